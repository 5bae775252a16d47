"""Compiling ahead of use: parallel precompilation, the probe of the cache, constants typed once."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import solvers
from ckik_qp.compiled import precompile as pc
from ckik_qp.compiled.cache import cache_dir
from ckik_qp.compiled.jit import HAVE_NUMBA, jit
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.engine import LOOP, kernels_of
from ckik_qp.ik.lanes import LANES, defer_all

ROOT = Path(__file__).resolve().parent.parent


class FakeKernel:
    """A Compilable that records its compilations (no numba involved)."""

    def __init__(self, name: str, cached: bool = False) -> None:
        self.name = name
        self.cached = cached
        self.compiles = 0

    def is_cached(self) -> bool:
        return self.cached

    def compile(self) -> None:
        self.compiles += 1
        self.cached = True


def test_makespan_is_the_longest_lane_of_longest_first_scheduling() -> None:
    assert pc.makespan([10, 8, 6, 4], 2) == 14
    assert pc.makespan([10, 8, 6, 4], 1) == 28
    assert pc.makespan([3], 4) == 3
    assert pc.makespan([], 2) == 0


@pytest.mark.skipif(not HAVE_NUMBA, reason="without numba nothing is compiled")
def test_precompile_compiles_only_what_the_cache_lacks_and_announces_it(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    a, b, c = FakeKernel("m:a"), FakeKernel("m:b", cached=True), FakeKernel("m:c")
    lines: list[str] = []
    report = pc.precompile([a, b, c, a], workers=1, announce=lines.append)
    assert (a.compiles, b.compiles, c.compiles) == (1, 0, 1)
    assert report.compiled == ("m:a", "m:c") and report.cached == ("m:b",) and report.workers == 1
    assert len(lines) == 1
    assert "compiling 2 kernels (a, c) in this process, roughly 20 s" in lines[0]
    times = json.loads((tmp_path / pc.TIMES_FILE).read_text())
    assert set(times) == {"m:a", "m:c"}
    # The next estimate uses the recorded times; a warm cache announces nothing.
    assert pc.recorded_times()["m:a"] == times["m:a"]
    again = pc.precompile([a, b, c], workers=1, announce=lines.append)
    assert again.compiled == () and len(lines) == 1


@pytest.mark.parametrize("workers", [0, -1, 1.5, True, "2"])
def test_precompile_rejects_a_bad_worker_count(workers) -> None:
    with pytest.raises(InvalidInput, match=r"workers.*positive integer"):
        pc.precompile([], workers=workers)


def test_kernels_of_lists_the_loop_once_and_each_compiled_step() -> None:
    strategies = [solvers.create(n) for n in solvers.available()] * 2
    steps = {s.compiled_step().kernel.name for s in strategies if s.compiled_step() is not None}
    compiled = [s.compiled_step() for s in strategies]
    lane_kernels = {c.lanes.name if c.lanes is not None else defer_all.name for c in compiled if c is not None}
    assert defer_all.name in lane_kernels and len(lane_kernels) > 1  # own lane kernels, and the deferring one
    for lanes, expected in ((False, steps), (True, steps | lane_kernels | {LANES.name})):
        kernels = kernels_of(strategies, lanes=lanes)
        names = [k.name for k in kernels]
        assert names[0] == LOOP.name and len(names) == len(set(names))
        assert set(names[1:]) == expected  # the lanes kernels only when asked for
        assert all(isinstance(k, pc.Compilable) and pc.importable(k) for k in kernels)
    assert kernels_of([solvers.create({"name": "hqp", "backend": "osqp"})]) == []  # the Python loop only


def test_a_kernel_made_inside_a_function_is_not_importable() -> None:
    from ckik_qp.ik.compiled_step import step_kernel

    @step_kernel()
    def local_step(q, J, v, w, lower, upper, qd_max, dt, params, state, ws, qd, held):  # pragma: no cover
        return 1.0

    assert not pc.importable(local_step)
    assert pc.importable(solvers.create("drm").compiled_step().kernel)


def _add(a: float, k: int) -> float:
    return a + k


_add_jit = jit(_add)


def _twice(a: float) -> float:
    return _add_jit(a, 1) + _add_jit(a, 2) + _add_jit(a, 3)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba's specialisation on constants is what is tested")
def test_a_helper_called_with_different_constants_compiles_once(tmp_path: Path, monkeypatch) -> None:
    # Fresh dispatchers and an empty cache, so that the helper is really compiled.
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    cache_dir.cache_clear()
    try:
        helper = jit(_add)
        monkeypatch.setitem(globals(), "_add_jit", helper)  # what the caller's compiled code will call
        assert jit(_twice)(1.0) == 9.0
        assert len(helper.signatures) == 1  # not one per literal 1, 2, 3
    finally:
        cache_dir.cache_clear()


_PLUGIN = """
from ckik_qp.ik.compiled_step import step_kernel


