"""``ckik failures DIR [--strategy LABEL]... [--sweep NAME] [--rerun] [--json] [--keys]``.

Puts every non-converged row of a sweep folder in one class of the failure
taxonomy (:mod:`experiments.reports.failures`, ``docs/sweeps.md``) and prints the
counts per grid point and strategy label x class.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "failures",
        help="failure taxonomy of a sweep folder: every non-converged row in one class",
        description="Put every non-converged row stored by `ckik sweep ... --out DIR` in exactly one class "
        "(QP failure, theta = 0, at a limit, orientation starved, still improving, position local minimum, "
        "stuck near tolerance, stalled, ...) by an ordered rule (docs/sweeps.md) and print the counts per grid "
        "point and strategy label x class, with a flag for runs that diverged. The classes that need a "
        "trajectory re-run those trials with a trace (--rerun), which must reproduce the stored outcome bit for bit.",
    )
    p.add_argument("directory", metavar="DIR", help="output folder of `ckik sweep` (holds sweep.sqlite)")
    p.add_argument("--strategy", action="append", metavar="LABEL", help="only this strategy label (repeatable)")
    p.add_argument("--sweep", metavar="NAME", help="only this sweep of the folder")
    p.add_argument(
        "--rerun",
        action="store_true",
        help="re-run the max_iterations trials no static rule explains, with a trace, to classify them "
        "(default: report them as needing --rerun)",
    )
    p.add_argument("--json", action="store_true", help="print strict JSON: counts, keys and details per class")
    p.add_argument("--keys", action="store_true", help="also print the trial keys of each class")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from experiments.commands.common import print_json
    from experiments.reports.failures import failure_report, render_markdown

    report = failure_report(args.directory, args.strategy, args.sweep, rerun_trials=args.rerun)
    if args.json:
        print_json(report.to_json())
    else:
        print(render_markdown(report, keys=args.keys))
    return 0
