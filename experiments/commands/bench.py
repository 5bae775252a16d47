"""``ckik bench``: per-iteration latency, QP backends, batched throughput, scaling.

Sections (``--section``, repeatable; default all):

* ``latency``: per-iteration time of every strategy in the project's loop on the
  Table III cases, beside a straightforward numpy implementation written in
  :mod:`experiments.bench.loop` (CRMRC, DRM, HQP through ``qpsolvers.solve_qp``
  with daqp), and the ratio;
* ``reproduce``: the compute time of ``ckik reproduce`` after imports;
* ``backends``: the HQP strategy per QP backend (:mod:`experiments.bench.qp`;
  ``--backend``, ``--casefile``, ``--max-iterations``, ``--regularization`` apply);
* ``batch``: batched engines, microseconds per trial-iteration at several
  batch sizes (``--batch``): the compiled loop and the lanes engine (rows
  ``NAME-lanes``; a strategy without a lane kernel runs its step there lane by
  lane), interleaved in the same run;
* ``scaling``: the same at batch 1000 versus the number of segments (1, 2, 3, 5);
* ``control``: :class:`ckik_qp.Controller` stepping from Python against the compiled
  loop on the same iterations (:mod:`experiments.bench.control`), and the one-shot
  :func:`ckik_qp.step`.

Figures depend on the machine and its load; nothing asserts them.
"""

from __future__ import annotations

import argparse
import platform
from dataclasses import asdict
from pathlib import Path
from typing import Any

from experiments.commands.common import print_json

#: The QP backends ckik-qp supports (:data:`ckik_qp.qp.BACKENDS`; a test keeps the two equal).
SUPPORTED_BACKENDS = ("daqp", "activeset", "proxqp", "osqp", "quadprog", "clarabel", "cvxpy")
#: Largest ``--batch`` (the memory of a batch grows linearly with it).
MAX_BATCH = 1_000_000
#: Most segments of the scaling section's robots.
MAX_SEGMENTS = 8
#: The case file of the backends section (as :data:`experiments.bench.qp.TABLE3_CONFIG`).
TABLE3_CONFIG = "paper_table3.yaml"

