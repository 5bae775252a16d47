# Every strategy on the 8-DoF three-segment preset (ckik_qp.three_segment): 500
# near-limit pairs (1-3 bounded variables of the start exactly at a limit), with
# theta = 0 as a hard limit and as a chart boundary.
#   ckik sweep experiments/configs/sweep_three_segment.yaml --out runs/three_segment
#   ckik table runs/three_segment --by theta_boundary,strategy
name: three_segment
description: every strategy x theta_boundary on 500 near-limit pairs of the three-segment robot
robot: three_segment
settings:
  max_iterations: 10000
  damping: 1.0e-6
strategies:
  - crmrc
  - drm
  - hqp                                             # hard velocity bounds (default)
  - {name: hqp, velocity_limits: scaled, label: hqp-scaled}   # eq. 12 scaling instead, as DRM
  - sns
  - {name: sns, saturation: inherited, label: sns-inherited}
  - wln
grid:
  settings.theta_boundary: [limit, reflect]
sampler:
  kind: near_limit
  count: [1, 3]
  side: both
  spread: {length: 10.0, angle: 0.3}
seed: 20261217
trials: 500
