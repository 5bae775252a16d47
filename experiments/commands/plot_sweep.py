"""``ckik plot-sweep DIR --out DIR2 [--by COLUMN] [--sweep NAME] [--format F] [--kind K]...``.

Reads the rows of a sweep folder (:func:`experiments.sweeps.store.load_trials`) and writes
``sweep.<fmt>`` (all four panels) and ``sweep-<kind>.<fmt>`` for the convergence
rate with 95 % Wilson intervals, the CDF of iterations to converge, the final-error
scatter and the outcomes (see :mod:`experiments.plots.sweep`); prints one path per line.
"""

from __future__ import annotations

import argparse

from ckik_qp.exceptions import UnknownName
from experiments.commands.common import output_folder

#: As :data:`experiments.plots.sweep.SWEEP_KINDS` (matplotlib is imported only when plotting).
SWEEP_KIND_NAMES: tuple[str, ...] = ("overview", "convergence", "iterations", "errors", "outcomes")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "plot-sweep",
        help="figures of a sweep: convergence rate, iterations CDF, final errors, outcomes",
        description=(
            "Plot the rows stored by `ckik sweep` in DIR: sweep.<fmt> (all panels) and sweep-<kind>.<fmt>. "
            "Rows are grouped by strategy and, with --by, by one more column (default: the first grid key)."
        ),
    )
    p.add_argument("directory", metavar="DIR", help="the --out folder of `ckik sweep`")
    p.add_argument("--out", required=True, metavar="DIR2", help="output folder (created)")
    p.add_argument(
        "--by",
        metavar="COLUMN",
        help="group by this column, strategy parameter or setting as well as the strategy "
        "(default: the sweep's first grid column; 'none': strategy only)",
    )
    p.add_argument("--sweep", metavar="NAME", help="only this sweep of the folder")
    p.add_argument("--format", default="png", help="png (default), svg or pdf")
    p.add_argument(
        "--kind",
        action="append",
        metavar="KIND",
        help="write only these figures (repeatable): " + ", ".join(SWEEP_KIND_NAMES) + " (default: all)",
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from experiments.plots.style import check_format
    from experiments.plots.sweep import SWEEP_KINDS, default_by, sweep_frame, sweep_title, write_sweep_figures
    from experiments.sweeps.store import load_sweeps, load_trials

    fmt = check_format(args.format)
    kinds = args.kind or SWEEP_KINDS
    for k in kinds:
        if k not in SWEEP_KINDS:
            raise UnknownName("--kind", k, list(SWEEP_KINDS))
    sweeps = load_sweeps(args.directory)
    if args.sweep is not None:
        names = [s.name for s in sweeps]
        if args.sweep not in names:
            raise UnknownName("--sweep", args.sweep, names, f"sweeps in {args.directory}")
        sweeps = [s for s in sweeps if s.name == args.sweep]
    df = load_trials(args.directory, args.sweep)
    by = default_by(sweeps) if args.by is None else (None if args.by == "none" else args.by)
    sf = sweep_frame(df, by, sweeps)
    title = sweep_title(sweeps, len(df))
    for path in write_sweep_figures(sf, output_folder(args.out), fmt=fmt, kinds=kinds, title=title):
        print(path)
    return 0
