"""us per trial-iteration of solve_batch, drm against radial, 1000 uniform pairs, reflect, interleaved runs."""
import statistics
import ckik_qp, solvers
from ckik_qp import LoopSettings, solve_batch
from experiments.bench.loop import random_pairs
from solvers.radial import RadialQP
robot = ckik_qp.paper()
starts, targets = random_pairs(robot, 1000, 0)
s = LoopSettings(max_iterations=1000, theta_boundary="reflect")
makers = {"drm": lambda: solvers.create("drm"), "radial": RadialQP}
for m in makers.values():
    solve_batch(robot, m, starts[:2], targets[:2], s)
t = {k: [] for k in makers}
for _ in range(3):
    for k, m in makers.items():
        t[k].append(solve_batch(robot, m, starts, targets, s).time_per_trial_iteration_us)
med = {k: statistics.median(v) for k, v in t.items()}
print({k: [round(x, 2) for x in v] for k, v in t.items()}, "median", {k: round(v, 2) for k, v in med.items()}, "ratio %.2f" % (med["radial"] / med["drm"]))
