"""Tables of run outcomes (Markdown, readable in a terminal and in the README)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # an annotation only: importing the runner loads numba and every strategy
    from experiments.runner import RunRecord

CONVERGENCE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("case", "case"),
    ("strategy", "strategy"),
    ("converged", "converged"),
    ("iterations", "iterations"),
    ("position_error", "eps_p [mm]"),
    ("orientation_error", "eps_R [rad]"),
    ("divergence", "largest rise of eps_p [mm]"),
    ("limit_violations", "clamped updates"),
    ("failure", "failure"),
    ("time_per_iteration_us", "us/iter"),
)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]], align: Sequence[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table; ``align`` is ``"l"``/``"r"`` per column."""
    cells = [[_fmt(v) for v in row] for row in rows]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(header)]
    align = align or ["l"] * len(header)

    def line(values: Sequence[str]) -> str:
        parts = [v.rjust(w) if a == "r" else v.ljust(w) for v, w, a in zip(values, widths, align, strict=True)]
        return "| " + " | ".join(parts) + " |"

    rule = (
        "|"
        + "|".join(("-" * (w + 1) + ":") if a == "r" else ("-" * (w + 2)) for w, a in zip(widths, align, strict=True))
        + "|"
    )
    return "\n".join([line(list(header)), rule] + [line(r) for r in cells])


def convergence_table(records: Sequence[RunRecord]) -> str:
    """The strategy x case convergence table of ``ckik run`` and ``ckik reproduce``."""
    rows = []
    for r in records:
        d = r.record()
        rows.append([d[k] for k, _ in CONVERGENCE_COLUMNS])
    header = [h for _, h in CONVERGENCE_COLUMNS]
    align = ["l", "l", "l", "r", "r", "r", "r", "r", "l", "r"]
    return markdown_table(header, rows, align)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0.0:
            return "0"
        if abs(v) >= 1000:
            return f"{v:.0f}"
        if abs(v) >= 0.01:
            return f"{v:.4g}"
        return f"{v:.2e}"
    return str(v)
