name: skid_steer
paper_reference: table2
system:
  kind: skid_steer
  v_max: 2.0
  omega_max_deg: 30.0
cost:
  kind: minimum_time
constraints:
  obstacles:
  - center:
    - 7.0
    - 7.0
    radius: 2.0
    dims:
    - 0
    - 1
    name: O1
  - center:
    - 4.0
    - 3.0
    radius: 2.0
    dims:
    - 0
    - 1
    name: O2
  state_bounds: null
grid:
  lower:
  - 0.0
  - 0.0
  upper:
  - 10.0
  - 10.0
  nodes: 100
action_grid: null
pcp:
  nodes: 100
  v_max: 1.0
reference:
  rule: tangent_to_obstacle
  point: null
  obstacle: 0
  line_dim: 1
  line_value: 0.0
  side: upper
  keep_clear: true
  margin: 0.01
command:
  steps:
  - t: 0.0
    value:
    - 10.0
    - 10.0
  waypoints: []
solver:
  tol: 1.0e-06
  max_sweeps: 2000
  warm_start: true
  penalty: 1000.0
  chunk_mib: 32.0
  backend: numba
  lookahead:
    max_steps: 150
    reach_tol: 0.001
    prune: false
  vi:
    scheme: modified_policy_iteration
    evaluation_sweeps: 20
  id_steps: auto
  saturation: per_axis
adaptation:
  enabled: true
  derivative: predicted
  true_values:
  - -0.05235987755982988
  initial_estimate:
  - 0.0
  step_size: 10.0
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
- id-vmc-vi
- id-vi
