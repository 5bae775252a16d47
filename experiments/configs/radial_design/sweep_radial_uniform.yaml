# Design copy of experiments/configs/sweep_radial_uniform.yaml (seed 1, 400 trials).
name: design_radial_uniform
description: radial (solvers/radial.py) against drm, hqp, hqp-scaled and
  wln, theta_boundary reflect, on 1000 uniform pairs; design seed 1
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
- drm
- hqp
- name: hqp
  velocity_limits: scaled
  label: hqp-scaled
- wln
sampler:
  kind: uniform
seed: 1
trials: 400
