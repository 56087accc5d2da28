# Benchmark (issue 24): the pendulum swing-up of Gymnasium's Pendulum-v1, written from its public physics
# (Gymnasium documentation, "Pendulum" environment, and its source gymnasium/envs/classic_control/pendulum.py):
#   th'' = 3 g / (2 l) sin(th) + 3 / (m l^2) u,   g = 10, m = l = 1,   |u| <= 2,   dt = 0.05,
# th = 0 upright, semi-implicit Euler (the rate first, then the angle with the new rate):
#   w+ = w + dt (3 g / (2 l) sin(th) + 3 / (m l^2) u),   th+ = th + dt w+.
# Pendulum-v1's clip of the rate to |w| <= 8 is not control-affine; the grid's rate axis spans it instead.
# Its reward is -(th^2 + 0.1 w^2 + 0.001 u^2): the quadratic cost below. The torque (2) is far below the one
# that holds the pendulum horizontal (3 g / (2 l) / (3 / (m l^2)) = 5): it must swing to gain energy,
# i.e. first move away from the command. Start hanging down (th = pi), command upright at rest.
# Not part of the paper's class: G = (3 dt^2, 3 dt) has rank 1 < n = 2.
# Regenerate: vmcdp compare configs/benchmarks/pendulum_swingup.yaml --methods vi,id-vi,id-vmc-vi,lqr,nmpc
#             --out results/benchmarks/pendulum_swingup
name: pendulum_swingup
system:
  kind: expression
  states: [th, w]
  controls: [u]
  constants: {g: 10.0, m: 1.0, l: 1.0}
  angles: [th]
  drift:
    - "th + T * w + T**2 * 3 * g / (2 * l) * sin(th)"
    - "w + T * 3 * g / (2 * l) * sin(th)"
  input_matrix:
    - ["3 * T**2 / (m * l**2)"]
    - ["3 * T / (m * l**2)"]
  u_lower: [-2.0]
  u_upper: [2.0]
cost:
  kind: quadratic
  Q: [1.0, 0.1]
  R: [0.001]
grid:                      # the angle axis spans a full turn (periodic); 61 x 41 nodes, th = 0 and w = 0 are nodes
  lower: [-3.141592653589793, -8.0]
  upper: [3.141592653589793, 8.0]
  nodes: [61, 41]
action_grid:
  nodes: 21
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
command:
  steps:
    - {t: 0.0, value: [0.0, 0.0]}
solver:
  id_steps: auto
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
nmpc:
  horizon: 10
adaptation:
  enabled: false
simulation:
  dt: 0.05
  horizon: 10.0
  initial_state: [3.141592653589793, 0.0]
  target_tol: 0.05
methods: [vi, id-vi, id-vmc-vi, lqr, nmpc]
