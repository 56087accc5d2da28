# A system outside the paper's invertible class (issue 10): a damped pendulum held upright,
# angle th from the upright (rad) and rate w (rad/s), torque input, semi-implicit Euler,
#   w+ = w + T (g/l sin(th) - b w + u / (m l^2)),   th+ = th + T w+,   |u| <= 12 N m.
# G = (T^2, T) / (m l^2) has rank 1 < n = 2, so the one-step ID law cannot reach arbitrary nearby
# states. solver.id_steps: 6 (0.3 s) takes the first of six controls that bring the nominal model to
# the state-to-reach (Gauss-Newton on the nonlinear six-step map); auto would give 2 (deadbeat, more
# aggressive). The VMC line runs from the fixed point (0.5, 0), so its points are states the pendulum
# can be held at. The damping b is unknown (true 0.5, first guess 0.2) and adapted.
# Regenerate: vmcdp run configs/pendulum.yaml   (all three methods)
name: pendulum
system:
  kind: expression
  states: [th, w]
  controls: [u]
  parameters: [b]
  constants: {g: 9.81, l: 1.0, m: 1.0}
  angles: [th]
  drift:
    - "th + T * w + T**2 * (g / l * sin(th) - b * w)"
    - "w + T * (g / l * sin(th) - b * w)"
  input_matrix:
    - ["T**2 / (m * l**2)"]
    - ["T / (m * l**2)"]
  u_lower: [-12.0]
  u_upper: [12.0]
cost:
  kind: quadratic
  Q: [1.0, 0.1]
  R: [0.001]
grid:                      # 0 and the initial state (0.5, 0) are nodes
  lower: [-0.5, -2.0]
  upper: [1.0, 1.0]
  nodes: 31
action_grid:
  nodes: 25
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: point
  point: [0.5, 0.0]
command:
  steps:
    - {t: 0.0, value: [0.0, 0.0]}
solver:
  id_steps: 6
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:
  enabled: true
  true_values: [0.5]
  initial_estimate: [0.2]
  step_size: 0.5
  lower: [0.0]
  upper: [5.0]
simulation:
  dt: 0.05
  horizon: 5.0
  initial_state: [0.5, 0.0]
  target_tol: 0.05
methods: [id-vmc-vi, id-vi, vi]
