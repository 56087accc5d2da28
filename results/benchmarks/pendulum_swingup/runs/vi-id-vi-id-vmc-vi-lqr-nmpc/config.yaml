name: pendulum_swingup
paper_reference: null
system:
  kind: expression
  states:
  - th
  - w
  controls:
  - u
  parameters: []
  constants:
    g: 10.0
    m: 1.0
    l: 1.0
  angles:
  - th
  drift:
  - th + T * w + T**2 * 3 * g / (2 * l) * sin(th)
  - w + T * 3 * g / (2 * l) * sin(th)
  input_matrix:
  - - 3 * T**2 / (m * l**2)
  - - 3 * T / (m * l**2)
  u_lower:
  - -2.0
  u_upper:
  - 2.0
  time: discrete
  discretization: null
  velocities: []
cost:
  kind: quadratic
  Q:
  - 1.0
  - 0.1
  R:
  - 0.001
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -3.141592653589793
  - -8.0
  upper:
  - 3.141592653589793
  - 8.0
  nodes:
  - 61
  - 41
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
  dt: 0.05
  horizon: 10.0
  initial_state:
  - 3.141592653589793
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
- vi
- id-vi
- id-vmc-vi
- lqr
- nmpc
