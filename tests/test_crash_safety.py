"""Crash safety of ``ckik sweep``: worker processes killed with SIGKILL lose nothing.

``tests/test_sweep.py`` kills the *parent* ``ckik sweep`` process and resumes it,
and runs engines that kill their own worker. Here a real ``ckik sweep``
subprocess runs with two local workers, and the test kills its worker processes
from outside, as the OOM killer or a user would: it finds them in ``/proc``
(children of the ``multiprocessing`` fork server), SIGKILLs one while rows are
being stored, then one of the rebuilt pool, lets the sweep continue by itself,
resumes it once more, and compares the database with an uninterrupted in-process
run: the same rows (timing columns excluded), each key once, none missing, and
no ``error`` row (an external kill is not the trial's fault).
"""

from __future__ import annotations

import functools
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main
from experiments.config.sweep import parse_sweep
from experiments.config.yamlio import parse_yaml
from experiments.sweeps.engine import Job, run_chunk
from experiments.sweeps.runner import ISOLATION_ATTEMPTS, run_sweep
from experiments.sweeps.store import TIMING_COLUMNS, TrialRow, load_trials

ROOT = Path(__file__).resolve().parents[1]

#: 20 near-limit pairs x 3 strategies; CRMRC and WLN often run to max_iterations, so a
#: trial takes tens of milliseconds and the sweep lasts seconds: long enough to kill workers mid-way.
CONFIG = """
name: crash
robot: paper
settings: {max_iterations: 1500}
strategies: [crmrc, drm, wln]
sampler: {kind: near_limit, count: [1, 2], spread: {length: 3.0, angle: 0.1}}
seed: 7
trials: 20
"""
TOTAL = 60


def _rows(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(TIMING_COLUMNS)).sort_values("key").reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    """The uninterrupted sweep, in this process, with the engine the subprocess uses (``--engine loop``)."""
    out = tmp_path_factory.mktemp("reference")
    config = parse_sweep(parse_yaml(CONFIG), "crash.yaml")
    summary = run_sweep(config, out, workers=0, quiet=True, engine=run_chunk)
    assert summary.computed == TOTAL and summary.errors == 0
    return load_trials(out)


# ------------------------------------------------------------------ /proc helpers (Linux)
def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()  # fields after the command name: state, ppid, ...


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            st = _stat(int(d.name))
            if st is not None and int(st[1]) == pid and st[0] != "Z":
                out.append(int(d.name))
    return out


def _workers(sweep_pid: int) -> list[int]:
    """The pool's worker processes: children of the fork server (or of the sweep itself, with ``fork``)."""
    direct = _children(sweep_pid)
    servers = [p for p in direct if "multiprocessing.forkserver" in _cmdline(p)]
    if servers:
        return sorted(p for s in servers for p in _children(s))
    return sorted(p for p in direct if "resource_tracker" not in _cmdline(p))


def _alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] != "Z"


def _count(db: Path, where: str = "") -> int:
    """Rows of the store (matching the SQL ``where`` clause), 0 while it does not exist yet."""
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return int(c.execute(f"SELECT COUNT(*) FROM trials {where}").fetchone()[0])
    except sqlite3.OperationalError:  # schema not there yet
        return 0


def _wait(condition, proc: subprocess.Popen[bytes], timeout: float) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if condition():
            return True
        time.sleep(0.01)
    return bool(condition())


# -------------------------------------------------------------------------- the test
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc to find the worker processes")
def test_workers_killed_with_sigkill_lose_nothing(tmp_path, reference):
    cfg = tmp_path / "crash.yaml"
    cfg.write_text(CONFIG)
    out = tmp_path / "out"
    db = out / "sweep.sqlite"
    args = ["sweep", str(cfg), "--out", str(out), "--workers", "2", "--chunk-size", "1", "--engine", "loop"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", *args], cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE
    )
    killed: list[int] = []
    stored_at_kill: list[int] = []
    try:
        # 1. a worker of the first pool, once a few rows are stored
        assert _wait(lambda: _count(db) >= 6 and len(_workers(proc.pid)) == 2, proc, 180), "the sweep never got going"
        victim = _workers(proc.pid)[0]
        os.kill(victim, signal.SIGKILL)
        killed.append(victim)
        stored_at_kill.append(_count(db))
        # 2. a worker of a pool started after the first kill, if the sweep is still running
        later = _count(db) + 12

        def fresh_worker() -> bool:
            return _count(db) >= later and any(p not in killed for p in _workers(proc.pid))

        if _wait(fresh_worker, proc, 180) and proc.poll() is None:
            victim = next(p for p in _workers(proc.pid) if p not in killed)
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)
            stored_at_kill.append(_count(db))
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert len(killed) == 2 and stored_at_kill[-1] < TOTAL, (killed, stored_at_kill)  # both while rows were coming in
    assert proc.returncode == 0, err.decode()
    assert f"{TOTAL} rows computed (0 errors), 0 already stored, {TOTAL} in all" in err.decode(), err.decode()
    assert not any(_alive(p) for p in killed)

    # resuming finds nothing to do
    assert main([*args, "--quiet"]) == 0
    with sqlite3.connect(db) as c:
        keys = [k for (k,) in c.execute("SELECT key FROM trials")]
    assert len(keys) == len(set(keys)) == TOTAL  # no duplicates, nothing lost
    df = load_trials(out)
    assert (df["failure"] != "error").all()
    pd.testing.assert_frame_equal(_rows(df), _rows(reference))


