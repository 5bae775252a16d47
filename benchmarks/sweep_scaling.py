"""Rows per second and parent memory of one sweep: the local process pool against local Dask clusters.

    python benchmarks/sweep_scaling.py [--config FILE] [--trials N] [--dask-workers 1 2 4] [--pool-workers 2]

For each set-up it runs ``ckik sweep CONFIG --trials N --out <empty folder>`` and prints the
rows stored, the wall time, rows per second and the peak resident memory (``VmHWM``) of the
``ckik`` parent process alone (its workers are separate processes). The Dask clusters are a
``dask scheduler`` on 127.0.0.1 and one ``dask worker`` process with ``--nworkers W`` one-thread
workers. Kernels are compiled first (``ckik warmup``), so every set-up runs warm. Needs the
``dask`` extra.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CKIK = [sys.executable, "-m", "experiments.cli"]


@dataclass(frozen=True)
class Run:
    """One measured sweep."""

    setup: str
    rows: int
    seconds: float
    parent_peak_mb: float

    @property
    def rows_per_second(self) -> float:
        return self.rows / self.seconds


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _peak_mb(pid: int) -> float:
    """``VmHWM`` of a live process, MiB (0 once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def _rows(out: Path) -> int:
    from experiments.sweeps.store import Store

    with Store(out, create=False) as store:
        return store.count()


def measure(setup: str, config: Path, trials: int, extra: list[str]) -> Run:
    """Run the sweep into a fresh folder and measure it."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        args = [*CKIK, "sweep", str(config), "--out", str(out), "--trials", str(trials), "--quiet", *extra]
        t0 = time.perf_counter()
        proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        peak = 0.0
        while proc.poll() is None:
            peak = max(peak, _peak_mb(proc.pid))
            time.sleep(0.2)
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            err = proc.stderr.read() if proc.stderr else ""
            raise SystemExit(f"{setup}: ckik sweep exited with {proc.returncode}: {err}")
        return Run(setup, _rows(out), seconds, peak)


@contextlib.contextmanager
def dask_cluster(workers: int) -> Iterator[str]:
    """A local scheduler and ``workers`` one-thread workers; yields the scheduler address."""
    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    if dask is None:
        raise SystemExit("the `dask` command is missing: pip install 'ckik-qp[dask]'")
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"]
    worker = [dask, "worker", address, "--nworkers", str(workers), "--nthreads", "1", "--no-dashboard"]
    procs = [subprocess.Popen(scheduler, **quiet)]
    try:
        time.sleep(1.0)
        procs.append(subprocess.Popen([*worker, "--memory-limit", "0"], cwd=ROOT, **quiet))
        with Client(address, timeout=60) as client:
            client.wait_for_workers(workers, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=30)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "experiments/configs/sweep_large.yaml")
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--pool-workers", type=int, nargs="+", default=[2])
    parser.add_argument("--dask-workers", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--flat", type=int, default=4, help="also run the pool with FLAT times the trials")
    args = parser.parse_args()
    subprocess.run([*CKIK, "warmup"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    runs = [measure(f"pool, {w} workers", args.config, args.trials, ["--workers", str(w)]) for w in args.pool_workers]
    if args.flat > 1:
        w = args.pool_workers[0]
        runs.append(measure(f"pool, {w} workers, {args.flat}x trials", args.config, args.flat * args.trials,
                            ["--workers", str(w)]))  # fmt: skip
    for w in args.dask_workers:
        with dask_cluster(w) as address:
            runs.append(measure(f"Dask, {w} local workers", args.config, args.trials, ["--scheduler", address]))
    print(f"`{args.config.name}`, --trials {args.trials}:\n")
    print("| set-up | rows | wall s | rows/s | parent peak MiB |")
    print("|---|---:|---:|---:|---:|")
    for r in runs:
        print(f"| {r.setup} | {r.rows} | {r.seconds:.1f} | {r.rows_per_second:.1f} | {r.parent_peak_mb:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
