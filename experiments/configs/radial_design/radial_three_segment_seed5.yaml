# Design set (three-segment near-limit, seed 5, 1000 pairs, radial only, reflect) used for the drift guard
# (drift_ratio, solvers/radial.py); from the repository root:
#   ckik sweep experiments/configs/radial_design/radial_three_segment_seed5.yaml --out runs/design_t5 --workers 1
name: t5
robot: three_segment
settings:
  max_iterations: 10000
  damping: 1.0e-06
  theta_boundary: reflect
strategies:
- name: radial
  label: radial
sampler:
  kind: near_limit
  count:
  - 1
  - 3
  side: both
  spread:
    length: 10.0
    angle: 0.3
seed: 5
trials: 1000
