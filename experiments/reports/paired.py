"""Paired comparisons of two strategies of a sweep (``ckik compare``): exact McNemar tests.

Every strategy of a sweep runs the same start/target pairs, so two strategy
labels A and B are compared pair by pair: the row of A and the row of B of the
same sweep, trial and grid point form one pair (:data:`PAIR_KEY`). A row without
such a partner is left out and counted (``unpaired_a``, ``unpaired_b``). Per
group of pairs (the whole sweep, or one group per value of ``--by`` columns):

* ``pairs``; the converged count and rate of A and of B, each rate with its 95 %
  Wilson score interval (:func:`experiments.reports.sweep.wilson_interval`);
* the discordant counts: ``only_a`` (A converged, B did not) and ``only_b``;
* ``p_value``: the exact two-sided McNemar test of ``only_a`` against ``only_b``
  (:func:`mcnemar_exact_p`).

A row whose trial raised (``failure == "error"``) counts as not converged, as in
``ckik table``. A strategy that does not take a ``strategy.*`` grid key runs only
at that key's first value (:meth:`experiments.config.sweep.SweepConfig.run`): its
rows pair with the other label's rows at those grid points only, so that no row
is counted in two pairs; the other label's remaining rows are unpaired.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ckik_qp.exceptions import InvalidInput, UnknownName
from experiments.reports.sweep import group_cell, rate_cell, wilson_interval
from experiments.reports.tables import markdown_table
from experiments.sweeps.store import COLUMNS, database_path, load_sweeps, load_trials

#: Columns whose values identify a pair: the rows of A and B that agree on them are compared.
PAIR_KEY = ("sweep", "trial", "grid_point")
#: Up to this many discordant pairs the p-value is computed with exact integer arithmetic.
EXACT_MAX_DISCORDANT = 10_000


def mcnemar_exact_p(b: int, c: int) -> float:
    """The exact two-sided McNemar p-value of ``b`` and ``c`` discordant pairs.

    McNemar, Q. (1947), "Note on the sampling error of the difference between
    correlated proportions or percentages", Psychometrika 12(2), 153-157. Under
    the null hypothesis each discordant pair goes either way with probability
    1/2, so the smaller count is tested exactly against that binomial:

    .. math::

        p = \\min\\bigl(1,\\; 2\\,P[X \\le \\min(b, c)]\\bigr), \\qquad X \\sim \\mathrm{Binomial}(b + c, 1/2)

    (``scipy.stats.binomtest(min(b, c), b + c).pvalue`` gives the same, and the
    tests compare with it). ``p = 1`` when ``b = c = 0`` and whenever
    ``min(b, c) >= (b + c - 1) / 2``.

    Up to :data:`EXACT_MAX_DISCORDANT` discordant pairs the tail is summed in
    integers and divided once by ``2**(b + c - 1)``, which Python rounds
    correctly: ``p`` is the float nearest the exact value (0.0 only where that is
    below the smallest float). Above, it is summed in floating point in log
    space (:func:`_log_lower_tail`): no overflow, no underflow before the final
    ``exp``, and a relative error below ``1e-11`` for ``b + c`` up to ``10**6`` (less
    where ``p`` is not tiny; p-values in the subnormal range, below
    ``2.2e-308``, keep only the bits a subnormal float has).

    Args:
        b: Pairs where only the first strategy converged (>= 0).
        c: Pairs where only the second converged (>= 0).

    Raises:
        InvalidInput: A count is not an integer >= 0.
    """
    b, c = _count("b", b), _count("c", c)
    n, k = b + c, min(b, c)
    if 2 * k + 1 >= n:  # P[X <= k] >= 1/2 (n = 0 included)
        return 1.0
    if n <= EXACT_MAX_DISCORDANT:
        return min(1.0, _lower_tail_count(n, k) / 2 ** (n - 1))
    return min(1.0, math.exp(math.log(2.0) + _log_lower_tail(n, k)))


def _count(name: str, value: int) -> int:
    """``value`` as a Python int (numpy integers too); a bool, a float or a negative number is refused."""
    try:
        count = operator.index(value) if not isinstance(value, bool) else -1
    except TypeError:
        count = -1
    if count < 0:
        raise InvalidInput(name, value, "a count of pairs (an integer >= 0)")
    return count


def _lower_tail_count(n: int, k: int) -> int:
    """``sum(C(n, i) for i in range(k + 1))``, exactly: ``2**n * P[X <= k]``."""
    term = total = 1
    for i in range(k):
        term = term * (n - i) // (i + 1)  # C(n, i + 1) = C(n, i) (n - i) / (i + 1), an exact division
        total += term
    return total


def _log_lower_tail(n: int, k: int) -> float:
    """``log P[X <= k]`` for ``X ~ Binomial(n, 1/2)`` and ``k < n / 2``, in floating point.

    ``P[X <= k] = pmf(k) * (1 + r_1 + r_2 + ...)`` with ``r_j = pmf(k - j) / pmf(k)``;
    ``pmf(i - 1) / pmf(i) = i / (n - i + 1) < 1``, so the ratios fall and the sum
    stops once a ratio no longer changes it. ``log pmf(k)``: :func:`_log_pmf_half`.
    """
    ratio = total = 1.0
    for i in range(k, 0, -1):
        ratio *= i / (n - i + 1)
        total += ratio
        if ratio < 1e-17 * total:
            break
    return _log_pmf_half(n, k) + math.log(total)


def _log_pmf_half(n: int, k: int) -> float:
    """``log(C(n, k) / 2**n)`` without the cancellation of ``lgamma(n + 1) - lgamma(k + 1) - ...``.

    Loader's saddle-point form (C. Loader, "Fast and accurate computation of
    binomial probabilities", 2000; R's ``dbinom``), with ``m = n / 2``:
    ``stirlerr(n) - stirlerr(k) - stirlerr(n - k) - bd0(k, m) - bd0(n - k, m)
    + log(n / (2 pi k (n - k))) / 2``. The ``bd0`` terms carry the size of the
    result, each to a relative error of a few ulp.
    """
    if k == 0:
        return -n * math.log(2.0)
    m = n / 2
    stirling = _stirlerr(n) - _stirlerr(k) - _stirlerr(n - k)
    return stirling - _bd0(k, m) - _bd0(n - k, m) + 0.5 * math.log(n / (2 * math.pi * k * (n - k)))


def _stirlerr(x: int) -> float:
    """``log(x!) - log(sqrt(2 pi x) (x / e)**x)``, the error of Stirling's formula, for ``x >= 1``."""
    if x <= 15:
        return math.lgamma(x + 1) - (x + 0.5) * math.log(x) + x - 0.5 * math.log(2 * math.pi)
    xx = float(x) * x  # the asymptotic series 1/(12x) - 1/(360x^3) + 1/(1260x^5) - 1/(1680x^7) + 1/(1188x^9)
    return (1 / 12 - (1 / 360 - (1 / 1260 - (1 / 1680 - 1 / 1188 / xx) / xx) / xx) / xx) / x


