"""The scripts in ``examples/``: each has a docstring and runs from another folder with the output it promises.

Every ``examples/*.py`` is found automatically (a new example is tested without
editing this file) and run as a subprocess, with the current directory in a
temporary folder, ``--out`` in another, and small sizes where the script offers
an option for them. The scripts import the checkout's packages (the repository
root is put first on ``PYTHONPATH``), and they share the compiled-code cache
with this process, so once the kernels are compiled each run takes seconds.
"""

from __future__ import annotations

import ast
import csv
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import solvers

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
#: Generous: the first run after an edit of the kernels compiles them (about a minute on two cores).
TIMEOUT_S = 600

#: Options that keep a script small; scripts not named here run with their defaults.
SMALL = {
    "batched_pairs.py": ["--pairs", "200"],
    "custom_strategy.py": ["--pairs", "20"],
    "sweep_to_pandas.py": ["--trials", "10"],
    "teleoperation.py": ["--seconds", "1", "--strategy", "hqp"],
}


def _row(stdout: str, *cells: str) -> str:
    """The first output line whose whitespace-separated cells start with ``cells``."""
    for line in stdout.splitlines():
        if line.split()[: len(cells)] == list(cells):
            return line
    raise AssertionError(f"no line starting with {' '.join(cells)!r} in:\n{stdout}")


def _rate(line: str) -> float:
    """The percentage printed as ``(97.5 %)`` in a line."""
    m = re.search(r"\(\s*([\d.]+) %\)", line)
    assert m is not None, line
    return float(m.group(1))


def check_quick_start(stdout: str, out: Path) -> None:
    # Table III as the README and tests/test_table3.py state it: DRM converges on both cases, CRMRC on neither.
    assert "4808" in _row(stdout, "#1", "drm", "yes")
    assert "189" in _row(stdout, "#2", "drm", "yes")
    assert "10000" in _row(stdout, "#1", "crmrc", "no")
    records = json.loads((out / "quick_start.json").read_text())
    assert {(r["case"], r["strategy"]) for r in records} >= {("#1", "drm"), ("#2", "crmrc")}


def check_custom_robot_yaml(stdout: str, out: Path) -> None:
    assert "robot 'long_reach': 3 segments, 8 variables" in stdout
    _row(stdout, "drm", "converged=True")
    _row(stdout, "hqp", "converged=True")
    data = json.loads((out / "custom_robot_yaml.json").read_text())
    assert data["robot"]["name"] == "long_reach" and len(data["records"]) == 5  # the five strategies it names


def check_custom_robot_python(stdout: str, out: Path) -> None:
    _row(stdout, "limit", "drm", "no")  # the straight first segment blocks DRM at theta1 = 0 ...
    assert _row(stdout, "reflect", "drm", "yes").split()[-1] == "1"  # ... and one reflection frees it
    data = json.loads((out / "custom_robot_python.json").read_text())
    assert len(data["records"]) == 2 * len(solvers.available())  # both boundaries x every registered strategy


def check_batched_pairs(stdout: str, out: Path) -> None:
    assert stdout.startswith("200 pairs")
    for name in ("crmrc", "drm"):
        assert _rate(_row(stdout, name)) > 90.0
    with (out / "batched_pairs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["strategy"] for r in rows] == ["crmrc", "drm"]
    assert all(int(r["pairs"]) == 200 and float(r["us_per_iter"]) > 0 for r in rows)


def check_sweep_to_pandas(stdout: str, out: Path) -> None:
    assert "60 rows computed" in stdout  # 10 pairs x 2 theta_boundary x 3 strategies
    for name in ("crmrc", "drm", "hqp"):
        assert re.search(rf"^{name}\s+limit\s+10\s", stdout, re.MULTILINE), stdout
    png = out / "sweep_to_pandas" / "comparison.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert (out / "sweep_to_pandas" / "sweep.sqlite").is_file()


def check_custom_strategy(stdout: str, out: Path) -> None:
    assert f"strategies: {', '.join(solvers.available())}, jt" in stdout
    assert _rate(_row(stdout, "drm")) > 90.0
    _row(stdout, "jt")
    with (out / "custom_strategy.csv").open() as f:
        names = [r["strategy"] for r in csv.DictReader(f)]
    assert names == [*solvers.available(), "jt"]


def check_teleoperation(stdout: str, out: Path) -> None:
    assert "hqp: 1000 periods of 1 ms" in stdout
    m = re.search(r"tip error: max ([\d.]+) mm", stdout)
    assert m is not None and float(m.group(1)) < 0.1, stdout  # the operator is followed within 0.1 mm
    assert "same configurations as ckik_qp.track: True" in stdout


#: What each known example must print or write; any other example must exit 0 and print something.
CHECKS: dict[str, Callable[[str, Path], None]] = {
    "quick_start.py": check_quick_start,
    "custom_robot_yaml.py": check_custom_robot_yaml,
    "custom_robot_python.py": check_custom_robot_python,
    "batched_pairs.py": check_batched_pairs,
    "sweep_to_pandas.py": check_sweep_to_pandas,
    "custom_strategy.py": check_custom_strategy,
    "teleoperation.py": check_teleoperation,
}


def test_there_are_at_least_six_examples_and_every_check_has_its_script() -> None:
    assert len(EXAMPLES) >= 6, EXAMPLES
    assert set(CHECKS) <= {p.name for p in EXAMPLES}


def test_the_examples_readme_lists_every_example() -> None:
    readme = (ROOT / "examples" / "README.md").read_text()
    missing = [p.name for p in EXAMPLES if p.name not in readme]
    assert not missing, f"examples/README.md does not list {missing}"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_has_a_docstring_saying_how_to_run_it(path: Path) -> None:
    doc = ast.get_docstring(ast.parse(path.read_text(), str(path)))
    assert doc, f"{path.name} has no module docstring"
    assert f"examples/{path.name}" in doc, f"the docstring of {path.name} does not say how to run it"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs_from_another_folder(path: Path, tmp_path: Path) -> None:
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    command = [sys.executable, str(path), *SMALL.get(path.name, [])]
    takes_out = "--out" in path.read_text()
    if takes_out:
        command += ["--out", str(out)]
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    proc = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 0, f"{path.name} exited with {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    assert proc.stdout.strip(), f"{path.name} printed nothing"
    check = CHECKS.get(path.name)
    if check is not None:
        check(proc.stdout, out)
    if takes_out:
        assert not any(cwd.iterdir()), f"{path.name} wrote into the current folder despite --out"
