# Example 1 (UAV rates): Monte Carlo over the initial inertia estimate, ID-VMC-VI with the shipped
# step size. Each entry of the initial estimate is drawn uniformly between 0.3 and 1.7 times its true
# value (the shipped estimate (0.07, 0.07, 0.1, 0, 0, 0) has ratios 0.78, 1.4 and 0.33 on the moments);
# products of inertia whose true value is 0 stay 0. Reproducible from the seed.
# Regenerate: vmcdp sweep --sweep sweeps/initial_estimate_mc.yaml --out results/sweeps/initial_estimate_mc
#             vmcdp plot results/sweeps/initial_estimate_mc
description: Example 1 Monte Carlo over the initial inertia estimate (ID-VMC-VI)
config: ../configs/uav.yaml
methods: [id-vmc-vi]
random:
  adaptation.initial_estimate: "uniform(0.3, 1.7, scale=adaptation.true_values)"
samples: 50
seed: 20261214
