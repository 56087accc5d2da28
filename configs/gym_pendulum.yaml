# Real plant (issue 27): gymnasium's Pendulum-v1 in the closed loop, scored by its own reward.
# The model is written from the environment's source, gymnasium/envs/classic_control/pendulum.py (gymnasium 1.x):
#   __init__: max_speed = 8, max_torque = 2.0, dt = 0.05, g = 10.0 (default), m = l = 1.0;
#   step: u clipped to [-2, 2]; costs = angle_normalize(th)^2 + 0.1 thdot^2 + 0.001 u^2 (reward = -costs, at the
#   state before the step); newthdot = thdot + (3 g / (2 l) sin(th) + 3 / (m l^2) u) dt, clipped to [-8, 8];
#   newth = th + newthdot dt; never terminates; the TimeLimit of its registration truncates at 200 steps;
#   reset: th ~ U[-pi, pi], thdot ~ U[-1, 1]; observation (cos th, sin th, thdot) as float32.
# (gymnasium 1.4.0: pendulum.py lines 102-108 __init__, 126-147 step with the cost at 136 and the step at
# 138-140, 162 reset, 171 the observation, 281 angle_normalize; envs/__init__.py lines 49-51 register
# Pendulum-v1 with max_episode_steps=200 and no reward_threshold.)
# So the continuous model th' = w, w' = 3 g / (2 l) sin(th) + 3 / (m l^2) u with the semi-implicit step (the
# velocity first, then the angle with the new velocity) is the environment's own step, except the clip of
# |w| at 8 (not control-affine); the grid's rate axis spans [-8, 8] instead. th = 0 is upright.
# Cost = the environment's: Q = diag(1, 0.1), R = 0.001 are its weights, and vmcdp's stage cost is
# L = T l = 0.05 (th^2 + 0.1 w^2 + 0.001 u^2), i.e. -0.05 x the reward of the same step (same state, same
# torque); the return reported is the environment's own reward summed over the episode.
# The observation map recovers th = atan2(sin, cos) in (-pi, pi] (angle_normalize's range) and w = thdot.
# Holding the pendulum horizontal needs 5 N m, more than the limit of 2: it must swing up.
# Regenerate: vmcdp compare configs/gym_pendulum.yaml --methods vi,id-vi,id-vmc-vi,lqr,nmpc
#             --out results/gym/pendulum
name: gym_pendulum
system:
  kind: expression
  states: [th, w]
  controls: [u]
  constants: {g: 10.0, m: 1.0, l: 1.0}
  angles: [th]
  time: continuous
  discretization: semi_implicit
  velocities: [w]
  drift:
    - "w"
    - "3 * g / (2 * l) * sin(th)"
  input_matrix:
    - ["0"]
    - ["3 / (m * l**2)"]
  u_lower: [-2.0]
  u_upper: [2.0]
cost:
  kind: quadratic
  Q: [1.0, 0.1]
  R: [0.001]
grid:                      # the angle axis spans a full turn (periodic); th = 0 and w = 0 are nodes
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
  dt: 0.05                 # the environment's dt (checked: a different one is refused)
  horizon: 10.0            # 200 steps, the environment's own time limit (which truncates first)
  initial_state: [3.141592653589793, 0.0]   # not used by the plant: every episode starts where its reset puts it
  target_tol: 0.05
plant:
  kind: gymnasium
  id: Pendulum-v1
  episodes: 100
  seed: 0                  # episode i resets with seed i
  trajectory_episodes: 3   # trajectory.csv keeps the per-step rows of the 3 episodes plotted (all 100: ~250 MB)
  observation: ["atan2(obs1, obs0)", "obs2"]
methods: [vi, id-vi, id-vmc-vi, lqr, nmpc]
