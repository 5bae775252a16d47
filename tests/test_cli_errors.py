"""Every ``ckik`` command fed bad input prints one line naming what to fix and exits 2.

Each entry of :data:`BAD_INPUTS` is one bad input: a command line (built from the
fixture files below) and a regular expression the single error line must match;
the expression names the field or option, the bad value and what was expected.
The test runs ``experiments.cli.main`` in this process and fails on any
exception (a "crash"), on an exit status other than 2, on more than one line of
output on stderr, or on a message without the expected text. A few entries also
run as a real ``python -m experiments.cli`` process, to show that the console
entry point prints no traceback either.

Count them with ``python -m pytest tests/test_cli_errors.py -q`` (one test per
entry, plus the subprocess ones).
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.config.sweep import load_sweep
from experiments.sweeps.runner import run_sweep

ROOT = Path(__file__).resolve().parents[1]
START = "[29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]"

CASEFILE = f"""
robot: paper
settings: {{max_iterations: 30}}
strategies: [drm]
cases:
  - name: near
    start: {START}
    target: {{configuration: [29.5, -1.0068, 1.3054, -1.3332, 2.0, -1.5215]}}
"""

SWEEP = """
name: tiny
robot: paper
settings: {max_iterations: 20}
strategies: [drm, crmrc]
grid: {strategy.damping: [1.0e-6, 1.0e-3]}
sampler: {kind: uniform}
seed: 3
trials: 2
"""

TRACK = f"""
robot: paper
strategies: [drm]
paths:
  - name: up
    start: {START}
    path: {{type: line, by: [0, 0, 1], speed: 10}}
