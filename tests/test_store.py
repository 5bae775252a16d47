"""The SQLite store: exact round trip, the documented columns, transactions, sweep identity."""

from __future__ import annotations

import math
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from ckik_qp import InvalidInput
from experiments.sweeps.store import COLUMNS, Store, TrialRow, load_sweeps, load_trials

#: The contract of docs/sweeps.md (the plot command reads these names).
CONTRACT = [
    "key",
    "sweep",
    "trial",
    "grid_point",
    "strategy",
    "strategy_name",
    "parameters",
    "robot",
    "sampler",
    "seed",
    "start",
    "target_position",
    "target_rotation",
    "target_configuration",
    "converged",
    "iterations",
    "position_error",
    "orientation_error",
    "divergence",
    "limit_violations",
    "max_limit_violation",
    "failure",
    "status",
    "final_configuration",
    "wall_time_s",
    "time_per_iteration_us",
]


def make_row(trial: int = 0, label: str = "drm", *, sweep: str = "s", grid_point: int = 0, **kw) -> TrialRow:
    rng = np.random.default_rng(trial)
    base = {
        "key": f"{sweep}/{trial}/{grid_point}/{label}",
        "sweep": sweep,
        "trial": trial,
        "grid_point": grid_point,
        "strategy": label,
        "strategy_name": label,
        "parameters": {"damping": 1e-6, "scaling": True},
        "settings": {"dt": 1e-3, "twist": "saturated"},
        "grid": {"strategy.damping": 1e-6},
        "robot": "paper",
        "sampler": "uniform",
        "seed": 3,
        "pair": None,
        "start": rng.uniform(size=6).tolist(),
        "target_position": rng.uniform(size=3).tolist(),
        "target_rotation": np.eye(3).tolist(),
        "target_configuration": rng.uniform(size=6).tolist(),
        "converged": True,
        "iterations": 123,
        "position_error": float(rng.uniform()) / 3,
        "orientation_error": 1e-17,
        "divergence": 0.0,
        "limit_violations": 0,
        "max_limit_violation": 0.0,
        "failure": None,
        "status": "ok",
        "final_configuration": rng.uniform(size=6).tolist(),
        "wall_time_s": 0.01,
        "time_per_iteration_us": 81.3,
    }
    base.update(kw)
    return TrialRow(**base)


def test_round_trip_is_exact_and_has_the_documented_columns(tmp_path):
    rows = [
        make_row(0),
        make_row(1, pair="#1", target_configuration=None),
        make_row(
            2,
            converged=False,
            failure="error",
            status="RuntimeError: boom",
            position_error=math.nan,
            orientation_error=math.nan,
            divergence=math.nan,
            final_configuration=None,
            time_per_iteration_us=math.nan,
        ),
    ]
    with Store(tmp_path) as store:
        store.register_sweep("s", "fp", {"grid": [{"key": "strategy.damping", "values": [1e-6]}]}, [])
        assert store.write(rows) == 3
    df = load_trials(tmp_path)
    assert set(CONTRACT) <= set(df.columns) and set(COLUMNS) <= set(df.columns)
    assert "damping" in df.columns  # one column per grid key, named by its last component
    assert df["converged"].dtype == bool and df["iterations"].dtype == np.int64
    assert df["key"].is_unique
    for want, got in zip(rows, df.to_dict("records"), strict=True):
        for c in COLUMNS:
            a, b = getattr(want, c), got[c]
            if isinstance(a, float) and math.isnan(a):
                assert math.isnan(b), c
            else:
                assert a == b and type(a) is type(b), (c, a, b)
        assert got["damping"] == 1e-6
    assert df.loc[2, "failure"] == "error" and df.loc[0, "failure"] is None
    assert df.loc[1, "target_configuration"] is None and df.loc[1, "pair"] == "#1"


def test_grid_columns_are_none_where_the_key_does_not_apply(tmp_path):
    info = {"grid": [{"key": "strategy.backend", "values": ["osqp", "proxqp"]}]}
    with Store(tmp_path) as store:
        store.register_sweep("s", "fp", info, [])
        store.write([make_row(0, "hqp", grid={"strategy.backend": "osqp"}), make_row(0, "drm", grid={}, grid_point=0)])
    df = load_trials(tmp_path)
    assert df.set_index("strategy")["backend"].to_dict() == {"drm": None, "hqp": "osqp"}


