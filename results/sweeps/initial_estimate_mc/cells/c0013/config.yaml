name: uav
paper_reference: table1
system:
  kind: uav_rates
  u_max: 0.8
cost:
  kind: quadratic
  Q:
  - 1.0
  - 1.0
  - 1.0
  R:
  - 0.01
  - 0.01
  - 0.01
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -1.0
  - -1.0
  - -1.0
  upper:
  - 3.0
  - 3.0
  - 3.0
  nodes: 41
action_grid:
  nodes: 41
  lower: null
  upper: null
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
  point: null
  obstacle: null
  line_dim: 1
  line_value: 0.0
  side: upper
  keep_clear: true
  margin: 0.01
command:
  steps:
  - t: 0.0
    value:
    - 2.0
    - 2.0
    - 1.0
  waypoints: []
solver:
  tol: 1.0e-06
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  chunk_mib: 32.0
  backend: numba
  lookahead:
    max_steps: 60
    reach_tol: 1.0e-06
    prune: true
  vi:
    scheme: modified_policy_iteration
    evaluation_sweeps: 20
  id_steps: auto
  saturation: per_axis
adaptation:
  enabled: true
  derivative: predicted
  true_values:
  - 0.09
  - 0.05
  - 0.3
  - 0.0
  - 0.01
  - 0.0
  initial_estimate:
  - 0.12442596132844355
  - 0.052245831092751244
  - 0.13096031458705734
  - 0.0
  - 0.015611060988076788
  - 0.0
  step_size:
  - 0.001
  - 0.001
  - 0.001
  - 0.0001
  - 0.0001
  - 0.0001
  lower: null
  upper: null
  max_consecutive_rejections: 25
simulation:
  dt: 0.1
  horizon: 20.0
  initial_state:
  - 0.0
  - 0.0
  - 0.0
  stop_at_target: false
  target_tol: 0.05
  max_off_grid_steps: 20
  error_dims: null
nmpc:
  horizon: 10
  terminal_weight: 1.0
  max_iter: 100
  tol: 1.0e-08
  constraint_tol: 1.0e-06
  obstacle_margin: 0.0
  solver: ipopt
  qp_solver: null
plant:
  kind: model
methods:
- id-vmc-vi
- id-vi
