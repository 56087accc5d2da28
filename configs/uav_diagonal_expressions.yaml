# Example 1's UAV with a diagonal inertia, written as expressions (issue 30): eq. 47 with
# I = diag(Ixx, Iyy, Izz), so (w x I w)_x = (Izz - Iyy) wy wz (and cyclic) and G = T diag(1/Ixx, 1/Iyy, 1/Izz).
# G is square with zero off-diagonal entries, so the generated ID step solves G u = r by one division per
# row (vmcdp_cli.model.codegen.DIAGONAL_SOLVE). Its twin is the built-in configs/uav.yaml: the same grid, cost,
# command and control box; the built-in estimates all six inertia entries and its plant has Ixz = 0.01, so
# the two runs differ slightly; with the same diagonal inertia and no adaptation they agree to 1e-9 on
# every method (tests/test_structure_codegen.py).
# Time it against its twin: vmcdp bench configs/uav.yaml --also configs/uav_diagonal_expressions.yaml -m id-vmc-vi -m id-vi
name: uav_diagonal_expressions
system:
  kind: expression
  states: [wx, wy, wz]
  controls: [ux, uy, uz]
  parameters: [Ixx, Iyy, Izz]
  drift:
    - "wx - T * (Izz - Iyy) * wy * wz / Ixx"
    - "wy - T * (Ixx - Izz) * wz * wx / Iyy"
    - "wz - T * (Iyy - Ixx) * wx * wy / Izz"
  input_matrix:
    - ["T / Ixx", "0", "0"]
    - ["0", "T / Iyy", "0"]
    - ["0", "0", "T / Izz"]
  u_lower: [-0.8, -0.8, -0.8]
  u_upper: [0.8, 0.8, 0.8]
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
  rule: current_state
command:
  steps:
    - {t: 0.0, value: [2.0, 2.0, 1.0]}
solver:
  tol: 1.0e-6
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:                # eq. 40 on the principal moments (the step sizes of configs/uav.yaml)
  enabled: true
  true_values: [0.09, 0.05, 0.3]
  initial_estimate: [0.07, 0.07, 0.1]
  step_size: [1.0e-3, 1.0e-3, 1.0e-3]
simulation:
  dt: 0.1
  horizon: 20.0
  initial_state: [0.0, 0.0, 0.0]
  stop_at_target: false
  target_tol: 0.05
methods: [id-vmc-vi, id-vi]
