# Issue 14 item 4: the radial-priority QP with stall escapes (solvers/radial.py)
# against crmrc, drm, hqp, hqp-scaled, sns and wln on 1000 starts with theta1 and/or theta2 = 0, target nearby, with theta = 0 a chart
# boundary (theta_boundary: reflect, the setting radial is designed for). Seed 93003 is held out (the earlier held-out seeds 91003 and 92003 are further checks):
# the design used seeds 1-4 (experiments/configs/radial_design/), uniform seeds 5-8 and three-segment seeds 5-6. From the repository root:
#   ckik sweep experiments/configs/sweep_radial_theta_zero.yaml --out runs/radial_theta_zero
#   ckik table runs/radial_theta_zero --by strategy; ckik failures runs/radial_theta_zero --rerun
name: radial_theta_zero
description: radial (solvers/radial.py) against crmrc, drm, hqp, hqp-scaled,
  sns and wln, theta_boundary reflect, on 1000 starts with theta1 and/or theta2 = 0, target
  nearby; held-out seed 93003
robot: paper
settings:
  max_iterations: 10000
  damping: 1.0e-06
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
  kind: near_limit
  variables:
  - theta1
  - theta2
  count:
  - 1
  - 2
  side: lower
  spread:
    length: 10.0
    angle: 0.3
seed: 93003
trials: 1000
