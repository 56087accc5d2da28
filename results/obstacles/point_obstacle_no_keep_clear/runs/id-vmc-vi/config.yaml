name: point_obstacle
paper_reference: null
system:
  kind: expression
  states:
  - px
  - py
  controls:
  - ux
  - uy
  parameters: []
  constants: {}
  angles: []
  drift:
  - px
  - py
  input_matrix:
  - - T
    - 0.0
  - - 0.0
    - T
  u_lower:
  - -1.0
  - -1.0
  u_upper:
  - 1.0
  - 1.0
  time: discrete
  discretization: null
  velocities: []
cost:
  kind: quadratic
  Q:
  - 1.0
  - 1.0
  R:
  - 0.01
  - 0.01
constraints:
  obstacles:
  - center:
    - 2.5
    - 2.5
    radius: 1.0
    dims:
    - 0
    - 1
    name: O1
  state_bounds: null
grid:
  lower:
  - 0.0
  - 0.0
  upper:
  - 5.0
  - 5.0
  nodes: 51
action_grid:
  nodes: 21
  lower: null
  upper: null
pcp:
  nodes: 51
  v_max: 1.0
reference:
  rule: current_state
  point: null
  obstacle: null
  line_dim: 1
  line_value: 0.0
  side: upper
  keep_clear: false
  margin: 0.01
command:
  steps:
  - t: 0.0
    value:
    - 5.0
    - 5.0
  waypoints: []
solver:
  tol: 1.0e-06
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  chunk_mib: 32.0
  backend: numba
  lookahead:
    max_steps: 80
    reach_tol: 0.001
    prune: true
  vi:
    scheme: modified_policy_iteration
    evaluation_sweeps: 20
  id_steps: auto
  saturation: per_axis
adaptation:
  enabled: false
  derivative: predicted
  true_values: []
  initial_estimate: []
  step_size: 0.0
  lower: null
  upper: null
  max_consecutive_rejections: 25
simulation:
  dt: 0.1
  horizon: 15.0
  initial_state:
  - 0.0
  - 0.0
  stop_at_target: true
  target_tol: 0.1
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
- vi
- id-vi
- id-vmc-vi
