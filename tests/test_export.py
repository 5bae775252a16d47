"""``ckik export``: Parquet and CSV files equal to ``load_trials``, options, one-line errors, atomic writes."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ckik_qp.exceptions import InvalidInput
from experiments.cli import main
from experiments.config.sweep import load_sweep
from experiments.sweeps import export as export_module
from experiments.sweeps.export import KINDS, METADATA_KEY, export_trials, grid_kind, read_export
from experiments.sweeps.runner import run_sweep
from experiments.sweeps.store import COLUMNS, Store, load_trials

from .test_store import make_row

#: Two sweeps in one folder: "tiny" with a float and a string grid key (None where a key does not apply).
TINY = """
name: tiny
robot: paper
settings: {max_iterations: 20}
strategies: [drm, crmrc, hqp]
grid: {strategy.damping: [1.0e-6, 1.0e-3], strategy.backend: [activeset, osqp]}
sampler: {kind: uniform}
seed: 3
trials: 2
"""
OTHER = """
name: other
robot: paper
settings: {max_iterations: 10}
strategies: [drm]
sampler: {kind: near_limit}
seed: 5
trials: 3
"""


def sweep_store(root: Path, configs: dict[str, str]) -> Path:
    """Run sweep configs (file name -> YAML text), in order, into one store ``root/db``; returns the folder."""
    for name, text in configs.items():
        (root / name).write_text(text)
        run_sweep(load_sweep(root / name), root / "db", workers=0, quiet=True)
    return root / "db"


@pytest.fixture(scope="module")
def db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real store: 16 rows of sweep 'tiny' and 3 of sweep 'other'."""
    return sweep_store(tmp_path_factory.mktemp("export"), {"tiny.yaml": TINY, "other.yaml": OTHER})


def _copy_store(db: Path, to: Path) -> Path:
    """A fresh folder holding only a copy of the store (so each test writes its own files)."""
    to.mkdir()
    with Store(db, create=False) as store:
        store.conn.execute("VACUUM INTO ?", (str(to / "sweep.sqlite"),))
    return to


