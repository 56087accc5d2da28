# A system outside the paper's invertible class (issue 10): a double integrator, position p and
# velocity v, one force input, exact zero-order-hold discretisation,
#   p+ = p + T v + T^2/2 f,   v+ = v + T f,   |f| <= 1.
# G = (T^2/2, T) has rank 1 < n = 2, so the paper's one-step ID law cannot reach arbitrary nearby
# states (solver.id_steps: 1 gets a warning from validate). solver.id_steps: auto would use the
# two-step law (the controllability index): deadbeat, gains of order 1/T^2, saturated nearly always,
# and it overshoots. A ten-step law (1 s; the minimum-norm ten controls that reach the state-to-reach)
# is gentler. The VMC line runs from the fixed point (1, 0) to the command, so that every PCP point is
# a state the system can rest at (zero velocity): the ID law cannot hold a moving state.
# Regenerate: vmcdp run configs/double_integrator.yaml   (all three methods)
name: double_integrator
system:
  kind: expression
  states: [p, v]
  controls: [f]
  drift:
    - "p + T * v"
    - "v"
  input_matrix:
    - ["T**2 / 2"]
    - ["T"]
  u_lower: [-1.0]
  u_upper: [1.0]
cost:
  kind: quadratic
  Q: [1.0, 0.1]
  R: [0.1]
grid:                      # 0 and the initial state (1, 0) are nodes
  lower: [-0.5, -1.5]
  upper: [1.5, 0.5]
  nodes: 41
action_grid:
  nodes: 21
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: point
  point: [1.0, 0.0]
command:
  steps:
    - {t: 0.0, value: [0.0, 0.0]}
solver:
  id_steps: 10
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:
  enabled: false
simulation:
  dt: 0.1
  horizon: 8.0
  initial_state: [1.0, 0.0]
  target_tol: 0.02
methods: [id-vmc-vi, id-vi, vi]
