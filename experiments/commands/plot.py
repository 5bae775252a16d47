"""``ckik plot CASEFILE --out DIR [--case NAME]... [--format F] [--linear] [--time-axis A]``: figures of cases.

For every selected case (default: all), runs every strategy of the case file with
the trace recorded and writes the paper-style overview (Fig. 5 / 6 layout) and its
three panels (see :mod:`experiments.plots.case`); prints one path per line.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from ckik_qp.exceptions import UnknownName
from experiments.commands.common import output_folder

if TYPE_CHECKING:
    from experiments.config.cases import CaseFile
    from experiments.runner import RunRecord

#: Figure kinds, as in :data:`experiments.plots.case.KINDS` (matplotlib is imported
#: only when a figure is made, so that other sub-commands start fast).
KIND_NAMES: tuple[str, ...] = ("overview", "trajectories", "errors", "poses")
#: As :data:`experiments.plots.style.TIME_SCALES`.
TIME_AXES: tuple[str, ...] = ("auto", "linear", "log")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "plot",
        help="figures of the cases of a case file (paper Fig. 5 / 6)",
        description=(
            "Run every strategy of CASEFILE on the selected cases and write, per case, the overview "
            "case-<name>.<fmt> (trajectories, errors, poses) and the panels case-<name>-<kind>.<fmt>."
        ),
    )
    p.add_argument("casefile", help="YAML case file (schema in the README)")
    p.add_argument("--case", action="append", metavar="NAME", help="plot this case (repeatable; default: all)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--format", default="png", help="png (default), svg or pdf")
    scale = p.add_mutually_exclusive_group()
    scale.add_argument("--log", action="store_true", help="logarithmic error axes (the default)")
    scale.add_argument("--linear", action="store_true", help="linear error axes from 0 instead")
    p.add_argument(
        "--time-axis",
        default="auto",
        choices=TIME_AXES,
        help="time axis: linear, log (linear up to 10 dt, logarithmic above), or auto (default: log when a "
        "strategy converges within the first tenth of the run)",
    )
    p.add_argument(
        "--kind",
        action="append",
        metavar="KIND",
        help="write only these figures (repeatable): " + ", ".join(KIND_NAMES) + " (default: all)",
    )
    p.add_argument(
        "--strategy", action="append", metavar="NAME", help="use this strategy instead of the file's (repeatable)"
    )
    p.set_defaults(handler=run)


def select_cases(cf: CaseFile, names: Sequence[str] | None, field: str = "--case") -> CaseFile:
    """The case file restricted to the named cases (all when ``names`` is ``None``)."""
    if names is None:
        return cf
    known = [c.name for c in cf.cases]
    for name in names:
        if name not in known:
            raise UnknownName(field, name, known, f"cases of {cf.source}")
    return replace(cf, cases=tuple(c for c in cf.cases if c.name in names))


def write_figures(
    cf: CaseFile,
    out: str | Path,
    *,
    fmt: str = "png",
    log: bool = True,
    kinds: Sequence[str] = KIND_NAMES,
    records: Sequence[RunRecord] | None = None,
    time_axis: str = "auto",
) -> list[Path]:
    """Write the figures of every case of ``cf`` into ``out``.

    Args:
        cf: The case file (its cases and strategies).
        out: Output folder.
        fmt: ``png``, ``svg`` or ``pdf``.
        log: Logarithmic error axes (the default).
        kinds: Which figures (:data:`~experiments.plots.case.KINDS`).
        records: Runs of ``cf`` with traces; ``None`` runs the case file.
        time_axis: ``auto``, ``linear`` or ``log`` time axis.
    """
    from experiments.plots.case import KINDS, case_records, write_case_figures
    from experiments.plots.style import check_format, file_stems
    from experiments.runner import run_case_file

    fmt = check_format(fmt)
    for k in kinds:
        if k not in KINDS:
            raise UnknownName("--kind", k, list(KINDS))
    if records is None:
        records = run_case_file(cf, record_trace=True)
    paths: list[Path] = []
    stems = file_stems([c.name for c in cf.cases])
    for case, stem in zip(cf.cases, stems, strict=True):
        paths += write_case_figures(
            cf.robot,
            cf.settings,
            case,
            case_records(records, case.name),
            out,
            fmt=fmt,
            log=log,
            kinds=kinds,
            stem=stem,
            time_axis=time_axis,
        )
    return paths


def run(args: argparse.Namespace) -> int:
    from experiments.config.cases import load_case_file
    from experiments.plots.style import check_format
    from experiments.runner import with_strategies

    fmt = check_format(args.format)
    cf = select_cases(with_strategies(load_case_file(args.casefile), args.strategy), args.case)
    out = output_folder(args.out)
    kinds = args.kind or KIND_NAMES
    for path in write_figures(cf, out, fmt=fmt, log=not args.linear, kinds=kinds, time_axis=args.time_axis):
        print(path)
    return 0
