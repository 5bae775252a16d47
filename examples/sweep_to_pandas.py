"""A small sweep from Python, loaded into pandas, compared in a table and a matplotlib figure.

Writes a tiny sweep config (near-limit pairs of the three-segment robot, crmrc,
drm and hqp, and a grid over ``settings.theta_boundary``), runs it with
``experiments.sweeps.runner.run_sweep`` (what ``ckik sweep`` runs) into an SQLite
store, reads every row with ``experiments.sweeps.store.load_trials`` as a
pandas DataFrame, prints the convergence rate and median iterations per
strategy and ``theta_boundary``, and saves a two-panel comparison plot.

Run::

    python examples/sweep_to_pandas.py [--trials N] [--workers N] [--out DIR]

``--out`` defaults to ``./example-output``. The config, the store and the plot go to
``DIR/sweep_to_pandas/`` (``sweep.yaml``, ``sweep.sqlite``, ``comparison.png``). The
store is resumable: a second run with the same folder computes only the rows it
lacks. ``ckik table DIR/sweep_to_pandas`` prints the project's own table of it.
Needs matplotlib (``pip install 'ckik-qp[plots]'``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullFormatter

from experiments.config.sweep import load_sweep
from experiments.identity import strategy_style
from experiments.sweeps.runner import run_sweep
from experiments.sweeps.store import load_trials

CONFIG = """\
name: sweep_to_pandas
robot: three_segment           # the 8-DoF preset
strategies: [crmrc, drm, hqp]
grid:
  settings.theta_boundary: [limit, reflect]
sampler: {kind: near_limit, count: [1, 3]}   # 1-3 bounded variables of the start exactly at a limit
seed: 7
trials: %d
"""


def main(argv: list[str] | None = None) -> int:
    """Run the sweep, compare the strategies with pandas and plot the comparison."""
    parser = argparse.ArgumentParser(description="A small sweep, loaded into pandas and plotted.")
    parser.add_argument("--trials", type=int, default=100, help="start/target pairs (default 100)")
    parser.add_argument("--workers", type=int, default=0, help="worker processes (default 0: this process)")
    parser.add_argument("--out", type=Path, default=Path("example-output"), help="output folder")
    args = parser.parse_args(argv)

    folder = args.out / "sweep_to_pandas"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.yaml").write_text(CONFIG % args.trials)
    config = load_sweep(folder / "sweep.yaml")
    summary = run_sweep(config, folder, workers=args.workers, quiet=True)
    print(f"sweep {summary.name!r}: {summary.computed} rows computed, {summary.skipped} already stored")

    df = load_trials(folder, sweep=config.name)  # one row per trial x grid point x strategy
    df = df[df.trial < args.trials].assign(  # (an earlier, larger run may have stored more trials)
        iterations_if_converged=lambda d: d.iterations.where(d.converged),  # NaN otherwise: medians skip it
        clamped=lambda d: d.limit_violations > 0,  # the loop's guard had to clip at least once
    )
    table = df.groupby(["strategy", "theta_boundary"]).agg(
        trials=("converged", "size"),
        rate=("converged", "mean"),
        median_iterations=("iterations_if_converged", "median"),
        clamped=("clamped", "sum"),
    )
    print(table.to_string(float_format=lambda x: f"{x:.3f}"))

    rate = table["rate"].unstack("theta_boundary")  # strategies x {limit, reflect}
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    rate.plot.bar(ax=left, rot=0, ylim=(0, 1.25), ylabel="convergence rate", title=f"{args.trials} near-limit pairs")
    left.legend(title="theta_boundary", loc="upper center", ncol=2)
    for (strategy, boundary), rows in df[df.converged].groupby(["strategy", "theta_boundary"]):
        its = np.sort(rows.iterations.to_numpy())
        look = strategy_style(strategy)  # the colour every ckik figure gives this strategy
        right.step(
            its,
            np.arange(1, len(its) + 1) / args.trials,
            where="post",
            color=look.color,
            ls="-" if boundary == "limit" else "--",
            label=f"{strategy}, {boundary}",
        )
    right.set(xscale="log", xlabel="iterations to converge", ylabel="fraction of pairs", title="converged by")
    right.xaxis.set_minor_formatter(NullFormatter())
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "comparison.png", dpi=100)
    print(f"wrote {folder / 'comparison.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
