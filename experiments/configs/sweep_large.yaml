# The study issue 18 asks for: 100 000 uniform pairs x 7 strategy variants x 2 theta_boundary
# settings, 1.4 M rows. Run a prefix with --trials; `benchmarks/sweep_scaling.py` measures the
# process pool and local Dask clusters on it (docs/sweeps.md, "Scaling a sweep").
#   ckik sweep experiments/configs/sweep_large.yaml --out runs/large --trials 1000
#   ckik sweep experiments/configs/sweep_large.yaml --out runs/large --scheduler tcp://HOST:8786
#   ckik table runs/large --by theta_boundary,strategy
name: large
description: every strategy x theta_boundary in {limit, reflect} on 100 000 uniform pairs
robot: paper
settings:
  dt: 1.0e-3
  v_lim: 100.0
  w_lim: 1.5707963267948966
  position_tolerance: 0.01
  orientation_tolerance: 0.01
  max_iterations: 10000
  damping: 1.0e-6
  twist: saturated
strategies:
  - crmrc
  - drm
  - hqp
  - {name: hqp, velocity_limits: scaled, label: hqp-scaled}
  - sns
  - {name: sns, saturation: inherited, label: sns-inherited}
  - wln
grid:
  settings.theta_boundary: [limit, reflect]
sampler:
  kind: uniform
seed: 20261218
trials: 100000
