# Benchmark (issue 24): the cart-pole of Barto, Sutton and Anderson (1983, IEEE Trans. SMC 13(5), 834-846),
# with the constants and integrator of Gymnasium's CartPole-v1 (gymnasium/envs/classic_control/cartpole.py):
# cart mass mc = 1.0 kg, pole mass mp = 0.1 kg, pole half-length l = 0.5 m, g = 9.8, dt = 0.02 s, force
# |F| <= 10 N (continuous here; CartPole-v1 applies +-10), frictionless. With M = mc + mp and
#   h = (F + mp l w^2 sin(th)) / M,
#   th'' = (g sin(th) - cos(th) h) / (l (4/3 - mp cos(th)^2 / M)),
#   x''  = h - mp l th'' cos(th) / M,
# both affine in F; explicit Euler as CartPole-v1 ("euler"): x+ = x + dt v, v+ = v + dt x'', th+ = th + dt w,
# w+ = w + dt th''. The drift below is these at F = 0, the input column their derivative in F.
# th = 0 is the pole upright. Start x = 0.5, th = 0.2 at rest; command all zero.
# Not part of the paper's class: G has rank 1 < n = 4.
# Regenerate: vmcdp compare configs/benchmarks/cartpole.yaml --methods id-vmc-vi,lqr,nmpc
#             --out results/benchmarks/cartpole
# (the committed result; vmcdp run ... --dry-run estimates a run of the other two on the 2-core machine
# at VI 27.5 s - 7.6 h, ID-VI 42.5 min: add them with --methods vi,id-vi,id-vmc-vi,lqr,nmpc)
name: cartpole
system:
  kind: expression
  states: [x, v, th, w]
  controls: [F]
  constants: {g: 9.8, mc: 1.0, mp: 0.1, l: 0.5}
  drift:
    - "x + T * v"
    - "v + T * (mp * l * w**2 * sin(th) / (mc + mp) - mp * l * cos(th) / (mc + mp) * (g * sin(th) - cos(th) * mp * l * w**2 * sin(th) / (mc + mp)) / (l * (4 / 3 - mp * cos(th)**2 / (mc + mp))))"
    - "th + T * w"
    - "w + T * (g * sin(th) - cos(th) * mp * l * w**2 * sin(th) / (mc + mp)) / (l * (4 / 3 - mp * cos(th)**2 / (mc + mp)))"
  input_matrix:
    - ["0"]
    - ["T * (1 / (mc + mp) + mp * l * cos(th)**2 / (mc + mp)**2 / (l * (4 / 3 - mp * cos(th)**2 / (mc + mp))))"]
    - ["0"]
    - ["-T * cos(th) / (mc + mp) / (l * (4 / 3 - mp * cos(th)**2 / (mc + mp)))"]
  u_lower: [-10.0]
  u_upper: [10.0]
cost:
  kind: quadratic
  Q: [1.0, 0.1, 1.0, 0.1]
  R: [0.01]
grid:                      # 9 x 9 x 11 x 11 nodes; zero is a node of every axis
  lower: [-2.0, -3.0, -0.5, -2.5]
  upper: [2.0, 3.0, 0.5, 2.5]
  nodes: [9, 9, 11, 11]
action_grid:
  nodes: 21
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
command:
  steps:
    - {t: 0.0, value: [0.0, 0.0, 0.0, 0.0]}
solver:
  id_steps: auto
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
nmpc:
  horizon: 50
adaptation:
  enabled: false
simulation:
  dt: 0.02
  horizon: 5.0
  initial_state: [0.5, 0.0, 0.2, 0.0]
  target_tol: 0.05
methods: [vi, id-vi, id-vmc-vi, lqr, nmpc]