def _bd0(x: float, m: float) -> float:
    """``x log(x / m) + m - x`` (>= 0), by its series in ``v = (x - m) / (x + m)`` when ``x`` is near ``m``."""
    if abs(x - m) >= 0.1 * (x + m):
        return x * math.log(x / m) + m - x
    v = (x - m) / (x + m)
    total, term = (x - m) * v, 2 * x * v
    for j in range(1, 1000):
        term *= v * v
        new = total + term / (2 * j + 1)
        if new == total:
            break
        total = new
    return total


@dataclass(frozen=True)
class PairedGroup:
    """The paired outcomes of one group: a 2x2 table of converged / not converged.

    Attributes:
        group: ``--by`` column -> value of this group (empty without ``--by``).
        pairs: Pairs compared.
        a_converged: Pairs where A converged.
        b_converged: Pairs where B converged.
        only_a: Pairs where A converged and B did not.
        only_b: Pairs where B converged and A did not.
        p_value: :func:`mcnemar_exact_p` of ``only_a`` and ``only_b``.
    """

    group: dict[str, Any]
    pairs: int
    a_converged: int
    b_converged: int
    only_a: int
    only_b: int
    p_value: float

    def interval(self, converged: int) -> tuple[float, float]:
        """The 95 % Wilson interval of ``converged`` out of :attr:`pairs`."""
        return wilson_interval(converged, self.pairs)

    def to_json(self) -> dict[str, Any]:
        """A JSON-friendly mapping (the elements of ``groups`` in ``ckik compare --json``)."""
        out: dict[str, Any] = {"group": dict(self.group), "pairs": self.pairs}
        for side, k in (("a", self.a_converged), ("b", self.b_converged)):
            low, high = self.interval(k)
            out.update({f"{side}_converged": k, f"{side}_rate": k / self.pairs})
            out.update({f"{side}_rate_low": low, f"{side}_rate_high": high})
        both = self.a_converged - self.only_a
        neither = self.pairs - both - self.only_a - self.only_b
        out.update(only_a=self.only_a, only_b=self.only_b, both=both, neither=neither, p_value=self.p_value)
        return out


