name: planar_quadrotor
paper_reference: null
system:
  kind: expression
  states:
  - x
  - z
  - th
  - vx
  - vz
  - w
  controls:
  - u1
  - u2
  parameters: []
  constants:
    g: 9.81
    m: 1.0
    L: 0.25
    I: 0.01
  angles: []
  drift:
  - x + T * vx
  - z + T * vz
  - th + T * w
  - vx
  - vz - T * g
  - w
  input_matrix:
  - - '0'
    - '0'
  - - '0'
    - '0'
  - - '0'
    - '0'
  - - -T * sin(th) / m
    - -T * sin(th) / m
  - - T * cos(th) / m
    - T * cos(th) / m
  - - T * L / I
    - -T * L / I
  u_lower:
  - 0.0
  - 0.0
  u_upper:
  - 10.0
  - 10.0
  time: discrete
  discretization: null
  velocities: []
cost:
  kind: quadratic
  Q:
  - 1.0
  - 1.0
  - 0.1
  - 0.1
  - 0.1
  - 0.01
  R:
  - 0.01
  - 0.01
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -0.5
  - -0.5
  - -0.5
  - -2.0
  - -2.0
  - -3.0
  upper:
  - 1.5
  - 1.5
  - 0.5
  - 2.0
  - 2.0
  - 3.0
  nodes: 5
action_grid:
  nodes: 5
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
    - 1.0
    - 1.0
    - 0.0
    - 0.0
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
  dt: 0.02
  horizon: 5.0
  initial_state:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  stop_at_target: false
  target_tol: 0.05
  max_off_grid_steps: 20
  error_dims: null
nmpc:
  horizon: 50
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
