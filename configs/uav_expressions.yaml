# Example 1 (Section 6.1) with the UAV written as expressions instead of the built-in uav_rates:
# eq. 47, w+ = w - T I^-1 (w x I w) + T I^-1 u, with the full symmetric inertia I (six parameters,
# Ixx Iyy Izz Ixy Ixz Iyz) and I^-1 = adj(I) / det(I) written out. Same problem as configs/uav.yaml;
# the performance index agrees with it to 1e-9 (tests/test_compiled_path.py).
# Regenerate: vmcdp run configs/uav_expressions.yaml
name: uav_expressions
system:
  kind: expression
  states: [wx, wy, wz]
  controls: [ux, uy, uz]
  parameters: [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]
  drift:
    - "wx - T * ((Iyy*Izz - Iyz**2) * (wy*(Ixz*wx + Iyz*wy + Izz*wz) - wz*(Ixy*wx + Iyy*wy + Iyz*wz)) + (-Ixy*Izz + Ixz*Iyz) * (-wx*(Ixz*wx + Iyz*wy + Izz*wz) + wz*(Ixx*wx + Ixy*wy + Ixz*wz)) + (Ixy*Iyz - Ixz*Iyy) * (wx*(Ixy*wx + Iyy*wy + Iyz*wz) - wy*(Ixx*wx + Ixy*wy + Ixz*wz))) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)"
    - "wy - T * ((-Ixy*Izz + Ixz*Iyz) * (wy*(Ixz*wx + Iyz*wy + Izz*wz) - wz*(Ixy*wx + Iyy*wy + Iyz*wz)) + (Ixx*Izz - Ixz**2) * (-wx*(Ixz*wx + Iyz*wy + Izz*wz) + wz*(Ixx*wx + Ixy*wy + Ixz*wz)) + (-Ixx*Iyz + Ixy*Ixz) * (wx*(Ixy*wx + Iyy*wy + Iyz*wz) - wy*(Ixx*wx + Ixy*wy + Ixz*wz))) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)"
    - "wz - T * ((Ixy*Iyz - Ixz*Iyy) * (wy*(Ixz*wx + Iyz*wy + Izz*wz) - wz*(Ixy*wx + Iyy*wy + Iyz*wz)) + (-Ixx*Iyz + Ixy*Ixz) * (-wx*(Ixz*wx + Iyz*wy + Izz*wz) + wz*(Ixx*wx + Ixy*wy + Ixz*wz)) + (Ixx*Iyy - Ixy**2) * (wx*(Ixy*wx + Iyy*wy + Iyz*wz) - wy*(Ixx*wx + Ixy*wy + Ixz*wz))) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)"
  input_matrix:
    - ["T * (Iyy*Izz - Iyz**2) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)", "T * (-Ixy*Izz + Ixz*Iyz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)", "T * (Ixy*Iyz - Ixz*Iyy) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)"]
    - ["T * (-Ixy*Izz + Ixz*Iyz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)", "T * (Ixx*Izz - Ixz**2) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)", "T * (-Ixx*Iyz + Ixy*Ixz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)"]
    - ["T * (Ixy*Iyz - Ixz*Iyy) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)", "T * (-Ixx*Iyz + Ixy*Ixz) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)", "T * (Ixx*Iyy - Ixy**2) / (Ixx*Iyy*Izz - Ixx*Iyz**2 - Ixy**2*Izz + 2*Ixy*Ixz*Iyz - Ixz**2*Iyy)"]
  u_lower: [-0.8, -0.8, -0.8]
  u_upper: [0.8, 0.8, 0.8]
cost:                      # eq. 49 as a rate: L = T [(x_d - x)^T Q (x_d - x) + u^T R u]
  kind: quadratic
  Q: [1.0, 1.0, 1.0]
  R: [0.01, 0.01, 0.01]
grid:                      # VI and ID-VI state grid; 2, 2 and 1 are nodes
  lower: [-1.0, -1.0, -1.0]
  upper: [3.0, 3.0, 3.0]
  nodes: 41
action_grid:               # VI only: [-0.8, 0.8] per axis
  nodes: 41
pcp:                       # ID-VMC-VI: 41 PCP nodes on [0, 1]
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state      # x_ref = the current state, re-chosen every step
command:
  steps:
    - {t: 0.0, value: [2.0, 2.0, 1.0]}
solver:
  tol: 1.0e-6
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:                # eq. 40
  enabled: true
  true_values: [0.09, 0.05, 0.3, 0.0, 0.01, 0.0]
  initial_estimate: [0.07, 0.07, 0.1, 0.0, 0.0, 0.0]
  # Diagonal step-size matrix: principal moments 1e-3, products of inertia 1e-4.
  # See docs/method.md ("Adaptation step size") for how this was chosen.
  step_size: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-4, 1.0e-4, 1.0e-4]
simulation:
  dt: 0.1
  horizon: 20.0
  initial_state: [0.0, 0.0, 0.0]
  stop_at_target: false
  target_tol: 0.05
methods: [id-vmc-vi, id-vi]