"""


@dataclass(frozen=True)
class Files:
    """Paths of the fixture files (good ones, and the broken shapes every loader must refuse)."""

    root: Path
    case: str
    sweep: str
    track: str
    db: str
    missing: str
    folder: str
    binary: str
    empty: str
    listing: str
    scalar: str
    syntax: str
    duplicate: str
    deep: str
    bomb: str
    selfref: str
    a_file: str
    under_a_file: str
    garbage_db: str
    db_is_folder: str

    def write(self, name: str, text: str) -> str:
        p = self.root / name
        p.write_text(text)
        return str(p)

    def case_with(self, old: str, new: str) -> str:
        """The good case file with one edit (a fresh file per edit)."""
        assert old in CASEFILE, old
        return self.write(f"case-{abs(hash((old, new)))}.yaml", CASEFILE.replace(old, new, 1))

    def sweep_with(self, old: str, new: str) -> str:
        assert old in SWEEP, old
        return self.write(f"sweep-{abs(hash((old, new)))}.yaml", SWEEP.replace(old, new, 1))

    def track_with(self, old: str, new: str) -> str:
        assert old in TRACK, old
        return self.write(f"track-{abs(hash((old, new)))}.yaml", TRACK.replace(old, new, 1))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    root = tmp_path_factory.mktemp("cli_errors")

    def w(name: str, data: str | bytes) -> str:
        p = root / name
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(data)
        return str(p)

    (root / "folder.yaml").mkdir()
    (root / "dbdir").mkdir()
    (root / "dbdir" / "sweep.sqlite").mkdir()
    sweep = w("tiny.yaml", SWEEP)
    db = root / "db"
    run_sweep(load_sweep(sweep), db, workers=0, quiet=True)
    a_file = w("a_file", "not a folder\n")
    return Files(
        root=root,
        case=w("case.yaml", CASEFILE),
        sweep=sweep,
        track=w("track.yaml", TRACK),
        db=str(db),
        missing=str(root / "missing.yaml"),
        folder=str(root / "folder.yaml"),
        binary=w("binary.yaml", b"\xff\xfe\x00robot: paper\n"),
        empty=w("empty.yaml", ""),
        listing=w("list.yaml", "- 1\n- 2\n"),
        scalar=w("scalar.yaml", "42\n"),
        syntax=w("syntax.yaml", "robot: [paper\n"),
        duplicate=w("duplicate.yaml", CASEFILE + "settings: {max_iterations: 40}\n"),
        deep=w("deep.yaml", "a: " + "[" * 700 + "]" * 700 + "\n"),
        bomb=w("bomb.yaml", BOMB),
        selfref=w("selfref.yaml", "robot: &r {preset: paper, more: *r}\n"),
        a_file=a_file,
        under_a_file=str(Path(a_file) / "case.yaml"),
        garbage_db=w("garbage.sqlite", "this is not an SQLite database\n" * 50),
        db_is_folder=str(root / "dbdir"),
    )


#: "Billion laughs": 9 levels of 10 aliases each, 70 bytes a line, 10^9 values expanded.
BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{b}: &{b} [{', '.join(['*' + a] * 10)}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True)
)

Argv = Callable[[Files], list[str]]
#: (id, command line, what the single error line must contain: field, bad value, expectation).
BAD_INPUTS: list[tuple[str, Argv, str]] = []


def bad(name: str, argv: Argv, message: str) -> None:
    BAD_INPUTS.append((name, argv, message))


# ------------------------------------------------- file system and document shape, every loader
_LOADERS: dict[str, Callable[[str], list[str]]] = {
    "run": lambda f: ["run", f],
    "plot": lambda f: ["plot", f, "--out", "unused-out"],
    "sweep": lambda f: ["sweep", f, "--out", "unused-out", "--workers", "0"],
    "track": lambda f: ["track", f],
    "fk-robot": lambda f: ["fk", "0", "0", "0", "0", "0", "0", "--robot", f],
    "bench-casefile": lambda f: ["bench", "--section", "backends", "--backend", "daqp", "--casefile", f],
}
_SHAPES: dict[str, tuple[str, str]] = {
    "missing": ("missing", r"file: got '.*missing\.yaml', expected an existing YAML file$"),
    "folder": ("folder", r"file: got '.*folder\.yaml', expected a readable UTF-8 YAML file \(IsADirectoryError\)$"),
    "binary": ("binary", r"file: got '.*binary\.yaml', expected a readable UTF-8 YAML file \(UnicodeDecodeError\)$"),
    "under-a-file": ("under_a_file", r"file: got '.*a_file/case\.yaml', expected a readable .*\(NotADirectoryError\)$"),
    "empty": ("empty", r"got None, expected a (mapping|preset name)"),
    "list": ("listing", r"got \[1, 2\], expected a (mapping|preset name)"),
    "scalar": ("scalar", r"got 42, expected a (mapping|preset name)"),
    "syntax": ("syntax", r"syntax\.yaml:\d+: got '<YAML syntax>', expected valid YAML \("),
    "duplicate-key": ("duplicate", r"duplicate\.yaml:\d+: got '<YAML syntax>', .*found duplicate key 'settings'"),
    "deep-nesting": ("deep", r"deep\.yaml: got '<YAML nesting>', expected YAML nested less deeply"),
    "alias-bomb": (
        "bomb",
        r"bomb\.yaml: got '<YAML document>', expected a document of at most 1000000 values \(aliases expanded\)",
    ),
    "alias-self": ("selfref", r"selfref\.yaml: got '<YAML alias>', expected a document without self-referencing"),
}
for _cmd, _argv in _LOADERS.items():
    for _shape, (_attr, _msg) in _SHAPES.items():
        bad(f"{_cmd}-{_shape}", lambda f, a=_argv, at=_attr: a(getattr(f, at)), _msg)

# ------------------------------------------------------------------------- case file content
_CASE_EDITS: list[tuple[str, str, str, str]] = [
    (
        "unknown-top-key",
        "strategies: [drm]",
        "strategies: [drm]\nstrategy: drm",
        r"strategy: got 'strategy', expected one of 'cases', 'clip_start'",
    ),
    (
        "unknown-settings-key",
        "max_iterations: 30",
        "max_iteration: 30",
        r"settings\.max_iteration: got 'max_iteration', expected one of",
    ),
    (
        "unknown-robot-key",
        "robot: paper",
        "robot: {preset: paper, gripe: 3}",
        r"robot\.gripe: got 'gripe', expected one of .*'gripper'",
    ),
    (
        "wrong-type-setting",
        "max_iterations: 30",
        "max_iterations: thirty",
        r"settings\.max_iterations: got 'thirty', expected an integer >= 0",
    ),
    (
        "wrong-type-start",
        f"start: {START}",
        "start: 12",
        r"cases\[0\]\.start: got 12, expected input should be a valid list",
    ),
    (
        "wrong-type-clip-start",
        "strategies: [drm]",
        "strategies: [drm]\nclip_start: 1",
        r"clip_start: got 1, expected input should be a valid boolean",
    ),
    (
        "short-start",
        f"start: {START}",
        "start: [1, 2, 3]",
        r"cases\[0\]\.start: got \[1\.0, 2\.0, 3\.0\], expected a list of 6 real numbers \(got length 3\)",
    ),
    (
        "long-target",
        "configuration: [29.5,",
        "configuration: [0, 29.5,",
        r"cases\[0\]\.target\.configuration: got .*expected a list of 6 real numbers \(got length 7\)",
    ),
    (
        "nan-start",
        f"start: {START}",
        "start: [.nan, 0, 1, 0, 1, 0]",
        r"cases\[0\]\.start\[0\]: got nan, expected input should be a finite number",
    ),
    (
        "inf-setting",
        "max_iterations: 30",
        "max_iterations: 30, dt: .inf",
        r"settings\.dt: got inf, expected a finite real number > 0",
    ),
    (
        "huge-max-iterations",
        "max_iterations: 30",
        "max_iterations: 100000000000",
        r"settings\.max_iterations: got 100000000000, expected an integer <= 10000000$",
    ),
    (
        "negative-dt",
        "max_iterations: 30",
        "max_iterations: 30, dt: -1.0e-3",
        r"settings\.dt: got -0\.001, expected a real number > 0",
    ),
    (
        "inverted-feed-limits",
        "robot: paper",
        "robot: {preset: paper, feed_limits: [150, 0]}",
        r"robot\.feed_limits: got \[150\.0, 0\.0\], expected \[low, high\] with low < high \(inverted or empty",
    ),
    (
        "empty-theta-limits",
        "robot: paper",
        "robot: {segments: [{length: 40, theta_limits: [1, 1]}]}",
        r"robot\.segments\[0\]\.theta_limits: got \[1\.0, 1\.0\], expected \[low, high\] with low < high",
    ),
    (
        "negative-length",
        "robot: paper",
        "robot: {segments: [{length: -40}]}",
        r"robot\.segments\[0\]\.length: got -40, expected a real number > 0",
    ),
    (
        "negative-gripper",
        "robot: paper",
        "robot: {preset: paper, gripper: -1}",
        r"robot\.gripper: got -1, expected a real number >= 0",
    ),
    (
        "stems-missing",
        "robot: paper",
        "robot: {segments: [{length: 40}, {length: 60}]}",
        r"robot\.stems: got None, expected a list of 1 rigid stem lengths in mm",
    ),
    (
        "unknown-preset",
        "robot: paper",
        "robot: papr",
        r"robot: got 'papr', expected one of 'one_segment', 'paper', 'three_segment'",
    ),
    (
        "start-outside-limits",
        f"start: {START}",
        "start: [29.0, -1.0, 1.6, -1.3, 2.0, -1.5]",
        r"cases\[0\]\.start\[2\] \(theta1\): got 1\.6, expected a value within the limits \[0, 1\.5708\]",
    ),
    (
        "unknown-strategy",
        "strategies: [drm]",
        "strategies: [drn]",
        r"strategies\[0\]: got 'drn', expected one of 'crmrc', 'drm', 'hqp'",
    ),
    (
        "unknown-backend",
        "strategies: [drm]",
        "strategies: [{name: hqp, backend: gurobi}]",
        r"strategies\[0\]\.backend: got 'gurobi', expected one of 'daqp', .* \(installed backends",
    ),
    (
        "unknown-parameter",
        "strategies: [drm]",
        "strategies: [{name: drm, dampng: 1.0e-3}]",
        r"strategies\[0\]\.dampng: got 'dampng', expected one of 'damping', 'scaling', 'priority'",
    ),
    (
        "bad-parameter",
        "strategies: [drm]",
        "strategies: [{name: drm, damping: -1}]",
        r"strategies\[0\]\.damping: got -1, expected a real number >= 0",
    ),
    (
        "duplicate-case",
        "cases:\n",
        f"cases:\n  - {{name: near, start: {START}, target: {{configuration: {START}}}}}\n",
        r"cases\[1\]\.name: got 'near', expected a case name unique in the file",
    ),
    (
        "two-target-forms",
        "target: {configuration:",
        "target: {position: [0, 0, 100], configuration:",
        r"cases\[0\]\.target: got \['configuration', 'position'\], expected either",
    ),
    (
        "non-rotation",
        "target: {configuration: [29.5, -1.0068, 1.3054, -1.3332, 2.0, -1.5215]}",
        "target: {position: [0, 0, 100], rotation: [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}",
        r"cases\[0\]\.target\.rotation: got .*expected an orthonormal 3x3 matrix",
    ),
]
for _name, _old, _new, _msg in _CASE_EDITS:
    bad(f"casefile-{_name}", lambda f, o=_old, n=_new: ["run", f.case_with(o, n)], _msg)
bad(
    "casefile-no-cases",
    lambda f: ["run", f.write("nocases.yaml", CASEFILE.split("cases:")[0] + "cases: []\n")],
    r"cases: got \[\], expected list should have at least 1 item",
)

# ------------------------------------------------------------------------ sweep file content
_SWEEP_EDITS: list[tuple[str, str, str, str]] = [
    ("unknown-key", "seed: 3", "seed: 3\nsed: 4", r"sed: got 'sed', expected one of .*'seed'"),
    (
        "unknown-sampler",
        "kind: uniform",
        "kind: gaussian",
        r"sampler\.kind: got 'gaussian', expected one of 'uniform', 'near_limit', 'file'",
    ),
    (
        "sampler-option",
        "sampler: {kind: uniform}",
        "sampler: {kind: uniform, range: {}}",
        r"sampler\.range: got 'range', expected one of 'ranges'",
    ),
    (
        "inverted-range",
        "sampler: {kind: uniform}",
        "sampler: {kind: uniform, ranges: {L0: [100, 10]}}",
        r"sampler\.ranges\.L0: got \[100\.0, 10\.0\], expected \[low, high\] with low < high",
    ),
    (
        "range-outside-limits",
        "sampler: {kind: uniform}",
        "sampler: {kind: uniform, ranges: {L0: [-5, 10]}}",
        r"sampler\.ranges\.L0: got \[-5\.0, 10\.0\], expected an interval within the limits of L0 \[0, 150\]",
    ),
    (
        "count-too-big",
        "sampler: {kind: uniform}",
        "sampler: {kind: near_limit, count: 9}",
        r"sampler\.count: got 9, expected at most 3",
    ),
    (
        "missing-pair-file",
        "sampler: {kind: uniform}",
        "sampler: {kind: file, path: nowhere.csv}",
        r"sampler\.path: got 'nowhere\.csv', expected a readable pair file \(FileNotFoundError",
    ),
    ("trials-zero", "trials: 2", "trials: 0", r"trials: got 0, expected input should be greater than or equal to 1"),
    (
        "trials-huge",
        "trials: 2",
        "trials: 1000000000000",
        r"trials: got 1000000000000, expected input should be less than or equal to 1000000",
    ),
    ("seed-negative", "seed: 3", "seed: -3", r"seed: got -3, expected input should be greater than or equal to 0"),
    ("seed-float", "seed: 3", "seed: 3.5", r"seed: got 3\.5, expected input should be a valid integer"),
    (
        "grid-scope",
        "strategy.damping:",
        "strategies.damping:",
        r"grid\.strategies\.damping: got 'strategies\.damping', expected a key 'settings\.<field>' or 'strategy\.",
    ),
    (
        "grid-setting",
        "strategy.damping: [1.0e-6, 1.0e-3]",
        "settings.dtt: [1.0e-3]",
        r"grid\.settings\.dtt: got 'dtt', expected one of .*'dt'",
    ),
    (
        "grid-value",
        "[1.0e-6, 1.0e-3]",
        "[1.0e-6, -1]",
        r"grid\.strategy\.damping\[1\]: got -1, expected a real number >= 0",
    ),
    (
        "grid-empty",
        "[1.0e-6, 1.0e-3]",
        "[]",
        r"grid\.strategy\.damping: got \[\], expected list should have at least 1 item",
    ),
    (
        "grid-nan",
        "[1.0e-6, 1.0e-3]",
        "[.nan]",
        r"grid\.strategy\.damping\[0\]: got nan, expected a number, string or bool \(finite\)",
    ),
]
for _name, _old, _new, _msg in _SWEEP_EDITS:
    bad(f"sweepfile-{_name}", lambda f, o=_old, n=_new: ["sweep", f.sweep_with(o, n), "--out", "x"], _msg)

# --------------------------------------------------------------------- tracking file content
_TRACK_EDITS: list[tuple[str, str, str, str]] = [
    (
        "unknown-path-type",
        "type: line",
        "type: spiral",
        r"paths\[0\]\.path: got \{'type': 'spiral'.*\}, expected input tag 'spiral' found using 'type' does not match",
    ),
    ("zero-speed", "speed: 10", "speed: 0", r"paths\[0\]\.path\.speed: got 0\.0, expected a real number > 0"),
    (
        "tiny-speed",
        "speed: 10",
        "speed: 1.0e-12",
        r"paths\[0\]\.path\.duration: got '1e\+12 s at dt = 0\.001 s', expected at most 10000000 control periods",
    ),
    (
        "to-and-by",
        "by: [0, 0, 1]",
        "by: [0, 0, 1], to: [0, 0, 1]",
        r"paths\[0\]\.path: got 'to/by', expected exactly one of 'to' \(absolute\) or 'by'",
    ),
    (
        "by-length",
        "by: [0, 0, 1]",
        "by: [0, 1]",
        r"paths\[0\]\.path\.by: got \[0\.0, 1\.0\], expected a list of 3 real numbers \(got length 2\)",
    ),
    (
        "start-outside",
        f"start: {START}",
        "start: [29.0, -1.0, 1.3, -1.3, 2.2, -1.5]",
        r"paths\[0\]\.start\[4\] \(theta2\): got 2\.2, expected a value within the limits",
    ),
    (
        "missing-csv",
        "path: {type: line, by: [0, 0, 1], speed: 10}",
        "path: {type: file, file: nowhere.csv}",
        r"paths\[0\]\.path\.file: got '.*nowhere\.csv', expected a readable CSV file",
    ),
    (
        "binary-csv",
        "path: {type: line, by: [0, 0, 1], speed: 10}",
        "path: {type: file, file: binary.yaml}",
        r"paths\[0\]\.path\.file: got '.*binary\.yaml', expected a readable CSV file .*\(UnicodeDecodeError\)",
    ),
    ("unknown-strategy", "strategies: [drm]", "strategies: [dmr]", r"strategies\[0\]: got 'dmr', expected one of"),
]
for _name, _old, _new, _msg in _TRACK_EDITS:
    bad(f"trackfile-{_name}", lambda f, o=_old, n=_new: ["track", f.track_with(o, n)], _msg)

# ------------------------------------------------------------------------------ CLI arguments
_Q = ["0", "0", "0", "0", "0", "0"]
_ARGS: list[tuple[str, Argv, str]] = [
    (
        "fk-word",
        lambda f: ["fk", "abc", *_Q[1:]],
        r"^ckik fk: error: argument Q: not a number: 'abc' \(see `ckik fk --help`\)$",
    ),
    ("fk-nan", lambda f: ["fk", "nan", *_Q[1:]], r"Q\[0\]: got nan, expected a finite real number"),
    ("fk-count", lambda f: ["fk", "1", "2"], r"Q: got \[1\.0, 2\.0\], expected 6 values for robot 'paper'"),
    (
        "fk-robot",
        lambda f: ["fk", *_Q, "--robot", "papr"],
        r"--robot: got 'papr', expected a preset \(one_segment, paper, three_segment\) or a YAML file",
    ),
    (
        "run-strategy",
        lambda f: ["run", f.case, "--strategy", "nope"],
        r"--strategy\[0\]: got 'nope', expected one of 'crmrc', 'drm'",
    ),
    (
        "run-backend",
        lambda f: ["run", f.case, "--backend", "gurobi"],
        r"--backend: got 'gurobi', expected one of 'daqp'.*\(installed backends",
    ),
    (
        "run-backend-unused",
        lambda f: ["run", f.case, "--backend", "daqp"],
        r"--backend: got 'daqp', expected a run with a strategy that takes a backend: hqp",
    ),
    (
        "run-option",
        lambda f: ["run", f.case, "--strategies", "drm"],
        r"^ckik: error: unrecognized arguments: --strategies drm \(see `ckik --help`\)$",
    ),
    ("sweep-no-out", lambda f: ["sweep", f.sweep], r"^ckik sweep: error: the following arguments are required: --out"),
    (
        "sweep-workers-negative",
        lambda f: ["sweep", f.sweep, "--out", str(f.root / "o"), "--workers", "-1"],
        r"--workers: got -1, expected an integer >= 0 \(0: run in this process\)",
    ),
    (
        "sweep-workers-huge",
        lambda f: ["sweep", f.sweep, "--out", str(f.root / "o"), "--workers", "100000"],
        r"--workers: got 100000, expected an integer <= \d+ \(4 per CPU of this machine\)$",
    ),
    (
        "sweep-workers-word",
        lambda f: ["sweep", f.sweep, "--out", "o", "--workers", "two"],
        r"^ckik sweep: error: argument --workers: invalid int value: 'two'",
    ),
    (
        "sweep-trials-zero",
        lambda f: ["sweep", f.sweep, "--out", "o", "--trials", "0"],
        r"--trials: got 0, expected an integer >= 1$",
    ),
    (
        "sweep-trials-huge",
        lambda f: ["sweep", f.sweep, "--out", "o", "--trials", "100000000"],
        r"--trials: got 100000000, expected an integer <= 1000000$",
    ),
    (
        "sweep-trials-float",
        lambda f: ["sweep", f.sweep, "--out", "o", "--trials", "2.5"],
        r"argument --trials: invalid int value: '2\.5'",
    ),
    (
        "sweep-chunk-zero",
        lambda f: ["sweep", f.sweep, "--out", str(f.root / "c0"), "--workers", "0", "--chunk-size", "0"],
        r"--chunk-size: got 0, expected an integer >= 1",
    ),
    (
        "sweep-chunk-negative",
        lambda f: ["sweep", f.sweep, "--out", str(f.root / "c1"), "--workers", "0", "--chunk-size", "-4"],
        r"--chunk-size: got -4, expected an integer >= 1",
    ),
    (
        "sweep-engine",
        lambda f: ["sweep", f.sweep, "--out", "o", "--engine", "turbo"],
        r"argument --engine: invalid choice: 'turbo' \(choose from 'batch', 'loop'\)",
    ),
    (
        "sweep-strategy-label",
        lambda f: ["sweep", f.sweep, "--out", "o", "--strategy", "hqp"],
        r"--strategy: got 'hqp', expected one of 'drm', 'crmrc' \(strategy labels of the sweep\)",
    ),
    (
        "sweep-scheduler-malformed",
        lambda f: ["sweep", f.sweep, "--out", str(f.root / "d1"), "--scheduler", "localhost"],
        r"--scheduler: got 'localhost', expected a Dask scheduler address such as tcp://HOST:PORT \(port 1-65535",
    ),
    (
        "sweep-scheduler-scheme",
        lambda f: ["sweep", f.sweep, "--out", str(f.root / "d2"), "--scheduler", "xyz://host:1"],
        r"--scheduler: got 'xyz://host:1', expected a Dask scheduler address .*schemes tcp, tls, ws, wss, ucx",
    ),
    (
        "sweep-out-is-a-file",
        lambda f: ["sweep", f.sweep, "--out", f.a_file, "--workers", "0"],
        r"--out: got '.*a_file', expected a folder that can be created \((FileExistsError|NotADirectoryError)",
    ),
    (
        "sweep-out-garbage-db",
        lambda f: ["sweep", f.sweep, "--out", f.garbage_db, "--workers", "0"],
        r"--out: got '.*garbage\.sqlite', expected a folder whose sweep\.sqlite SQLite can open and write \(file is",
    ),
    (
        "sweep-out-db-is-folder",
        lambda f: ["sweep", f.sweep, "--out", f.db_is_folder, "--workers", "0"],
        r"--out: got '.*dbdir', expected a folder whose sweep\.sqlite SQLite can open and write \(unable to open",
    ),
    (
        "table-missing",
        lambda f: ["table", str(f.root / "nowhere")],
        r"DIR: got '.*nowhere', expected a folder holding sweep\.sqlite",
    ),
    ("table-a-file", lambda f: ["table", f.a_file], r"DIR: got '.*a_file', expected a folder holding sweep\.sqlite"),
    (
        "table-garbage-db",
        lambda f: ["table", f.garbage_db],
        r"DIR: got '.*garbage\.sqlite', expected a folder whose sweep\.sqlite SQLite can open .*\(file is not a",
    ),
    (
        "table-db-is-folder",
        lambda f: ["table", f.db_is_folder],
        r"DIR: got '.*dbdir', expected a folder whose sweep\.sqlite SQLite can open",
    ),
    (
        "table-by-unknown",
        lambda f: ["table", f.db, "--by", "strategy,dampin"],
        r"--by: got 'dampin', expected one of .*'damping'.*\(columns, parameters, settings\)",
    ),
    (
        "table-by-repeated",
        lambda f: ["table", f.db, "--by", "damping,damping"],
        r"--by: got 'damping,damping', expected column names without repeats",
    ),
    (
        "table-by-list-column",
        lambda f: ["table", f.db, "--by", "start"],
        r"--by: got 'start', expected a column of single values \(this one holds lists or mappings\)",
    ),
    (
        "table-by-dict-column",
        lambda f: ["table", f.db, "--by", "parameters"],
        r"--by: got 'parameters', expected a column of single values",
    ),
    (
        "table-format",
        lambda f: ["table", f.db, "--format", "xlsx"],
        r"argument --format: invalid choice: 'xlsx' \(choose from 'md', 'csv', 'json'\)",
    ),
    (
        "table-divergence-negative",
        lambda f: ["table", f.db, "--divergence", "-1"],
        r"--divergence: got -1\.0, expected a distance in mm > 0",
    ),
    (
        "table-divergence-nan",
        lambda f: ["table", f.db, "--divergence", "nan"],
        r"--divergence: got nan, expected a distance in mm > 0",
    ),
    (
        "table-divergence-word",
        lambda f: ["table", f.db, "--divergence", "far"],
        r"argument --divergence: invalid float value: 'far'",
    ),
    ("table-sweep", lambda f: ["table", f.db, "--sweep", "huge"], r"--sweep: got 'huge', expected one of 'tiny'"),
    (
        "failures-missing",
        lambda f: ["failures", str(f.root / "nowhere")],
        r"DIR: got '.*nowhere', expected a folder holding sweep\.sqlite",
    ),
    (
        "failures-strategy",
        lambda f: ["failures", f.db, "--strategy", "hqp"],
        r"--strategy: got 'hqp', expected one of 'drm', 'crmrc' \(strategy labels in the store\)",
    ),
    ("failures-sweep", lambda f: ["failures", f.db, "--sweep", "huge"], r"--sweep: got 'huge', expected one of 'tiny'"),
    (
        "plot-sweep-by-unknown",
        lambda f: ["plot-sweep", f.db, "--out", str(f.root / "p1"), "--by", "dampin"],
        r"--by: got 'dampin', expected one of",
    ),
    (
        "plot-sweep-by-list-column",
        lambda f: ["plot-sweep", f.db, "--out", str(f.root / "p2"), "--by", "final_configuration"],
        r"--by: got 'final_configuration', expected a column of single values",
    ),
    (
        "plot-sweep-format",
        lambda f: ["plot-sweep", f.db, "--out", str(f.root / "p3"), "--format", "gif"],
        r"--format: got 'gif', expected one of 'png', 'svg', 'pdf'",
    ),
    (
        "plot-sweep-kind",
        lambda f: ["plot-sweep", f.db, "--out", str(f.root / "p4"), "--kind", "pie"],
        r"--kind: got 'pie', expected one of 'overview', 'convergence'",
    ),
    (
        "plot-sweep-sweep",
        lambda f: ["plot-sweep", f.db, "--out", str(f.root / "p5"), "--sweep", "x"],
        r"--sweep: got 'x', expected one of 'tiny'",
    ),
    (
        "plot-sweep-out-is-a-file",
        lambda f: ["plot-sweep", f.db, "--out", f.a_file],
        r"--out: got '.*a_file', expected a folder that can be created \(FileExistsError",
    ),
    (
        "plot-sweep-missing-dir",
        lambda f: ["plot-sweep", str(f.root / "nowhere"), "--out", str(f.root / "p6")],
        r"DIR: got '.*nowhere', expected a folder holding sweep\.sqlite",
    ),
    (
        "plot-out-is-a-file",
        lambda f: ["plot", f.case, "--out", f.a_file],
        r"--out: got '.*a_file', expected a folder that can be created \(FileExistsError",
    ),
    (
        "plot-out-under-a-file",
        lambda f: ["plot", f.case, "--out", f.under_a_file],
        r"--out: got '.*a_file/case\.yaml', expected a folder that can be created \(NotADirectoryError",
    ),
    (
        "plot-format",
        lambda f: ["plot", f.case, "--out", str(f.root / "q1"), "--format", "bmp"],
        r"--format: got 'bmp', expected one of 'png', 'svg', 'pdf'",
    ),
    (
        "plot-case",
        lambda f: ["plot", f.case, "--out", str(f.root / "q2"), "--case", "far"],
        r"--case: got 'far', expected one of 'near' \(cases of",
    ),
    (
        "plot-kind",
        lambda f: ["plot", f.case, "--out", str(f.root / "q3"), "--kind", "pie"],
        r"--kind: got 'pie', expected one of 'overview', 'trajectories', 'errors', 'poses'",
    ),
    (
        "plot-strategy",
        lambda f: ["plot", f.case, "--out", str(f.root / "q4"), "--strategy", "x"],
        r"--strategy\[0\]: got 'x', expected one of",
    ),
    (
        "reproduce-figures-a-file",
        lambda f: ["reproduce", "--figures", f.a_file],
        r"--figures: got '.*a_file', expected a folder that can be created \(FileExistsError",
    ),
    ("reproduce-option", lambda f: ["reproduce", "--fast"], r"^ckik: error: unrecognized arguments: --fast"),
    ("bench-backend", lambda f: ["bench", "--backend", "gurobi"], r"--backend: got 'gurobi', expected one of 'daqp'"),
    ("bench-section", lambda f: ["bench", "--section", "all"], r"argument --section: invalid choice: 'all'"),
    ("bench-batch", lambda f: ["bench", "--batch", "0"], r"--batch: got 0, expected a batch size in \[1, 1000000\]"),
    (
        "bench-max-iterations",
        lambda f: ["bench", "--max-iterations", "-5"],
        r"--max-iterations: got -5, expected an integer >= 0$",
    ),
    (
        "bench-regularization",
        lambda f: ["bench", "--regularization", "-1"],
        r"--regularization: got -1\.0, expected a real number >= 0",
    ),
    ("bench-strategy", lambda f: ["bench", "--strategy", "x"], r"--strategy: got 'x', expected one of"),
    ("track-set-syntax", lambda f: ["track", f.track, "--set", "dt"], r"--set: got 'dt', expected KEY=VALUE"),
    (
        "track-set-key",
        lambda f: ["track", f.track, "--set", "dtt=1"],
        r"settings\.dtt: got 'dtt', expected one of .*'dt'",
    ),
    (
        "track-set-value",
        lambda f: ["track", f.track, "--set", "dt=-1"],
        r"settings\.dt: got -1, expected a real number > 0",
    ),
    (
        "track-set-yaml",
        lambda f: ["track", f.track, "--set", "dt=[1"],
        r"--set dt:\d+: got '<YAML syntax>', expected valid YAML",
    ),
    (
        "track-plot-a-file",
        lambda f: ["track", f.track, "--plot", f.a_file],
        r"--plot: got '.*a_file', expected a folder that can be created \(FileExistsError",
    ),
    (
        "track-plot-format",
        lambda f: ["track", f.track, "--plot", str(f.root / "t1"), "--format", "jpg"],
        r"--format: got 'jpg', expected one of 'png', 'svg', 'pdf'",
    ),
    ("track-strategy", lambda f: ["track", f.track, "--strategy", "x"], r"--strategy\[0\]: got 'x', expected one of"),
    ("unknown-command", lambda f: ["swep"], r"^ckik: error: argument COMMAND: invalid choice: 'swep'"),
    ("no-command", lambda f: [], r"^ckik: error: the following arguments are required: COMMAND"),
]
for _name, _argv, _msg in _ARGS:
    bad(f"arg-{_name}", _argv, _msg)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's usage errors exit by themselves
        rc = int(e.code or 0)
    err = capsys.readouterr().err
    return rc, err


@pytest.mark.parametrize(("argv", "message"), [(a, m) for _, a, m in BAD_INPUTS], ids=[n for n, _, _ in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2(files, capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)  # relative outputs ("o", "unused-out") land in the test's folder
    rc, err = _run(argv(files), capsys)
    lines = err.splitlines()
    assert rc == 2, err
    assert len(lines) == 1, err
    assert re.match(r"^ckik( [a-z-]+)?: error: ", lines[0]), lines[0]
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "option", [["--scheduler", "localhost"], ["--scheduler", "xyz://host:1"], ["--workers", "100000"]]
)
def test_a_bad_executor_option_leaves_no_trace_in_the_output_folder(files, capsys, tmp_path, option):
    """The executor is made before the store: nothing is registered for a sweep that cannot run."""
    out = tmp_path / "out"
    rc, _ = _run(["sweep", files.sweep, "--out", str(out), *option], capsys)
    assert rc == 2
    assert not out.exists()


def test_an_unreadable_file_is_one_line(files, capsys, monkeypatch):
    """Permission denied (simulated: the suite may run as root, which reads any file)."""
    real = Path.read_text

    def read_text(self, *a, **kw):
        if self.name == "case.yaml":
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *a, **kw)

    monkeypatch.setattr(Path, "read_text", read_text)
    rc, err = _run(["run", files.case], capsys)
    assert rc == 2 and err.count("\n") == 1
    assert re.search(r"file: got '.*case\.yaml', expected a readable UTF-8 YAML file \(PermissionError\)$", err.strip())


def test_an_unexpected_file_system_error_is_still_one_line(files, capsys, monkeypatch):
    """The CLI's last resort: an ``OSError`` no command turned into a project error."""
    import experiments.reports.sweep as report

    def full(*a, **kw):
        raise OSError(28, "No space left on device", "/somewhere/sweep.sqlite")

    monkeypatch.setattr(report, "sweep_table", full)
    rc, err = _run(["table", files.db], capsys)
    assert rc == 2
    assert err == "ckik table: error: /somewhere/sweep.sqlite: OSError: No space left on device\n"


def test_an_unreachable_target_runs_and_reports_why_it_did_not_converge(files, capsys):
    """Not an input error: the run happens and the record says why it failed."""
    import json

    far = files.case_with(
        "target: {configuration: [29.5, -1.0068, 1.3054, -1.3332, 2.0, -1.5215]}",
        "target: {position: [0, 0, 1000], axis_angle: [0, 0, 0]}",  # 1 m up: beyond any reach
    )
    assert main(["run", far, "--json"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["converged"] is False
    assert rec["failure"] in ("max_iterations", "stalled")
    assert rec["position_error"] > 800


SUBPROCESS = ["casefile-start-outside-limits", "arg-sweep-out-is-a-file", "arg-sweep-workers-word", "run-binary"]


@pytest.mark.parametrize("name", SUBPROCESS)
def test_the_console_entry_point_prints_no_traceback(files, tmp_path, name):
    argv, message = next((a, m) for n, a, m in BAD_INPUTS if n == name)
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.cli", *argv(files)], cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), proc.stderr
