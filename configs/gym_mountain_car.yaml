# Real plant (issue 27): gymnasium's MountainCarContinuous-v0 in the closed loop, scored by its own reward.
# The model is written from the environment's source, gymnasium/envs/classic_control/continuous_mountain_car.py:
#   __init__: min_action = -1, max_action = 1, min_position = -1.2, max_position = 0.6, max_speed = 0.07,
#   goal_position = 0.45, goal_velocity = 0, power = 0.0015;
#   step: force = u clipped to [-1, 1]; velocity += force power - 0.0025 cos(3 position), clipped to
#   [-0.07, 0.07]; position += velocity, clipped to [-1.2, 0.6] (and velocity = 0 at the left wall);
#   terminated when position >= 0.45 and velocity >= 0; reward = 100 (when terminated) - 0.1 u^2;
#   the TimeLimit of its registration truncates at 999 steps; reward_threshold 90 ("solved");
#   reset: position ~ U[-0.6, -0.4], velocity 0; observation (position, velocity).
# (gymnasium 1.4.0: continuous_mountain_car.py lines 117-126 __init__, 153-176 step (the force clip at 153,
# the velocity at 155, the position at 160, termination at 169, the reward at 175-176: its -0.1 u^2 uses the
# unclipped action), 190 reset; envs/__init__.py lines 42-45 register MountainCarContinuous-v0 with
# max_episode_steps=999 and reward_threshold=90.0.)
# One environment step is one time unit: with T = 1 the continuous model p' = v, v' = power u - 0.0025 cos(3 p)
# and the semi-implicit step (the velocity first, then the position with the new velocity) is the environment's
# own step, except its clips (not control-affine): the grid spans the clipped box instead.
# Cost: not the environment's reward. The reward's +100 arrives once, at the goal, and ends the episode: it is a
# terminal bonus, which an undiscounted DP with V pinned to 0 at the command cannot write as a stage cost. The
# stage cost pulls the position to the command p = 0.5 (beyond the goal 0.45: the episode terminates on the way)
# with the reward's own control weight, l = q (p - 0.5)^2 + 0.1 u^2; the velocity is free (error_dims: [0]).
# The reward has no time penalty, only the 0.1 u^2: a smaller q spends less force and arrives later. q was chosen
# on seeds 1000-1003, not the 100 evaluation seeds (vmcdp compare ... --methods vi --set plant.episodes=4
# --set plant.seed=1000 --set cost.Q=[q,0.0]): VI's mean return for q = 1, 0.1, 0.01, 0.003, 0.001 was 94.6,
# 95.7, 98.0, 98.7, 99.1 with 80, 84, 168, 306, 539 steps; q = 0.003 is the smallest whose episodes all ended
# within half the 999-step limit. On the coarser 37 x 29 grid VI's policy wasted force (q = 1: 91.4).
# The return reported is the environment's own reward summed over the episode; solved means return >= 90.
# Regenerate: vmcdp compare configs/gym_mountain_car.yaml --methods vi,id-vi,id-vmc-vi,lqr,nmpc
#             --out results/gym/mountain_car
name: gym_mountain_car
system:
  kind: expression
  states: [p, v]
  controls: [u]
  constants: {power: 0.0015}
  time: continuous
  discretization: semi_implicit
  velocities: [v]
  drift:
    - "v"
    - "-0.0025 * cos(3 * p)"
  input_matrix:
    - ["0"]
    - ["power"]
  u_lower: [-1.0]
  u_upper: [1.0]
cost:
  kind: quadratic
  Q: [0.003, 0.0]
  R: [0.1]
grid:                      # the environment's clipped box; p = 0.5 and v = 0 are nodes (spacings 0.025, 0.0025)
  lower: [-1.2, -0.07]
  upper: [0.6, 0.07]
  nodes: [73, 57]
action_grid:
  nodes: 21
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
command:
  steps:
    - {t: 0.0, value: [0.5, 0.0]}
solver:
  id_steps: auto
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
nmpc:
  horizon: 10
adaptation:
  enabled: false
simulation:
  dt: 1.0                  # one environment step (the environment has no dt of its own)
  horizon: 999.0           # the environment's time limit, 999 steps
  initial_state: [-0.5, 0.0]   # not used by the plant: every episode starts where its reset puts it
  target_tol: 0.05
  error_dims: [0]
plant:
  kind: gymnasium
  id: MountainCarContinuous-v0
  episodes: 100
  seed: 0                  # episode i resets with seed i
  trajectory_episodes: 3   # trajectory.csv keeps the per-step rows of the 3 episodes plotted (all 100: ~250 MB)
  observation: ["obs0", "obs1"]
methods: [vi, id-vi, id-vmc-vi, lqr, nmpc]
