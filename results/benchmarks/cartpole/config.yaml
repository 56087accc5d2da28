name: cartpole
paper_reference: null
system:
  kind: expression
  states:
  - x
  - v
  - th
  - w
  controls:
  - F
  parameters: []
  constants:
    g: 9.8
    mc: 1.0
    mp: 0.1
    l: 0.5
  angles: []
  drift:
  - x + T * v
  - v + T * (mp * l * w**2 * sin(th) / (mc + mp) - mp * l * cos(th) / (mc + mp) *
    (g * sin(th) - cos(th) * mp * l * w**2 * sin(th) / (mc + mp)) / (l * (4 / 3 -
    mp * cos(th)**2 / (mc + mp))))
  - th + T * w
  - w + T * (g * sin(th) - cos(th) * mp * l * w**2 * sin(th) / (mc + mp)) / (l * (4
    / 3 - mp * cos(th)**2 / (mc + mp)))
  input_matrix:
  - - '0'
  - - T * (1 / (mc + mp) + mp * l * cos(th)**2 / (mc + mp)**2 / (l * (4 / 3 - mp *
      cos(th)**2 / (mc + mp))))
  - - '0'
  - - -T * cos(th) / (mc + mp) / (l * (4 / 3 - mp * cos(th)**2 / (mc + mp)))
  u_lower:
  - -10.0
  u_upper:
  - 10.0
  time: discrete
  discretization: null
  velocities: []
cost:
  kind: quadratic
  Q:
  - 1.0
  - 0.1
  - 1.0
  - 0.1
  R:
  - 0.01
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -2.0
  - -3.0
  - -0.5
  - -2.5
  upper:
  - 2.0
  - 3.0
  - 0.5
  - 2.5
  nodes:
  - 9
  - 9
  - 11
  - 11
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
  - 0.5
  - 0.0
  - 0.2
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
