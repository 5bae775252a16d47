# Design copy of experiments/configs/sweep_radial_theta_zero.yaml (seed 3, 400 trials).
name: design_radial_theta_zero
description: radial (solvers/radial.py) against drm, hqp, hqp-scaled and
  wln, theta_boundary reflect, on 1000 starts with theta1 and/or theta2 = 0, target
  nearby; design seed 3
robot: paper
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
seed: 3
trials: 400
