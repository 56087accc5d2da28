name: gym_mountain_car
paper_reference: null
system:
  kind: expression
  states:
  - p
  - v
  controls:
  - u
  parameters: []
  constants:
    power: 0.0015
  angles: []
  drift:
  - v
  - -0.0025 * cos(3 * p)
  input_matrix:
  - - '0'
  - - power
  u_lower:
  - -1.0
  u_upper:
  - 1.0
  time: continuous
  discretization: semi_implicit
  velocities:
  - v
cost:
  kind: quadratic
  Q:
  - 0.003
  - 0.0
  R:
  - 0.1
constraints:
  obstacles: []
  state_bounds: null
grid:
  lower:
  - -1.2
  - -0.07
  upper:
  - 0.6
  - 0.07
  nodes:
  - 73
  - 57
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
    - 0.5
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
  dt: 1.0
  horizon: 999.0
  initial_state:
  - -0.5
  - 0.0
  stop_at_target: false
  target_tol: 0.05
  max_off_grid_steps: 20
  error_dims:
  - 0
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
  kind: gymnasium
  id: MountainCarContinuous-v0
  make_kwargs: {}
  episodes: 100
  seed: 0
  max_episode_steps: null
  observation:
  - obs0
  - obs1
  action: null
  solved_return: null
  trajectory_episodes: 3
methods:
- vi
- id-vi
- id-vmc-vi
- lqr
- nmpc
