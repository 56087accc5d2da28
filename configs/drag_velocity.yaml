# A system written purely with expressions (not in the paper): the planar velocity of a
# hovering vehicle with quadratic air drag in a steady cross-wind, force input per axis.
#   v+ = v + T [ -(c/m) |v - w| (v - w) + u / m ],   |u_i| <= 1 N
# The drag coefficient c is unknown (true 0.3, first guess 0.1) and adapted by eq. 40.
# Two velocity steps exercise a piecewise-constant command.
# Regenerate: vmcdp run configs/drag_velocity.yaml   (all three methods; about a minute)
name: drag_velocity
system:
  kind: expression
  states: [vx, vy]
  controls: [fx, fy]
  parameters: [c]
  constants: {m: 0.5, wx: 0.4, wy: -0.2}
  drift:
    - "vx - T * c / m * sqrt((vx - wx)**2 + (vy - wy)**2) * (vx - wx)"
    - "vy - T * c / m * sqrt((vx - wx)**2 + (vy - wy)**2) * (vy - wy)"
  input_matrix:
    - ["T / m", "0"]
    - ["0", "T / m"]
  u_lower: [-1.0, -1.0]
  u_upper: [1.0, 1.0]
cost:
  kind: expression
  state: "(vx_d - vx)**2 + (vy_d - vy)**2"
  control: "0.05 * (fx**2 + fy**2)"
grid:                      # commands (1, 0.5) and (-0.5, 1) are nodes
  lower: [-1.5, -1.5]
  upper: [2.0, 2.0]
  nodes: 36
action_grid:
  nodes: 21
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
command:
  steps:
    - {t: 0.0, value: [1.0, 0.5]}
    - {t: 5.0, value: [-0.5, 1.0]}
solver:
  tol: 1.0e-6
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:
  enabled: true
  true_values: [0.3]
  initial_estimate: [0.1]
  step_size: 0.5
  lower: [0.0]
  upper: [5.0]
simulation:
  dt: 0.1
  horizon: 10.0
  initial_state: [0.0, 0.0]
  target_tol: 0.05
methods: [id-vmc-vi, id-vi, vi]
