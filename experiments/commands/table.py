"""``ckik table DIR [--by strategy,damping,...] [--format md|csv|json] [--divergence MM]``."""

from __future__ import annotations

import argparse

#: Output formats and the default divergence threshold, as in :mod:`experiments.reports.sweep`
#: (which imports pandas; a test keeps them equal).
FORMATS = ("md", "csv", "json")
DEFAULT_DIVERGENCE_MM = 1.0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "table",
        help="convergence table of a sweep folder",
        description="Tabulate the rows stored by `ckik sweep ... --out DIR`: per group, trials, convergence rate "
        "with its 95 %% Wilson interval, iterations of converged trials (median, p90), median final errors, "
        "divergences, failure reasons and time per iteration.",
    )
    p.add_argument("directory", metavar="DIR", help="output folder of `ckik sweep` (holds sweep.sqlite)")
    p.add_argument(
        "--by",
        metavar="COLS",
        help="comma-separated grouping: columns (strategy, sweep, grid keys such as damping), strategy parameters "
        "or settings (default: the grid keys, then strategy)",
    )
    p.add_argument("--format", choices=FORMATS, default="md", help="output format (default: md)")
    p.add_argument(
        "--divergence",
        type=float,
        default=DEFAULT_DIVERGENCE_MM,
        metavar="MM",
        help="count a trial as diverged when its position error rose more than MM mm "
        f"(default {DEFAULT_DIVERGENCE_MM:g})",
    )
    p.add_argument("--sweep", metavar="NAME", help="only this sweep of the folder")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from experiments.reports.sweep import sweep_table

    by = [s.strip() for s in args.by.split(",") if s.strip()] if args.by else None
    print(sweep_table(args.directory, by, args.format, args.divergence, args.sweep))
    return 0
