"""``ckik compare``: rows paired as stored, exact McNemar p-values against scipy, ``--by``, JSON, one-line errors."""

from __future__ import annotations

import json
import math
import random
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from ckik_qp.exceptions import InvalidInput
from experiments.reports import paired
from experiments.reports.paired import EXACT_MAX_DISCORDANT, compare_labels, mcnemar_exact_p
from experiments.reports.sweep import wilson_interval
from experiments.sweeps.store import Store, load_trials

from .test_export import TINY, _run, sweep_store
from .test_store import make_row

#: 40 near-limit pairs x crmrc, drm x theta_boundary; at most 120 iterations, so that some pairs converge with
#: one strategy only (both ways).
PAIRS = """
name: pairs
robot: paper
settings: {max_iterations: 120}
strategies: [crmrc, drm]
grid: {settings.theta_boundary: [limit, reflect]}
sampler: {kind: near_limit, count: [1, 2], spread: {length: 3.0, angle: 0.1}}
seed: 11
trials: 40
"""
#: The same sweep with a third label, run on the first 10 pairs only: drm's other rows have no drm-always partner.
PAIRS_MORE = PAIRS.replace("[crmrc, drm]", "[crmrc, drm, {name: drm, priority: always, label: drm-always}]").replace(
    "trials: 40", "trials: 10"
)


