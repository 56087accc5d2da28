name: uav_expressions
paper_reference: null
system:
  kind: expression
  states:
  - wx
  - wy
  - wz
  controls:
  - ux
  - uy
  - uz
  parameters:
  - Ixx
  - Iyy
  - Izz
  - Ixy
  - Ixz
  - Iyz
  constants: {}
  angles: []
  drift:
  - wx - T * ((Iyy*Izz - Iyz**2) * (wy*(Ixz*wx + Iyz*wy + Izz*wz) - wz*(Ixy*wx + Iyy*wy
    + Iyz*wz)) + (-Ixy*Izz + Ixz*Iyz) * (-wx*(Ixz*wx + Iyz*wy + Izz*wz) + wz*(Ixx*wx
    + Ixy*wy + Ixz*wz)) + (Ixy*Iyz - Ixz*Iyy) * (wx*(Ixy*wx + Iyy*wy + Iyz*wz) - wy*(Ixx*wx
    + Ixy*wy + Ixz*wz))) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
    - Ixz**2*Iyy)
  - wy - T * ((-Ixy*Izz + Ixz*Iyz) * (wy*(Ixz*wx + Iyz*wy + Izz*wz) - wz*(Ixy*wx +
    Iyy*wy + Iyz*wz)) + (Ixx*Izz - Ixz**2) * (-wx*(Ixz*wx + Iyz*wy + Izz*wz) + wz*(Ixx*wx
    + Ixy*wy + Ixz*wz)) + (-Ixx*Iyz + Ixy*Ixz) * (wx*(Ixy*wx + Iyy*wy + Iyz*wz) -
    wy*(Ixx*wx + Ixy*wy + Ixz*wz))) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
    - Ixz**2*Iyy)
  - wz - T * ((Ixy*Iyz - Ixz*Iyy) * (wy*(Ixz*wx + Iyz*wy + Izz*wz) - wz*(Ixy*wx +
    Iyy*wy + Iyz*wz)) + (-Ixx*Iyz + Ixy*Ixz) * (-wx*(Ixz*wx + Iyz*wy + Izz*wz) + wz*(Ixx*wx
    + Ixy*wy + Ixz*wz)) + (Ixx*Iyy - Ixy**2) * (wx*(Ixy*wx + Iyy*wy + Iyz*wz) - wy*(Ixx*wx
    + Ixy*wy + Ixz*wz))) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
    - Ixz**2*Iyy)
  input_matrix:
  - - T * (Iyy*Izz - Iyz**2) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
    - T * (-Ixy*Izz + Ixz*Iyz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
    - T * (Ixy*Iyz - Ixz*Iyy) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
  - - T * (-Ixy*Izz + Ixz*Iyz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
    - T * (Ixx*Izz - Ixz**2) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
    - T * (-Ixx*Iyz + Ixy*Ixz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
  - - T * (Ixy*Iyz - Ixz*Iyy) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
    - T * (-Ixx*Iyz + Ixy*Ixz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
    - T * (Ixx*Iyy - Ixy**2) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz
      - Ixz**2*Iyy)
  u_lower:
  - -0.8
  - -0.8
  - -0.8
  u_upper:
  - 0.8
  - 0.8
  - 0.8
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
  - 0.07
  - 0.07
  - 0.1
  - 0.0
  - 0.0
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
methods:
- id-vmc-vi
- id-vi
