"""``ckik sweep CONFIG.yaml --out DIR [--workers N] [--scheduler ADDRESS] [--trials N] [--quiet]``."""

from __future__ import annotations

import argparse
import sys

from experiments.commands.common import sigterm_as_interrupt

#: Names of :data:`experiments.sweeps.engine.ENGINES` (a test keeps the two equal).
ENGINE_NAMES = ("batch", "loop")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "sweep",
        help="run (or resume) a YAML-configured sweep",
        description="Run every trial x grid point x strategy of CONFIG into DIR/sweep.sqlite. Rows already stored "
        "are skipped, so the same command resumes a killed sweep. Schema: docs/sweeps.md.",
    )
    p.add_argument("config", metavar="CONFIG.yaml", help="sweep config (docs/sweeps.md)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: the CPUs available; 0: run in this process; at most 4 per CPU)",
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed cluster, e.g. tcp://host:8786")
    p.add_argument("--trials", type=int, metavar="N", help="use N pairs instead of the config's `trials`")
    p.add_argument(
        "--strategy",
        action="append",
        metavar="LABEL",
        help="run only this strategy label of the config (repeatable)",
    )
    p.add_argument("--chunk-size", type=int, metavar="K", help="trials per job (default: automatic, at most 25)")
    p.add_argument(
        "--engine",
        choices=ENGINE_NAMES,
        default="batch",
        help="batch: trials of a chunk in lockstep (default); loop: one trial after the other",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary line")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ckik_qp.exceptions import InvalidInput
    from experiments.config.sweep import load_sweep
    from experiments.sweeps.engine import ENGINES
    from experiments.sweeps.runner import run_sweep
    from experiments.sweeps.store import Store

    config = load_sweep(args.config)
    if args.trials is not None:
        config = config.with_trials(args.trials)
    if args.strategy:
        config = config.with_strategies(args.strategy)
    if args.workers is not None and args.workers < 0:
        raise InvalidInput("--workers", args.workers, "an integer >= 0 (0: run in this process)")
    try:
        with sigterm_as_interrupt():  # `kill PID` stops as cleanly as Ctrl-C
            summary = run_sweep(
                config,
                args.out,
                workers=args.workers,
                scheduler=args.scheduler,
                quiet=args.quiet,
                chunk_size=args.chunk_size,
                engine=ENGINES[args.engine],
            )
    except KeyboardInterrupt:
        with Store(args.out) as store:
            n = store.count(config.name)
        print(
            f"ckik sweep: interrupted; {n} rows of {config.name!r} are stored in {store.path}; "
            "run the same command to resume",
            file=sys.stderr,
        )
        return 130
    if not args.quiet:
        print(
            f"sweep {summary.name!r}: {summary.computed} rows computed ({summary.errors} errors), "
            f"{summary.skipped} already stored, {summary.total} in all; {summary.elapsed_s:.1f} s on "
            f"{summary.executor}; {summary.database}",
            file=sys.stderr,
        )
    return 0
