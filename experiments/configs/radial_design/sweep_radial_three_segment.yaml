# Design copy of experiments/configs/sweep_radial_three_segment.yaml (seed 4, 200 trials).
name: design_radial_three_segment
description: radial (solvers/radial.py) against drm, hqp, hqp-scaled and
  wln, theta_boundary reflect, on 500 near-limit pairs of the three-segment robot
  (1-3 bounded variables at a limit); design seed 4
robot: three_segment
settings:
  max_iterations: 10000
  damping: 1.0e-06
  theta_boundary: reflect
strategies:
- name: radial
  label: radial
- drm
- hqp
- name: hqp
  velocity_limits: scaled
  label: hqp-scaled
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
seed: 4
trials: 200
