"""The batched sweep engine stores the rows of the trial-by-trial engine."""

from __future__ import annotations

import dataclasses

import pytest

import solvers
from experiments.config.sweep import parse_sweep
from experiments.config.yamlio import parse_yaml
from experiments.sweeps.engine import run_batch, run_chunk
from experiments.sweeps.runner import plan

CONFIG = """
name: engines
robot: {preset: paper}
settings: {max_iterations: 400}
strategies: [crmrc, drm, {name: drm, priority: always, label: drm-always}]
grid: {settings.theta_boundary: [limit, reflect]}
sampler: {kind: near_limit, count: [1, 2], spread: {length: 3.0, angle: 0.1}}
seed: 5
trials: 12
"""

TIMING = {"wall_time_s", "time_per_iteration_us"}


def _rows(rows):
    return {r.key: {k: v for k, v in dataclasses.asdict(r).items() if k not in TIMING} for r in rows}


@pytest.mark.parametrize("extra", ["", "hqp"])
def test_batch_engine_rows_equal_loop_engine_rows(extra):
    text = CONFIG
    if extra:
        if extra not in solvers.available():
            pytest.fail(f"{extra} is not registered")
        text = text.replace("strategies: [crmrc, drm,", f"strategies: [{extra}, crmrc, drm,").replace(
            "trials: 12", "trials: 3"
        )
    jobs = plan(parse_sweep(parse_yaml(text), "engines.yaml"), chunk_size=6)
    assert jobs
    for job in jobs:
        a, b = _rows(run_batch(job)), _rows(run_chunk(job))
        assert a == b


def test_a_batch_engine_exception_is_reported_never_rerun(monkeypatch):
    """An exception of the batch engine itself makes every trial of the chunk an error row naming it, with a
    warning; nothing is rerun on the loop engine."""
    import experiments.sweeps.engine as engine

    job = plan(parse_sweep(parse_yaml(CONFIG), "engines.yaml"), chunk_size=6)[0]

    def broken(*args, **kwargs):
        raise RuntimeError("engine bug")

    def no_loop(job):
        raise AssertionError("the chunk must not be rerun on the loop engine")

    monkeypatch.setattr(engine, "solve_batch", broken)
    monkeypatch.setattr(engine, "run_chunk", no_loop)
    with pytest.warns(RuntimeWarning, match=r"batch engine: RuntimeError: engine bug; \d+ trials stored as errors"):
        rows = engine.run_batch(job)
    assert len(rows) == len(job.trials) > 0
    assert all(r.failure == "error" and r.status == "batch engine: RuntimeError: engine bug" for r in rows)