@pytest.fixture(scope="module")
def db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real store: sweep 'pairs' (160 rows of crmrc and drm, 20 of drm-always) and test_export's sweep 'tiny'.

    'tiny' (2 trials, grid damping x backend) has 8 rows of hqp and 4 each of crmrc and drm: they do not take
    ``backend`` and run at its first value only.
    """
    configs = {"pairs.yaml": PAIRS, "more.yaml": PAIRS_MORE, "tiny.yaml": TINY}
    return sweep_store(tmp_path_factory.mktemp("compare"), configs)


def _direct_counts(db: Path, a: str, b: str, sweep: str, column: str) -> dict[object, tuple[int, int, int, int, int]]:
    """(pairs, A converged, B converged, only A, only B) per value of ``column``, counted from load_trials."""
    df = load_trials(db, sweep)
    wide = df[df["strategy"].isin([a, b])].pivot(
        index=["sweep", "trial", "grid_point", column], columns="strategy", values="converged"
    )
    wide = wide.dropna()  # pairs only
    out = {}
    for value, g in wide.groupby(level=column):
        ca, cb = g[a].astype(bool), g[b].astype(bool)
        out[value] = (len(g), int(ca.sum()), int(cb.sum()), int((ca & ~cb).sum()), int((cb & ~ca).sum()))
    return out


# ------------------------------------------------------------------------ p-value
def _exact_p(b: int, c: int) -> float:
    """min(1, 2 P[X <= min(b, c)]), X ~ Binomial(b + c, 1/2), as a correctly rounded float (math.comb, Fraction)."""
    n, k = b + c, min(b, c)
    tail = Fraction(sum(math.comb(n, i) for i in range(k + 1)), 2**n)
    return float(min(Fraction(1), 2 * tail))


def _scipy_p(b: int, c: int) -> float:
    return 1.0 if b + c == 0 else float(binomtest(min(b, c), b + c, 0.5).pvalue)


def test_p_value_equals_scipy_binomtest_on_every_small_table() -> None:
    for b in range(41):
        for c in range(41):
            assert mcnemar_exact_p(b, c) == pytest.approx(_scipy_p(b, c), rel=1e-11, abs=0), (b, c)
    assert mcnemar_exact_p(0, 0) == 1.0 and mcnemar_exact_p(3, 3) == 1.0 and mcnemar_exact_p(2, 3) == 1.0
    assert mcnemar_exact_p(1, 5) == 14 / 64  # 2 (C(6,0) + C(6,1)) / 2**6
    assert mcnemar_exact_p(5, 1) == mcnemar_exact_p(1, 5)


def test_p_value_is_the_correctly_rounded_exact_tail_up_to_the_integer_threshold() -> None:
    rng = random.Random(7)
    tables = [(rng.randint(0, 300), rng.randint(0, 300)) for _ in range(200)]
    tables += [(k, EXACT_MAX_DISCORDANT - k) for k in (0, 1, 2, 4000, 4900, 4999, 5000)]
    for b, c in tables:
        assert mcnemar_exact_p(b, c) == _exact_p(b, c), (b, c)
    for n in range(1, 1100):  # p = 2**(1 - n): exact down to the smallest subnormal, then 0.0
        assert mcnemar_exact_p(0, n) == 2.0 ** (1 - n), n
    assert mcnemar_exact_p(0, 1076) == 0.0 < mcnemar_exact_p(0, 1075)


LARGE = [
    (0, 10**6),  # p = 2**(1 - 10**6): 0.0 in both
    (300, 10**6 - 300),
    (499_999, 500_001),  # p = 1 - tiny
    (500_000, 500_000),
    (499_251, 500_749),
    (499_000, 501_000),
    (497_000, 503_000),
    (483_502, 516_498),  # p ~ 1e-239
    (480_000, 520_000),
    (12, 10_001),
    (4_990, 5_011),
    (20_000, 20_400),
    (49_700, 50_300),
    (123_456, 124_567),
]


@pytest.mark.parametrize(("b", "c"), LARGE)
def test_p_value_for_large_counts_equals_scipy_without_overflow_or_underflow(b: int, c: int) -> None:
    assert b + c > EXACT_MAX_DISCORDANT  # the floating-point path
    p, want = mcnemar_exact_p(b, c), _scipy_p(b, c)
    assert math.isfinite(p) and 0.0 <= p <= 1.0
    if want == 0.0:
        assert p == 0.0
    else:
        assert p == pytest.approx(want, rel=1e-10, abs=0)
    assert mcnemar_exact_p(c, b) == p


def test_the_floating_point_path_agrees_with_the_exact_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """With no exact range every table takes the log-space path; it must give the exact values."""
    rng = random.Random(3)
    tables = [(0, 7), (1, 30), (15, 17), (14, 17), (2, 900), (400, 600), (3000, 3200)]
    tables += [(rng.randint(0, 2000), rng.randint(0, 2000)) for _ in range(100)]
    monkeypatch.setattr(paired, "EXACT_MAX_DISCORDANT", 0)
    for b, c in tables:
        assert mcnemar_exact_p(b, c) == pytest.approx(_exact_p(b, c), rel=1e-12, abs=0), (b, c)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3", None])
def test_a_count_that_is_not_an_integer_at_least_0_is_refused(bad: object) -> None:
    with pytest.raises(InvalidInput, match=r"^b: got .*, expected a count of pairs \(an integer >= 0\)$"):
        mcnemar_exact_p(bad, 1)
    assert mcnemar_exact_p(np.int64(2), np.int64(9)) == mcnemar_exact_p(2, 9)


# ------------------------------------------------------------------ a real store
def test_discordant_counts_are_those_of_the_stored_rows(db: Path) -> None:
    result = compare_labels(db, "crmrc", "drm", ["theta_boundary"], sweep="pairs")
    want = _direct_counts(db, "crmrc", "drm", "pairs", "theta_boundary")
    got = {
        g.group["theta_boundary"]: (g.pairs, g.a_converged, g.b_converged, g.only_a, g.only_b) for g in result.groups
    }
    assert got == want
    assert list(got) == ["limit", "reflect"]  # grid order
    assert sum(g.only_a + g.only_b for g in result.groups) > 0  # the sweep has discordant pairs to count
    assert (result.unpaired_a, result.unpaired_b) == (0, 0)
    for g in result.groups:
        assert g.pairs == 40
        assert g.p_value == pytest.approx(_scipy_p(g.only_a, g.only_b), rel=1e-11)
        assert g.interval(g.a_converged) == wilson_interval(g.a_converged, 40)


def test_markdown_is_one_row_per_group_with_the_counts(db: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(["compare", str(db), "crmrc", "drm", "--sweep", "pairs", "--by", "theta_boundary"], capsys)
    assert (rc, err) == (0, "")
    lines = [line for line in out.splitlines() if line.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == [
        "theta_boundary",
        "pairs",
        "crmrc converged [95 % CI]",
        "drm converged [95 % CI]",
        "only crmrc",
        "only drm",
        "exact McNemar p",
    ]
    want = _direct_counts(db, "crmrc", "drm", "pairs", "theta_boundary")
    assert len(lines) == 1 + len(want)
    for line in lines[1:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        n, ka, kb, oa, ob = want[cells[0]]
        assert cells[1] == str(n) and cells[4:6] == [str(oa), str(ob)]
        for cell, k in ((cells[2], ka), (cells[3], kb)):
            low, high = wilson_interval(k, n)
            assert cell == f"{100 * k / n:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"
        assert float(cells[6]) == pytest.approx(_scipy_p(oa, ob), rel=0.05)  # two significant digits
    assert "Left out" not in out


def _strict(text: str) -> object:
    def refuse(token: str) -> object:
        raise AssertionError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_json_is_strict_and_holds_the_whole_comparison(db: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(["compare", str(db), "drm", "crmrc", "--by", "sweep,theta_boundary", "--json"], capsys)
    assert rc == 0
    data = _strict(out)
    assert isinstance(data, dict)
    assert data == json.loads(json.dumps(compare_labels(db, "drm", "crmrc", ["sweep", "theta_boundary"]).to_json()))
    assert (data["a"], data["b"], data["by"], data["sweep"]) == ("drm", "crmrc", ["sweep", "theta_boundary"], None)
    assert data["paired_by"] == ["sweep", "trial", "grid_point"]
    want = _direct_counts(db, "drm", "crmrc", "pairs", "theta_boundary")
    for g in data["groups"]:
        if g["group"]["sweep"] != "pairs":
            continue
        n, ka, kb, oa, ob = want[g["group"]["theta_boundary"]]
        assert (g["pairs"], g["a_converged"], g["b_converged"], g["only_a"], g["only_b"]) == (n, ka, kb, oa, ob)
        assert g["both"] + g["only_a"] + g["only_b"] + g["neither"] == n
        assert [g["a_rate_low"], g["a_rate_high"]] == pytest.approx(list(wilson_interval(ka, n)))
        assert g["p_value"] == pytest.approx(_scipy_p(oa, ob), rel=1e-11)


def test_by_is_repeatable_or_comma_separated_and_a_folder_of_two_sweeps_is_split_by_sweep(
    db: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    outs = [
        _run(["compare", str(db), "crmrc", "drm", *argv, "--json"], capsys)[1]
        for argv in (["--by", "sweep", "--by", "theta_boundary"], ["--by", "sweep,theta_boundary"])
    ]
    assert outs[0] == outs[1]
    groups = [tuple(g["group"].values()) for g in _strict(outs[0])["groups"]]
    assert groups == [("pairs", "limit"), ("pairs", "reflect"), ("tiny", None)]  # 'tiny' has no theta_boundary

    default = compare_labels(db, "crmrc", "drm")
    assert default.by == ("sweep",)
    assert [(g.group, g.pairs) for g in default.groups] == [({"sweep": "pairs"}, 80), ({"sweep": "tiny"}, 4)]
    assert compare_labels(db, "crmrc", "drm", sweep="pairs").by == ()

    by_damping = compare_labels(db, "crmrc", "drm", ["damping"])
    assert [(g.group["damping"], g.pairs) for g in by_damping.groups] == [(None, 80), (1e-6, 2), (1e-3, 2)]
    rc, out, _ = _run(["compare", str(db), "crmrc", "drm", "--by", "damping"], capsys)
    assert rc == 0
    assert re.search(r"^\| 1e-06 +\| +2 \|", out, re.MULTILINE) and re.search(r"^\| - +\| +80 \|", out, re.MULTILINE)


def test_a_strategy_without_a_grid_key_pairs_at_its_first_value_only(db: Path) -> None:
    """In 'tiny' drm runs at backend 'activeset' only (it takes no backend): hqp's 'osqp' rows have no partner."""
    result = compare_labels(db, "drm", "hqp", ["damping", "backend"], sweep="tiny")
    assert [(g.group, g.pairs) for g in result.groups] == [
        ({"damping": 1e-6, "backend": "activeset"}, 2),  # drm's None backend takes hqp's value
        ({"damping": 1e-3, "backend": "activeset"}, 2),
    ]
    assert (result.unpaired_a, result.unpaired_b) == (0, 4)


