name: drag_velocity
paper_reference: null
system:
  kind: expression
  states:
  - vx
  - vy
  controls:
  - fx
  - fy
  parameters:
  - c
  constants:
    m: 0.5
    wx: 0.4
    wy: -0.2
  angles: []
  drift:
  - vx - T * c / m * sqrt((vx - wx)**2 + (vy - wy)**2) * (vx - wx)
  - vy - T * c / m * sqrt((vx - wx)**2 + (vy - wy)**2) * (vy - wy)
  input_matrix:
  - - T / m
    - '0'
  - - '0'
    - T / m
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
  kind: expression
  state: (vx_d - vx)**2 + (vy_d - vy)**2
  control: 0.05 * (fx**2 + fy**2)
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -1.5
  - -1.5
  upper:
  - 2.0
  - 2.0
  nodes: 36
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
    - 1.0
    - 0.5
  - t: 5.0
    value:
    - -0.5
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
  - 0.3
  initial_estimate:
  - 0.1
  step_size: 0.5
  lower:
  - 0.0
  upper:
  - 5.0
  max_consecutive_rejections: 25
simulation:
  dt: 0.1
  horizon: 10.0
  initial_state:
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
- vi
