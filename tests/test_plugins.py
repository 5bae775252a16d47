"""Strategies outside the packages: ``module:Class`` names and the ``ckik_qp.strategies`` entry points,
through the Python API, ``ckik run``, ``ckik sweep`` (batched, compiled) and ``ckik track``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import solvers
from ckik_qp import InvalidInput, UnknownName
from ckik_qp.ik.registry import ENTRY_POINT_GROUP, StrategyRegistry, entry_point_names
from experiments.cli import main
from experiments.sweeps.store import load_trials

ROOT = Path(__file__).resolve().parent.parent
PLUGIN_DIR = ROOT / "examples" / "custom_strategy"
PLUGIN = "my_strategies:DampedJacobianTranspose"


@pytest.fixture
def plugin_path(monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))


@pytest.fixture
def entry_point(tmp_path, monkeypatch, plugin_path):
    """A distribution on ``sys.path`` that declares the example plugin as entry point ``jt``."""
    dist = tmp_path / "ckik_jt_example-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ckik-jt-example\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\njt = {PLUGIN}\n")
    monkeypatch.syspath_prepend(str(tmp_path))


def test_module_class_resolves_and_registers_under_the_class_name(plugin_path):
    registry = StrategyRegistry()
    cls = registry.get(PLUGIN)
    assert cls.name == "jt" and registry.get("jt") is cls
    assert "jt" not in registry.names() and "jt" in registry.known()


def test_an_entry_point_resolves_by_its_name(entry_point):
    assert "jt" in entry_point_names()
    registry = StrategyRegistry()
    strategy = registry.create({"name": "jt", "damping": 1e-3})
    assert strategy.name == "jt" and strategy.damping == 1e-3 and strategy.compiled_step() is not None


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("no_such_module_xyz:Thing", r"^strategy: got 'no_such_module_xyz:Thing', expected an importable module"),
        ("my_strategies:Nope", r"^strategy: got 'my_strategies:Nope', expected a class defined in module"),
        ("my_strategies:val", r"^strategy: got .my_strategies:val., expected a subclass of ckik_qp.Strategy"),
        (":Thing", r"^strategy: got ':Thing', expected 'module:Class' with both parts non-empty"),
    ],
)
def test_bad_plugin_names_raise_one_clear_error(plugin_path, spec, match):
    with pytest.raises(InvalidInput, match=match):
        StrategyRegistry().get(spec)


def test_an_unknown_plain_name_lists_the_valid_ones():
    with pytest.raises(UnknownName, match=r"^strategy: got 'jtx', expected one of 'crmrc', 'drm'"):
        solvers.create("jtx")


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


CASES = """
robot: paper
settings: {max_iterations: 200}
strategies: [crmrc, {name: "my_strategies:DampedJacobianTranspose", damping: 1.0e-4}]
cases:
  - name: a
    start: [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]
    target: {configuration: [41.8520, -1.0461, 1.5276, -1.3863, 2.0940, -1.5534]}
"""


def test_ckik_run_with_a_plugin(plugin_path, tmp_path, capsys):
    assert main(["run", str(_write(tmp_path / "cases.yaml", CASES)), "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert [r["strategy"] for r in records] == ["crmrc", "jt"]
    assert records[1]["parameters"] == {"damping": 1e-4, "scaling": True} and records[1]["iterations"] > 0


SWEEP = """
name: plugin
robot: {preset: paper}
settings: {max_iterations: 300}
strategies: [crmrc, {name: "my_strategies:DampedJacobianTranspose", label: jt}]
sampler: {kind: uniform}
seed: 3
trials: 6
"""


def test_ckik_sweep_with_a_plugin_runs_batched_and_compiled(plugin_path, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["sweep", str(_write(tmp_path / "sweep.yaml", SWEEP)), "--out", str(out), "--workers", "0"]) == 0
    df = load_trials(out)
    jt = df[df["strategy"] == "jt"]
    assert len(jt) == 6 and (jt["failure"] != "error").all() and set(jt["strategy_name"]) == {PLUGIN}
    # the same rows as the single-trial loop engine
    loop_out = tmp_path / "loop"
    sweep = str(tmp_path / "sweep.yaml")
    assert main(["sweep", sweep, "--out", str(loop_out), "--workers", "0", "--engine", "loop"]) == 0
    cols = ["key", "converged", "iterations", "position_error", "orientation_error", "limit_violations"]
    a = df[cols].sort_values("key").reset_index(drop=True)
    b = load_trials(loop_out)[cols].sort_values("key").reset_index(drop=True)
    assert a.equals(b)


def test_ckik_track_with_a_plugin(plugin_path, tmp_path, capsys):
    config = ROOT / "experiments" / "configs" / "track_paper.yaml"
    code = main(["track", str(config), "--strategy", PLUGIN, "--json"])
    assert code == 0
    records = json.loads(capsys.readouterr().out)
    assert records and {r["strategy"] for r in records} == {"jt"}


def test_sweep_workers_import_the_plugin_from_pythonpath(tmp_path, monkeypatch):
    """Worker processes resolve ``module:Class`` themselves (PYTHONPATH reaches them; sys.path does not)."""
    import subprocess

    config = _write(tmp_path / "sweep.yaml", SWEEP.replace("trials: 6", "trials: 4"))
    env = {"PYTHONPATH": f"{PLUGIN_DIR}:{ROOT}", "PATH": "/usr/bin:/bin"}
    cmd = [
        sys.executable,
        "-m",
        "experiments.cli",
        "sweep",
        str(config),
        "--out",
        str(tmp_path / "o"),
        "--workers",
        "2",
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    df = load_trials(tmp_path / "o")
    assert len(df) == 8 and (df["failure"] != "error").all()


def test_registering_a_name_again_lists_it_once() -> None:
    from ckik_qp.ik.registry import StrategyRegistry

    registry = StrategyRegistry()
    registry.register(solvers.DRM)
    registry.register(solvers.DRM)
    assert registry.names() == ["drm"]
