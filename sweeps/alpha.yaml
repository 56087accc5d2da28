# Example 1 (UAV rates): the adaptation step size alpha, which the paper does not give
# (docs/method.md, "Adaptation step size"). Each value is the diagonal of the step-size matrix:
# three principal moments of inertia, then three products of inertia.
# Regenerate: vmcdp sweep --sweep sweeps/alpha.yaml --out results/sweeps/alpha
#             vmcdp plot results/sweeps/alpha
description: Example 1 adaptation step size study (both ID methods)
config: ../configs/uav.yaml
methods: [id-vmc-vi, id-vi]
grid:
  adaptation.step_size:
    - [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-4, 1.0e-4, 1.0e-4]   # shipped in configs/uav.yaml
    - [2.0e-3, 2.0e-3, 2.0e-3, 2.0e-4, 2.0e-4, 2.0e-4]
    - [5.0e-3, 5.0e-3, 5.0e-3, 5.0e-4, 5.0e-4, 5.0e-4]
    - [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]   # isotropic
