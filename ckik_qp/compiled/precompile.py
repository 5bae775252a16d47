"""Compile several kernels at once, in parallel processes, before a command runs them.

numba compiles a kernel on its first use, one after another, in the process that
uses it. With an empty cache a command that runs five strategies would sit silent
while it compiles the loop and five steps in turn. :func:`precompile` instead
takes every kernel the command will use, skips those the cache already holds,
announces the others in one line (what, and roughly how long) and compiles them
in up to ``workers`` processes at once (this one, in a thread, and fresh
interpreters), each taking the next kernel, longest first, when it is free, and
each writing the shared cache (:mod:`ckik_qp.compiled.cache`). The command then
loads what the others compiled from the cache in milliseconds, and so does
every later process: sweep workers, test sessions.

A kernel takes part if it is :class:`Compilable`: it has an importable
``module:attribute`` name (so a fresh process can find it), says whether the
cache holds it, and compiles on request. The loop
(:data:`ckik_qp.ik.engine.LOOP`) and every step kernel
(:class:`ckik_qp.ik.compiled_step.StepKernel`) are. A kernel that a fresh process
cannot import (defined in ``__main__`` or inside a function) is compiled in this
process, after the others.

The seconds each kernel took are kept next to the cache (``compile-times.json``)
and give the estimate of the next announcement and schedule, after an edit or
an upgrade. A kernel never timed here is estimated from the bytecode numba will
type for it (:func:`estimate_seconds`), or counts :data:`UNTIMED_SECONDS` when it
does not expose its Python function.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import json
import os
import queue
import selectors
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import CodeType, ModuleType
from typing import IO, Protocol, cast, runtime_checkable

from ckik_qp.compiled.cache import cache_bases
from ckik_qp.compiled.jit import HAVE_NUMBA
from ckik_qp.exceptions import InvalidInput

#: Seconds assumed for a kernel whose compilation was never timed on this machine.
UNTIMED_SECONDS = 10.0
#: Seconds of compilation per byte of :func:`reachable_bytecode`: 0.6-1.8 ms, median 0.8, for the
#: seven shipped kernels compiled two at a time on the 2-core reference machine (2026-12-15).
SECONDS_PER_BYTECODE_BYTE = 8e-4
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


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector inside (as it was, after).

    numba's compiler makes millions of small objects, many in reference cycles
    (its IR, types and LLVM builders), so the collector runs often during a
    compile, each full pass traversing everything numba has built so far: 10-17 %
    of the compile time of the seven shipped kernels (25.7-26.4 s with it off
    against 28.7-31.2 s with it on, one after another in one process, two runs
    each, 2026-12-15). Paused, the cycles are freed at the next collection after
    it: the peak is about 240 MB higher for those seven kernels in one process.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _compile_by_name(name: str) -> tuple[str, float]:
    """Worker: compile the kernel called ``name``; its name and the seconds it took."""
    t0 = time.perf_counter()
    resolve(name).compile()
    return name, time.perf_counter() - t0


def _answer(name: str) -> dict[str, object]:
    """What a worker answers for ``name``: ``{name: seconds}``, or ``{"failed": name}``.

    The caller compiles a failed kernel again, in its main thread, where its
    error is raised.
    """
    try:
        return dict([_compile_by_name(name)])
    except Exception:  # reported to the caller, which compiles it again and raises
        return {"failed": name}


def reachable_functions(function: Callable[..., object]) -> dict[Callable[..., object], int]:
    """The Python functions numba types to compile ``function``, each with its bytes of CPython bytecode.

    ``function`` itself and its compiled helpers: the numba dispatchers it names,
    directly or as attributes of a module it names, followed through their own
    helpers. Nested functions (closures, generator bodies) count with their parent.
    """
    found: dict[Callable[..., object], int] = {}
    pending = [function]
    while pending:
        fn = pending.pop()
        if fn in found:
            continue
        found[fn] = 0
        module_globals = getattr(fn, "__globals__", {})
        for code in _code_objects(getattr(fn, "__code__", None)):
            found[fn] += len(code.co_code)
            for name in code.co_names:
                value = module_globals.get(name)
                named = [getattr(value, a, None) for a in code.co_names] if isinstance(value, ModuleType) else [value]
                helpers = (getattr(h, "py_func", None) for h in named)
                pending += [h for h in helpers if callable(h)]
    return found


def reachable_bytecode(function: Callable[..., object]) -> int:
    """Bytes of CPython bytecode numba types to compile ``function`` (:func:`reachable_functions`), each once."""
    return sum(reachable_functions(function).values())


def _code_objects(code: CodeType | None) -> list[CodeType]:
    """``code`` and the code objects nested in its constants, depth first."""
    if code is None:
        return []
    nested = [c for c in code.co_consts if isinstance(c, CodeType)]
    return [code, *(inner for c in nested for inner in _code_objects(c))]


def estimate_seconds(kernel: Compilable, recorded: dict[str, float]) -> float:
    """Seconds ``kernel`` will take to compile, for the schedule and the announcement.

    Its last measured time on this machine (:func:`recorded_times`) if there is
    one; else :data:`SECONDS_PER_BYTECODE_BYTE` times :func:`reachable_bytecode`
    of its Python function (the ``python`` attribute of a step kernel or the loop);
    else :data:`UNTIMED_SECONDS`.
    """
    if kernel.name in recorded:
        return recorded[kernel.name]
    python = getattr(kernel, "python", None)
    return SECONDS_PER_BYTECODE_BYTE * reachable_bytecode(python) if callable(python) else UNTIMED_SECONDS


#: Two kernels compile in the same worker when the helpers they share are at least this fraction
#: of the larger one's bytecode: a second worker would type those helpers again. (Of the smaller
#: one's, a small kernel sharing a little with a large one would pull the whole study into one group.)
SHARED_FRACTION = 0.3


@dataclass(frozen=True)
class Group:
    """Kernels to compile one after another in one worker (:func:`schedule`).

    Attributes:
        names: Their ``module:attribute`` names, in the order to compile them.
        seconds: The estimated wall time of the group, s.
    """

    names: tuple[str, ...]
    seconds: float


def schedule(kernels: Sequence[Compilable], recorded: dict[str, float]) -> list[Group]:
    """The kernels in groups to compile each in one worker, in the order to hand them out.

    Kernels whose shared helpers (:func:`reachable_functions`) are at least
    :data:`SHARED_FRACTION` of the larger one's bytecode are grouped, transitively:
    in one process a helper is typed once, whoever calls it. A group's estimate is
    the sum of its members' (:func:`estimate_seconds`) times the fraction of their
    bytecode that is not shared within the group. Groups go longest first, and the
    members of a group largest first; equal estimates keep the order given.
    """
    functions = [_functions_of(k) for k in kernels]
    size = [sum(f.values()) for f in functions]
    parent = list(range(len(kernels)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(kernels)):
        for j in range(i):
            shared = sum(b for f, b in functions[i].items() if f in functions[j])
            if size[i] and size[j] and shared >= SHARED_FRACTION * max(size[i], size[j]):
                parent[root(i)] = root(j)
    seconds = [estimate_seconds(k, recorded) for k in kernels]
    members: dict[int, list[int]] = {}
    for i in range(len(kernels)):
        members.setdefault(root(i), []).append(i)

    def estimate(group: list[int]) -> float:
        unique: dict[Callable[..., object], int] = {}
        for i in group:
            unique.update(functions[i])
        total = sum(size[i] for i in group)
        return sum(seconds[i] for i in group) * (sum(unique.values()) / total if total else 1.0)

    groups = [
        Group(tuple(kernels[i].name for i in sorted(g, key=lambda i: -seconds[i])), estimate(g))
        for g in members.values()
    ]
    return sorted(groups, key=lambda g: -g.seconds)


def _functions_of(kernel: Compilable) -> dict[Callable[..., object], int]:
    """:func:`reachable_functions` of the kernel's Python function; empty when it exposes none."""
    python = getattr(kernel, "python", None)
    return reachable_functions(python) if callable(python) else {}


