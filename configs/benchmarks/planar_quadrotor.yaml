# Benchmark (issue 24): the planar quadrotor (a quadrotor restricted to the vertical x-z plane), written
# from its public physics as in R. Tedrake, "Underactuated Robotics", chapter "Acrobots, cart-poles and
# quadrotors" (underactuated.mit.edu), with two rotor thrusts u1, u2 at arm length L from the centre:
#   m x'' = -(u1 + u2) sin(th),   m z'' = (u1 + u2) cos(th) - m g,   I th'' = L (u1 - u2),
# affine in the thrusts, explicit Euler with dt = 0.02 s. Constants chosen here: m = 1 kg, L = 0.25 m,
# I = 0.01 kg m^2, g = 9.81; thrusts in [0, 10] N (hover: m g / 2 = 4.905 N each).
# Task: hover at (0, 0) -> hover at (1, 1), all rates zero. States [x, z, th, vx, vz, w].
# Not part of the paper's class: G has rank 2 < n = 6; at zero thrust th does not steer x (rank of
# the r-step map < 6 for every r), at hover it does (validate diagnoses at the operating points).
# Regenerate: vmcdp compare configs/benchmarks/planar_quadrotor.yaml --methods id-vmc-vi,lqr,nmpc
#             --out results/benchmarks/planar_quadrotor
# (the committed result; vmcdp run ... --dry-run estimates a run of the other two on the 2-core machine
# at VI up to 11.6 h, ID-VI 3.6 h: add them with --methods vi,id-vi,id-vmc-vi,lqr,nmpc)
name: planar_quadrotor
system:
  kind: expression
  states: [x, z, th, vx, vz, w]
  controls: [u1, u2]
  constants: {g: 9.81, m: 1.0, L: 0.25, I: 0.01}
  drift:
    - "x + T * vx"
    - "z + T * vz"
    - "th + T * w"
    - "vx"
    - "vz - T * g"
    - "w"
  input_matrix:
    - ["0", "0"]
    - ["0", "0"]
    - ["0", "0"]
    - ["-T * sin(th) / m", "-T * sin(th) / m"]
    - ["T * cos(th) / m", "T * cos(th) / m"]
    - ["T * L / I", "-T * L / I"]
  u_lower: [0.0, 0.0]
  u_upper: [10.0, 10.0]
cost:
  kind: quadratic
  Q: [1.0, 1.0, 0.1, 0.1, 0.1, 0.01]
  R: [0.01, 0.01]
grid:                      # 5^6 nodes; 0 and 1 are nodes of x and z, 0 of every other axis
  lower: [-0.5, -0.5, -0.5, -2.0, -2.0, -3.0]
  upper: [1.5, 1.5, 0.5, 2.0, 2.0, 3.0]
  nodes: 5
action_grid:
  nodes: 5
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
command:
  steps:
    - {t: 0.0, value: [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]}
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
  initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  target_tol: 0.05
methods: [vi, id-vi, id-vmc-vi, lqr, nmpc]
