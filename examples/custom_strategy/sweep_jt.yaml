# Uniform sweep of the plugin strategy against CRMRC: 50 start/target pairs drawn
# uniformly within the limits of the paper's robot (as experiments/configs/sweep_uniform.yaml),
# Sec. IV loop settings, damping 1e-6. The plugin module must be importable in the
# sweep's worker processes, so put its folder on PYTHONPATH (not sys.path):
#   PYTHONPATH=examples/custom_strategy ckik sweep examples/custom_strategy/sweep_jt.yaml --out runs/jt
#   ckik table runs/jt
name: uniform_jt
description: 50 uniform start/target pairs, paper robot, Sec. IV settings, crmrc vs the jt plugin
robot: paper
settings:
  dt: 1.0e-3                 # s
  v_lim: 100.0               # mm/s
  w_lim: 1.5707963267948966  # rad/s (pi/2)
  position_tolerance: 0.01   # mm
  orientation_tolerance: 0.01  # rad
  max_iterations: 10000      # 10 s
  damping: 1.0e-6
  twist: saturated
strategies:
  - crmrc
  - {name: "my_strategies:DampedJacobianTranspose", label: jt}
sampler:
  kind: uniform
seed: 20261213
trials: 50