class _Worker(Protocol):
    """A process that compiles the names it is sent, answering one JSON line each (:func:`_answer`)."""

    @property
    def output(self) -> IO[str]:
        """Its answers, one line each; end of file once it has ended."""
        ...

    def send(self, name: str) -> bool:
        """Ask it to compile ``name``; ``False`` if it has died."""
        ...

    def close(self) -> None:
        """Tell it there is no more work: it ends after its current kernel."""
        ...

    def wait(self) -> None:
        """Wait for it to end."""
        ...


class _ProcessWorker:
    """A fresh interpreter, ``python -m ckik_qp.compiled.precompile --serve``, started with ``env``."""

    def __init__(self, env: dict[str, str]) -> None:
        command = [sys.executable, "-m", "ckik_qp.compiled.precompile", "--serve"]
        self._process = subprocess.Popen(command, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.output = cast(IO[str], self._process.stdout)

    def send(self, name: str) -> bool:
        try:
            stdin = cast(IO[str], self._process.stdin)
            stdin.write(name + "\n")
            stdin.flush()
        except OSError:
            return False
        return True

    def close(self) -> None:
        with contextlib.suppress(OSError):
            cast(IO[str], self._process.stdin).close()

    def wait(self) -> None:
        self._process.wait()


class _ThreadWorker:
    """This process as one of the workers: a thread compiles the names and answers through a pipe.

    It needs no interpreter started and nothing imported, and what it compiles
    is in this process already, with no cache load afterwards.
    """

    def __init__(self) -> None:
        read, write = os.pipe()
        self.output = os.fdopen(read, "r")
        self._answers = os.fdopen(write, "w")
        self._names: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name="ckik-precompile", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        with self._answers:
            for name in iter(self._names.get, None):
                print(json.dumps(_answer(name)), file=self._answers, flush=True)

    def send(self, name: str) -> bool:
        self._names.put(name)
        return True

    def close(self) -> None:
        self._names.put(None)

    def wait(self) -> None:
        self._thread.join()
        self.output.close()


def _compile_in_processes(groups: Sequence[Group], workers: int) -> dict[str, float]:
    """Compile ``groups`` of names in ``workers`` processes at once; the seconds each kernel took.

    This process is the first worker (:class:`_ThreadWorker`); the others are
    fresh interpreters, ``python -m ckik_qp.compiled.precompile --serve``,
    started with this process's ``sys.path``. Unlike ``multiprocessing``'s spawn,
    they do not import this process's main module, so a script that compiles
    without an ``if __name__ == "__main__":`` guard (or code read from standard
    input) works. A worker gets one name at a time: the next of its group, else
    the first of the next group (:func:`schedule`), so the workers stay busy to
    the end however wrong the estimates were. A name that failed, or whose worker
    died, is missing from the result; the caller compiles it in this process's
    main thread (where its error is raised).
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([p for p in sys.path if p] + [env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    pending = [list(g.names) for g in groups if g.names]
    count = min(workers, len(pending))
    pool: list[_Worker] = [_ThreadWorker(), *(_ProcessWorker(env) for _ in range(count - 1))]
    current: dict[int, list[str]] = {}  # worker index -> the rest of its group
    measured: dict[str, float] = {}
    with selectors.DefaultSelector() as selector:
        for i, worker in enumerate(pool):
            selector.register(worker.output, selectors.EVENT_READ, i)
            _hand_out(pool, i, current, pending)
        while selector.get_map():
            for key, _ in selector.select():
                i = key.data
                line = pool[i].output.readline()
                if not line:  # the worker ended: done, or died
                    selector.unregister(key.fileobj)
                    pool[i].close()
                    if current.get(i):
                        pending.insert(0, current.pop(i))  # the rest of its group, to another worker
                    continue
                with contextlib.suppress(ValueError, TypeError, AttributeError):
                    measured.update({str(k): float(v) for k, v in json.loads(line).items() if k != "failed"})
                _hand_out(pool, i, current, pending)
    for worker in pool:
        worker.wait()
    return measured


def _hand_out(pool: Sequence[_Worker], i: int, current: dict[int, list[str]], pending: list[list[str]]) -> None:
    """Give worker ``i`` the next name of its group, else of the next pending group; else tell it to end."""
    if not current.get(i):
        if not pending:
            current.pop(i, None)
            pool[i].close()
            return
        current[i] = pending.pop(0)
    rest = current[i]
    name = rest.pop(0)
    if not pool[i].send(name):  # it died: the rest of its group goes to another worker (or this process)
        pending.insert(0, [name, *rest])
        current.pop(i, None)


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
    recorded = recorded_times()
    groups = schedule(remote, recorded) if remote else []
    processes = min(workers, len(groups)) if groups else 1
    if announce is not None:
        where = f"in {processes} processes" if processes > 1 else "in this process"
        names = ", ".join(short_name(k.name) for k in missing)
        seconds = [g.seconds for g in schedule(missing, recorded)]
        announce(
            f"ckik: compiling {len(missing)} kernel{'s' if len(missing) > 1 else ''} ({names}) {where}, "
            f"roughly {makespan(seconds, processes):.0f} s; later runs load them from the cache"
        )
    with collector_paused():
        return _compile_missing(remote, local, groups, processes, cached)


def _compile_missing(
    remote: list[Compilable], local: list[Compilable], groups: list[Group], processes: int, cached: tuple[str, ...]
) -> PrecompileReport:
    """:func:`precompile`'s compilation: ``remote`` in ``processes`` (by ``groups``), then ``local`` here."""
    t0 = time.perf_counter()
    measured: dict[str, float] = {}
    done: list[str] = []
    if remote:
        # This process and fresh interpreters: numba and LLVM state are never shared across a fork.
        measured = _compile_in_processes(groups, processes)
        done += [k.name for k in remote if k.name in measured]
        local += [k for k in remote if k.name not in measured]  # a failed worker: compile (and fail) here
        for k in remote:  # load what the other workers compiled (milliseconds; nothing for this one's)
            if k.name in measured:
                k.compile()
    for k in local:
        t1 = time.perf_counter()
        k.compile()
        measured[k.name] = time.perf_counter() - t1
        done.append(k.name)
    _record_times(measured)
    return PrecompileReport(tuple(done), cached, processes, time.perf_counter() - t0)


def _serve() -> None:
    """``python -m ckik_qp.compiled.precompile --serve``: compile each name read, answer in JSON (:func:`_answer`)."""
    gc.disable()  # this process only compiles, and ends when told (:func:`collector_paused`)
    for line in sys.stdin:
        name = line.strip()
        if name:
            print(json.dumps(_answer(name)), flush=True)


if __name__ == "__main__":
    _serve()
