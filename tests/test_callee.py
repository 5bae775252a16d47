"""Helpers compiled for their compiled callers make no machine code of their own (ckik_qp.compiled.callee)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ckik_qp.compiled import HAVE_NUMBA

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="callee compilation exists only with numba")


def _chain(x: float) -> float:
    """Rounding-sensitive arithmetic: a different operation order would change the bits."""
    return math.sqrt(x * 1.1 + 0.3) * math.sin(x) / 3.0 - x * x * 1e-3


KERNELS = """
import math
from ckik_qp.compiled import jit, jit_inline


@jit
def leaf(x):
    return math.sqrt(x * 1.1 + 0.3) * math.sin(x) / 3.0


@jit
def middle(x):
    return leaf(x) - x * x * 1e-3


@jit_inline
def inlined(x):
    return middle(x)


@jit
def kernel(values, out):
    for i in range(values.shape[0]):
        out[i] = inlined(values[i])
"""


def _fresh_kernels() -> dict:
    """The kernels above, new dispatchers each call; in a module with no source file, so never cached."""
    namespace: dict = {"__name__": "kernels_without_a_source_file"}
    exec(compile(KERNELS, "<test_callee kernels>", "exec"), namespace)
    return namespace


def _overload(dispatcher, *types):
    """The compile result of ``dispatcher`` for argument types given as numba type expressions."""
    from numba.core import types as nt

    return dispatcher.overloads[tuple(eval(t, {"float64": nt.float64}) for t in types)]


def test_a_helper_compiled_for_a_caller_has_no_machine_code_until_python_calls_it():
    from ckik_qp.compiled.callee import CalleeEntry, CalleeLibrary

    k = _fresh_kernels()
    values = np.linspace(0.1, 7.0, 50)
    out = np.empty_like(values)
    k["kernel"](values, out)
    for helper in (k["leaf"], k["middle"]):
        cres = _overload(helper, "float64")
        assert isinstance(cres.entry_point, CalleeEntry)
        assert isinstance(cres.library, CalleeLibrary) and not cres.library._materialized
        # Nor a Python wrapper: the IR holds the helper alone (as numba's own internal helpers are).
        assert cres.fndesc.llvm_cpython_wrapper_name not in cres.library.get_llvm_str()
    assert not isinstance(_overload(k["kernel"], "float64[::1]", "float64[::1]").entry_point, CalleeEntry)

    # Python calls the helper itself: it is compiled then, as numba compiles any function, and used from then on.
    assert k["middle"](2.5) == _chain(2.5)
    cres = _overload(k["middle"], "float64")
    assert not isinstance(cres.entry_point, CalleeEntry) and not isinstance(cres.library, CalleeLibrary)
    assert k["middle"](3.5) == _chain(3.5)
    assert k["kernel"](values, out) is None and np.array_equal(out, [_chain(v) for v in values])


def test_the_bits_do_not_depend_on_where_the_helper_was_optimised():
    k = _fresh_kernels()
    values = np.linspace(-3.0, 9.0, 201) ** 2 / 7.0
    out = np.empty_like(values)
    k["kernel"](values, out)  # the helpers optimised once, inside the kernel
    alone = np.array([k["middle"](v) for v in values])  # optimised on their own
    python = np.array([_chain(v) for v in values])
    assert np.array_equal(out, python) and np.array_equal(alone, python)


PLUGIN = {
    "calleepkg/__init__.py": "",
    "calleepkg/helper.py": (
        "import math\nfrom ckik_qp.compiled import jit\n\n\n@jit\ndef scaled(x):\n    return math.sqrt(x) * 3.0\n"
    ),
    "calleepkg/kern.py": (
        "from ckik_qp.compiled import jit\nfrom calleepkg.helper import scaled\n\n\n"
        "@jit\ndef value(x):\n    return scaled(x) + 1.0\n"
    ),
}

SCRIPT = """
import json
from numba.core import event
from calleepkg import kern, helper
compiled = []
class Listener(event.Listener):
    def on_start(self, e):
        compiled.append(e.data["dispatcher"].py_func.__name__)
    def on_end(self, e):
        pass
with event.install_listener("numba:compile", Listener()):
    v = kern.value(4.0)
stats = kern.value.stats
print(json.dumps({"value": v, "hits": sum(stats.cache_hits.values()), "compiled": compiled}))
"""


def test_the_caller_is_cached_with_the_helper_inside_and_the_helper_is_not_cached_alone(tmp_path):
    for name, text in PLUGIN.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    cache = tmp_path / "cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}

    def run() -> dict:
        done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    first = run()
    assert first["value"] == 7.0 and first["hits"] == 0 and first["compiled"] == ["value", "scaled"]
    kernel_entries = list(cache.glob("calleepkg.kern-*/**/*.nbi"))
    helper_entries = list(cache.glob("calleepkg.helper-*/**/*.nbi"))
    assert kernel_entries and not helper_entries
    second = run()
    assert second == {"value": 7.0, "hits": 1, "compiled": []}


def test_callee_module_is_documented_in_the_api_pages():
    text = (Path(__file__).resolve().parent.parent / "docs" / "api").glob("*.md")
    assert any("ckik_qp.compiled.callee" in p.read_text() for p in text)
