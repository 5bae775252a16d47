"""Compile several kernels at once, in parallel processes, before a command runs them.

numba compiles a kernel on its first use, one after another, in the process that
uses it. With an empty cache a command that runs five strategies would sit silent
while it compiles the loop and five steps in turn. :func:`precompile` instead
takes every kernel the command will use, skips those the cache already holds,
announces the others in one line (what, and roughly how long) and compiles them
in up to ``workers`` fresh processes at once, each writing the shared cache
(:mod:`ckik_qp.compiled.cache`). The command then loads them from the cache in
milliseconds, and so does every later process: sweep workers, test sessions.

A kernel takes part if it is :class:`Compilable`: it has an importable
``module:attribute`` name (so a fresh process can find it), says whether the
cache holds it, and compiles on request. The loop
(:data:`ckik_qp.ik.engine.LOOP`) and every step kernel
(:class:`ckik_qp.ik.compiled_step.StepKernel`) are. A kernel that a fresh process
cannot import (defined in ``__main__`` or inside a function) is compiled in this
process, after the others.

The seconds each kernel took are kept next to the cache (``compile-times.json``)
and give the estimate of the next announcement, after an edit or an upgrade;
kernels never timed count :data:`UNTIMED_SECONDS`.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from ckik_qp.compiled.cache import cache_bases
from ckik_qp.compiled.jit import HAVE_NUMBA
from ckik_qp.exceptions import InvalidInput

#: Seconds assumed for a kernel whose compilation was never timed on this machine.
UNTIMED_SECONDS = 10.0
#: File, in the cache's base folder, of the last measured compile time of each kernel.
TIMES_FILE = "compile-times.json"


@runtime_checkable
class Compilable(Protocol):
    """A compiled entry point that :func:`precompile` can compile ahead of its first use."""

    @property
    def name(self) -> str:
        """``module:attribute`` under which a fresh process finds this object."""
        ...

    def is_cached(self) -> bool:
        """Whether its machine code is in the cache (so using it compiles nothing)."""
        ...

    def compile(self) -> None:
        """Compile it now (or load it from the cache)."""
        ...


@dataclass(frozen=True)
class PrecompileReport:
    """What :func:`precompile` did.

    Attributes:
        compiled: Names of the kernels it compiled, in the order they finished.
        cached: Names of the kernels the cache already held.
        workers: Processes it compiled in (0: none was needed; 1: this process).
        seconds: Wall time of the compilation, s.
    """

    compiled: tuple[str, ...]
    cached: tuple[str, ...]
    workers: int
    seconds: float


def short_name(name: str) -> str:
    """The attribute part of ``module:attribute``, for messages."""
    return name.rpartition(":")[2]


def resolve(name: str) -> Compilable:
    """The object called ``module:attribute`` (imports the module)."""
    module, _, attribute = name.partition(":")
    target = getattr(importlib.import_module(module), attribute, None)
    if not isinstance(target, Compilable):
        raise InvalidInput("kernel", name, "the module:attribute name of a compilable kernel")
    return target


def importable(kernel: Compilable) -> bool:
    """Whether a fresh process finds ``kernel`` under its name (the very same object)."""
    module, _, attribute = kernel.name.partition(":")
    if module == "__main__" or "." in attribute or "<" in attribute:
        return False
    found = getattr(sys.modules.get(module), attribute, None)
    return found is kernel


def _compile_by_name(name: str) -> tuple[str, float]:
    """Worker: compile the kernel called ``name``; its name and the seconds it took."""
    t0 = time.perf_counter()
    resolve(name).compile()
    return name, time.perf_counter() - t0


def lanes_of(names: Sequence[str], seconds: Sequence[float], workers: int) -> list[list[str]]:
    """``names`` split over at most ``workers`` lanes, longest first, each to the least loaded lane.

    The schedule :func:`makespan` measures; lanes left empty are dropped.
    """
    lanes: list[list[str]] = [[] for _ in range(max(workers, 1))]
    load = [0.0] * len(lanes)
    for s, name in sorted(zip(seconds, names, strict=True), key=lambda p: -p[0]):
        i = load.index(min(load))
        lanes[i].append(name)
        load[i] += s
    return [lane for lane in lanes if lane]


def _compile_in_processes(lanes: list[list[str]]) -> dict[str, float]:
    """Compile each lane's kernels, in order, in a fresh interpreter per lane; the seconds each took.

    The workers are ``python -m ckik_qp.compiled.precompile NAME...``, started
    with this process's ``sys.path``: unlike ``multiprocessing``'s spawn, they do
    not import this process's main module, so a script that compiles without an
    ``if __name__ == "__main__":`` guard (or code read from standard input) works.
    A lane that fails reports nothing; its kernels are then compiled here.
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([p for p in sys.path if p] + [env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "ckik_qp.compiled.precompile", *lane], env=env, stdout=subprocess.PIPE, text=True
        )
        for lane in lanes
    ]
    measured: dict[str, float] = {}
    for p in procs:
        out, _ = p.communicate()
        if p.returncode == 0 and out.strip():
            with contextlib.suppress(ValueError):
                measured.update({str(k): float(v) for k, v in json.loads(out.strip().splitlines()[-1]).items()})
    return measured


