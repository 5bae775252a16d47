# Design copy of experiments/configs/sweep_radial_near_limit.yaml (seed 2, 400 trials).
name: design_radial_near_limit
description: radial (solvers/radial.py) against drm, hqp, hqp-scaled and
  wln, theta_boundary reflect, on 1000 near-limit pairs (1-2 bounded variables of
  the start exactly at a limit); design seed 2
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
  kind: near_limit
  count:
  - 1
  - 2
  side: both
  spread:
    length: 10.0
    angle: 0.3
seed: 2
trials: 400
