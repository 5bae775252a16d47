"""``ckik warmup [--strategy NAME]... [--workers N]``: compile every kernel ahead of its first use.

For container images and CI: run it once after the install and every later
command, sweep worker and test session loads the machine code from the cache
(``NUMBA_CACHE_DIR``, else the package's ``__pycache__``; see
:mod:`ckik_qp.compiled.cache`) instead of compiling.
"""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "warmup",
        help="compile every strategy's kernels now (for images and CI)",
        description="Compile the loop and the compiled step of every registered strategy (or of those named), "
        "in parallel processes, into the compiled-code cache; kernels already cached are skipped.",
    )
    p.add_argument(
        "--strategy",
        action="append",
        metavar="NAME",
        help="a registered name or module:Class (repeatable; default: every registered strategy)",
    )
    p.add_argument("--workers", type=int, metavar="N", help="compile in at most N processes (default: the CPUs)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import solvers
    from ckik_qp.compiled.precompile import precompile
    from ckik_qp.ik.engine import kernels_of

    names = args.strategy or solvers.REGISTRY.known()
    strategies = [solvers.REGISTRY.create(n, field="--strategy") for n in names]
    report = precompile(kernels_of(strategies, lanes=True), workers=args.workers)
    if report.compiled:
        print(f"ckik warmup: compiled {len(report.compiled)} kernels in {report.seconds:.1f} s", file=sys.stderr)
    print(
        f"ckik warmup: {len(report.compiled) + len(report.cached)} kernels of {len(strategies)} strategies "
        f"are in the cache ({len(report.cached)} were already)",
        file=sys.stderr,
    )
    return 0
