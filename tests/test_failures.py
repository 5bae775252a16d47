"""``ckik failures``: the taxonomy's rules, their order and thresholds, the bit-for-bit re-run, output, errors."""

from __future__ import annotations

import json
import math
import re
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import experiments.reports.failures as F
from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.ik.results import Trace
from ckik_qp.model.robot import paper
from experiments.cli import main
from experiments.config.sweep import load_sweep
from experiments.reports.failures import FailedTrial, FailureClass, RerunMismatch, classify, failure_report
from experiments.sweeps.runner import run_sweep
from experiments.sweeps.store import Store, load_trials

ROBOT = paper()
THETA1_MAX, THETA2_MAX = math.pi / 2, 2 * math.pi / 3
#: An interior configuration of the paper robot: no bounded variable near a limit.
INTERIOR = [75.0, 0.3, 0.8, -1.0, 1.0, 2.0]


def trial(
    final: list[float] | None = None, *, failure: str = "stalled", boundary: str = "limit", **kw: Any
) -> FailedTrial:
    """A constructed non-converged row of the paper robot (position not converged, nothing at a limit)."""
    row: dict[str, Any] = {
        "key": "s/0/0/drm",
        "sweep": "s",
        "trial": 0,
        "grid_point": 0,
        "strategy": "drm",
        "strategy_name": "drm",
        "parameters": {"damping": 1e-6},
        "settings": {"theta_boundary": boundary, "max_iterations": 1000},
        "grid": {},
        "robot": "paper",
        "sampler": "uniform",
        "seed": 0,
        "pair": None,
        "start": INTERIOR,
        "target_position": [0.0, 0.0, 150.0],
        "target_rotation": np.eye(3).tolist(),
        "target_configuration": None,
        "converged": False,
        "iterations": 1000 if failure == "max_iterations" else 400,
        "position_error": 5.0,
        "orientation_error": 0.5,
        "divergence": 0.0,
        "limit_violations": 0,
        "max_limit_violation": 0.0,
        "failure": failure,
        "status": "ok",
        "final_configuration": list(INTERIOR if final is None else final),
        "wall_time_s": 0.01,
        "time_per_iteration_us": 10.0,
    }
    row.update(kw)
    return FailedTrial.from_row(row)


def at(**values: float) -> list[float]:
    """``INTERIOR`` with some variables replaced (``L0=150``, ``theta1=0``)."""
    q = list(INTERIOR)
    for name, v in values.items():
        q[ROBOT.names.index(name)] = v
    return q


def trace(position_error: np.ndarray, *, clamped: dict[int, int] | None = None) -> Trace:
    """A trace with the given ``eps_p`` history; ``clamped``: variable index -> clipped in every that many updates."""
    k = position_error.shape[0] - 1
    clip = np.zeros((k, ROBOT.n), bool)
    for i, every in (clamped or {}).items():
        clip[::every, i] = True
    return Trace(
        q=np.tile(INTERIOR, (k + 1, 1)),
        position_error=position_error.astype(float),
        orientation_error=np.full(k + 1, 0.5),
        held=np.zeros((k, ROBOT.n), bool),
        clamped=clip,
        scale=np.ones(k),
    )


def history(final: float, tail_drop: float, updates: int = 1000) -> np.ndarray:
    """``eps_p`` falling from 50 mm to ``final + tail_drop`` by 90 % of the run, then by ``tail_drop`` to ``final``."""
    knee = updates - math.ceil(F.TAIL_FRACTION * updates)
    head = np.linspace(50.0, final + tail_drop, knee + 1)
    tail = np.linspace(final + tail_drop, final, updates - knee + 1)[1:]
    return np.concatenate([head, tail])


# ------------------------------------------------------------------------------------ the rule table


def test_every_class_has_one_rule_in_the_documented_order_and_a_heading():
    assert [c for c, _ in F.RULES] == list(FailureClass)
    assert all(c.heading for c in FailureClass)
    assert F.THRESHOLDS["at_limit_relative_tolerance"] == F.AT_LIMIT_RELATIVE_TOLERANCE