def test_a_frame_of_some_columns_holds_the_same_values_as_the_whole_frame(tmp_path):
    info = {"grid": [{"key": "strategy.backend", "values": ["osqp", "proxqp"]}]}
    grid = [{"strategy.backend": "osqp"}, {"strategy.backend": "x"}]
    rows = [make_row(t, s, grid_point=i, grid=grid[i]) for t in range(3) for s in ("hqp", "sns") for i in (0, 1)]
    with Store(tmp_path) as store:
        store.register_sweep("s", "fp", info, [])
        store.write(rows)
        lean = store.frame(columns=("strategy", "converged", "parameters"))
        whole = store.frame()
        with pytest.raises(InvalidInput, match=r"columns: got \['nope'\], expected names of stored columns: key, "):
            store.frame(columns=("strategy", "nope"))
    assert list(lean.columns) == ["strategy", "parameters", "grid", "converged", "backend"] and len(lean) == 12
    order = ["strategy", "backend", "converged"]
    a = lean.sort_values(order).reset_index(drop=True)
    b = whole[lean.columns].sort_values(order).reset_index(drop=True)
    assert a.to_dict("records") == b.to_dict("records")


def test_duplicate_keys_are_ignored_and_a_failing_batch_writes_nothing(tmp_path):
    with Store(tmp_path) as store:
        assert store.write([make_row(0), make_row(1)]) == 2
        assert store.write([make_row(1), make_row(2)]) == 1  # key 1 already there
        bad = make_row(4, parameters={"damping": math.nan})  # not representable in JSON
        with pytest.raises(ValueError):
            store.write([make_row(3), bad])
        assert store.count() == 3 and store.done_keys("s") == {"s/0/0/drm", "s/1/0/drm", "s/2/0/drm"}


def test_sweep_identity_is_checked(tmp_path):
    with Store(tmp_path) as store:
        store.register_sweep("s", "fp1", {}, [("drm", "drm", {"damping": 1e-6})])
        store.register_sweep("s", "fp1", {}, [("drm", "drm", {"damping": 1e-6}), ("crmrc", "crmrc", {})])
        with pytest.raises(InvalidInput, match=r"^--out .*: got 's', expected a sweep name not used in this folder"):
            store.register_sweep("s", "fp2", {}, [])
        with pytest.raises(InvalidInput, match=r"^strategies\[drm\]: got .*, expected the name and parameters"):
            store.register_sweep("s", "fp1", {}, [("drm", "drm", {"damping": 1e-3})])
        store.register_sweep("other", "fp2", {}, [("drm", "drm", {})])
    sweeps = load_sweeps(tmp_path)
    assert [s.name for s in sweeps] == ["s", "other"]
    assert sweeps[0].strategies == ("drm", "crmrc")


def test_missing_database_is_an_input_error(tmp_path):
    with pytest.raises(InvalidInput, match=r"^DIR: got '.*nothing', expected a folder holding sweep\.sqlite"):
        load_trials(tmp_path / "nothing")
    (tmp_path / "sweep.sqlite").write_bytes(b"")
    sqlite3.connect(tmp_path / "sweep.sqlite").execute("CREATE TABLE x (a)").connection.commit()
    with pytest.raises(InvalidInput, match=r"has no ckik schema"):
        load_trials(tmp_path)


WRITER = """
import sys, time
sys.path.insert(0, {root!r})
from tests.test_store import make_row
from experiments.sweeps.store import Store
store = Store({out!r})
store.register_sweep("s", "fp", {{}}, [])
for batch in range(10_000):
    store.write([make_row(batch * 7 + i) for i in range(7)])
    print(batch, flush=True)
"""


def test_a_killed_writer_leaves_only_whole_transactions(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = textwrap.dedent(WRITER.format(root=root, out=str(tmp_path)))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for _ in range(20):  # let it commit a few batches, then kill it in the middle of the next ones
        proc.stdout.readline()
    time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    df = load_trials(tmp_path)
    n = len(df)
    assert n >= 20 * 7 and n % 7 == 0  # every batch of 7 is either all there or not at all
    assert sorted(df["trial"]) == list(range(n))
    pd.testing.assert_frame_equal(df, load_trials(tmp_path / "sweep.sqlite"))


@pytest.mark.parametrize(
    "status",
    [
        "FutureCancelledError: run_batch-81c3 cancelled for reason: unknown",
        "CancelledError",
        "distributed.client.ClosedClientError: Client is closed",
        "CommClosedError: in <TCP (closed)>: Stream is closed",
    ],
)
def test_a_row_whose_trial_never_ran_is_not_a_result_and_is_refused(tmp_path, status):
    """The rule of docs/reliability.md, enforced by the store: infrastructure failures are never rows."""
    with Store(tmp_path) as store:
        good = make_row(0)
        lost = make_row(1, converged=False, failure="error", status=status)
        with pytest.raises(InvalidInput, match=r"^rows: got \['s/1/0/drm'\], expected rows of trials that ran"):
            store.write([good, lost])
        assert store.count() == 0  # nothing of the batch
        assert store.write([make_row(2, converged=False, failure="error", status="ValueError: the trial raised")]) == 1
