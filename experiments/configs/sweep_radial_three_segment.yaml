# Issue 14 item 4: the radial-priority QP with stall escapes (solvers/radial.py)
# against crmrc, drm, hqp, hqp-scaled, sns and wln on 500 near-limit pairs of the three-segment robot (1-3 bounded variables at a limit), with theta = 0 a chart
# boundary (theta_boundary: reflect, the setting radial is designed for). Seed 93004 is held out (the earlier held-out seeds 91004 and 92004 are further checks):
# the design used seeds 1-4 (experiments/configs/radial_design/), uniform seeds 5-8 and three-segment seeds 5-6. From the repository root:
#   ckik sweep experiments/configs/sweep_radial_three_segment.yaml --out runs/radial_three_segment
#   ckik table runs/radial_three_segment --by strategy; ckik failures runs/radial_three_segment --rerun
name: radial_three_segment
description: radial (solvers/radial.py) against crmrc, drm, hqp, hqp-scaled,
  sns and wln, theta_boundary reflect, on 500 near-limit pairs of the three-segment robot
  (1-3 bounded variables at a limit); held-out seed 93004
robot: three_segment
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
  count:
  - 1
  - 3
  side: both
  spread:
    length: 10.0
    angle: 0.3
seed: 93004
trials: 500