@dataclass(frozen=True)
class PairedComparison:
    """What ``ckik compare DIR A B`` prints.

    Attributes:
        directory: The sweep folder read.
        sweep: The ``--sweep`` it was limited to, or ``None``.
        a: Label A.
        b: Label B.
        by: Grouping columns.
        groups: One table per group, in the order the groups first occur in the rows.
        unpaired_a: Rows of A left out: no row of B at the same sweep, trial and grid point.
        unpaired_b: Rows of B left out.
    """

    directory: str
    sweep: str | None
    a: str
    b: str
    by: tuple[str, ...]
    groups: tuple[PairedGroup, ...]
    unpaired_a: int
    unpaired_b: int

    def to_json(self) -> dict[str, Any]:
        """A JSON-friendly mapping (``ckik compare --json``)."""
        return {
            "directory": self.directory,
            "sweep": self.sweep,
            "a": self.a,
            "b": self.b,
            "paired_by": list(PAIR_KEY),
            "by": list(self.by),
            "unpaired_a": self.unpaired_a,
            "unpaired_b": self.unpaired_b,
            "groups": [g.to_json() for g in self.groups],
        }


def compare_labels(
    directory: str | Path,
    a: str,
    b: str,
    by: Sequence[str] = (),
    sweep: str | None = None,
) -> PairedComparison:
    """Compare two strategy labels of a sweep folder pair by pair.

    Args:
        directory: The ``--out`` folder of ``ckik sweep`` (or its ``.sqlite`` file).
        a: Label A.
        b: Label B (another label).
        by: Grid columns (``damping``, ``theta_boundary``, ...) or ``sweep`` to
            group the pairs by; default one group, or one per sweep when the rows
            of A and B span several.
        sweep: Only this sweep of the folder.

    Raises:
        InvalidInput: No store in ``directory``, no rows, an unknown sweep, label
            or ``--by`` column, ``a == b``, or a ``--by`` column holding lists or
            mappings (:class:`~ckik_qp.exceptions.UnknownName` for unknown names).
    """
    df = _rows(directory, sweep)
    labels = sorted(set(df["strategy"]))
    for field, label in (("A", a), ("B", b)):
        if label not in labels:
            where = f"sweep {sweep!r}" if sweep is not None else str(directory)
            raise UnknownName(field, label, labels, f"strategy labels stored in {where}")
    if a == b:
        raise InvalidInput("B", b, "a strategy label other than A's (compare two different strategies)")
    df = df[df["strategy"].isin([a, b])]
    keys = _grouping(df, by)
    rows_a, rows_b = _outcomes(df, a, keys), _outcomes(df, b, keys)
    common = [k for k in rows_a if k in rows_b]
    return PairedComparison(
        directory=str(directory),
        sweep=sweep,
        a=a,
        b=b,
        by=keys,
        groups=_tables(common, rows_a, rows_b, keys),
        unpaired_a=len(rows_a) - len(common),
        unpaired_b=len(rows_b) - len(common),
    )


def _rows(directory: str | Path, sweep: str | None) -> pd.DataFrame:
    """The rows of :func:`~experiments.sweeps.store.load_trials`, after checking ``sweep``."""
    names = [s.name for s in load_sweeps(directory)]
    if sweep is not None and sweep not in names:
        raise UnknownName("--sweep", sweep, names, f"sweeps in {database_path(directory)}")
    df = load_trials(directory, sweep)
    if df.empty:
        raise InvalidInput("DIR", str(directory), "a sweep folder with at least one stored row")
    return df