# ------------------------------------------------------- a kill during the isolation phase
def _killed_twice(job: Job, *, trial: int, marker: str) -> list[TrialRow]:
    """Kill the worker the first two times ``trial`` runs (once in the pool, once alone), then run it."""
    if any(t.trial == trial for t in job.trials) and job.strategy.label == "drm":
        count = Path(marker)
        n = int(count.read_text()) if count.exists() else 0
        if n < 2:
            count.write_text(str(n + 1))
            os.kill(os.getpid(), signal.SIGKILL)
    return run_chunk(job)


def test_a_worker_killed_again_while_its_trial_runs_alone_still_loses_nothing(tmp_path, reference):
    """The isolation phase retries a trial once in a fresh worker before blaming it."""
    assert ISOLATION_ATTEMPTS == 2
    marker = tmp_path / "kills"
    engine = functools.partial(_killed_twice, trial=4, marker=str(marker))
    config = parse_sweep(parse_yaml(CONFIG), "crash.yaml")
    summary = run_sweep(config, tmp_path / "out", workers=2, chunk_size=5, quiet=True, engine=engine)
    assert marker.read_text() == "2"  # killed in the pool, then alone, then it ran
    assert summary.computed == TOTAL and summary.errors == 0
    pd.testing.assert_frame_equal(_rows(load_trials(tmp_path / "out")), _rows(reference))


# ------------------------------------------------- a parent killed but not yet reaped (a zombie)
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc to see a zombie")
def test_process_alive_counts_a_zombie_as_dead():
    from experiments.sweeps.runner import process_alive

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    try:
        deadline = time.monotonic() + 30
        while (_stat(child.pid) or ["?"])[0] != "Z" and time.monotonic() < deadline:
            time.sleep(0.01)  # exited but not reaped: a zombie
        assert _stat(child.pid)[0] == "Z"
        assert not process_alive(child.pid)
        os.kill(child.pid, 0)  # what the old watchdog asked: it succeeds on a zombie
    finally:
        child.wait()
    assert process_alive(os.getpid())
    assert not process_alive(child.pid)  # reaped: gone


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc to find the worker processes")
def test_a_supervisor_reading_the_pipes_of_a_killed_unreaped_sweep_never_deadlocks(tmp_path):
    """SIGKILL the sweep, then ``communicate()`` before reaping it: every worker must exit and close the pipes."""
    cfg = tmp_path / "crash.yaml"
    cfg.write_text(CONFIG)
    out = tmp_path / "out"
    args = ["sweep", str(cfg), "--out", str(out), "--workers", "2", "--chunk-size", "1", "--engine", "loop"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", *args], cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE
    )
    try:
        assert _wait(lambda: _count(out / "sweep.sqlite") >= 3 and len(_workers(proc.pid)) == 2, proc, 180)
        workers = _workers(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)  # not reaped: communicate() reads the pipes first
        proc.communicate(timeout=60)  # EOF only once every process holding the pipes has exited
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    assert not any(_alive(p) for p in workers)


# ------------------------------------------------------------------------ a full disk
@pytest.fixture
def small_tmpfs(tmp_path):
    """A 224 KiB tmpfs (root only: `.ci/run` runs as root), grown to 16 MiB by calling the returned function."""
    mount = tmp_path / "tmpfs"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=224k", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {made.stderr.decode().strip()}")

    def grow() -> None:
        subprocess.run(["mount", "-o", "remount,size=16m", str(mount)], check=True)

    yield mount, grow
    subprocess.run(["umount", str(mount)], check=False)


def test_a_full_disk_is_one_line_and_the_resumed_store_equals_an_uninterrupted_run(small_tmpfs, reference, capsys):
    mount, grow = small_tmpfs
    cfg = mount.parent / "crash.yaml"
    cfg.write_text(CONFIG)
    out = mount / "out"
    args = ["sweep", str(cfg), "--out", str(out), "--workers", "0", "--engine", "loop", "--chunk-size", "1"]
    assert main([*args, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert re.fullmatch(
        r"ckik sweep: error: cannot write .*sweep\.sqlite: database or disk is full \(SQLITE_FULL\); the rows "
        r"stored before are intact: free some space and run the same command to resume\n",
        err,
    ), err
    stored = _count(out / "sweep.sqlite")
    assert 0 < stored < TOTAL, stored  # the disk filled mid-way
    grow()  # space comes back
    assert main([*args, "--quiet"]) == 0
    df = load_trials(out)
    assert len(df) == TOTAL and (df["failure"] != "error").all()
    pd.testing.assert_frame_equal(_rows(df), _rows(reference))
