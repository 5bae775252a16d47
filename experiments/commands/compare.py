"""``ckik compare DIR A B [--by COLUMN]... [--sweep NAME] [--json]``: two strategies of a sweep, pair by pair.

Matches the rows of labels A and B of the same sweep, trial and grid point and
prints, per group, the pairs, both convergence rates with 95 % Wilson intervals,
the discordant counts and the exact McNemar p-value
(:mod:`experiments.reports.paired`; ``docs/sweeps.md``).
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "compare",
        help="compare two strategies of a sweep folder pair by pair (exact McNemar test)",
        description="Compare strategy labels A and B of a folder written by `ckik sweep ... --out DIR` pair by "
        "pair: the rows of A and B of the same sweep, trial and grid point form a pair (rows without a partner are "
        "left out and counted). Per group: pairs, the convergence rate of each with its 95 %% Wilson interval, the "
        "discordant counts (only A converged, only B converged) and the exact two-sided McNemar p-value, "
        "min(1, 2 P[X <= min(b, c)]) with X ~ Binomial(b + c, 1/2). Details: docs/sweeps.md.",
    )
    p.add_argument("directory", metavar="DIR", help="output folder of `ckik sweep` (holds sweep.sqlite)")
    p.add_argument("a", metavar="A", help="strategy label (as in `ckik table`)")
    p.add_argument("b", metavar="B", help="another strategy label of the same sweep")
    p.add_argument(
        "--by",
        action="append",
        default=[],
        metavar="COLUMN",
        help="group the pairs by a grid column (theta_boundary, damping, ...) or by sweep; repeatable, or "
        "comma-separated (default: one group, or one per sweep when the folder holds several)",
    )
    p.add_argument("--sweep", metavar="NAME", help="only this sweep of the folder")
    p.add_argument("--json", action="store_true", help="print strict JSON (non-finite numbers as null)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from experiments.commands.common import print_json
    from experiments.reports.paired import compare_labels, render_markdown

    by = [s.strip() for item in args.by for s in item.split(",") if s.strip()]
    result = compare_labels(args.directory, args.a, args.b, by, args.sweep)
    if args.json:
        print_json(result.to_json())
    else:
        print(render_markdown(result))
    return 0
