"""The distribution: declared dependencies, extras with one-line errors, a fast CLI, ``--version``."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import ckik_qp
from ckik_qp.exceptions import MissingExtra
from ckik_qp.extras import EXTRAS, require
from experiments.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: Importable name -> distribution, where they differ.
DISTRIBUTION = {
    "yaml": "pyyaml",
    "distributed": "dask",
    "PIL": "pillow",
    "mpl_toolkits": "matplotlib",
    "material": "mkdocs-material",
}
STDLIB = set(sys.stdlib_module_names)
PROJECT = {"ckik_qp", "solvers", "experiments", "tests"}


def _requirement_names(reqs: list[str]) -> set[str]:
    return {re.split(r"[\[<>=!~ ;]", r, maxsplit=1)[0].lower() for r in reqs}


def _imported_packages() -> set[str]:
    found: set[str] = set()
    for package in ("ckik_qp", "solvers", "experiments"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    found.update(a.name.partition(".")[0] for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    found.add(node.module.partition(".")[0])
    return found - STDLIB - PROJECT - {"__future__"}


def test_every_imported_package_is_declared() -> None:
    project = PYPROJECT["project"]
    declared = _requirement_names(project["dependencies"])
    for extra in EXTRAS:
        declared |= _requirement_names(project["optional-dependencies"][extra])
    missing = {p for p in _imported_packages() if DISTRIBUTION.get(p, p).lower() not in declared}
    assert not missing, f"imported but not declared in pyproject.toml: {sorted(missing)}"


def test_the_extras_of_pyproject_are_those_of_ckik_qp_extras_and_dev_holds_them_all() -> None:
    optional = PYPROJECT["project"]["optional-dependencies"]
    for extra, packages in EXTRAS.items():
        names = {DISTRIBUTION.get(p, p) for p in packages}
        assert names <= _requirement_names(optional[extra]), extra
    assert f"ckik-qp[{','.join(EXTRAS)}]" in optional["dev"]
    core = _requirement_names(PYPROJECT["project"]["dependencies"])
    assert {"numpy", "qpsolvers", "osqp", "proxsuite", "cvxpy"} <= core  # the design card's packages
    assert not core & {"dask", "daqp", "quadprog", "clarabel", "matplotlib"}  # none of them on the default path


def test_a_missing_extra_is_one_error_naming_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    with pytest.raises(MissingExtra, match=r"figures need the package 'matplotlib'.*pip install 'ckik-qp\[plots\]'"):
        require("matplotlib", "plots", "figures")
    with pytest.raises(ValueError, match="does not install 'numpy'"):
        require("numpy", "plots", "figures")


def test_a_dask_sweep_without_the_extra_says_which_extra(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    config = ROOT / "experiments" / "configs" / "sweep_strategies_uniform.yaml"
    status = main(["sweep", str(config), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert err.splitlines() == [
        "ckik sweep: error: Dask sweeps (--scheduler) need the package 'distributed', which is not installed: "
        "pip install 'ckik-qp[dask]'"
    ]
    assert not (tmp_path / "out").exists()


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"ckik-qp {ckik_qp.__version__}"


HEAVY = (
    "numba",
    "numpy",
    "pandas",
    "pyarrow",
    "matplotlib",
    "dask",
    "scipy",
    "qpsolvers",
    "cvxpy",
    "pydantic",
    "plotly",
    "solvers",
)
_PROBE = """
import json, sys
from experiments.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(m for m in {heavy} if m in sys.modules)))
"""


def _commands() -> list[str]:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sorted(sub.choices)


@pytest.mark.parametrize("command", [None, *_commands()])
def test_help_imports_nothing_heavy(command: str | None) -> None:
    """``ckik --help`` and ``ckik CMD --help`` import none of the heavy packages (so they start fast)."""
    argv = ["--help"] if command is None else [command, "--help"]
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(heavy=HEAVY), *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_static_lists_of_the_cli_equal_their_sources() -> None:
    from ckik_qp.qp import BACKENDS
    from experiments.commands import bench, export, sweep, table
    from experiments.reports import sweep as report
    from experiments.sweeps import export as exporter
    from experiments.sweeps.engine import ENGINES

    assert tuple(BACKENDS) == bench.SUPPORTED_BACKENDS
    assert tuple(sorted(ENGINES)) == sweep.ENGINE_NAMES
    assert (table.FORMATS, table.DEFAULT_DIVERGENCE_MM) == (report.FORMATS, report.DEFAULT_DIVERGENCE_MM)
    assert export.FORMATS == exporter.FORMATS