def _times_path() -> Path | None:
    bases = [b for b in cache_bases() if b.is_dir()]
    return bases[0] / TIMES_FILE if bases else None


def recorded_times() -> dict[str, float]:
    """The last measured compile seconds of each kernel name (empty when none were kept)."""
    path = _times_path()
    if path is None or not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return {str(k): float(v) for k, v in data.items() if isinstance(v, int | float)} if isinstance(data, dict) else {}


def _record_times(measured: dict[str, float]) -> None:
    path = _times_path()
    if path is None or not measured:
        return
    times = recorded_times() | {k: round(v, 2) for k, v in measured.items()}
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(times, indent=1, sort_keys=True))
        tmp.replace(path)
    except OSError:
        tmp.unlink(missing_ok=True)


def makespan(seconds: Sequence[float], workers: int) -> float:
    """Wall time of running jobs of the given lengths, longest first, on ``workers`` processes."""
    lanes = [0.0] * max(workers, 1)
    for s in sorted(seconds, reverse=True):
        lanes[lanes.index(min(lanes))] += s
    return max(lanes)


def default_workers() -> int:
    """Processes to compile in: the CPUs this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def announce_to_stderr(line: str) -> None:
    """The default announcement: ``line`` on standard error."""
    print(line, file=sys.stderr, flush=True)


def precompile(
    kernels: Sequence[Compilable],
    *,
    workers: int | None = None,
    announce: Callable[[str], None] | None = announce_to_stderr,
) -> PrecompileReport:
    """Compile every kernel of ``kernels`` that the cache does not hold, in parallel.

    Args:
        kernels: The kernels a command is about to use (duplicates are ignored).
        workers: At most this many processes (default :func:`default_workers`;
            1 compiles in this process).
        announce: Called with one line before compiling anything (``None``: silent).

    Returns:
        What was compiled, in how many processes and how long it took.

    Raises:
        InvalidInput: ``workers`` is not a positive integer.
    """
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInput("workers", workers, "a positive integer")
    unique = list({k.name: k for k in kernels}.values())
    if not HAVE_NUMBA:
        return PrecompileReport((), tuple(k.name for k in unique), 0, 0.0)
    missing = [k for k in unique if not k.is_cached()]
    cached = tuple(k.name for k in unique if k not in missing)
    if not missing:
        return PrecompileReport((), cached, 0, 0.0)
    remote = [k for k in missing if importable(k)] if workers > 1 and len(missing) > 1 else []
    local = [k for k in missing if k not in remote]
    lanes = min(workers, len(remote)) if remote else 1
    times = recorded_times()
    estimate = [times.get(k.name, UNTIMED_SECONDS) for k in missing]
    if announce is not None:
        where = f"in {lanes} processes" if lanes > 1 else "in this process"
        names = ", ".join(short_name(k.name) for k in missing)
        announce(
            f"ckik: compiling {len(missing)} kernel{'s' if len(missing) > 1 else ''} ({names}) {where}, "
            f"roughly {makespan(estimate, lanes):.0f} s; later runs load them from the cache"
        )
    t0 = time.perf_counter()
    measured: dict[str, float] = {}
    done: list[str] = []
    if remote:
        # Fresh interpreters: numba and LLVM state are never shared across a fork.
        remote_names = [k.name for k in remote]
        seconds = [times.get(n, UNTIMED_SECONDS) for n in remote_names]
        measured = _compile_in_processes(lanes_of(remote_names, seconds, lanes))
        done += [k.name for k in remote if k.name in measured]
        local += [k for k in remote if k.name not in measured]  # a failed worker: compile (and fail) here
        for k in remote:  # load what the workers compiled (milliseconds)
            if k.name in measured:
                k.compile()
    for k in local:
        t1 = time.perf_counter()
        k.compile()
        measured[k.name] = time.perf_counter() - t1
        done.append(k.name)
    _record_times(measured)
    return PrecompileReport(tuple(done), cached, lanes, time.perf_counter() - t0)


def _worker(names: Sequence[str]) -> None:
    """``python -m ckik_qp.compiled.precompile NAME...``: compile each, print ``{name: seconds}`` as JSON."""
    print(json.dumps(dict(_compile_by_name(n) for n in names)), flush=True)


if __name__ == "__main__":
    _worker(sys.argv[1:])
