# Issue 14 item 4: the radial-priority QP with stall escapes (solvers/radial.py)
# against crmrc, drm, hqp, hqp-scaled, sns and wln on 1000 uniform pairs, with theta = 0 a chart
# boundary (theta_boundary: reflect, the setting radial is designed for). Seed 93001 is held out (the earlier held-out seeds 91001 and 92001 are further checks):
# the design used seeds 1-4 (experiments/configs/radial_design/), uniform seeds 5-8 and three-segment seeds 5-6. From the repository root:
#   ckik sweep experiments/configs/sweep_radial_uniform.yaml --out runs/radial_uniform
#   ckik table runs/radial_uniform --by strategy; ckik failures runs/radial_uniform --rerun
name: radial_uniform
description: radial (solvers/radial.py) against crmrc, drm, hqp, hqp-scaled,
  sns and wln, theta_boundary reflect, on 1000 uniform pairs; held-out seed 93001
robot: paper
settings:
  dt: 0.001
  v_lim: 100.0
  w_lim: 1.5707963267948966
  position_tolerance: 0.01
  orientation_tolerance: 0.01
  max_iterations: 10000
  damping: 1.0e-06
  twist: saturated
  theta_boundary: reflect
strategies:
- name: radial
  label: radial
- crmrc
- drm
- hqp
- name: hqp
  velocity_limits: scaled
  label: hqp-scaled
- sns
- wln
sampler:
  kind: uniform
seed: 93001
trials: 1000
