# The delta singularity: 1000 pairs whose start has one or both bending angles
# exactly at 0 (straight segments, where the delta column of the Jacobian
# vanishes), target nearby; every strategy, theta = 0 as a hard limit and as a
# chart boundary.
#   ckik sweep experiments/configs/sweep_theta_zero.yaml --out runs/theta_zero
#   ckik table runs/theta_zero --by theta_boundary,strategy
name: theta_zero
description: starts with theta1 and/or theta2 = 0; every strategy x theta_boundary
robot: paper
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
  variables: [theta1, theta2]
  count: [1, 2]
  side: lower
  spread: {length: 10.0, angle: 0.3}
seed: 20261218
trials: 1000
