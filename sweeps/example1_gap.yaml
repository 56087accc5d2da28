# Example 1 (UAV rates): why ID-VI and ID-VMC-VI coincide in vmcdp while the paper reports ID-VI
# 7.5 % better (2.447 vs 2.631, Table 1). Each grid key is one reading the paper leaves open
# (docs/method.md, "Why ID-VI and ID-VMC-VI coincide in Example 1"); 32 cells:
#   grid.lower       [-1, -1, -1] makes the command (2, 2, 1) a grid node (shipped); [0, 0, 0] does not
#   pcp              v_max 1.0 (shipped) or 1.2 (a 20 % overshoot; 49 nodes keep v = 1 a node)
#   solver.saturation per_axis clipping (shipped) or scaling the vector back into the box
#   adaptation.derivative  the paper's x-hat form (predicted, shipped) or toward the state-to-reach
#   reference        x_ref = the current state (shipped) or the fixed start point (0, 0, 0)
# Readings that cannot change a method still run for it (v_max and reference do not enter ID-VI),
# so the table shows that they do not.
# Regenerate: vmcdp sweep --sweep sweeps/example1_gap.yaml --out results/studies/example1_gap --workers 1
#             vmcdp plot results/studies/example1_gap
description: Example 1 gap between ID-VI and ID-VMC-VI under the readings the paper leaves open
config: ../configs/uav.yaml
methods: [id-vi, id-vmc-vi]
grid:
  grid.lower:
    - [-1.0, -1.0, -1.0]
    - [0.0, 0.0, 0.0]
  pcp:
    - {nodes: 41, v_max: 1.0}
    - {nodes: 49, v_max: 1.2}
  solver.saturation: [per_axis, scale]
  adaptation.derivative: [predicted, target]
  reference:
    - {rule: current_state}
    - {rule: point, point: [0.0, 0.0, 0.0]}