SECTIONS = ("latency", "reproduce", "backends", "batch", "scaling", "control")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "bench",
        help="benchmarks: latency per iteration, QP backends, batched throughput, scaling",
        description=(
            "Print benchmark tables (sections: " + ", ".join(SECTIONS) + f"). The backends section runs the hqp "
            f"strategy with each QP backend on experiments/configs/{TABLE3_CONFIG} (default: every installed one of "
            + ", ".join(SUPPORTED_BACKENDS)
            + ")."
        ),
    )
    p.add_argument("--section", action="append", choices=SECTIONS, help="run only this section (repeatable)")
    p.add_argument("--strategy", action="append", metavar="NAME", help="strategies of latency/batch/scaling")
    p.add_argument("--batch", action="append", type=int, metavar="B", help="batch sizes (default 1 10 100 1000)")
    p.add_argument("--backend", action="append", metavar="NAME", help="time this backend (repeatable; default: all)")
    p.add_argument("--casefile", metavar="FILE", help="backends: use the cases and settings of this case file")
    p.add_argument(
        "--max-iterations",
        type=int,
        metavar="N",
        help="cap the loop iterations of each run (backends: default none; batch: 1000; scaling: 500)",
    )
    p.add_argument(
        "--segments",
        action="append",
        type=int,
        metavar="K",
        help=f"scaling: robots of K segments (repeatable; 1..{MAX_SEGMENTS}; default 1 2 3 5)",
    )
    p.add_argument(
        "--figure",
        metavar="DIR",
        help="also draw the batch and scaling sections: DIR/bench-batch.png, DIR/bench-scaling.png (needs plots)",
    )
    p.add_argument("--regularization", type=float, metavar="RHO", help="backends: hqp level-1 regularization")
    p.add_argument("--json", action="store_true", help="print one JSON object with a list of rows per section")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import solvers
    from ckik_qp import validation as val
    from ckik_qp.compiled.precompile import precompile
    from ckik_qp.exceptions import InvalidInput
    from ckik_qp.ik.engine import kernels_of
    from ckik_qp.ik.settings import MAX_ITERATIONS_LIMIT
    from ckik_qp.qp import check_backend
    from experiments.bench.loop import (
        batch_rows,
        latency_rows,
        latency_table,
        memory_table,
        pivot_table,
        reproduce_compute,
        scaling_rows,
    )
    from experiments.bench.qp import bench_hqp, bench_table

    sections = args.section or list(SECTIONS)
    names = args.strategy or solvers.available()
    for n in names:
        solvers.REGISTRY.get(n, "--strategy")
    sizes = args.batch or [1, 10, 100, 1000]
    for b in sizes:
        if not 1 <= b <= MAX_BATCH:
            raise InvalidInput("--batch", b, f"a batch size in [1, {MAX_BATCH}]")
    if args.max_iterations is not None:  # checked before any section runs, under the option's name
        val.integer("--max-iterations", args.max_iterations, minimum=0, maximum=MAX_ITERATIONS_LIMIT)
    if args.regularization is not None:
        val.real("--regularization", args.regularization, minimum=0.0)
    segments = args.segments or [1, 2, 3, 5]
    for k in segments:
        val.integer("--segments", k, minimum=1, maximum=MAX_SEGMENTS)
    if args.figure is not None:
        from ckik_qp.extras import require

        require("matplotlib", "plots", "benchmark figures (ckik bench --figure)")
    for b in args.backend or []:
        check_backend(b, "--backend")
    precompile(kernels_of((solvers.create(n) for n in names), lanes=True))  # compiling is not what the sections time
    out: dict[str, Any] = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(),
    }
    text: list[str] = []
    if "latency" in sections:
        rows = latency_rows(names)
        out["latency"] = [asdict(r) for r in rows]
        text += ["## Per-iteration latency (Table III, single trial)", latency_table(rows)]
    if "reproduce" in sections:
        r = reproduce_compute()
        out["reproduce"] = asdict(r)
        text += [
            "## ckik reproduce",
            f"{r.runs} runs ({r.strategies} strategies x 2 cases), {r.iterations} "
            f"iterations, {r.compute_s:.2f} s of compute after imports",
        ]
    if "backends" in sections:
        params = {} if args.regularization is None else {"regularization": args.regularization}
        qrows = bench_hqp(
            args.backend, case_file=args.casefile, max_iterations=args.max_iterations, strategy_params=params
        )
        out["backends"] = [q.record() for q in qrows]
        text += ["## HQP per QP backend (Table III)", bench_table(qrows)]
        refused = {q.backend: q.status for q in qrows if q.failure == "refused"}
        text += [f"{b} refused: {message}" for b, message in refused.items()]
    if "batch" in sections:
        its = 1000 if args.max_iterations is None else args.max_iterations
        brows = batch_rows(names, sizes, max_iterations=its)
        out["batch"] = [asdict(b) for b in brows]
        title = (
            f"Batched engines, us per trial-iteration (paper robot, uniform pairs, <= {its} iterations; "
            "NAME-lanes: the lanes engine, median of 3 rounds interleaved with the compiled loop)"
        )
        text += [f"## {title}", pivot_table(brows, "batch"), "Peak memory of solve_batch, MiB:", memory_table(brows)]
        if args.figure is not None:
            from experiments.plots.bench import batch_figure

            text.append(f"figure: {batch_figure(brows, Path(args.figure) / 'bench-batch.png', title)}")
    if "scaling" in sections:
        its = 500 if args.max_iterations is None else args.max_iterations
        srows = scaling_rows(names, segments, max(sizes), max_iterations=its)
        out["scaling"] = [asdict(s) for s in srows]
        title = f"Scaling with the number of segments, us per trial-iteration (batch {max(sizes)}, <= {its} iterations)"
        text += [f"## {title}", pivot_table(srows, "segments")]
        if args.figure is not None:
            from experiments.plots.bench import scaling_figure

            text.append(f"figure: {scaling_figure(srows, Path(args.figure) / 'bench-scaling.png', title)}")
    if "control" in sections:
        from experiments.bench.control import control_row, control_table

        crows = [control_row(n) for n in names]
        out["control"] = [asdict(c) for c in crows]
        text += [
            "## One control step from Python (Table III #1, fastest of 21 interleaved repeats of 500 iterations)",
            control_table(crows),
        ]
    if args.json:
        print_json(out)
    else:
        print("\n\n".join(text))
    return 0
