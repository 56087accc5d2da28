name: double_integrator
paper_reference: null
system:
  kind: expression
  states:
  - p
  - v
  controls:
  - f
  parameters: []
  constants: {}
  angles: []
  drift:
  - p + T * v
  - v
  input_matrix:
  - - T**2 / 2
  - - T
  u_lower:
  - -1.0
  u_upper:
  - 1.0
  time: discrete
  discretization: null
  velocities: []
cost:
  kind: quadratic
  Q:
  - 1.0
  - 0.1
  R:
  - 0.1
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -0.5
  - -1.5
  upper:
  - 1.5
  - 0.5
  nodes: 41
action_grid:
  nodes: 21
  lower: null
  upper: null
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: point
  point:
  - 1.0
  - 0.0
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
    max_steps: 60
    reach_tol: 1.0e-06
    prune: true
  vi:
    scheme: modified_policy_iteration
    evaluation_sweeps: 20
  id_steps: 10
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
  horizon: 8.0
  initial_state:
  - 1.0
  - 0.0
  stop_at_target: false
  target_tol: 0.02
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
- vi
