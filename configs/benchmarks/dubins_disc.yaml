# Benchmark (issue 24): the Dubins car (L. E. Dubins, 1957, Amer. J. Math. 79(3), 497-516: the shortest
# paths of a car of constant speed and bounded turning rate), minimum time around a disc that sits on the
# straight line from the start to the goal:
#   x' = V cos(th),   y' = V sin(th),   th' = w,   V = 1 m/s,   |w| <= 1 rad/s,
# explicit Euler with dt = 0.1 s (affine in w; the speed is fixed, so it is in the drift).
# Start (0, 0) heading 0, goal (6, 0) with any heading (arrival and errors use x and y only), disc of
# radius 1 m at (3, 0). The car must leave the straight line, i.e. first move away from the command.
# Not part of the paper's class: G = (0, 0, T) has rank 1 < n = 3.
# Regenerate: vmcdp compare configs/benchmarks/dubins_disc.yaml --methods vi,id-vi,id-vmc-vi,nmpc
#             --out results/benchmarks/dubins_disc       (lqr refuses minimum time; three methods fail
#             here: the table shows them with status failed, and compare exits 1)
name: dubins_disc
system:
  kind: expression
  states: [x, y, th]
  controls: [w]
  constants: {V: 1.0}
  angles: [th]
  drift:
    - "x + T * V * cos(th)"
    - "y + T * V * sin(th)"
    - "th"
  input_matrix:
    - ["0"]
    - ["0"]
    - ["T"]
  u_lower: [-1.0]
  u_upper: [1.0]
cost:
  kind: minimum_time
constraints:
  obstacles:
    - {center: [3.0, 0.0], radius: 1.0, name: disc}
grid:                      # 0.25 m in x and y, 15 deg in heading (periodic); (0, 0) and (6, 0) are nodes
  lower: [-1.0, -3.0, -3.141592653589793]
  upper: [7.0, 3.0, 3.141592653589793]
  nodes: [33, 25, 25]
action_grid:
  nodes: 21
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
  keep_clear: true
command:
  steps:
    - {t: 0.0, value: [6.0, 0.0, 0.0]}
solver:
  id_steps: auto
  lookahead: {max_steps: 80, reach_tol: 0.01}
adaptation:
  enabled: false
simulation:
  dt: 0.1
  horizon: 15.0
  initial_state: [0.0, 0.0, 0.0]
  stop_at_target: true
  target_tol: 0.2
  error_dims: [0, 1]
methods: [vi, id-vi, id-vmc-vi, nmpc]
