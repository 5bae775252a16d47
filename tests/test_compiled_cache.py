"""The compiled-code cache is keyed by every source a kernel can depend on (ckik_qp.compiled.cache)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ckik_qp.compiled import HAVE_NUMBA
from ckik_qp.compiled.cache import cache_dir, source_closure, source_key

ROOT = Path(__file__).resolve().parent.parent


def _names(paths: list[Path]) -> set[str]:
    return {str(p.relative_to(ROOT)) for p in paths if ROOT in p.parents}


def test_a_strategy_module_depends_on_the_core_kernels_it_imports_and_not_on_other_strategies():
    closure = _names(source_closure("solvers.drm"))
    assert {"solvers/drm.py", "ckik_qp/linalg/kernels.py", "ckik_qp/ik/compiled_step.py"} <= closure
    assert "ckik_qp/compiled/jit.py" in closure and "solvers/__init__.py" not in closure
    assert "solvers/hqp.py" not in closure and "solvers/sns.py" not in closure
    hqp = _names(source_closure("solvers.hqp"))
    assert "ckik_qp/qp/activeset.py" in hqp  # the active-set solver its fused step calls


def test_each_kernel_module_has_its_own_cache_folder():
    a, b = cache_dir("solvers.drm"), cache_dir("solvers.crmrc")
    assert a is not None and b is not None and a != b
    assert Path(a).name == f"solvers.drm-{source_key('solvers.drm')}"


PLUGIN = {
    "plugpkg/__init__.py": "",
    "plugpkg/helper.py": (
        "from ckik_qp.compiled import jit\n\n\n@jit\ndef offset():\n    return OFFSET\n\n\nOFFSET = 1.0\n"
    ),
    "plugpkg/kern.py": (
        "from ckik_qp.compiled import jit\nfrom plugpkg.helper import offset\n\n\n"
        "@jit\ndef value(x):\n    return x + offset()\n"
    ),
}

SCRIPT = """
import json
from plugpkg import kern
v = kern.value(1.0)
stats = kern.value.stats
print(json.dumps({"value": v, "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}))
"""


@pytest.mark.skipif(not HAVE_NUMBA, reason="the cache exists only with numba (CKIK_NO_NUMBA runs plain Python)")
def test_editing_a_dependency_of_a_kernel_recompiles_it(tmp_path):
    """A kernel in a plugin calls a kernel of another module; editing only that other module must not reuse the
    first kernel's machine code (numba's own cache checks only the defining file)."""
    for rel, text in PLUGIN.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}", "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("CKIK_NO_NUMBA", None)

    def run() -> dict[str, float]:
        proc = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)

    first = run()
    assert first["value"] == 2.0 and first["misses"] == 1  # compiled
    again = run()
    assert again["value"] == 2.0 and again["hits"] == 1  # loaded from the cache
    helper = tmp_path / "plugpkg" / "helper.py"
    helper.write_text(helper.read_text().replace("OFFSET = 1.0", "OFFSET = 5.0"))
    edited = run()
    assert edited["value"] == 6.0 and edited["misses"] == 1  # recompiled: no stale machine code
    folders = sorted(p.name for p in (tmp_path / "cache").iterdir() if p.name.startswith("plugpkg.kern-"))
    assert len(folders) == 1  # the folder of the earlier sources was removed
