# Published returns of trained reinforcement-learning agents (issue 27), shown by `vmcdp compare` beside
# vmcdp's mean return over its seeded episodes for a config with plant: {kind: gymnasium}.
# Source: rl-baselines3-zoo, benchmark.md ("Performance of trained agents": one trained agent per algorithm,
# deterministic policy, mean_reward and std_reward over its eval_episodes), https://github.com/DLR-RM/rl-baselines3-zoo
# (benchmark.md at commit 0088472b8cb622732bdbc4aa3d0d0abde86c67ed; the TQC Pendulum row only in the older
# benchmark.md at commit 9c6dc41244e7e20a1f63112463330361f0d50ff0, as Pendulum-v0). Values as printed there.
environments:
  Pendulum-v1:
    source: "rl-baselines3-zoo benchmark.md (750 evaluation episodes per agent, 150000 steps)."
    note: "TQC's row is Pendulum-v0's (older benchmark.md; the newer one has no TQC Pendulum row); gymnasium's
      Pendulum-v1 changed the equations' form only, not the behaviour (pendulum.py, Version History)."
    agents:
      TQC: {mean: -151.340, std: 87.893}
      TD3: {mean: -151.855, std: 90.227}
      DDPG: {mean: -152.099, std: 94.282}
      SAC: {mean: -156.995, std: 88.714}
      A2C: {mean: -162.965, std: 103.210}
      PPO: {mean: -172.225, std: 104.159}
      TRPO: {mean: -174.631, std: 127.577}
      ARS: {mean: -212.540, std: 160.444}
  MountainCarContinuous-v0:
    source: "rl-baselines3-zoo benchmark.md (186 to 2275 evaluation episodes per agent, about 150000 steps)."
    agents:
      TQC: {mean: 63.641, std: 45.259}
      TD3: {mean: 93.483, std: 0.075}
      DDPG: {mean: 93.512, std: 0.048}
      SAC: {mean: 94.679, std: 1.134}
      A2C: {mean: 91.166, std: 0.255}
      PPO: {mean: 88.343, std: 2.572}
      TRPO: {mean: 92.489, std: 0.355}
      ARS: {mean: 96.672, std: 0.784}
