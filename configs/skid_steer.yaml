# Example 2 of the paper (Section 6.2, Table 2): skid-steer vehicle, minimum time to (10, 10)
# around two circular obstacles, with an unknown turn-rate bias b_c = -3 deg/s.
# Regenerate: vmcdp run configs/skid_steer.yaml
name: skid_steer
paper_reference: table2
system:
  kind: skid_steer         # eq. 50; state (x, y, heading), control (V, omega), parameter b_c (rad/s)
  v_max: 2.0               # 0 <= V <= 2 m/s
  omega_max_deg: 30.0      # |omega| <= 30 deg/s
cost:
  kind: minimum_time       # L = T: the performance index is the arrival time in seconds
constraints:
  obstacles:
    - {center: [7.0, 7.0], radius: 2.0, name: O1}
    - {center: [4.0, 3.0], radius: 2.0, name: O2}
grid:                      # ID-VI: planar position, 100 x 100 nodes; (10, 10) is a node
  lower: [0.0, 0.0]
  upper: [10.0, 10.0]
  nodes: 100
pcp:                       # ID-VMC-VI: 100 PCP nodes on [0, 1]
  nodes: 100
  v_max: 1.0
reference:                 # where the upper tangent of O1 through the target meets y = 0: (4 sqrt(14) - 8, 0)
  rule: tangent_to_obstacle
  obstacle: 0
  line_dim: 1
  line_value: 0.0
  side: upper
command:
  steps:
    - {t: 0.0, value: [10.0, 10.0]}
solver:
  tol: 1.0e-6
  max_sweeps: 2000
  warm_start: true
  penalty: 1000.0
  # The lookahead tolerance must be far below the 0.101 m candidate spacing; see docs/method.md.
  lookahead: {max_steps: 150, reach_tol: 0.001}
adaptation:                # eq. 40 on the bias
  enabled: true
  true_values: [-0.05235987755982988]      # -3 deg/s
  initial_estimate: [0.0]
  step_size: 10.0
simulation:
  dt: 0.1
  horizon: 20.0            # time limit; a run that has not arrived by then is reported as not reached
  initial_state: [0.0, 0.0, 0.0]   # at the origin, facing north (heading 0 along +x)
  stop_at_target: true
  target_tol: 0.1          # reach_tol of the run: within 0.1 m of the target
methods: [id-vmc-vi, id-vi]
