# Every strategy on 1000 uniform pairs, paper robot, Sec. IV settings,
# damping 1e-6, with theta = 0 treated as the paper does (a hard lower limit) and as
# a chart boundary (theta -> -theta, delta -> delta + pi).
#   ckik sweep experiments/configs/sweep_strategies_uniform.yaml --out runs/strategies_uniform
#   ckik table runs/strategies_uniform --by theta_boundary,strategy
name: strategies_uniform
description: every strategy x theta_boundary in {limit, reflect} on 1000 uniform pairs
robot: paper
settings:
  dt: 1.0e-3
  v_lim: 100.0
  w_lim: 1.5707963267948966
  position_tolerance: 0.01
  orientation_tolerance: 0.01
  max_iterations: 10000
  damping: 1.0e-6
  twist: saturated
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
  kind: uniform
seed: 20261215
trials: 1000