def test_loop_reported_failures_come_first_whatever_the_configuration():
    """A QP failure at a limit is a QP failure: the loop's own report wins (order)."""
    v = classify(trial(at(L0=150.0), failure="qp_failed", status="activeset: infeasible"), ROBOT)
    assert (v.failure_class, v.detail) == (FailureClass.QP_FAILED, "activeset: infeasible")
    assert classify(trial(at(theta1=0.0), failure="non_finite"), ROBOT).failure_class is FailureClass.NON_FINITE
    err = trial(
        failure="error",
        status="RuntimeError: boom",
        position_error=math.nan,
        orientation_error=math.nan,
        final_configuration=None,
    )
    assert (classify(err, ROBOT).failure_class, classify(err, ROBOT).detail) == (FailureClass.ERROR, "RuntimeError")


def test_theta_zero_needs_the_hard_limit_and_the_documented_tolerance():
    tol1 = F.AT_LIMIT_RELATIVE_TOLERANCE * THETA1_MAX
    v = classify(trial(at(theta1=0.0)), ROBOT)
    assert (v.failure_class, v.detail, v.limits) == (FailureClass.THETA_ZERO, "theta1 = 0", ((2, "theta1 = 0"),))
    assert classify(trial(at(theta1=0.9 * tol1)), ROBOT).failure_class is FailureClass.THETA_ZERO
    assert classify(trial(at(theta1=1.1 * tol1)), ROBOT).failure_class is FailureClass.STALLED
    # with theta = 0 a chart boundary, 0 is no limit of any kind
    assert classify(trial(at(theta1=0.0), boundary="reflect"), ROBOT).failure_class is FailureClass.STALLED


def test_theta_zero_comes_before_the_other_limits_and_the_detail_names_all_of_them():
    v = classify(trial(at(L0=150.0, theta2=0.0)), ROBOT)
    assert (v.failure_class, v.detail) == (FailureClass.THETA_ZERO, "L0 upper, theta2 = 0")


def test_a_variable_one_update_short_of_its_limit_is_at_it_two_updates_short_is_not():
    """One full-speed update moves L0 by 0.1 mm = 6.7e-4 of its 150 mm, inside the 1e-3 tolerance."""
    v = classify(trial(at(L0=150.0 - 0.1)), ROBOT)
    assert (v.failure_class, v.detail) == (FailureClass.AT_LIMIT, "L0 upper")
    assert classify(trial(at(L0=150.0 - 0.2)), ROBOT).failure_class is FailureClass.STALLED
    v = classify(trial(at(L0=0.0, theta2=THETA2_MAX)), ROBOT)
    assert (v.failure_class, v.detail) == (FailureClass.AT_LIMIT, "L0 lower, theta2 upper")


def test_a_limit_explains_a_starved_orientation_before_the_starvation_does():
    converged_position = {"position_error": 0.004, "orientation_error": 0.3}
    assert classify(trial(at(theta2=THETA2_MAX), **converged_position), ROBOT).failure_class is FailureClass.AT_LIMIT
    assert classify(trial(**converged_position), ROBOT).failure_class is FailureClass.ORIENTATION_STARVED


def test_orientation_starved_uses_the_loops_strict_test():
    """The loop converges on eps_p < tolerance: eps_p equal to it is not a converged position."""
    assert classify(trial(position_error=0.01), ROBOT).failure_class is FailureClass.STALLED


def test_max_iterations_without_a_trajectory_is_not_guessed():
    assert classify(trial(failure="max_iterations"), ROBOT).failure_class is FailureClass.NEEDS_RERUN
    assert classify(trial(failure="stalled"), ROBOT).failure_class is FailureClass.STALLED


def test_still_improving_is_one_percent_of_the_commanded_approach_over_the_tail():
    """Far from the target the twist asks 0.1 mm per update: over a 100-update tail, 10 mm; 1 % is 0.1 mm."""
    t = trial(failure="max_iterations", position_error=10.0)
    fast = classify(t, ROBOT, trace(history(10.0, 0.11)))
    slow = classify(t, ROBOT, trace(history(10.0, 0.09)))
    assert fast.failure_class is FailureClass.STILL_IMPROVING
    assert fast.evidence["tail_updates"] == 100 and fast.evidence["commanded_mm"] == pytest.approx(10.0)
    assert slow.failure_class is FailureClass.LOCAL_MINIMUM
    assert slow.evidence["efficiency"] == pytest.approx(0.009)


