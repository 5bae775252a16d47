"""Running a sweep: every trial x grid point x strategy, resumable, in parallel.

:func:`run_sweep` expands a :class:`~experiments.config.sweep.SweepConfig` into
rows keyed ``"{sweep}/{trial}/{grid_point}/{label}"``, skips the keys the output
folder's store already holds, groups the rest into :class:`~experiments.sweeps.engine.Job`
chunks (trials sharing one grid point and one strategy) and hands them to an
executor:

* ``workers=0``: in this process (debugging, profiling);
* default: a local pool of ``workers`` processes (``concurrent.futures.ProcessPoolExecutor``);
* ``scheduler=ADDRESS`` (or a ``dask.distributed.Client``): the workers of a Dask
  distributed cluster.

The rows of every finished chunk are written to SQLite in one transaction as soon
as the chunk comes back, so a killed sweep loses at most the chunks in flight and
the same call resumes it. A trial that raises is recorded by the engine as
``failure = "error"``; a chunk whose worker process dies is re-run trial by trial
in isolation (local pool) or resubmitted trial by trial (Dask, which already
retries on other workers), and a trial that still brings its worker down is
recorded as ``"error"`` with the reason. Nothing aborts the sweep except an
interrupt, after which every row computed so far is in the store.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from ckik_qp.compiled.precompile import precompile
from ckik_qp.exceptions import CkikError, InvalidInput
from ckik_qp.ik.engine import LANES_MIN_TRIALS, kernels_of
from ckik_qp.ik.strategy import Strategy
from experiments.config.sweep import SweepConfig
from experiments.sweeps.engine import Job, TrialInput, describe_exception, error_row, run_batch
from experiments.sweeps.progress import progress_for
from experiments.sweeps.store import Store, TrialRow

#: An engine runs one job and returns one row per trial (see :mod:`experiments.sweeps.engine`).
Engine = Callable[[Job], list[TrialRow]]
#: Largest default chunk (trials per job).
MAX_DEFAULT_CHUNK = 25
#: Times a trial runs alone in a fresh worker before a dying worker is blamed on it.
ISOLATION_ATTEMPTS = 2


def trial_key(sweep: str, trial: int, grid_point: int, label: str) -> str:
    """The unique key of a row."""
    return f"{sweep}/{trial}/{grid_point}/{label}"


def default_chunk_size(rows: int, slots: int) -> int:
    """Trials per job: about 8 jobs per worker slot, at most :data:`MAX_DEFAULT_CHUNK`."""
    return max(1, min(MAX_DEFAULT_CHUNK, math.ceil(rows / (8 * max(slots, 1)))))


def plan(config: SweepConfig, done: Iterable[str] = (), chunk_size: int | None = None, slots: int = 1) -> list[Job]:
    """The jobs that compute every row of ``config`` whose key is not in ``done``.

    Jobs are ordered trial block outer, then grid point, then strategy, so an
    interrupted sweep holds complete comparisons for its first trials.

    Args:
        config: The sweep.
        done: Keys already stored.
        chunk_size: Trials per job (default :func:`default_chunk_size`).
        slots: Worker slots (for the default chunk size).
    """
    finished = set(done)
    pairs = config.sampler.pairs(config.trials, config.seed)
    runs = config.runs()
    todo = [
        [i for i in range(len(pairs)) if trial_key(config.name, i, r.point.index, r.strategy.label) not in finished]
        for r in runs
    ]
    remaining = sum(len(t) for t in todo)
    size = chunk_size if chunk_size is not None else default_chunk_size(remaining, slots)
    if size < 1:
        raise InvalidInput("--chunk-size", size, "an integer >= 1")
    jobs = []
    for start in range(0, len(pairs), size):
        for r, trials in zip(runs, todo, strict=True):
            block = tuple(
                TrialInput(trial_key(config.name, i, r.point.index, r.strategy.label), i, pairs[i])
                for i in trials
                if start <= i < start + size
            )
            if block:
                jobs.append(
                    Job(
                        sweep=config.name,
                        grid_point=r.point.index,
                        grid=r.grid,
                        robot=config.robot,
                        settings=r.settings,
                        strategy=r.strategy,
                        sampler=config.sampler.kind,
                        seed=config.seed,
                        trials=block,
                    )
                )
    return jobs


def total_rows(config: SweepConfig) -> int:
    """Rows of the complete sweep: trials x (grid point, strategy) combinations that run."""
    return config.trials * len(config.runs())


@dataclass(frozen=True)
class SweepSummary:
    """What :func:`run_sweep` did.

    Attributes:
        name: Sweep name.
        database: The SQLite file.
        total: Rows of the complete sweep.
        skipped: Rows already stored before this call.
        computed: Rows written by this call.
        errors: Rows written by this call with ``failure = "error"``.
        elapsed_s: Wall time of this call, s.
        executor: Where the trials ran (``"in-process"``, ``"local pool, 2 workers"``, ``"dask tcp://..."``).
    """

    name: str
    database: Path
    total: int
    skipped: int
    computed: int
    errors: int
    elapsed_s: float
    executor: str


# ---------------------------------------------------------------- executors
Emit = Callable[[Job, list[TrialRow]], None]


def job_failure_rows(job: Job, reason: str) -> list[TrialRow]:
    """``failure = "error"`` rows for every trial of a job that failed as a whole."""
    return [error_row(job, t, reason) for t in job.trials]


class Executor(ABC):
    """Where jobs run. ``execute`` calls ``emit(job, rows)`` once per finished job."""

    #: Concurrent worker slots (for the default chunk size).
    slots: int = 1
    description: str = ""

    @abstractmethod
    def execute(self, jobs: list[Job], engine: Engine, emit: Emit) -> None:
        """Run every job; never raise for a failing job (only for an interrupt)."""

    def close(self) -> None:  # noqa: B027 - intentionally empty default
        """Release resources."""


class InProcess(Executor):
    """Run jobs one after the other in this process (``--workers 0``)."""

    description = "in-process"

    def execute(self, jobs: list[Job], engine: Engine, emit: Emit) -> None:
        for job in jobs:
            try:
                rows = engine(job)
            except Exception as e:
                rows = job_failure_rows(job, describe_exception(e))
            emit(job, rows)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` is running: it exists and, where ``/proc`` tells, is not a zombie.

    ``os.kill(pid, 0)`` alone succeeds on a zombie: a parent killed with SIGKILL
    whose own parent has not reaped it yet (a supervisor that reads its pipes
    before it waits), which would keep the workers, and so the pipes, open.
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user
        pass
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    except OSError:  # no /proc on this system: trust os.kill
        return True
    fields = stat.rpartition(")")[2].split()  # after "pid (command)": the state letter first
    return not fields or fields[0] not in ("Z", "X")


def _worker_init(parent: int) -> None:
    """Worker start-up: leave Ctrl-C to the parent, and exit if the parent dies.

    A parent killed with SIGKILL cannot stop its pool; without the watchdog its
    workers would finish their job and then wait for work forever. The parent
    counts as dead once it is a zombie (:func:`process_alive`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    ppid = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if not process_alive(parent) or os.getppid() != ppid:
                os._exit(1)

    threading.Thread(target=watch, name="ckik-parent-watchdog", daemon=True).start()


class LocalPool(Executor):
    """A local pool of worker processes (``forkserver`` start method where available).

    At most ``workers + 1`` jobs are in flight (what the pool's call queue holds),
    so when a worker dies only those can be affected: they are split into single
    trials and re-run one by one in a one-worker pool, where a trial that kills
    its worker again (:data:`ISOLATION_ATTEMPTS` times in a row) is identified and
    recorded as ``"error"``.

    Args:
        workers: Number of worker processes (>= 1).
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.slots = workers
        self.description = f"local pool, {workers} worker{'s' if workers != 1 else ''}"
        methods = multiprocessing.get_all_start_methods()
        self.context = multiprocessing.get_context("forkserver" if "forkserver" in methods else None)
        if "forkserver" in methods:
            self.context.set_forkserver_preload(["experiments.sweeps.engine"])

    def _pool(self, workers: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=workers, mp_context=self.context, initializer=_worker_init, initargs=(os.getpid(),)
        )

    def execute(self, jobs: list[Job], engine: Engine, emit: Emit) -> None:
        queue = deque(jobs)
        idle_breaks = 0
        while queue:
            suspects = self._run(queue, engine, emit)
            if suspects:
                idle_breaks = 0
                self._isolate([single for job in suspects for single in job.split()], engine, emit)
            elif queue:
                idle_breaks += 1  # broke before any job ran: the workers cannot start
                if idle_breaks >= 3:
                    raise CkikError(f"the local worker pool broke {idle_breaks} times before running any job")

    def _run(self, queue: deque[Job], engine: Engine, emit: Emit) -> list[Job]:
        """Run jobs from ``queue`` until it is empty or the pool breaks; return the jobs lost with it."""
        pool = self._pool(self.workers)
        running: dict[Future[list[TrialRow]], Job] = {}
        lost: list[Job] = []
        broken = False
        interrupted = True
        try:
            while (queue or running) and not broken:
                while queue and len(running) < self.workers + 1:
                    job = queue.popleft()
                    try:
                        running[pool.submit(engine, job)] = job
                    except BrokenProcessPool:
                        queue.appendleft(job)
                        broken = True
                        break
                if broken:
                    wait(running)  # a broken pool fails every outstanding future at once
                    done = set(running)
                else:
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    if any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                        broken = True
                        wait(running)
                        done = set(running)
                for fut in done:
                    job = running.pop(fut)
                    exc = fut.exception()
                    if isinstance(exc, BrokenProcessPool):
                        lost.append(job)
                    elif exc is not None:
                        emit(job, job_failure_rows(job, describe_exception(exc)))
                    else:
                        emit(job, fut.result())
            interrupted = False
        finally:
            if interrupted:
                _drain(running, emit)
                _stop(pool)
            else:
                pool.shutdown(wait=True, cancel_futures=True)
        return lost

    def _isolate(self, singles: list[Job], engine: Engine, emit: Emit) -> None:
        """Run single-trial jobs one at a time, each alone in a worker.

        A trial whose lone worker dies is run once more in a fresh worker before it
        is recorded as ``"error"``: a worker killed from outside (the OOM killer, a
        user) during isolation must not mark an innocent trial as failed for good.
        """
        pool = self._pool(1)
        try:
            for job in singles:
                for _ in range(ISOLATION_ATTEMPTS):
                    fut = pool.submit(engine, job)
                    exc = fut.exception()
                    if not isinstance(exc, BrokenProcessPool):
                        break
                    pool.shutdown(wait=True)
                    pool = self._pool(1)
                if isinstance(exc, BrokenProcessPool):
                    reason = (
                        f"WorkerDied: the worker process ended abruptly running this trial ({ISOLATION_ATTEMPTS} times)"
                    )
                    emit(job, job_failure_rows(job, reason))
                elif exc is not None:
                    emit(job, job_failure_rows(job, describe_exception(exc)))
                else:
                    emit(job, fut.result())
        except BaseException:
            _stop(pool)
            raise
        pool.shutdown(wait=True)


def _drain(running: dict[Future[list[TrialRow]], Job], emit: Emit) -> None:
    """On an interrupt: store the results that came back but were not stored yet."""
    for fut, job in running.items():
        if fut.done() and not fut.cancelled() and fut.exception() is None:
            emit(job, fut.result())


def _stop(pool: ProcessPoolExecutor) -> None:
    """Shut a pool down now: cancel what is queued, terminate its worker processes."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5)


#: Seconds the client may take to close its connection.
DASK_CLOSE_S = 5.0
#: Seconds between two checks of the cluster while no job finishes.
DASK_POLL_S = 2.0
#: Default seconds a Dask cluster may stay without any worker before the sweep gives up
#: (``CKIK_DASK_NO_WORKERS_S`` overrides it).
DASK_NO_WORKERS_S = 60.0


def no_workers_s() -> float:
    """Seconds a cluster may have no worker before :class:`DaskCluster` ends the sweep."""
    text = os.environ.get("CKIK_DASK_NO_WORKERS_S")
    if text is None:
        return DASK_NO_WORKERS_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0:
        raise InvalidInput("CKIK_DASK_NO_WORKERS_S", text, "a number of seconds > 0")
    return value


class ClusterLost(CkikError):
    """The sweep's infrastructure failed (Dask scheduler lost, no workers left); no trial failed.

    Nothing computed is lost: every row stored stays, and the same command resumes.
    """


def _infrastructure_errors() -> tuple[type[BaseException], ...]:
    """Exceptions of a future that say the cluster, not the trial, failed."""
    from concurrent.futures import CancelledError

    from distributed.client import ClosedClientError, FuturesCancelledError
    from distributed.comm.core import CommClosedError

    return (CancelledError, FuturesCancelledError, ClosedClientError, CommClosedError, TimeoutError, ConnectionError)


def _quiet_dask_logs() -> None:
    """Silence Dask's (and its event loop's) loggers: after a lost scheduler or a Ctrl-C they log
    tracebacks of cancelled reconnect tasks while the client closes."""
    prefixes = ("distributed", "tornado", "asyncio")
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in prefixes]
    for name in {*prefixes, *names}:  # Dask's config gives some children their own level
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _first_line(e: BaseException) -> str:
    """``Type: first line of the message`` (Dask's messages span several lines)."""
    return describe_exception(e).splitlines()[0].rstrip(":")


