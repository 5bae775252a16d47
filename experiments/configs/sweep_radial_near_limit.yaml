# Issue 14 item 4: the radial-priority QP with stall escapes (solvers/radial.py)
# against crmrc, drm, hqp, hqp-scaled, sns and wln on 1000 near-limit pairs (1-2 bounded variables of the start exactly at a limit), with theta = 0 a chart
# boundary (theta_boundary: reflect, the setting radial is designed for). Seed 93002 is held out (the earlier held-out seeds 91002 and 92002 are further checks):
# the design used seeds 1-4 (experiments/configs/radial_design/), uniform seeds 5-8 and three-segment seeds 5-6. From the repository root:
#   ckik sweep experiments/configs/sweep_radial_near_limit.yaml --out runs/radial_near_limit
#   ckik table runs/radial_near_limit --by strategy; ckik failures runs/radial_near_limit --rerun
name: radial_near_limit
description: radial (solvers/radial.py) against crmrc, drm, hqp, hqp-scaled,
  sns and wln, theta_boundary reflect, on 1000 near-limit pairs (1-2 bounded variables of
  the start exactly at a limit); held-out seed 93002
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
  kind: near_limit
  count:
  - 1
  - 2
  side: both
  spread:
    length: 10.0
    angle: 0.3
seed: 93002
trials: 1000
