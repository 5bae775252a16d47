# HQP's exact priority (the default, rho = 0: the position level is the position-only bounded
# least-squares optimum) against the regularised position level (rho = 1e-2, named explicitly),
# with hard velocity bounds and with eq. 12 scaling, on 300 uniform pairs, both theta_boundary settings.
#   ckik sweep experiments/configs/sweep_hqp_priority.yaml --out runs/hqp_priority
#   ckik table runs/hqp_priority --by theta_boundary,strategy
name: hqp_priority
description: hqp exact priority (default) vs regularised (rho 1e-2), hard and scaled velocity limits, 300 uniform pairs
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
  - hqp                                                     # exact priority (the default)
  - {name: hqp, regularization: 0.01, label: hqp-regularised}
  - {name: hqp, velocity_limits: scaled, label: hqp-scaled}
  - {name: hqp, velocity_limits: scaled, regularization: 0.01, label: hqp-scaled-regularised}
grid:
  settings.theta_boundary: [limit, reflect]
sampler:
  kind: uniform
seed: 777
trials: 300