def test_a_run_cut_off_at_full_speed_is_still_improving_however_far_it_still_is():
    e = np.linspace(200.0, 170.0, 301)  # 0.1 mm per update: the saturated twist at 100 mm/s, 1 ms
    v = classify(trial(failure="max_iterations", position_error=170.0), ROBOT, trace(e))
    assert v.failure_class is FailureClass.STILL_IMPROVING and v.evidence["efficiency"] == pytest.approx(1.0)


def test_a_plateau_near_the_tolerance_is_not_a_local_minimum():
    flat = trace(history(0.05, 0.0))
    assert classify(trial(failure="max_iterations", position_error=0.05), ROBOT, flat).failure_class is (
        FailureClass.NEAR_TOLERANCE
    )
    assert classify(
        trial(failure="max_iterations", position_error=0.11), ROBOT, trace(history(0.11, 0.0))
    ).failure_class is (FailureClass.LOCAL_MINIMUM)


def test_a_bouncing_error_is_judged_by_its_best_value_and_the_contacts_are_named():
    """An error oscillating in the tail (CRMRC at a clamp) makes no progress however much it moves."""
    e = history(5.0, 0.0)
    e[-100:] += np.where(np.arange(100) % 2 == 0, 0.5, 0.0)
    v = classify(trial(failure="max_iterations", position_error=5.0), ROBOT, trace(e, clamped={4: 2}))
    assert (v.failure_class, v.detail) == (FailureClass.LOCAL_MINIMUM, "in contact: theta2")
    assert v.evidence["contact.theta2"] == pytest.approx(0.5)


def test_diverged_is_a_flag_over_the_limit():
    assert trial(divergence=1.5).diverged and not trial(divergence=F.DIVERGENCE_MM).diverged


def test_a_converged_row_is_refused():
    with pytest.raises(InvalidInput, match=r"rows\[s/0/0/drm\]\.converged: got True, expected a row that did not"):
        trial(converged=True)


# ------------------------------------------------------------------------------- a real small sweep

SWEEP = """
name: tiny
robot: paper
settings: {max_iterations: 300}
strategies: [crmrc, drm, hqp]
grid: {settings.theta_boundary: [limit, reflect]}
sampler: {kind: uniform}
seed: 11
trials: 6
"""


@pytest.fixture(scope="module")
def db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """36 rows, most of them cut off by max_iterations = 300 (1000 updates would converge)."""
    root = tmp_path_factory.mktemp("failures")
    (root / "tiny.yaml").write_text(SWEEP)
    run_sweep(load_sweep(root / "tiny.yaml"), root / "db", workers=0, quiet=True)
    return root / "db"


def test_every_failure_of_a_real_sweep_is_in_exactly_one_class(db):
    df = load_trials(db)
    failed = set(df.loc[~df["converged"], "key"])
    for rerun in (False, True):
        report = failure_report(db, rerun_trials=rerun)
        keys = [k for g in report.groups for c in FailureClass for k in g.keys(c)]
        assert sorted(keys) == sorted(failed) and report.failures == len(failed) and report.trials == len(df)
        assert [(g.values["theta_boundary"], g.values["strategy"]) for g in report.groups] == [
            (b, s) for b in ("limit", "reflect") for s in ("crmrc", "drm", "hqp")
        ]
    assert sum(g.count(FailureClass.NEEDS_RERUN) for g in failure_report(db).groups) > 0
    assert all(g.count(FailureClass.NEEDS_RERUN) == 0 for g in report.groups)
    assert report.reran > 0
    # 300 updates are 0.3 s: the runs cut off far from their targets were still closing in at full speed
    assert sum(g.count(FailureClass.STILL_IMPROVING) for g in report.groups) >= report.reran // 2


