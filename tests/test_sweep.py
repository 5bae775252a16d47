"""Sweeps end to end: CLI, resume after SIGKILL, dying workers, failing trials, Dask, tables."""

from __future__ import annotations

import functools
import io
import json
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ckik_qp import InvalidInput
from experiments.cli import main
from experiments.config.sweep import parse_sweep
from experiments.config.yamlio import parse_yaml
from experiments.reports.sweep import render, summarize, wilson_interval
from experiments.sweeps import engine as engine_module
from experiments.sweeps.engine import Job, run_chunk
from experiments.sweeps.runner import plan, run_sweep, total_rows
from experiments.sweeps.store import TIMING_COLUMNS, TrialRow, load_trials

ROOT = Path(__file__).resolve().parents[1]

#: 20 near-limit trials x 3 strategies, short runs (at most 300 iterations).
CONFIG = """
name: small
robot: paper
settings: {max_iterations: 300}
strategies:
  - crmrc
  - drm
  - {name: drm, priority: always, label: drm-always}
sampler: {kind: near_limit, count: [1, 2], spread: {length: 3.0, angle: 0.1}}
seed: 11
trials: 20
"""


def _write(tmp_path: Path, text: str = CONFIG, name: str = "small.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _config(text: str = CONFIG):
    return parse_sweep(parse_yaml(text), "small.yaml")


def _inputs_and_outcomes(df: pd.DataFrame) -> pd.DataFrame:
    """Every column except the measured times, in key order."""
    return df.drop(columns=list(TIMING_COLUMNS)).sort_values("key").reset_index(drop=True)


def _assert_same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(_inputs_and_outcomes(a), _inputs_and_outcomes(b))


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> pd.DataFrame:
    """The uninterrupted sweep of CONFIG, run in this process."""
    out = tmp_path_factory.mktemp("reference")
    summary = run_sweep(_config(), out, workers=0, quiet=True)
    assert summary.computed == summary.total == 60 and summary.errors == 0
    return load_trials(out)


# ------------------------------------------------------------------ plan
def test_plan_covers_every_key_once_and_skips_finished_ones():
    cfg = _config()
    jobs = plan(cfg, chunk_size=6)
    keys = [t.key for j in jobs for t in j.trials]
    assert len(keys) == len(set(keys)) == total_rows(cfg) == 60
    assert {len(j.trials) for j in jobs} == {6, 2}  # 20 = 6 + 6 + 6 + 2 per strategy
    # trial blocks outer, strategies inner: the first jobs compare every strategy on the same trials
    assert [j.strategy.label for j in jobs[:3]] == ["crmrc", "drm", "drm-always"]
    done = set(keys[::2])
    rest = [t.key for j in plan(cfg, done, chunk_size=6) for t in j.trials]
    assert sorted(rest) == sorted(set(keys) - done)
    assert plan(cfg, keys) == []


def test_a_strategy_without_a_grid_parameter_runs_once_per_other_point():
    cfg = _config(CONFIG.replace("trials: 20", "trials: 2\ngrid: {strategy.priority: [reduced, always]}"))
    jobs = plan(cfg, chunk_size=10)
    runs = sorted({(j.strategy.label, j.grid_point, json.dumps(dict(j.grid))) for j in jobs})
    assert runs == [
        ("crmrc", 0, "{}"),
        ("drm", 0, '{"strategy.priority": "reduced"}'),
        ("drm", 1, '{"strategy.priority": "always"}'),
        ("drm-always", 0, '{"strategy.priority": "reduced"}'),
        ("drm-always", 1, '{"strategy.priority": "always"}'),
    ]


# ------------------------------------------------------------------- CLI
def test_cli_sweep_20_trials_3_strategies_end_to_end(tmp_path, capsys, reference):
    cfg, out = _write(tmp_path), tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "sweep 'small': 60 rows computed (0 errors), 0 already stored, 60 in all" in err
    df = load_trials(out)
    assert len(df) == 60 and df["key"].is_unique
    assert df.groupby("strategy").size().to_dict() == {"crmrc": 20, "drm": 20, "drm-always": 20}
    # every strategy saw the same 20 pairs
    starts = {s: g.sort_values("trial")["start"].tolist() for s, g in df.groupby("strategy")}
    assert starts["crmrc"] == starts["drm"] == starts["drm-always"]
    assert (df.loc[df["strategy_name"] == "drm", "limit_violations"] == 0).all()  # DRM never needs the clamp
    assert df.loc[df["strategy"] == "drm-always", "parameters"].map(lambda p: p["priority"]).eq("always").all()
    _assert_same_rows(df, reference)  # local pool == in-process

    # the same command again: nothing to do
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "2"]) == 0
    assert "0 rows computed (0 errors), 60 already stored, 60 in all" in capsys.readouterr().err

    assert main(["table", str(out), "--format", "json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert [r["strategy"] for r in table] == ["crmrc", "drm", "drm-always"]
    for r in table:
        g = df[df["strategy"] == r["strategy"]]
        assert r["trials"] == 20 and r["converged"] == int(g["converged"].sum())
        assert r["rate_low"] <= r["rate"] <= r["rate_high"]
        assert r["iterations_median"] == float(g.loc[g["converged"], "iterations"].median())
    assert main(["table", str(out)]) == 0
    md = capsys.readouterr().out
    assert "| strategy   | trials |" in md and "strategies side by side" in md
    assert main(["table", str(out), "--format", "csv", "--by", "strategy_name"]) == 0
    csv = pd.read_csv(io.StringIO(capsys.readouterr().out))
    assert csv.set_index("strategy_name")["trials"].to_dict() == {"crmrc": 20, "drm": 40}


def test_cli_trials_override_and_changed_config_refused(tmp_path, capsys, reference):
    cfg, out = _write(tmp_path), tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "0", "--trials", "5", "--quiet"]) == 0
    assert len(load_trials(out)) == 15
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "0", "--quiet"]) == 0  # extends to 20
    _assert_same_rows(load_trials(out), reference)
    changed = _write(tmp_path, CONFIG.replace("max_iterations: 300", "max_iterations: 301"))
    assert main(["sweep", str(changed), "--out", str(out), "--quiet"]) == 2
    assert "expected a sweep name not used in this folder with another configuration" in capsys.readouterr().err
    assert main(["table", str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().err.startswith("ckik table: error: DIR: got ")


# ---------------------------------------------------------- kill / resume
def _descendants(pid: int) -> set[int]:
    """Process ids below ``pid`` (Linux /proc)."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parents[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - out
        out |= frontier
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _count(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return int(c.execute("SELECT COUNT(*) FROM trials").fetchone()[0])
    except sqlite3.OperationalError:  # schema not created yet
        return 0


def test_sweep_killed_with_sigkill_resumes_to_the_rows_of_an_uninterrupted_run(tmp_path, reference):
    cfg, out = _write(tmp_path), tmp_path / "out"
    args = ["sweep", str(cfg), "--out", str(out), "--workers", "2", "--chunk-size", "1", "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "experiments.cli", *args], cwd=ROOT)
    db = out / "sweep.sqlite"
    deadline = time.monotonic() + 120
    while _count(db) < 6 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    children = _descendants(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stored = _count(db)
    assert 6 <= stored < 60, "the sweep should have been killed mid-way"
    assert children, "the sweep ran its trials in worker processes"
    deadline = time.monotonic() + 30  # orphaned workers notice the dead parent and exit
    while any(_alive(p) for p in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in children)

    assert main(args) == 0  # the same command resumes
    df = load_trials(out)
    assert len(df) == 60
    _assert_same_rows(df, reference)


def _dying_engine(job: Job, *, trial: int, marker: str | None, label: str | None = None) -> list[TrialRow]:
    """Kill the worker when ``job`` holds ``trial`` (of strategy ``label``): once (``marker`` file) or every time."""
    if any(t.trial == trial for t in job.trials) and label in (None, job.strategy.label):
        if marker is None:
            os.kill(os.getpid(), signal.SIGKILL)
        elif not os.path.exists(marker):
            Path(marker).touch()
            os.kill(os.getpid(), signal.SIGKILL)
    return run_chunk(job)


def test_a_worker_killed_once_loses_nothing(tmp_path, reference):
    engine = functools.partial(_dying_engine, trial=7, marker=str(tmp_path / "killed"))
    summary = run_sweep(_config(), tmp_path / "out", workers=2, chunk_size=3, quiet=True, engine=engine)
    assert (tmp_path / "killed").exists()
    assert summary.computed == 60 and summary.errors == 0
    _assert_same_rows(load_trials(tmp_path / "out"), reference)


def test_a_trial_that_always_kills_its_worker_is_recorded_and_the_rest_completes(tmp_path, reference):
    engine = functools.partial(_dying_engine, trial=7, marker=None, label="drm")
    summary = run_sweep(_config(), tmp_path / "out", workers=2, chunk_size=3, quiet=True, engine=engine)
    assert summary.computed == 60 and summary.errors == 1
    df = load_trials(tmp_path / "out")
    culprit = (df["trial"] == 7) & (df["strategy"] == "drm")
    bad = df[culprit]
    assert (bad["failure"] == "error").all() and not bad["converged"].any()
    assert bad["status"].str.startswith("WorkerDied: the worker process ended abruptly").all()
    assert bad["final_configuration"].isna().all() and bad["position_error"].isna().all()
    assert (df.loc[~culprit, "failure"] != "error").all()
    ref_culprit = (reference["trial"] == 7) & (reference["strategy"] == "drm")
    _assert_same_rows(df[~culprit], reference[~ref_culprit])


def test_an_exception_in_a_trial_is_recorded_with_its_reason(tmp_path, reference, monkeypatch):
    real = engine_module.solve
    poisoned = reference.loc[reference["trial"] == 4, "start"].iloc[0]

    def solve(robot, strategy, start, *a, **kw):
        if list(start) == poisoned and strategy.name == "drm":
            raise RuntimeError("boom")
        return real(robot, strategy, start, *a, **kw)

    monkeypatch.setattr(engine_module, "solve", solve)
    # The trial-by-trial engine (the batched default runs no per-trial `solve`).
    summary = run_sweep(_config(), tmp_path / "out", workers=0, quiet=True, engine=engine_module.run_chunk)
    assert summary.computed == 60 and summary.errors == 2
    df = load_trials(tmp_path / "out")
    bad = df[df["failure"] == "error"]
    assert sorted(bad["strategy"]) == ["drm", "drm-always"] and (bad["trial"] == 4).all()
    assert (bad["status"] == "RuntimeError: boom").all() and (bad["iterations"] == 0).all()
    assert bad["parameters"].map(lambda p: p["damping"]).eq(1e-6).all()
    good = df["failure"] != "error"
    _assert_same_rows(df[good], reference[(reference["trial"] != 4) | (reference["strategy"] == "crmrc")])
    table = summarize(df).set_index("strategy")
    assert table["error"].to_dict() == {"crmrc": 0, "drm": 1, "drm-always": 1}


# ------------------------------------------------------------------ Dask
def test_dask_local_cluster_gives_the_rows_of_the_local_pool(tmp_path, capsys, reference):
    from dask.distributed import LocalCluster

    cfg = _write(tmp_path)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        args = ["sweep", str(cfg), "--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address]
        assert main([*args, "--chunk-size", "4"]) == 0
        assert f"on dask {cluster.scheduler_address}, 2 threads" in capsys.readouterr().err
        # a worker that dies once: Dask reruns its task elsewhere, nothing is lost
        from dask.distributed import Client

        with Client(cluster) as client:
            engine = functools.partial(_dying_engine, trial=5, marker=str(tmp_path / "killed"))
            summary = run_sweep(_config(), tmp_path / "dask2", scheduler=client, quiet=True, engine=engine)
        assert summary.computed == 60 and summary.errors == 0 and (tmp_path / "killed").exists()
    local = tmp_path / "local"
    assert main(["sweep", str(cfg), "--out", str(local), "--workers", "2", "--quiet"]) == 0
    _assert_same_rows(load_trials(tmp_path / "dask"), load_trials(local))
    _assert_same_rows(load_trials(tmp_path / "dask2"), reference)
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["sweep", str(cfg), "--out", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler: got 'tcp://127.0.0.1:1', expected the address of a running Dask scheduler" in (
        capsys.readouterr().err
    )


# -------------------------------------------------------------- progress
class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_in_rows_on_a_terminal_and_lines_in_a_log(tmp_path, monkeypatch):
    cfg = _config(CONFIG.replace("trials: 20", "trials: 4"))
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    run_sweep(cfg, tmp_path / "a", workers=0)
    text = term.getvalue()
    assert "small: 100%" in text and "12/12" in text and "row/s" in text and "<00:00" in text
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    run_sweep(cfg, tmp_path / "b", workers=0, quiet=True)
    assert term.getvalue() == ""
    plain = io.StringIO()  # not a terminal: a line at most every 30 s, and a last one
    monkeypatch.setattr(sys, "stderr", plain)
    run_sweep(cfg, tmp_path / "c", workers=0)
    assert "\r" not in plain.getvalue()
    assert re.fullmatch(r"sweep 'small': 12/12 rows \(100\.0 %\), [0-9.e+]+ rows/s\n", plain.getvalue())


# ---------------------------------------------------------------- tables
@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (5, 10, 0.2366, 0.7634),
        (1, 1, 0.2065, 1.0),
        (50, 100, 0.4038, 0.5962),
    ],
)
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


@given(st.integers(1, 10_000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_contains_the_estimate(kn):
    k, n = kn
    lo, hi = wilson_interval(k, n)
    assert 0 <= lo <= k / n <= hi <= 1 and hi - lo > 0


def _synthetic() -> pd.DataFrame:
    rows = []
    for i in range(10):
        for label, name in (("a", "drm"), ("b", "crmrc")):
            conv = label == "a" or i < 4
            failure = None if conv else ("max_iterations" if i < 8 else ("stalled" if i == 8 else "error"))
            rows.append(
                {
                    "sweep": "s",
                    "strategy": label,
                    "strategy_name": name,
                    "parameters": {"damping": 1e-6 if i % 2 else 1e-3},
                    "settings": {"dt": 1e-3},
                    "converged": conv,
                    "iterations": i * 10 if conv else 1000,
                    "position_error": float(i),
                    "orientation_error": 0.1 * i,
                    "divergence": 0.5 * i,
                    "limit_violations": 0 if label == "a" else i,
                    "failure": failure,
                    "time_per_iteration_us": 100.0 + i,
                }
            )
    df = pd.DataFrame(rows)
    df.loc[df["failure"] == "error", ["position_error", "orientation_error", "divergence"]] = math.nan
    return df


def test_summary_statistics():
    s = summarize(_synthetic(), ["strategy"], divergence_mm=2.0).set_index("strategy")
    a, b = s.loc["a"], s.loc["b"]
    assert a["trials"] == b["trials"] == 10 and a["converged"] == 10 and b["converged"] == 4
    assert (a["rate_low"], a["rate_high"]) == pytest.approx(wilson_interval(10, 10))
    assert a["iterations_median"] == 45.0 and a["iterations_p90"] == pytest.approx(81.0)
    assert b["iterations_median"] == 15.0  # converged trials only (0, 10, 20, 30)
    assert b["position_error_median"] == 4.0  # trials 0..8 (the 'error' row has no final error)
    assert a["diverged"] == 5 and b["diverged"] == 4  # divergence 2.5 .. 4.5 mm > 2 mm; b's trial 9 is an error
    assert a["clamped"] == 0 and b["clamped"] == 9
    assert (b["max_iterations"], b["stalled"], b["error"], b["qp_failed"]) == (4, 1, 1, 0)
    assert a["time_per_iteration_us_median"] == 105.0  # trials 1..9: a run of 0 iterations has no time per iteration
    # group by a strategy parameter that is not a column; strategies side by side in Markdown
    by = summarize(_synthetic(), ["damping", "strategy"])
    assert by[["damping", "strategy", "trials"]].values.tolist() == [
        [1e-6, "a", 5],
        [1e-6, "b", 5],
        [1e-3, "a", 5],
        [1e-3, "b", 5],
    ]
    md = render(by, "md", 1.0)
    side = md.split("side by side:")[1]
    assert "| damping |                     a |                   b |" in side
    assert "| 1e-06   | 100.0 % [56.6, 100.0] | 40.0 % [11.8, 76.9] |" in side
    assert json.loads(render(by, "json"))[0]["iterations_p90"] == pytest.approx(
        float(np.percentile([10, 30, 50, 70, 90], 90))
    )
    with pytest.raises(InvalidInput, match=r"^--by: got 'nope', expected one of .*'damping'"):
        summarize(_synthetic(), ["nope"])
    with pytest.raises(InvalidInput, match=r"^--divergence: got -1, expected a distance in mm > 0$"):
        summarize(_synthetic(), None, -1)