@step_kernel()
def {name}(q, J, v, w, lower, upper, qd_max, dt, params, state, ws, qd, held):
    for i in range(q.shape[0]):
        qd[i] = {value}
        held[i] = False
    return 1.0
"""

_DRIVER = """
import json, sys
sys.path.insert(0, sys.argv[1])
from ckik_qp.compiled.precompile import precompile
import plugin_a, plugin_b
kernels = [plugin_a.step_a, plugin_b.step_b]
report = precompile(kernels, workers=2, announce=None)
print(json.dumps({"compiled": sorted(report.compiled), "workers": report.workers,
                  "cached_after": [k.is_cached() for k in kernels]}))
"""


@pytest.mark.skipif(not HAVE_NUMBA, reason="compiles in worker processes")
def test_precompile_compiles_in_worker_processes_and_later_processes_load_the_cache(tmp_path: Path) -> None:
    pkg = tmp_path / "src"
    pkg.mkdir()
    (pkg / "plugin_a.py").write_text(_PLUGIN.format(name="step_a", value=1.0))
    (pkg / "plugin_b.py").write_text(_PLUGIN.format(name="step_b", value=2.0))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}

    def run() -> dict:
        out = subprocess.run(
            [sys.executable, "-c", textwrap.dedent(_DRIVER), str(pkg)],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
            check=True,
        )
        return json.loads(out.stdout.strip().splitlines()[-1])

    first = run()
    assert first == {"compiled": ["plugin_a:step_a", "plugin_b:step_b"], "workers": 2, "cached_after": [True, True]}
    second = run()
    assert second == {"compiled": [], "workers": 0, "cached_after": [True, True]}


@pytest.mark.skipif(not HAVE_NUMBA, reason="compiles in worker processes")
@pytest.mark.parametrize("how", ["script", "stdin"])
def test_a_script_without_a_main_guard_compiles_in_workers(tmp_path: Path, how: str) -> None:
    """multiprocessing's spawn re-imports the parent's main module: such a script broke the pool."""
    pkg = tmp_path / "src"
    pkg.mkdir()
    (pkg / "plugin_a.py").write_text(_PLUGIN.format(name="step_a", value=1.0))
    (pkg / "plugin_b.py").write_text(_PLUGIN.format(name="step_b", value=2.0))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}
    driver = textwrap.dedent(_DRIVER)  # top-level code, no `if __name__ == "__main__":`
    if how == "script":
        script = tmp_path / "study.py"
        script.write_text(driver)
        command, stdin = [sys.executable, str(script), str(pkg)], None
    else:
        command, stdin = [sys.executable, "-", str(pkg)], driver
    out = subprocess.run(command, input=stdin, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report == {"compiled": ["plugin_a:step_a", "plugin_b:step_b"], "workers": 2, "cached_after": [True, True]}


def _shared(x: float) -> float:
    y = x
    for k in range(10):
        y = y * 0.5 + k * 0.25 - y * y * 1e-3 + (y - k) * 1e-2 + (y + k) * 2e-2 - (y * k) * 3e-2
    return y


_shared_jit = jit(_shared)


def _uses_shared_a(x: float) -> float:
    return _shared_jit(x) + 1.0


def _uses_shared_b(x: float) -> float:
    return _shared_jit(x) * 2.0


def _alone(x: float) -> float:
    return x - 3.0


class KernelOf(FakeKernel):
    def __init__(self, python) -> None:
        super().__init__(f"m:{python.__name__}")
        self.python = python


def test_kernels_sharing_helpers_compile_in_one_group_with_the_shared_part_counted_once() -> None:
    a, b, alone = KernelOf(_uses_shared_a), KernelOf(_uses_shared_b), KernelOf(_alone)
    groups = pc.schedule([alone, a, b], {})
    assert [g.names for g in groups] == [("m:_uses_shared_a", "m:_uses_shared_b"), ("m:_alone",)]
    size = {k: pc.reachable_bytecode(k.python) for k in (a, b)}
    unique = size[a] + size[b] - pc.reachable_bytecode(_shared)
    assert groups[0].seconds == pytest.approx(pc.SECONDS_PER_BYTECODE_BYTE * unique)
    # Recorded times are the estimates; a kernel without a Python function is a group of its own.
    timed = pc.schedule([alone, FakeKernel("m:x")], {"m:_alone": 50.0})
    assert [(g.names, g.seconds) for g in timed] == [(("m:_alone",), 50.0), (("m:x",), pc.UNTIMED_SECONDS)]


def test_reachable_bytecode_counts_the_function_and_each_compiled_helper_once() -> None:
    own, helper = len(_twice.__code__.co_code), len(_add.__code__.co_code)
    assert pc.reachable_bytecode(_add) == helper
    assert pc.reachable_bytecode(_twice) == own + helper  # _add_jit is named three times, counted once


def test_an_estimate_is_the_recorded_time_else_the_bytecode_else_the_untimed_default() -> None:
    assert pc.estimate_seconds(LOOP, {LOOP.name: 3.25}) == 3.25
    from_bytecode = pc.SECONDS_PER_BYTECODE_BYTE * pc.reachable_bytecode(LOOP.python)
    assert pc.estimate_seconds(LOOP, {}) == pytest.approx(from_bytecode)
    assert pc.estimate_seconds(FakeKernel("m:a"), {}) == pc.UNTIMED_SECONDS


_FAKES = """
import gc
import os
from pathlib import Path


