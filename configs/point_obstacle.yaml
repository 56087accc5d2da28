# Issue 16's case: a planar point with velocity input, from (0, 0) to (5, 5), with a circular obstacle
# of radius 1 at (2.5, 2.5) right on the straight line. Written as expressions, as a user would.
# ID-VMC-VI's VMC line from the current state to the command crosses the obstacle; the reference is
# re-chosen on a tangent from the command (reference.keep_clear, docs/method.md), and a step with no
# feasible candidate uses the constraint-safe fallback. Every executed step is checked against the obstacle.
# Regenerate: vmcdp run configs/point_obstacle.yaml   (VI takes about 1.5 min of CPU, the ID methods seconds)
name: point_obstacle
system:
  kind: expression
  states: [px, py]
  controls: [ux, uy]
  drift: [px, py]                        # x+ = x + T u
  input_matrix: [[T, 0], [0, T]]
  u_lower: [-1.0, -1.0]                  # |u_i| <= 1 m/s
  u_upper: [1.0, 1.0]
cost:                                    # L = T [(x_d - x)^T Q (x_d - x) + u^T R u]
  kind: quadratic
  Q: [1.0, 1.0]
  R: [0.01, 0.01]
constraints:
  obstacles:
    - {center: [2.5, 2.5], radius: 1.0, name: O1}
grid:                                    # VI and ID-VI: 51 x 51 nodes, spacing 0.1 m; (5, 5) is a node
  lower: [0.0, 0.0]
  upper: [5.0, 5.0]
  nodes: 51
action_grid:                             # VI only: 21 values per axis on [-1, 1]
  nodes: 21
pcp:                                     # ID-VMC-VI: 51 PCP nodes on [0, 1]
  nodes: 51
  v_max: 1.0
reference:
  rule: current_state                    # re-chosen on a tangent from the command while the line is blocked
  keep_clear: true
command:
  steps:
    - {t: 0.0, value: [5.0, 5.0]}
solver:
  tol: 1.0e-6
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  lookahead: {max_steps: 80, reach_tol: 0.001}
adaptation:
  enabled: false
simulation:
  dt: 0.1
  horizon: 15.0
  initial_state: [0.0, 0.0]
  stop_at_target: true
  target_tol: 0.1
methods: [vi, id-vi, id-vmc-vi]