def _grouping(df: pd.DataFrame, by: Sequence[str]) -> tuple[str, ...]:
    """The checked ``--by`` columns (default: ``sweep`` when the rows span several sweeps, else none)."""
    if not by:
        return ("sweep",) if df["sweep"].nunique() > 1 else ()
    valid = ["sweep", *(c for c in df.columns if c not in COLUMNS and df[c].notna().any())]
    for name in by:
        if name not in valid:
            raise UnknownName("--by", name, valid, "sweep, or a grid column of these rows")
        if any(isinstance(v, (list, dict)) for v in df[name]):
            raise InvalidInput("--by", name, "a column of single values (this one holds lists or mappings)")
    if len(set(by)) != len(by):
        raise InvalidInput("--by", ",".join(by), "column names without repeats")
    return tuple(by)


#: A pair's key (:data:`PAIR_KEY` values) -> (converged, values of the grouping columns).
_Outcomes = dict[tuple[Any, ...], tuple[bool, tuple[Any, ...]]]


def _outcomes(df: pd.DataFrame, label: str, keys: Sequence[str]) -> _Outcomes:
    """The rows of one label, by pair key, in the order of the frame (sweep, trial, grid point)."""
    rows = df.loc[df["strategy"] == label, list(dict.fromkeys([*PAIR_KEY, "converged", *keys]))]  # sweep once
    return {
        tuple(r[c] for c in PAIR_KEY): (bool(r["converged"]), tuple(r[c] for c in keys))
        for r in rows.to_dict("records")
    }


def _tables(
    common: Sequence[tuple[Any, ...]], rows_a: _Outcomes, rows_b: _Outcomes, keys: Sequence[str]
) -> tuple[PairedGroup, ...]:
    """Count the 2x2 table of every group; a grid value missing on one side (None) is taken from the other."""
    counts: dict[tuple[Any, ...], list[int]] = {}
    for pair in common:
        (conv_a, group_a), (conv_b, group_b) = rows_a[pair], rows_b[pair]
        group = tuple(x if x is not None else y for x, y in zip(group_a, group_b, strict=True))
        c = counts.setdefault(group, [0, 0, 0, 0, 0])  # pairs, a converged, b converged, only a, only b
        c[0] += 1
        c[1] += conv_a
        c[2] += conv_b
        c[3] += conv_a and not conv_b
        c[4] += conv_b and not conv_a
    return tuple(
        PairedGroup(dict(zip(keys, group, strict=True)), n, ka, kb, oa, ob, mcnemar_exact_p(oa, ob))
        for group, (n, ka, kb, oa, ob) in counts.items()
    )


def p_cell(p: float) -> str:
    """A p-value as written in Markdown: two significant digits (``0.0026``, ``7.6e-55``, ``1``)."""
    return f"{p:.2g}" if p > 0 else "< 5e-324"


def render_markdown(result: PairedComparison) -> str:
    """The comparison as a Markdown table, with a line on the rows left out (if any)."""
    a, b = result.a, result.b
    title = (
        f"{a} (A) vs {b} (B), paired by sweep, trial and grid point; "
        "p: exact two-sided McNemar test on the discordant pairs"
    )
    if not result.groups:
        text = f"{title}\n\n(no pairs: no row of {a} has a row of {b} at the same sweep, trial and grid point)"
    else:
        header = [*result.by, "pairs", f"{a} converged [95 % CI]", f"{b} converged [95 % CI]"]
        header += [f"only {a}", f"only {b}", "exact McNemar p"]
        rows = []
        for g in result.groups:
            rates = [rate_cell(k / g.pairs, *g.interval(k)) for k in (g.a_converged, g.b_converged)]
            values = [group_cell(g.group[k]) for k in result.by]
            rows.append([*values, g.pairs, *rates, g.only_a, g.only_b, p_cell(g.p_value)])
        align = ["l"] * len(result.by) + ["r"] * 6
        text = f"{title}:\n\n{markdown_table(header, rows, align)}"
    if result.unpaired_a or result.unpaired_b:
        text += (
            f"\n\nLeft out (no row of the other label at the same sweep, trial and grid point): "
            f"{result.unpaired_a} row{'s' * (result.unpaired_a != 1)} of {a}, "
            f"{result.unpaired_b} row{'s' * (result.unpaired_b != 1)} of {b}."
        )
    return text
