# Design set (uniform, seed 5, 1000 pairs, radial only, reflect) used for the feed sweep; from the repository root:
#   ckik sweep experiments/configs/radial_design/radial_uniform_seed5.yaml --out runs/design_u5 --workers 1
name: d5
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
sampler:
  kind: uniform
seed: 5
trials: 1000