def _assert_equal(got: pd.DataFrame, want: pd.DataFrame) -> None:
    """Equal frames, dtypes and floats exactly (assert_frame_equal's default compares floats to 1e-5)."""
    pd.testing.assert_frame_equal(got, want, check_exact=True)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's usage errors exit by themselves
        rc = int(e.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


#: Edge rows: NaN and inf, None lists, an error row, text that CSV must quote, mixed grid values.
EDGE_ROWS = [
    make_row(0, grid={"strategy.damping": 0, "settings.dt": 1e-3, "strategy.scaling": True, "strategy.mix": "a"}),
    make_row(
        1,
        pair='#1, "quoted" ü',
        target_configuration=None,
        position_error=math.inf,
        status='line one,\nline "two"',
        grid={"strategy.damping": 1e-3, "settings.dt": 5e-4, "strategy.scaling": False, "strategy.mix": 2},
    ),
    make_row(
        2,
        label="hqp",
        converged=False,
        failure="error",
        status="RuntimeError: boom",
        iterations=0,
        position_error=math.nan,
        orientation_error=math.nan,
        divergence=math.nan,
        final_configuration=None,
        time_per_iteration_us=math.nan,
        grid={"strategy.mix": [1, 2]},
    ),
]


@pytest.fixture
def edge_db(tmp_path: Path) -> Path:
    with Store(tmp_path / "edge") as store:
        store.register_sweep("s", "fp", {}, [])
        store.write(EDGE_ROWS)
    return tmp_path / "edge"


# ------------------------------------------------------------ round trips
def test_parquet_is_the_frame_of_load_trials_with_list_columns(db, tmp_path, capsys) -> None:
    folder = _copy_store(db, tmp_path / "p")
    rc, out, err = _run(["export", str(folder), "--format", "parquet"], capsys)
    assert (rc, err) == (0, "")
    path = folder / "trials.parquet"
    assert out == f"wrote 19 rows to {path}\n"
    df = load_trials(folder)
    _assert_equal(read_export(path), df)

    table = pq.read_table(path)
    assert table.column_names == list(df.columns) == [*COLUMNS, "damping", "backend"]
    schema = table.schema
    assert schema.field("start").type == pa.list_(pa.float64())
    assert schema.field("target_rotation").type == pa.list_(pa.list_(pa.float64()))
    assert schema.field("damping").type == pa.float64() and schema.field("backend").type == pa.string()
    assert schema.field("converged").type == pa.bool_() and schema.field("iterations").type == pa.int64()
    meta = json.loads(schema.metadata[METADATA_KEY])
    assert meta["json_columns"] == ["parameters", "settings", "grid"]
    assert meta["grid_columns"] == ["damping", "backend"]

    plain = pd.read_parquet(path)  # what any reader gets, without read_export
    assert isinstance(plain["start"][0], np.ndarray)
    for i in range(len(df)):
        np.testing.assert_array_equal(plain["start"][i], df["start"][i])
        np.testing.assert_array_equal(np.stack(plain["target_rotation"][i]), np.array(df["target_rotation"][i]))
        assert json.loads(plain["parameters"][i]) == df["parameters"][i]
    assert plain["backend"].isna().tolist() == [v is None for v in df["backend"]]
    assert set(df["sweep"]) == {"tiny", "other"} and df["backend"].notna().any() and df["backend"].isna().any()


def test_csv_is_the_frame_of_load_trials_with_json_cells(db, tmp_path, capsys) -> None:
    folder = _copy_store(db, tmp_path / "c")
    rc, out, _ = _run(["export", str(folder), "--format", "csv"], capsys)
    path = folder / "trials.csv"
    assert rc == 0 and out == f"wrote 19 rows to {path}\n"
    df = load_trials(folder)
    _assert_equal(read_export(path), df)

    plain = pd.read_csv(path, keep_default_na=False)
    assert list(plain.columns) == list(df.columns)
    assert [json.loads(s) for s in plain["start"]] == df["start"].tolist()
    assert [json.loads(s) for s in plain["target_rotation"]] == df["target_rotation"].tolist()
    assert [json.loads(s) if s else None for s in plain["backend"]] == df["backend"].tolist()
    assert plain["position_error"].tolist() == df["position_error"].tolist()  # exact floats
    assert plain["converged"].tolist() == df["converged"].tolist()


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_edge_values_round_trip(edge_db, fmt) -> None:
    result = export_trials(edge_db, fmt)
    assert (result.path, result.rows) == (edge_db / f"trials.{fmt}", 3)
    df = load_trials(edge_db)
    got = read_export(result.path)
    _assert_equal(got, df)
    assert math.isinf(got["position_error"][1]) and math.isnan(got["position_error"][2])
    assert got["status"][1] == 'line one,\nline "two"' and got["pair"][1] == '#1, "quoted" ü'
    assert got["target_configuration"][1] is None and got["final_configuration"][2] is None
    assert got["scaling"].tolist() == [True, False, None] and got["mix"].tolist() == ["a", 2, [1, 2]]
    assert got["damping"].tolist() == [0, 1e-3, None]  # int 0 mixed with floats reads back as 0.0 (== 0)


def test_grid_columns_keep_one_type_or_become_json(edge_db) -> None:
    assert [grid_kind(v) for v in ([1e-6, None], [1, 2], [True], ["osqp", None], [0, 1e-3])] == [
        "float",
        "int",
        "bool",
        "text",
        "float",
    ]
    assert [grid_kind(v) for v in (["a", 2], [True, 1], [2**60, 0.5], [None], [[1, 2]])] == ["json"] * 5
    schema = pq.read_schema(export_trials(edge_db, "parquet").path)
    types = {c: schema.field(c).type for c in ("damping", "dt", "scaling", "mix")}
    assert types == {"damping": pa.float64(), "dt": pa.float64(), "scaling": pa.bool_(), "mix": pa.string()}
    assert json.loads(schema.metadata[METADATA_KEY])["json_columns"] == ["parameters", "settings", "grid", "mix"]
    assert set(KINDS) == set(COLUMNS)


# ------------------------------------------------------------ options
def test_sweep_option_and_its_default_path(db, tmp_path, capsys) -> None:
    folder = _copy_store(db, tmp_path / "s")
    rc, out, _ = _run(["export", str(folder), "--format", "csv", "--sweep", "other"], capsys)
    path = folder / "trials-other.csv"
    assert rc == 0 and out == f"wrote 3 rows to {path}\n"
    _assert_equal(read_export(path), load_trials(folder, sweep="other"))
    assert set(read_export(path)["sweep"]) == {"other"}

    rc, out, err = _run(["export", str(folder), "--format", "csv", "--sweep", "huge"], capsys)
    assert (rc, out) == (2, "")
    assert err == (
        f"ckik export: error: --sweep: got 'huge', expected one of 'tiny', 'other' "
        f"(sweeps in {folder / 'sweep.sqlite'})\n"
    )


def test_out_option_creates_folders_and_the_sqlite_path_works_as_dir(db, tmp_path, capsys) -> None:
    out = tmp_path / "new" / "deeper" / "rows.parquet"
    rc, stdout, _ = _run(["export", str(db / "sweep.sqlite"), "--format", "parquet", "--out", str(out)], capsys)
    assert rc == 0 and stdout == f"wrote 19 rows to {out}\n"
    _assert_equal(read_export(out), load_trials(db))
    assert not (db / "trials.parquet").exists()


def test_an_existing_file_is_replaced_only_with_force(db, tmp_path, capsys) -> None:
    out = tmp_path / "rows.csv"
    argv = ["export", str(db), "--format", "csv", "--out", str(out)]
    assert _run(argv, capsys)[0] == 0
    before = out.read_bytes()
    rc, stdout, err = _run([*argv, "--sweep", "other"], capsys)
    assert (rc, stdout) == (2, "")
    assert err == (
        f"ckik export: error: --out: got '{out}', expected a path where no file exists "
        "(pass --force to replace the file)\n"
    )
    assert out.read_bytes() == before
    rc, stdout, _ = _run([*argv, "--sweep", "other", "--force"], capsys)
    assert rc == 0 and stdout == f"wrote 3 rows to {out}\n"
    assert len(read_export(out)) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows.csv"]  # no temporary file left


# ------------------------------------------------------------ errors
def test_errors_are_one_line_naming_the_value(db, tmp_path, capsys) -> None:
    cases = [
        (["export", str(tmp_path / "nowhere"), "--format", "csv"], r"DIR: got '.*nowhere', expected a folder holding"),
        (["export", str(db), "--format", "csv", "--out", str(tmp_path)], r"--out: got '.*', expected a file path \("),
    ]
    (tmp_path / "a_file").write_text("x")
    cases.append(
        (
            ["export", str(db), "--format", "csv", "--out", str(tmp_path / "a_file" / "rows.csv")],
            r"--out: got '.*a_file/rows\.csv', expected a file path whose folder can be created \(\w+Error",
        )
    )
    with Store(tmp_path / "empty") as store:
        store.register_sweep("s", "fp", {}, [])
    cases.append(
        (
            ["export", str(tmp_path / "empty"), "--format", "parquet"],
            r"DIR: got '.*empty', expected a sweep folder with at least one stored row$",
        )
    )
    cases.append(
        (["export", str(db), "--format", "xlsx"], r"invalid choice: 'xlsx' \(choose from '?parquet'?, '?csv'?\)")
    )
    cases.append((["export", str(db)], r"the following arguments are required: --format"))
    for argv, pattern in cases:
        rc, out, err = _run(argv, capsys)
        assert (rc, out) == (2, ""), argv
        assert err.count("\n") == 1 and re.search(pattern, err), (argv, err)
    assert not (tmp_path / "empty" / "trials.parquet").exists()


def test_without_pyarrow_parquet_is_the_missing_extra_error_and_csv_still_works(
    db, tmp_path, capsys, monkeypatch
) -> None:
    folder = _copy_store(db, tmp_path / "m")
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    rc, out, err = _run(["export", str(folder), "--format", "parquet"], capsys)
    assert (rc, out) == (2, "")
    assert err == (
        "ckik export: error: Parquet exports (--format parquet) need the package 'pyarrow', which is not "
        "installed: pip install 'ckik-qp[parquet]'\n"
    )
    assert sorted(p.name for p in folder.iterdir()) == ["sweep.sqlite"]
    assert _run(["export", str(folder), "--format", "csv"], capsys)[0] == 0
    _assert_equal(read_export(folder / "trials.csv"), load_trials(folder))


def test_read_export_refuses_other_files(tmp_path) -> None:
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(InvalidInput, match=r"^path: got '.*x\.csv', expected a file written by `ckik export`"):
        read_export(tmp_path / "x.csv")
    pq.write_table(pa.table({"a": [1]}), tmp_path / "x.parquet")
    with pytest.raises(InvalidInput, match=r"expected a file written by `ckik export` \(no ckik\.export metadata\)"):
        read_export(tmp_path / "x.parquet")


def test_a_bad_csv_cell_names_row_and_column(edge_db) -> None:
    path = export_trials(edge_db, "csv").path
    text = path.read_text().replace(",True,", ",yes,", 1)
    path.write_text(text)
    with pytest.raises(InvalidInput, match=r": row 1 \(converged\): got 'yes', expected a bool cell"):
        read_export(path)


# ------------------------------------------------------------ atomic writes
def test_a_failing_write_leaves_no_file_and_keeps_the_old_one(edge_db, monkeypatch, capsys) -> None:
    def fail(df, f) -> None:
        f.write(b"key,sweep\npartial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(export_module, "_write_csv", fail)
    rc, out, err = _run(["export", str(edge_db), "--format", "csv"], capsys)
    assert (rc, out, err) == (2, "", "ckik export: error: OSError: No space left on device\n")
    assert sorted(p.name for p in edge_db.iterdir() if not p.name.startswith("sweep.sqlite")) == []

    monkeypatch.undo()
    path = export_trials(edge_db, "csv").path
    before = path.read_bytes()
    monkeypatch.setattr(export_module, "_write_csv", fail)
    assert _run(["export", str(edge_db), "--format", "csv", "--force"], capsys)[0] == 2
    assert path.read_bytes() == before
    assert sorted(p.name for p in edge_db.iterdir() if not p.name.startswith("sweep.sqlite")) == ["trials.csv"]


def test_a_file_that_appears_during_the_export_is_not_replaced(edge_db, monkeypatch) -> None:
    write_csv = export_module._write_csv
    target = edge_db / "trials.csv"

    def racing(df, f) -> None:
        target.write_text("someone else's file\n")
        write_csv(df, f)

    monkeypatch.setattr(export_module, "_write_csv", racing)
    with pytest.raises(InvalidInput, match=r"^--out: got '.*trials\.csv', expected a path where no file exists"):
        export_trials(edge_db, "csv")
    assert target.read_text() == "someone else's file\n"
    assert sorted(p.name for p in edge_db.iterdir() if not p.name.startswith("sweep.sqlite")) == ["trials.csv"]


@pytest.mark.parametrize("how", ["ctrl-c", "kill"])
def test_an_interrupted_export_leaves_no_file(edge_db, monkeypatch, capsys, how) -> None:
    def interrupted(df, f) -> None:
        f.write(b"key,sweep\npartial")
        if how == "kill":
            os.kill(os.getpid(), signal.SIGTERM)  # `kill PID`: the command turns it into Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(export_module, "_write_csv", interrupted)
    previous = signal.getsignal(signal.SIGTERM)
    rc, out, err = _run(["export", str(edge_db), "--format", "csv"], capsys)
    assert (rc, out, err) == (130, "", "ckik export: interrupted; no partial file is left\n")
    assert sorted(p.name for p in edge_db.iterdir() if not p.name.startswith("sweep.sqlite")) == []
    assert signal.getsignal(signal.SIGTERM) == previous
