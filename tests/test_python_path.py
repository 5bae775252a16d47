"""Without numba (``CKIK_NO_NUMBA=1``) the kernels run as Python and give the same bits as compiled.

``x ** 2`` on a numpy float is ``pow(x, 2)`` of the C library, which may differ
from ``x * x`` (what numba computes) in the last bit; the kernels therefore
write squares as products. Found on Table III: CRMRC on #2 left the compiled
trajectory at iteration 1265 through the angle of ``log_so3_flat``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import solvers
from ckik_qp import LoopSettings, paper, solve
from ckik_qp.compiled.jit import HAVE_NUMBA
from ckik_qp.model import kernels as mk
from ckik_qp.model.rotations import exp_so3

from .problems import TABLE3, target_of

ROOT = Path(__file__).resolve().parents[1]
RUNS = [("crmrc", "#2", 1500), ("wln", "#1", 5000)]
_SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1])
import solvers
from ckik_qp import LoopSettings, paper, solve
from tests.problems import TABLE3, target_of
out = []
for name, case, iterations in json.loads(sys.argv[2]):
    start, goal = TABLE3[case]
    robot = paper()
    res = solve(robot, solvers.create(name, damping=1e-6), start, target_of(robot, goal),
                LoopSettings(max_iterations=iterations, damping=1e-6), record_trace=False)
    q = [x.hex() for x in res.configuration]
    out.append([res.iterations, res.position_error.hex(), res.orientation_error.hex(), q])
print(json.dumps(out))
"""


def _outcome(res) -> list:
    return [res.iterations, res.position_error.hex(), res.orientation_error.hex(), [x.hex() for x in res.configuration]]


@pytest.mark.skipif(not HAVE_NUMBA, reason="compares the compiled path with the Python one")
def test_the_python_path_gives_the_compiled_bits_on_table3():
    env = {**os.environ, "CKIK_NO_NUMBA": "1"}
    done = subprocess.run(
        [sys.executable, "-c", _SCRIPT, str(ROOT), json.dumps(RUNS)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    python = json.loads(done.stdout.strip().splitlines()[-1])
    robot = paper()
    compiled = []
    for name, case, iterations in RUNS:
        start, goal = TABLE3[case]
        res = solve(
            robot,
            solvers.create(name, damping=1e-6),
            start,
            target_of(robot, goal),
            LoopSettings(max_iterations=iterations, damping=1e-6),
            record_trace=False,
        )
        compiled.append(_outcome(res))
    assert python == compiled


@pytest.mark.skipif(not HAVE_NUMBA, reason="compares the compiled kernel with its Python function")
def test_the_rotation_log_kernel_gives_the_same_bits_compiled_and_as_python():
    rng = np.random.default_rng(3)
    r = np.zeros(3)
    for v in rng.normal(size=(5000, 3)) * rng.uniform(0, 3.1, (5000, 1)):
        R = np.ascontiguousarray(exp_so3(v)).ravel()
        a = mk.log_so3_flat(R, r)
        out = r.copy()
        b = mk.log_so3_flat.py_func(R, r)
        assert a.hex() == float(b).hex() and np.array_equal(out, r)
