"""Kernels compiled without numba's runtime (``jit_noalloc``) leave no allocation alive, and give the same bits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ckik_qp.compiled import HAVE_NUMBA

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba's runtime exists only with numba")

ROOT = Path(__file__).resolve().parents[1]

#: Runs every registered compiled strategy in both engines (and steps that reach the ``eigh`` branch of
#: ``spd_solve``: no damping, straight segments), counting numba's allocations and frees around each run,
#: and a deliberately leaking ``jit_noalloc`` function, so that the count is shown to see a leak.
SCRIPT = """
import json, sys
import numpy as np
from numba.core.runtime import rtsys
import solvers
from ckik_qp import LoopSettings, Target
from ckik_qp.compiled import jit, jit_noalloc
from ckik_qp.ik.batch import solve_batch
from tests.problems import ROBOTS, random_configurations


@jit
def make(n):
    return np.ones(n)


@jit_noalloc
def keeps(values):  # keeps an array an allocating helper made: nothing frees it
    total = 0.0
    for i in range(values.shape[0]):
        total += make(3)[0] * values[i]
    return total


def live(run):
    before = rtsys.get_allocation_stats()
    run()
    after = rtsys.get_allocation_stats()
    return (after.alloc - before.alloc) - (after.free - before.free)


robot = ROBOTS["paper"]
starts = random_configurations(robot, 40, 5)
starts[::2, 2] = 0.0
targets = [Target.from_configuration(robot, g) for g in random_configurations(robot, 40, 6)]
settings = LoopSettings(max_iterations=60)
specs = [*solvers.available(), {"name": "crmrc", "damping": 0.0}, {"name": "drm", "damping": 0.0}]
solve_batch(robot, lambda: solvers.create("drm"), starts[:1], targets[:1], settings)  # starts the runtime
out = {}
for spec in specs:
    if solvers.create(spec).compiled_step() is None:
        continue
    for engine in ("loop", "lanes"):
        def run(spec=spec, engine=engine):
            solve_batch(robot, lambda: solvers.create(spec), starts, targets, settings, engine=engine)

        out[f"{json.dumps(spec)} {engine}"] = live(run)
out["leaking"] = live(lambda: keeps(np.ones(5)))
print(json.dumps(out))
"""


def test_no_compiled_strategy_leaves_an_allocation_alive():
    env = dict(os.environ, NUMBA_NRT_STATS="1", PYTHONPATH=os.pathsep.join([str(ROOT), *sys.path]))
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-3000:]
    live = json.loads(done.stdout.strip().splitlines()[-1])
    assert live.pop("leaking") == 5  # the count sees a leak: one array per call of make
    assert len(live) >= 2 * 6
    assert all(v == 0 for v in live.values()), {k: v for k, v in live.items() if v}


def test_a_function_that_makes_an_array_is_refused_at_compile_time():
    from numba.core.errors import TypingError

    from ckik_qp.compiled import jit_noalloc

    @jit_noalloc
    def makes(n):
        return np.zeros(n).sum()

    with pytest.raises(TypingError, match="Only accept returning of array passed into the function"):
        makes(3)