class DaskCluster(Executor):
    """The workers of a Dask distributed cluster, through ``dask.distributed.Client``.

    Dask re-runs the tasks of a lost worker elsewhere and gives up on a task
    that keeps killing workers (``KilledWorker``); such a job is resubmitted trial
    by trial, and a single trial that fails as a whole is recorded as ``"error"``.

    Args:
        scheduler: ``"tcp://host:8786"`` (a client is opened and closed here) or a
            connected ``Client`` (left open).
    """

    def __init__(self, scheduler: Any) -> None:
        from ckik_qp.extras import require

        require("distributed", "dask", "Dask sweeps (--scheduler)")
        from dask.distributed import Client

        if isinstance(scheduler, str):
            try:
                self.client = Client(scheduler)  # timeout: Dask's distributed.comm.timeouts.connect
            except (OSError, TimeoutError, ValueError) as e:  # ValueError: a malformed address
                raise InvalidInput(
                    "--scheduler", scheduler, f"the address of a running Dask scheduler ({describe_exception(e)})"
                ) from None
            self.own = True
        else:
            self.client, self.own = scheduler, False
        self.infrastructure = _infrastructure_errors()
        # The client warns of every result it must recompute after a worker died ("Couldn't gather ...,
        # rescheduling"); the sweep handles that, and says so itself when the cluster cannot go on.
        logging.getLogger("distributed.client").setLevel(logging.ERROR)
        # A lost scheduler makes the batched comm log "Batched Comm Closed" with a traceback at INFO level,
        # sometimes before the sweep notices; the sweep's own one line says what happened.
        logging.getLogger("distributed.batched").setLevel(logging.WARNING)
        self.slots = max(1, sum(self.client.nthreads().values()))
        address = self.client.scheduler_info().get("address", "?")
        self.description = f"dask {address}, {self.slots} threads"

    def execute(self, jobs: list[Job], engine: Engine, emit: Emit) -> None:
        from dask.distributed import wait

        queue = deque(jobs)
        running: dict[Any, Job] = {}
        window = 2 * self.slots + 2
        no_workers_since: float | None = None

        def top_up() -> None:
            while queue and len(running) < window:
                job = queue.popleft()
                try:
                    fut = self.client.submit(engine, job, pure=False)
                except self.infrastructure as e:
                    queue.appendleft(job)
                    raise ClusterLost(f"cannot submit to the Dask scheduler ({describe_exception(e)})") from None
                running[fut] = job

        try:
            top_up()
            while running:
                try:
                    done, _ = wait(list(running), timeout=DASK_POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:  # nothing finished within the poll interval
                    done = set()
                except self.infrastructure as e:  # futures cancelled: the scheduler connection was lost
                    raise ClusterLost(f"lost the Dask scheduler ({_first_line(e)})") from None
                if not done:
                    no_workers_since = self._check_cluster(no_workers_since)
                    continue
                no_workers_since = None
                for fut in done:
                    if self._collect(fut, running[fut], queue, emit):
                        del running[fut]
                top_up()
        except BaseException as exc:
            if isinstance(exc, ClusterLost | KeyboardInterrupt):
                _quiet_dask_logs()  # the sweep's one line says what happened; Dask would log tracebacks
            if running and self.client.status == "running":
                self.client.cancel(list(running))
            raise

    def _collect(self, fut: Any, job: Job, queue: deque[Job], emit: Emit) -> bool:
        """Store the rows of a finished future, or split / record its job (the trial's own failure).

        Returns ``False`` if the result could not be fetched in time: its worker
        died after finishing, Dask is computing it again, and the future stays running.
        """
        try:
            rows = fut.result(timeout=DASK_POLL_S)
        except TimeoutError:
            return False
        except self.infrastructure as e:  # cancelled, client closed, connection lost: not the trial's doing
            raise ClusterLost(f"lost the Dask scheduler while fetching a result ({_first_line(e)})") from None
        except Exception as e:  # the engine raised, or the task killed its workers (KilledWorker)
            if len(job.trials) > 1:
                queue.extendleft(reversed(job.split()))
            else:
                emit(job, job_failure_rows(job, describe_exception(e)))
        else:
            emit(job, rows)
        fut.release()
        return True

    def _check_cluster(self, no_workers_since: float | None) -> float | None:
        """Raise :class:`ClusterLost` if the scheduler is gone, or has had no worker for :func:`no_workers_s`.

        Returns when the cluster was first seen without workers (``None``: it has some).
        """
        if self.client.status != "running":
            raise ClusterLost(f"the connection to the Dask scheduler is {self.client.status}")
        try:
            workers = len(self.client.nthreads())
        except self.infrastructure as e:
            raise ClusterLost(f"the Dask scheduler does not answer ({describe_exception(e)})") from None
        if workers:
            return None
        now = time.monotonic()
        if no_workers_since is None:
            return now
        if now - no_workers_since >= no_workers_s():
            raise ClusterLost(f"the Dask cluster has had no worker for {no_workers_s():g} s")
        return no_workers_since

    def close(self) -> None:
        if not self.own:
            return
        if self.client.status != "running":  # the scheduler is gone: its reconnect task would log tracebacks
            _quiet_dask_logs()
        with contextlib.suppress(*self.infrastructure):  # a scheduler already gone: nothing to close
            self.client.close(timeout=DASK_CLOSE_S)


#: Local worker processes allowed per CPU: more only adds memory and start-up time (each worker
#: imports numpy and loads the compiled kernels).
MAX_WORKERS_PER_CPU = 4


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def max_workers() -> int:
    """The largest ``--workers`` accepted: :data:`MAX_WORKERS_PER_CPU` per available CPU."""
    return MAX_WORKERS_PER_CPU * _cpus()


#: Address schemes of Dask's communication layer.
DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_scheduler_address(address: str, field: str = "--scheduler") -> str:
    """Return ``address`` if it is a well-formed Dask scheduler address, before any connection is tried.

    ``SCHEME://HOST:PORT`` with a scheme of :data:`DASK_SCHEMES` (``HOST:PORT``
    alone means ``tcp``) and a port in 1..65535 (``inproc://`` addresses as they are). A malformed address would
    otherwise wait for Dask's whole connect timeout before failing.

    Raises:
        InvalidInput: Naming ``field``, the address and the expected form.
    """
    expected = (
        "a Dask scheduler address such as tcp://HOST:PORT (port 1-65535; schemes " + ", ".join(DASK_SCHEMES) + ")"
    )
    text = address if "://" in address else f"tcp://{address}"
    parts = urlsplit(text)
    if parts.scheme not in DASK_SCHEMES:
        raise InvalidInput(field, address, expected)
    if parts.scheme == "inproc":
        return address
    try:
        port = parts.port
    except ValueError:  # not a number, or outside 0-65535
        raise InvalidInput(field, address, expected) from None
    if not parts.hostname or port is None or port == 0 or parts.path not in ("", "/"):
        raise InvalidInput(field, address, expected)
    return address


def make_executor(workers: int | None = None, scheduler: Any = None) -> Executor:
    """The executor for ``--workers`` / ``--scheduler``."""
    if scheduler is not None:
        if isinstance(scheduler, str):
            check_scheduler_address(scheduler)
        return DaskCluster(scheduler)
    if workers is None:
        workers = _cpus()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise InvalidInput("--workers", workers, "an integer >= 0 (0: run in this process)")
    if workers > max_workers():
        raise InvalidInput(
            "--workers", workers, f"an integer <= {max_workers()} ({MAX_WORKERS_PER_CPU} per CPU of this machine)"
        )
    return InProcess() if workers == 0 else LocalPool(workers)


# ------------------------------------------------------------------ driver
def run_sweep(
    config: SweepConfig,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    quiet: bool = False,
    chunk_size: int | None = None,
    engine: Engine = run_batch,
) -> SweepSummary:
    """Run (or resume) a sweep into ``out/sweep.sqlite``.

    Args:
        config: The validated sweep.
        out: Output folder (created if missing).
        workers: Local worker processes (default: the CPUs available; 0: in this process).
        scheduler: A Dask scheduler address or ``Client``; overrides ``workers``.
        quiet: No progress display (else a bar on a terminal, progress lines in a log:
            :mod:`experiments.sweeps.progress`).
        chunk_size: Trials per job (default :func:`default_chunk_size`).
        engine: The function that runs a job (default :func:`~experiments.sweeps.engine.run_batch`, the
            batched lockstep engine; :func:`~experiments.sweeps.engine.run_chunk` runs trials one by one).

    Returns:
        What was computed and skipped. ``KeyboardInterrupt`` propagates after
        every finished chunk has been stored.

    Raises:
        InvalidInput: The folder holds a different sweep of the same name, or bad options (checked
            before anything is written to ``out``).
    """
    t0 = time.perf_counter()
    # The executor first: a bad --workers or an unreachable --scheduler must leave no trace in ``out``.
    executor = make_executor(workers, scheduler)
    try:
        store = Store(out)
        try:
            _check_stored_settings(store, config)
            store.register_sweep(
                config.name,
                config.fingerprint(),
                config.describe(),
                [(s.label, s.name, s.params) for s in config.strategies],
                config.source,
            )
            done = store.done_keys(config.name)
            jobs = plan(config, done, chunk_size, executor.slots)
            total = total_rows(config)
            todo = sum(len(j.trials) for j in jobs)
            skipped = total - todo
            counts = {"rows": 0, "errors": 0}
            # once here, not in every worker; the lanes kernels only if a batched job is large enough to use them
            lanes = engine is run_batch and any(len(j.trials) >= LANES_MIN_TRIALS for j in jobs)
            precompile(kernels_of(_strategies(jobs), lanes=lanes))
            progress = progress_for(config.name, total, skipped, quiet=quiet)

            def emit(job: Job, rows: list[TrialRow]) -> None:
                rows = _complete(job, rows)
                counts["rows"] += store.write(rows)
                counts["errors"] += sum(r.failure == "error" for r in rows)
                progress.update(len(rows), counts["errors"])

            try:
                executor.execute(jobs, engine, emit)
            except ClusterLost as e:
                n = store.count(config.name)
                raise ClusterLost(
                    f"{e}; {n} rows of {config.name!r} are stored in {store.path}; run the same command to resume"
                ) from None
            finally:
                progress.close()
        finally:
            store.close()
    finally:
        executor.close()
    return SweepSummary(
        name=config.name,
        database=store.path,
        total=total,
        skipped=skipped,
        computed=counts["rows"],
        errors=counts["errors"],
        elapsed_s=time.perf_counter() - t0,
        executor=executor.description,
    )


def _check_stored_settings(store: Store, config: SweepConfig) -> None:
    """Refuse to resume a label whose stored rows ran with other loop settings than its runs would now.

    The fingerprint pins the config's ``settings:``, and a label its name and parameters; a
    strategy's ``loop_defaults`` (or a change of them) can still change the settings a label runs
    with, and its new rows would then be mixed with the old ones.

    Raises:
        InvalidInput: Naming the label, the grid point and the settings that differ.
    """
    if {i.name: i.fingerprint for i in store.sweeps()}.get(config.name) != config.fingerprint():
        return  # a new sweep, or another one of this name (which ``register_sweep`` refuses)
    stored = store.stored_settings(config.name)
    for run in config.runs():
        before = stored.get((run.strategy.label, run.point.index))
        now = json.loads(json.dumps(run.settings.to_mapping()))
        if before is not None and before != now:
            changed = {k: (before.get(k), v) for k, v in now.items() if before.get(k) != v}
            raise InvalidInput(
                f"strategies[{run.strategy.label}]",
                {k: new for k, (_, new) in changed.items()},
                f"the settings its rows at grid point {run.point.index} ran with in {store.path} "
                f"({', '.join(f'{k} = {old!r}' for k, (old, _) in changed.items())}); give it a new label "
                "or use another --out",
            )


def _strategies(jobs: Iterable[Job]) -> list[Strategy]:
    """One instance of each distinct strategy configuration of ``jobs`` (those that can be built).

    A strategy that cannot be built is skipped here: its jobs store the error as their rows.
    """
    out: dict[tuple[str, str, float], Strategy] = {}
    for job in jobs:
        key = (job.strategy.label, repr(sorted(job.strategy.params.items())), job.settings.damping)
        if key not in out:
            try:
                out[key] = job.strategy.build(job.settings)
            except Exception:  # the job's own run stores this error in its rows
                continue
    return list(out.values())


def _complete(job: Job, rows: list[TrialRow]) -> list[TrialRow]:
    """The rows of ``job``'s trials: foreign keys dropped, missing trials as ``"error"`` rows."""
    wanted = {t.key: t for t in job.trials}
    out = [r for r in rows if r.key in wanted]
    got = {r.key for r in out}
    out += [
        error_row(job, t, "EngineError: the engine returned no row for this trial")
        for k, t in wanted.items()
        if k not in got
    ]
    return out
