# Example 1 of the paper (Section 6.1, Table 1): UAV angular-rate tracking.
# Step commands (2, 2, 1) rad/s for 20 s from rest, T = 0.1 s, |u_i| <= 0.8 N m.
# Regenerate: vmcdp run configs/uav.yaml            (ID-VMC-VI and ID-VI)
#             vmcdp run configs/uav.yaml --method vi (classical VI, 41^3 x 41^3; long)
name: uav
paper_reference: table1   # vmcdp compare shows configs/paper_tables.yaml:table1 beside our numbers
system:
  kind: uav_rates          # eq. 47; parameters (Ixx, Iyy, Izz, Ixy, Ixz, Iyz), kg m^2
  u_max: 0.8
cost:                      # eq. 49 as a rate: L = T [(x_d - x)^T Q (x_d - x) + u^T R u]
  kind: quadratic
  Q: [1.0, 1.0, 1.0]
  R: [0.01, 0.01, 0.01]
grid:                      # VI and ID-VI state grid; 2, 2 and 1 are nodes
  lower: [-1.0, -1.0, -1.0]
  upper: [3.0, 3.0, 3.0]
  nodes: 41
action_grid:               # VI only: [-0.8, 0.8] per axis
  nodes: 41
pcp:                       # ID-VMC-VI: 41 PCP nodes on [0, 1]
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state      # x_ref = the current state, re-chosen every step
command:
  steps:
    - {t: 0.0, value: [2.0, 2.0, 1.0]}
solver:
  tol: 1.0e-6
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:                # eq. 40
  enabled: true
  true_values: [0.09, 0.05, 0.3, 0.0, 0.01, 0.0]
  initial_estimate: [0.07, 0.07, 0.1, 0.0, 0.0, 0.0]
  # Diagonal step-size matrix: principal moments 1e-3, products of inertia 1e-4.
  # See docs/method.md ("Adaptation step size") for how this was chosen.
  step_size: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-4, 1.0e-4, 1.0e-4]
simulation:
  dt: 0.1
  horizon: 20.0
  initial_state: [0.0, 0.0, 0.0]
  stop_at_target: false
  target_tol: 0.05
methods: [id-vmc-vi, id-vi]