def test_rows_without_a_partner_are_left_out_and_counted(db: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = compare_labels(db, "drm", "drm-always", ["theta_boundary"], sweep="pairs")
    assert [g.pairs for g in result.groups] == [10, 10]
    assert (result.unpaired_a, result.unpaired_b) == (60, 0)  # drm: 2 x 40 rows, drm-always: 2 x 10
    rc, out, _ = _run(["compare", str(db), "drm-always", "drm"], capsys)  # and drm's 4 rows of sweep 'tiny'
    assert rc == 0
    assert out.rstrip().endswith(
        "Left out (no row of the other label at the same sweep, trial and grid point): "
        "0 rows of drm-always, 64 rows of drm."
    )


def _synthetic(tmp_path: Path, rows: list) -> str:
    with Store(tmp_path / "synthetic") as store:
        for sweep in sorted({r.sweep for r in rows}):
            store.register_sweep(sweep, f"fp-{sweep}", {}, [])
        store.write(rows)
    return str(tmp_path / "synthetic")


def test_a_known_two_by_two_table(tmp_path: Path) -> None:
    """7 pairs only x converged, 2 only y, 15 both, 6 neither: p = 2 (1 + 9 + 36) / 2**9 exactly."""
    pattern = [(True, False)] * 7 + [(False, True)] * 2 + [(True, True)] * 15 + [(False, False)] * 6
    rows = [make_row(t, "x", converged=cx) for t, (cx, _) in enumerate(pattern)]
    rows += [make_row(t, "y", converged=cy) for t, (_, cy) in enumerate(pattern)]
    rows += [make_row(t, "y", converged=True) for t in range(30, 33)]  # three pairs x never ran
    (g,) = compare_labels(_synthetic(tmp_path, rows), "x", "y").groups
    assert (g.pairs, g.a_converged, g.b_converged, g.only_a, g.only_b) == (30, 22, 17, 7, 2)
    assert g.p_value == 2 * (1 + 9 + 36) / 2**9
    assert g.to_json()["both"] == 15 and g.to_json()["neither"] == 6


def test_labels_of_different_sweeps_have_no_pairs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = [make_row(t, "x", sweep="s1") for t in range(3)] + [make_row(t, "y", sweep="s2") for t in range(2)]
    folder = _synthetic(tmp_path, rows)
    result = compare_labels(folder, "x", "y")
    assert (result.groups, result.unpaired_a, result.unpaired_b) == ((), 3, 2)
    rc, out, _ = _run(["compare", folder, "x", "y"], capsys)
    assert rc == 0 and "(no pairs: no row of x has a row of y at the same sweep, trial and grid point)" in out


# ------------------------------------------------------------------------ errors
ERRORS = [
    ("no-store", ["{root}/nowhere", "crmrc", "drm"], r"DIR: got '.*nowhere', expected a folder holding sweep\.sqlite"),
    ("no-rows", ["{empty}", "crmrc", "drm"], r"DIR: got '.*empty', expected a sweep folder with at least one stored"),
    ("sweep", ["{db}", "crmrc", "drm", "--sweep", "huge"], r"--sweep: got 'huge', expected one of 'pairs', 'tiny'"),
    (
        "label-a",
        ["{db}", "dmr", "drm"],
        r"A: got 'dmr', expected one of 'crmrc', 'drm', 'drm-always', 'hqp' \(strategy labels stored in .*db\)$",
    ),
    (
        "label-b-of-another-sweep",
        ["{db}", "drm", "drm-always", "--sweep", "tiny"],
        r"B: got 'drm-always', expected one of 'crmrc', 'drm', 'hqp' \(strategy labels stored in sweep 'tiny'\)$",
    ),
    ("same-label", ["{db}", "drm", "drm"], r"B: got 'drm', expected a strategy label other than A's"),
    (  # not 'backend': None in every row of crmrc and drm
        "by-unknown",
        ["{db}", "crmrc", "drm", "--by", "dampin"],
        r"--by: got 'dampin', expected one of 'sweep', 'theta_boundary', 'damping' \(sweep, or a grid column",
    ),
    (
        "by-column-of-another-sweep",
        ["{db}", "crmrc", "drm", "--sweep", "pairs", "--by", "damping"],
        r"--by: got 'damping', expected one of 'sweep', 'theta_boundary' \(",
    ),
    ("by-strategy", ["{db}", "crmrc", "drm", "--by", "strategy"], r"--by: got 'strategy', expected one of 'sweep'"),
    (
        "by-repeated",
        ["{db}", "crmrc", "drm", "--by", "sweep", "--by", "sweep"],
        r"--by: got 'sweep,sweep', expected column names without repeats",
    ),
    ("by-list", ["{lists}", "drm", "hqp", "--by", "mix"], r"--by: got 'mix', expected a column of single values"),
]


@pytest.mark.parametrize(("argv", "message"), [(a, m) for _, a, m in ERRORS], ids=[n for n, _, _ in ERRORS])
def test_bad_input_is_one_line_naming_the_value_and_the_options(
    db: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    with Store(tmp_path / "empty") as store:
        store.register_sweep("s", "fp", {}, [])
    lists = _synthetic(tmp_path, [make_row(0, "drm", grid={"strategy.mix": [1, 2]}), make_row(0, "hqp")])
    paths = {"db": str(db), "root": str(tmp_path), "empty": str(tmp_path / "empty"), "lists": lists}
    rc, out, err = _run(["compare", *(a.format(**paths) for a in argv)], capsys)
    assert (rc, out) == (2, "")
    assert len(err.splitlines()) == 1 and err.startswith("ckik compare: error: "), err
    assert re.search(message, err.strip()), err


def test_errors_are_project_exceptions_from_the_api(db: Path) -> None:
    with pytest.raises(InvalidInput, match=r"^A: got 'dmr', expected one of 'crmrc', 'drm', 'drm-always'"):
        compare_labels(db, "dmr", "drm")
    with pytest.raises(InvalidInput, match=r"^B: got 'crmrc', expected a strategy label other than A's"):
        compare_labels(db, "crmrc", "crmrc")
    with pytest.raises(KeyError):  # UnknownName is also a KeyError, as for every unknown name
        compare_labels(db, "crmrc", "drm", ["strategy"])
