# A unicycle that must turn across +-pi (issue 19 item 1): start heading 150 deg, command heading
# -150 deg, so the short turn (+60 deg) crosses the seam at 180 deg and the long one is -300 deg.
# The heading grid spans a full turn, so it is periodic (its two end nodes are the same heading).
# Regenerate: vmcdp run configs/unicycle.yaml
name: unicycle
system:
  kind: expression
  states: [x, y, th]
  controls: [v, w]
  parameters: []
  angles: [th]                # th differences wrap to (-pi, pi]; the grid below spans a full turn
  drift: ["x", "y", "th"]
  input_matrix:               # G has rank 2 < 3: the one-step ID law cannot reach every target
    - ["T * cos(th)", "0"]
    - ["T * sin(th)", "0"]
    - ["0", "T"]
  u_lower: [-1.0, -1.0]
  u_upper: [1.0, 1.0]
cost:
  kind: quadratic
  Q: [1.0, 1.0, 1.0]
  R: [0.1, 0.1]
grid:                         # coarse: 11 x 11 x 13 nodes; the heading axis has 30 deg spacing
  lower: [-1.0, -1.0, -3.141592653589793]
  upper: [1.0, 1.0, 3.141592653589793]
  nodes: [11, 11, 13]
action_grid:                  # VI only: speed and turn rate in steps of 0.2
  nodes: [11, 11]
pcp:
  nodes: 41
  v_max: 1.0
reference:
  rule: current_state
command:                      # -5 pi / 6: a heading node; (0, 0) is a position node
  steps:
    - {t: 0.0, value: [0.0, 0.0, -2.6179938779914944]}
solver:
  tol: 1.0e-6
  max_sweeps: 1000
  warm_start: true
  penalty: 1000.0
  lookahead: {max_steps: 60, reach_tol: 1.0e-6}
adaptation:
  enabled: false
simulation:
  dt: 0.1
  horizon: 6.0
  initial_state: [0.0, 0.0, 2.6179938779914944]   # 5 pi / 6, at the commanded position
  stop_at_target: true
  target_tol: 0.05
methods: [vi, id-vi, id-vmc-vi]
