"""``ckik run CASEFILE [--strategy NAME]... [--backend NAME] [--json]``: every case with every strategy."""

from __future__ import annotations

import argparse

from experiments.commands.bench import SUPPORTED_BACKENDS
from experiments.commands.common import print_json


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("run", help="run a case file", description="Run every case of CASEFILE with every strategy.")
    p.add_argument("casefile", help="YAML case file (schema in the README)")
    p.add_argument(
        "--strategy", action="append", metavar="NAME", help="use this strategy instead of the file's (repeatable)"
    )
    p.add_argument(
        "--backend",
        metavar="NAME",
        help="QP backend of every strategy that takes one (hqp): one of " + ", ".join(SUPPORTED_BACKENDS),
    )
    p.add_argument("--json", action="store_true", help="print a JSON list of records")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import solvers
    from ckik_qp.exceptions import InvalidInput
    from ckik_qp.qp import check_backend
    from experiments.config.cases import load_case_file
    from experiments.reports.tables import convergence_table
    from experiments.runner import run_case_file, with_strategies

    params = None
    if args.backend is not None:
        params = {"backend": check_backend(args.backend, "--backend")}
    cf = with_strategies(load_case_file(args.casefile), args.strategy, params=params)
    if params and not any("backend" in solvers.REGISTRY.get(s.name).parameter_names() for s in cf.strategies):
        takes = [n for n in solvers.available() if "backend" in solvers.REGISTRY.get(n).parameter_names()]
        raise InvalidInput("--backend", args.backend, "a run with a strategy that takes a backend: " + ", ".join(takes))
    records = run_case_file(cf, record_trace=False)
    if args.json:
        print_json([r.record() for r in records])
    else:
        print(convergence_table(records))
    return 0
