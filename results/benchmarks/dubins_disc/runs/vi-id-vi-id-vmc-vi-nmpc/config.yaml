name: dubins_disc
paper_reference: null
system:
  kind: expression
  states:
  - x
  - y
  - th
  controls:
  - w
  parameters: []
  constants:
    V: 1.0
  angles:
  - th
  drift:
  - x + T * V * cos(th)
  - y + T * V * sin(th)
  - th
  input_matrix:
  - - '0'
  - - '0'
  - - T
  u_lower:
  - -1.0
  u_upper:
  - 1.0
  time: discrete
  discretization: null
  velocities: []
cost:
  kind: minimum_time
constraints:
  obstacles:
  - center:
    - 3.0
    - 0.0
    radius: 1.0
    dims:
    - 0
    - 1
    name: disc
  state_bounds: null
grid:
  lower:
  - -1.0
  - -3.0
  - -3.141592653589793
  upper:
  - 7.0
  - 3.0
  - 3.141592653589793
  nodes:
  - 33
  - 25
  - 25
action_grid:
  nodes: 21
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
    - 6.0
    - 0.0
    - 0.0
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
    reach_tol: 0.01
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
  - 0.0
  stop_at_target: true
  target_tol: 0.2
  max_off_grid_steps: 20
  error_dims:
  - 0
  - 1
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
- nmpc
