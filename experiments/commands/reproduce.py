"""``ckik reproduce``: the paper's Table III cases with every registered strategy."""

from __future__ import annotations

import argparse
import sys

from experiments.commands.common import output_folder, print_json

CONFIG = "paper_table3.yaml"


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's Table III",
        description=f"Run experiments/configs/{CONFIG} with every registered strategy.",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list of records")
    p.add_argument("--figures", metavar="DIR", help="also write the figures of #1 and #2 (paper Fig. 5, 6) into DIR")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import solvers
    from experiments.commands.plot import write_figures
    from experiments.config.cases import load_case_file
    from experiments.reports.tables import convergence_table
    from experiments.runner import config_path, run_case_file, with_strategies

    cf = with_strategies(load_case_file(config_path(CONFIG)), solvers.available())
    if args.figures is not None:
        output_folder(args.figures, "--figures")  # before the runs: a bad folder fails at once
    records = run_case_file(cf, record_trace=args.figures is not None)
    if args.figures is not None:
        paths = write_figures(cf, args.figures, records=records)
        print(f"wrote {len(paths)} figures to {args.figures}", file=sys.stderr)
    if args.json:
        print_json([r.record() for r in records])
        return 0
    s = cf.settings
    print(
        f"Table III (paper Sec. IV): dt = {s.dt:g} s, damping = {s.damping:g}, thresholds "
        f"{s.position_tolerance:g} mm / {s.orientation_tolerance:g} rad, at most {s.max_iterations} iterations, "
        f"twist = {s.twist.value}"
    )
    base = s.to_mapping()
    for spec in cf.strategies:  # a strategy's own loop_defaults, where they change a setting
        own = {k: v for k, v in cf.settings_for(spec).to_mapping().items() if v != base[k]}
        if own:
            print(f"{spec.label} runs with " + ", ".join(f"{k} = {v}" for k, v in own.items()) + " (its loop_defaults)")
    print()
    print(convergence_table(records))
    return 0
