"""A Dask cluster that fails under a sweep: the sweep ends in one line, stores no infrastructure failure
as a result, and a resume gives exactly the rows of an uninterrupted run.

A real scheduler and two workers (``dask scheduler`` / ``dask worker`` processes on
127.0.0.1) are started per test; the test kills the scheduler, or every worker,
while rows are coming in.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main
from experiments.config.sweep import parse_sweep
from experiments.config.yamlio import parse_yaml
from experiments.sweeps.runner import run_sweep
from experiments.sweeps.store import load_trials

from .test_crash_safety import _count, _rows

pytest.importorskip("distributed", reason="the dask extra is not installed")
ROOT = Path(__file__).resolve().parents[1]
DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
pytestmark = pytest.mark.skipif(DASK is None, reason="the `dask` command of the dask extra is not on PATH")

CONFIG = """
name: dask-faults
robot: paper
settings: {max_iterations: 1500}
strategies: [crmrc, drm, wln]
sampler: {kind: near_limit, count: [1, 2], spread: {length: 3.0, angle: 0.1}}
seed: 11
trials: 40
"""
TOTAL = 120


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("reference")
    summary = run_sweep(parse_sweep(parse_yaml(CONFIG), "faults.yaml"), out, workers=0, quiet=True)
    assert summary.computed == TOTAL
    return load_trials(out)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two one-thread workers; yields (address, scheduler process, worker processes)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": tmp_path}
    scheduler = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet
    )
    workers = [
        subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"], **quiet)
        for _ in range(2)
    ]
    try:
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, scheduler, workers
    finally:
        for p in [scheduler, *workers]:
            p.kill()
            p.wait()


def _sweep(config: Path, out: Path, address: str) -> subprocess.Popen[bytes]:
    env = {**os.environ, "CKIK_DASK_NO_WORKERS_S": "5"}
    args = ["sweep", str(config), "--out", str(out), "--scheduler", address, "--chunk-size", "2"]
    return subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


@pytest.mark.parametrize("kill", ["scheduler", "workers"])
def test_a_lost_scheduler_or_every_worker_ends_the_sweep_in_one_line_and_a_resume_is_exact(
    tmp_path, cluster, reference, kill
):
    address, scheduler, workers = cluster
    config = tmp_path / "faults.yaml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    db = out / "sweep.sqlite"
    proc = _sweep(config, out, address)
    deadline = time.monotonic() + 180
    while _count(db) < 10 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    stored = _count(db)
    assert proc.poll() is None and 10 <= stored < TOTAL, stored  # killed while rows are coming in
    for p in [scheduler] if kill == "scheduler" else workers:
        p.kill()
    try:
        _, err_bytes = proc.communicate(timeout=120)  # bounded: Dask's reconnect, or 5 s without workers
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err_bytes = proc.communicate()
        pytest.fail(f"the sweep did not end within 120 s of the kill: {err_bytes.decode()[-3000:]}")
    err = err_bytes.decode()
    assert proc.returncode == 2, err
    lines = [ln for ln in err.splitlines() if not ln.startswith("sweep 'dask-faults': ")]  # progress lines
    assert len(lines) == 1, err
    reason = "lost the Dask scheduler" if kill == "scheduler" else "the Dask cluster has had no worker for 5 s"
    assert lines[0].startswith(f"ckik sweep: error: {reason}"), err
    assert lines[0].endswith("run the same command to resume"), err
    assert _count(db, "WHERE failure = 'error'") == 0  # no cancelled future stored as a result
    assert main(["sweep", str(config), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    pd.testing.assert_frame_equal(_rows(load_trials(out)), _rows(reference))