def test_the_rerun_reproduces_every_stored_outcome_bit_for_bit(db):
    df = load_trials(db)
    robot = paper()
    for row in df[df["failure"] == "max_iterations"].to_dict("records"):
        t = FailedTrial.from_row(row)
        tr = F.rerun(t, robot)
        assert tr.position_error.shape == (t.iterations + 1,)
        assert tr.position_error[-1] == t.position_error and list(tr.q[-1]) == list(t.final_configuration or [])


def test_a_rerun_that_differs_in_the_last_bit_is_an_error_never_silent(db, tmp_path):
    (tmp_path / "copy").mkdir()
    with Store(db, create=False) as store:
        store.conn.execute("VACUUM INTO ?", (str(tmp_path / "copy" / "sweep.sqlite"),))
    report = failure_report(db)
    key = next(r.key for g in report.groups for r in g.rows if r.failure_class is FailureClass.NEEDS_RERUN)
    conn = sqlite3.connect(tmp_path / "copy" / "sweep.sqlite")
    (stored,) = conn.execute("SELECT position_error FROM trials WHERE key = ?", (key,)).fetchone()
    conn.execute("UPDATE trials SET position_error = ? WHERE key = ?", (float(np.nextafter(stored, 1e9)), key))
    conn.commit()
    conn.close()
    failure_report(tmp_path / "copy")  # without --rerun nothing is re-run, nothing to compare
    with pytest.raises(
        RerunMismatch, match=rf"re-run of '{re.escape(key)}' did not reproduce .*position_error: stored"
    ):
        failure_report(tmp_path / "copy", rerun_trials=True)
    rc = main(["failures", str(tmp_path / "copy"), "--rerun"])
    assert rc == 2


def test_json_is_strict_and_holds_the_counts_and_keys_of_each_class(db, capsys):
    assert main(["failures", str(db), "--rerun", "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-standard JSON token {c}"))
    assert [c["name"] for c in data["classes"]] == [c.value for c in FailureClass]
    assert data["by"] == ["theta_boundary", "strategy"] and data["rerun"] is True
    for g in data["groups"]:
        assert sum(g["counts"].values()) == g["failures"] == sum(len(v) for v in g["keys"].values())
        assert all(len(g["keys"][c]) == n for c, n in g["counts"].items())
    assert {r["key"] for r in data["rows"]} == {k for g in data["groups"] for v in g["keys"].values() for k in v}
    assert data["thresholds"] == F.THRESHOLDS


def test_the_text_output_has_the_table_and_with_keys_the_keys(db, capsys):
    assert main(["failures", str(db), "--strategy", "hqp", "--strategy", "drm", "--keys"]) == 0
    out = capsys.readouterr().out
    assert "| theta_boundary | strategy | trials | failures |" in out
    assert "crmrc" not in out.split("Keys:")[0]
    assert "add --rerun" in out and "Keys:" in out
    report = failure_report(db, ["hqp", "drm"])
    for g in report.groups:
        for c in FailureClass:
            if g.count(c):
                assert f"{g.values['theta_boundary']}, {g.values['strategy']}, {c.heading} ({g.count(c)}): " in out


# ------------------------------------------------------------------------------------------- errors


def test_errors_name_the_bad_value_and_the_valid_ones(db, tmp_path):
    with pytest.raises(UnknownName, match=r"^--strategy: got 'hqp-x', expected one of 'crmrc', 'drm', 'hqp' \("):
        failure_report(db, ["hqp-x"])
    with pytest.raises(UnknownName, match=r"^--sweep: got 'huge', expected one of 'tiny' \(sweeps in "):
        failure_report(db, sweep="huge")
    with pytest.raises(InvalidInput, match=r"^DIR: got '.*nowhere', expected a folder holding sweep\.sqlite"):
        failure_report(tmp_path / "nowhere")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--strategy", "nope"], r"--strategy: got 'nope', expected one of 'crmrc', 'drm', 'hqp'"),
        (["--sweep", "x"], r"--sweep: got 'x', expected one of 'tiny'"),
    ],
)
def test_cli_errors_are_one_line_with_exit_status_2(db, capsys, argv, message):
    rc = main(["failures", str(db), *argv])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("ckik failures: error: ") and re.search(message, err)