class Fake:
    python = None

    def __init__(self, name, fail=False):
        self.name, self.key, self.fail = f"fakes:{name}", name, fail

    def _file(self):
        return Path(os.environ["FAKE_OUT"]) / self.key

    def is_cached(self):
        return self._file().exists()

    def compile(self):
        if self.fail:
            raise RuntimeError(f"{self.key} cannot compile")
        if not self.is_cached():
            self._file().write_text(f"{os.getpid()} {int(gc.isenabled())}")


a, b, c, d, bad = Fake("a"), Fake("b"), Fake("c"), Fake("d"), Fake("bad", fail=True)
"""


@pytest.fixture
def fakes(tmp_path: Path, monkeypatch):
    """Importable fake kernels that write ``FAKE_OUT/<name>`` (the compiling process's pid) when compiled."""
    (tmp_path / "fakes.py").write_text(_FAKES)
    (tmp_path / "out").mkdir()
    monkeypatch.setenv("FAKE_OUT", str(tmp_path / "out"))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("fakes", None)
    import fakes as module

    yield module
    sys.modules.pop("fakes", None)


def _compiled_by(fakes, *names: str) -> set[int]:
    """The pids of the processes that compiled ``names``."""
    return {int((Path(os.environ["FAKE_OUT"]) / n).read_text().split()[0]) for n in names}


def _collector_was_on(fakes, *names: str) -> set[bool]:
    """Whether Python's garbage collector was enabled while each of ``names`` compiled."""
    return {(Path(os.environ["FAKE_OUT"]) / n).read_text().split()[1] == "1" for n in names}


@pytest.mark.skipif(not HAVE_NUMBA, reason="without numba nothing is compiled")
def test_this_process_and_a_fresh_one_each_take_the_next_kernel_when_free(fakes) -> None:
    kernels = [fakes.a, fakes.b, fakes.c, fakes.d]
    report = pc.precompile(kernels, workers=2, announce=None)
    assert sorted(report.compiled) == sorted(k.name for k in kernels) and report.workers == 2
    pids = _compiled_by(fakes, "a", "b", "c", "d")
    assert len(pids) == 2 and os.getpid() in pids  # this process is one of the two
    assert _collector_was_on(fakes, "a", "b", "c", "d") == {False} and gc.isenabled()  # paused, then restored


@pytest.mark.skipif(not HAVE_NUMBA, reason="without numba nothing is compiled")
def test_a_kernel_that_fails_in_a_worker_raises_here_and_the_others_are_kept(fakes) -> None:
    with pytest.raises(RuntimeError, match="bad cannot compile"):
        pc.precompile([fakes.bad, fakes.a, fakes.b, fakes.c], workers=2, announce=None)
    assert all(k.is_cached() for k in (fakes.a, fakes.b, fakes.c))  # the others compiled, and kept


def test_the_collector_pause_restores_what_it_found() -> None:
    assert gc.isenabled()
    with pc.collector_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with pc.collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # it was off before: it stays off
    finally:
        gc.enable()


@pytest.mark.skipif(not HAVE_NUMBA, reason="without numba nothing is compiled")
def test_a_kernel_compiled_here_alone_compiles_with_the_collector_paused(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    seen: list[bool] = []

    class Probe(FakeKernel):
        def compile(self) -> None:
            seen.append(gc.isenabled())
            super().compile()

    pc.precompile([Probe("m:p")], workers=1, announce=None)
    assert seen == [False] and gc.isenabled()
