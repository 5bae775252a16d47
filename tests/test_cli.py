"""The ``ckik`` command line, run in-process and as a console script."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ckik_qp import forward, paper
from experiments.cli import main

from .problems import TABLE3

CASEFILE = """
robot: paper
settings: {max_iterations: 300}
cases:
  - name: near
    start: [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]
    target: {configuration: [29.5, -1.0068, 1.3054, -1.3332, 2.0, -1.5215]}
"""


def test_fk_json_equals_model_and_accepts_negative_numbers(capsys):
    q = TABLE3["#1"][0]
    assert main(["fk", *map(str, q), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    pose = forward(paper(), q)
    np.testing.assert_allclose(out["position"], pose.position, atol=1e-12)
    np.testing.assert_allclose(out["rotation"], pose.rotation, atol=1e-12)
    assert main(["fk", "10", "-1e-3", "0", "-.5", "0.1", "-2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["position"], forward(paper(), [10, -1e-3, 0, -0.5, 0.1, -2]).position)


def test_fk_errors_are_one_line_exit_2(capsys):
    assert main(["fk", "1", "2", "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Q: got [1.0, 2.0], expected 6 values" in err
    assert main(["fk", "1", "2", "3", "4", "5", "6", "--robot", "nope"]) == 2
    assert "--robot: got 'nope'" in capsys.readouterr().err


def test_run_json_records(tmp_path, capsys):
    f = tmp_path / "cases.yaml"
    f.write_text(CASEFILE)
    assert main(["run", str(f), "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    import solvers

    assert {r["strategy"] for r in records} == set(solvers.available())
    keys = {
        "strategy",
        "case",
        "converged",
        "iterations",
        "position_error",
        "orientation_error",
        "configuration",
        "failure",
        "time_per_iteration_us",
    }
    for r in records:
        assert keys <= set(r) and r["case"] == "near"
        assert r["converged"] == (r["failure"] is None)
    assert main(["run", str(f), "--strategy", "drm", "--json"]) == 0
    assert [r["strategy"] for r in json.loads(capsys.readouterr().out)] == ["drm"]


def test_run_bad_file_prints_one_line(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text(CASEFILE.replace("max_iterations", "max_iteration"))
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "settings.max_iteration" in err[0]
    assert main(["run", str(tmp_path / "missing.yaml")]) == 2
    assert "expected an existing YAML file" in capsys.readouterr().err
    f.write_text(CASEFILE)
    assert main(["run", str(f), "--strategy", "hqpp"]) == 2
    assert "--strategy[0]: got 'hqpp'" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("ckik") is None, reason="console script not installed in this environment")
def test_console_script_reproduce():
    out = subprocess.run(["ckik", "reproduce", "--json"], capture_output=True, text=True, check=True).stdout
    records = json.loads(out)
    by = {(r["strategy"], r["case"]): r for r in records}
    for case in ("#1", "#2"):
        assert not by[("crmrc", case)]["converged"]
        assert by[("drm", case)]["converged"]


def test_module_entry_point():
    out = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "fk", "0", "0", "0", "0", "0", "0", "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    np.testing.assert_allclose(json.loads(out)["position"], [0, 0, 140])


def test_json_output_is_strict_json_with_non_finite_numbers_as_null(tmp_path, capsys):
    """A target at 1e308 makes the position error infinite; ``--json`` must not print ``Infinity``."""
    case = tmp_path / "far.yaml"
    case.write_text(
        "robot: paper\nsettings: {max_iterations: 5}\nstrategies: [drm]\ncases:\n  - name: far\n"
        "    start: [100, 0, 0.5, 0, 0.5, 0]\n"
        "    target: {position: [1e308, 0, 0], rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}\n"
    )
    assert main(["run", str(case), "--json"]) == 0
    out = capsys.readouterr().out
    assert "Infinity" not in out and "NaN" not in out

    def reject(token: str) -> None:
        raise ValueError(f"non-standard JSON token {token}")

    (record,) = json.loads(out, parse_constant=reject)
    assert record["position_error"] is None and record["converged"] is False
