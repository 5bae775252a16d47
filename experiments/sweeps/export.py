"""Export the rows of a sweep store to one Parquet or CSV file (``ckik export``), and read such a file back.

The file holds the frame of :func:`experiments.sweeps.store.load_trials`: one row
per (trial, grid point, strategy), its columns in the same order, with one
encoding per kind of column (the table for users is in ``docs/sweeps.md``):

* text: Parquet ``string``; CSV the text (an empty cell is None in ``pair`` and ``failure``);
* integers: ``int64``; CSV decimal;
* floats: ``double``, NaN as null; CSV ``repr`` of the float, NaN as an empty cell;
* ``converged``: ``bool``; CSV ``True`` / ``False``;
* vectors (``start``, ...): ``list<double>``, ``target_rotation`` ``list<list<double>>``;
  CSV a JSON array; None as null / an empty cell;
* mappings (``parameters``, ``settings``, ``grid``): JSON text in both;
* grid columns: in Parquet the one type of all their values (``double``, ``int64``,
  ``bool``, ``string``; ints mixed with floats ``double``, see :func:`grid_kind`),
  else JSON text; in CSV always a JSON value; None as null / an empty cell.

A Parquet file carries, in its schema's metadata under ``ckik.export``, which
columns are JSON text and which are grid columns. Every JSON value is strict
(RFC 8259) and written as the store writes it, so floats read back exactly.
:func:`read_export` reads either format back into a frame equal to
``load_trials``'s (dtypes included).

The file is written next to its final path under a temporary name, flushed to
disk, then renamed: a crash or Ctrl-C leaves either no file or the whole file.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import secrets
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import pandas as pd

from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.extras import require
from experiments.sweeps.store import COLUMNS, SCHEMA_VERSION, Store, TrialRow, database_path

#: Output formats of ``ckik export`` (:data:`experiments.commands.export.FORMATS` equals it; a test checks).
FORMATS = ("parquet", "csv")
#: Key of the Parquet schema metadata that describes the file.
METADATA_KEY = b"ckik.export"
#: Version of the export layout (the metadata's ``export_version``).
EXPORT_VERSION = 1
_PARQUET_MAGIC = b"PAR1"
#: What needs pyarrow, in the message of :class:`~ckik_qp.exceptions.MissingExtra`.
_FEATURE = "Parquet exports (--format parquet)"

#: Kind of a column, from its :class:`TrialRow` annotation.
_KIND_OF_ANNOTATION = {
    "str": "text",
    "str | None": "text",
    "int": "int",
    "float": "float",
    "bool": "bool",
    "list[float]": "vector",
    "list[float] | None": "vector",
    "list[list[float]]": "matrix",
    "dict[str, Any]": "mapping",
}
#: Kind of every column of the store (an import error if :class:`TrialRow` gains an annotation not above).
KINDS: dict[str, str] = {c: _KIND_OF_ANNOTATION[str(TrialRow.__annotations__[c])] for c in COLUMNS}
#: Columns that may hold None (the others never do; NaN of a float column is not None).
NULLABLE = frozenset(c for c in COLUMNS if str(TrialRow.__annotations__[c]).endswith("| None"))
#: Largest integer a double holds exactly: a grid column mixing ints and floats is ``double`` only within it.
_EXACT_INT = 2**53


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_trials` wrote.

    Attributes:
        path: The file.
        rows: Rows written.
        columns: Columns written (those of :data:`COLUMNS`, then one per grid key).
    """

    path: Path
    rows: int
    columns: int


def default_path(directory: str | Path, fmt: str, sweep: str | None = None) -> Path:
    """``DIR/trials.<fmt>``, or ``DIR/trials-<sweep>.<fmt>`` for one sweep (DIR: the folder of the database)."""
    stem = "trials" if sweep is None else f"trials-{sweep}"
    return database_path(directory).parent / f"{stem}.{fmt}"


def grid_kind(values: Iterable[Any]) -> str:
    """Kind of a grid column: ``"bool"``, ``"int"``, ``"float"``, ``"text"`` or ``"json"``.

    The non-None values decide: all of one type (bool, int, float, str) give that
    kind; ints mixed with floats give ``"float"`` when every int is exactly a double
    (an int ``0`` then reads back as ``0.0``, equal to it); anything else (strings
    mixed with numbers, a bool among numbers, no value at all) gives ``"json"``.
    """
    types = set()
    big = False
    for v in values:
        if v is None:
            continue
        t = type(v)
        types.add(t)
        if t is int and abs(v) > _EXACT_INT:
            big = True
    if len(types) == 1:
        return {bool: "bool", int: "int", float: "float", str: "text"}.get(types.pop(), "json")
    if types == {int, float} and not big:
        return "float"
    return "json"


#: Strict, compact JSON, as the store writes it (one encoder: ``json.dumps`` with options builds one per call).
_ENCODER = json.JSONEncoder(allow_nan=False, separators=(",", ":"))


def _json(value: Any) -> str | None:
    """Strict, compact JSON (as the store writes it), or None for None."""
    return None if value is None else _ENCODER.encode(value)


# ------------------------------------------------------------------ writing
def export_trials(
    directory: str | Path,
    fmt: str,
    out: str | Path | None = None,
    *,
    sweep: str | None = None,
    force: bool = False,
) -> ExportResult:
    """Write the rows of a sweep folder to one Parquet or CSV file.

    Args:
        directory: The ``--out`` folder of ``ckik sweep`` (or its ``.sqlite`` file).
        fmt: ``"parquet"`` or ``"csv"`` (:data:`FORMATS`).
        out: The file to write; default :func:`default_path`. Missing parent
            folders are created.
        sweep: Only this sweep of the folder (default: every sweep).
        force: Replace ``out`` if it exists (default: refuse).

    Returns:
        The path written and its numbers of rows and columns.

    Raises:
        MissingExtra: ``fmt == "parquet"`` and pyarrow is not installed.
        InvalidInput: No sweep database in ``directory``, no row to export,
            ``out`` exists (without ``force``) or is a folder, or its folder
            cannot be created.
        UnknownName: ``fmt`` is not a format, or ``sweep`` not a sweep of the folder.
    """
    if fmt not in FORMATS:
        raise UnknownName("--format", fmt, FORMATS)
    if fmt == "parquet":  # before reading anything: the one-line error of the missing extra
        require("pyarrow", "parquet", _FEATURE)
    with Store(directory, create=False) as store:
        names = [s.name for s in store.sweeps()]
        if sweep is not None and sweep not in names:
            raise UnknownName("--sweep", sweep, names, f"sweeps in {store.path}")
        path = Path(out) if out is not None else default_path(directory, fmt, sweep)
        _check_target(path, force)
        df = store.frame(sweep)
    if df.empty:
        what = "a sweep folder with at least one stored row" + ("" if sweep is None else f" of sweep {sweep!r}")
        raise InvalidInput("DIR", str(directory), what)
    grid = {c: grid_kind(df[c]) for c in df.columns if c not in KINDS}
    if fmt == "parquet":
        import pyarrow.parquet as pq

        table = _arrow_table(df, grid)
        _write_atomically(path, lambda f: pq.write_table(table, f, compression="zstd"), force)
    else:
        _write_atomically(path, lambda f: _write_csv(df, f), force)
    return ExportResult(path, len(df), len(df.columns))


#: What ``--out`` must be without ``--force``.
_NO_FILE = "a path where no file exists (pass --force to replace the file)"


def _check_target(path: Path, force: bool) -> None:
    """Refuse a folder, or an existing file without ``force``."""
    if path.is_dir():
        raise InvalidInput("--out", str(path), "a file path (this is a folder)")
    if path.exists() and not force:
        raise InvalidInput("--out", str(path), _NO_FILE)


def _write_atomically(path: Path, write: Callable[[IO[bytes]], None], force: bool) -> None:
    """Write ``path`` through a temporary file in its folder, flushed to disk, then renamed.

    Without ``force`` the rename does not replace a file that appeared meanwhile
    (a hard link, which fails if ``path`` exists; where the file system has no hard
    links, a check just before the rename).
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # e.g. a parent is a file
        reason = f"{type(e).__name__}: {e.strerror or e}"
        raise InvalidInput("--out", str(path), f"a file path whose folder can be created ({reason})") from None
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "xb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        if force:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)
            except FileExistsError:  # the file appeared while this export ran
                raise InvalidInput("--out", str(path), _NO_FILE) from None
            except OSError:  # no hard links on this file system (FAT, some network shares)
                _check_target(path, force)
                os.replace(tmp, path)
        _fsync_folder(path.parent)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where folders can be opened; not on Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def _arrow_table(df: pd.DataFrame, grid: dict[str, str]) -> Any:
    """The frame as a ``pyarrow.Table`` of the documented schema (with its ``ckik.export`` metadata)."""
    pa = require("pyarrow", "parquet", _FEATURE)
    types = {
        "text": pa.string(),
        "int": pa.int64(),
        "float": pa.float64(),
        "bool": pa.bool_(),
        "vector": pa.list_(pa.float64()),
        "matrix": pa.list_(pa.list_(pa.float64())),
        "mapping": pa.string(),
        "json": pa.string(),
    }
    arrays, fields = [], []
    for c in df.columns:
        kind = KINDS.get(c) or grid[c]
        values = df[c].tolist()
        if kind in ("mapping", "json"):
            values = [_json(v) for v in values]
        nullable = c not in KINDS or c in NULLABLE or kind == "float"
        arrays.append(pa.array(values, type=types[kind], from_pandas=True))  # from_pandas: NaN -> null
        fields.append(pa.field(c, types[kind], nullable=nullable))
    meta = {
        "export_version": EXPORT_VERSION,
        "store_schema_version": SCHEMA_VERSION,
        "json_columns": [c for c in df.columns if (KINDS.get(c) or grid[c]) in ("mapping", "json")],
        "grid_columns": list(grid),
    }
    schema = pa.schema(fields, metadata={METADATA_KEY: json.dumps(meta).encode()})
    return pa.Table.from_arrays(arrays, schema=schema)


def _csv_cell(kind: str) -> Callable[[Any], str]:
    """The encoder of one column's CSV cells."""
    if kind == "text":
        return lambda v: "" if v is None else str(v)
    if kind == "int":
        return lambda v: str(int(v))
    if kind == "float":
        return lambda v: "" if math.isnan(v) else repr(float(v))
    if kind == "bool":
        return lambda v: "True" if v else "False"
    return lambda v: _json(v) or ""  # vectors, matrices, mappings and every grid column: JSON


def _write_csv(df: pd.DataFrame, f: IO[bytes]) -> None:
    text = io.TextIOWrapper(f, encoding="utf-8", newline="")
    writer = csv.writer(text, lineterminator="\n")
    columns = list(df.columns)
    writer.writerow(columns)
    cells = [_csv_cell(KINDS.get(c, "json")) for c in columns]
    for row in zip(*(df[c].tolist() for c in columns), strict=True):
        writer.writerow([cell(v) for cell, v in zip(cells, row, strict=True)])
    text.flush()
    text.detach()  # the caller flushes and closes ``f``


# ------------------------------------------------------------------ reading
def read_export(path: str | Path) -> pd.DataFrame:
    """A file written by ``ckik export`` as the frame :func:`~experiments.sweeps.store.load_trials` gives.

    The format is recognised by the file's content (Parquet's ``PAR1`` magic
    number), not its name. JSON cells are decoded, lists read as Python lists,
    null floats as NaN, and grid columns hold Python values or None (object dtype).

    Raises:
        InvalidInput: The file cannot be read or was not written by ``ckik export``.
        MissingExtra: A Parquet file and no pyarrow.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            magic = f.read(4)
    except OSError as e:
        raise InvalidInput("path", str(p), f"a readable file ({type(e).__name__}: {e.strerror or e})") from None
    return _read_parquet(p) if magic == _PARQUET_MAGIC else _read_csv(p)


def _series(name: str, values: list[Any], kind: str) -> pd.Series:
    """A column with the dtype of :meth:`Store.frame`."""
    if kind == "float":
        return pd.Series([math.nan if v is None else float(v) for v in values], dtype=float, name=name)
    if kind == "int":
        return pd.Series(values, dtype="int64", name=name)
    if kind == "bool":
        return pd.Series(values, dtype=bool, name=name)
    return pd.Series(values, dtype=object, name=name)


def _read_parquet(path: Path) -> pd.DataFrame:
    require("pyarrow", "parquet", "Parquet files")
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise InvalidInput("path", str(path), f"a file written by `ckik export` (no {METADATA_KEY.decode()} metadata)")
    meta = json.loads(raw)
    as_json = set(meta["json_columns"])
    data = {}
    for name in table.column_names:
        values = table.column(name).to_pylist()
        if name in as_json:
            values = [None if v is None else json.loads(v) for v in values]
        data[name] = _series(name, values, KINDS.get(name, "json"))
    return pd.DataFrame(data)


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise InvalidInput("path", str(path), f"a UTF-8 CSV file written by `ckik export` ({e})") from None
    if not rows or not set(COLUMNS) <= set(rows[0]):
        raise InvalidInput("path", str(path), "a file written by `ckik export` (a header with the store's columns)")
    header, body = rows[0], rows[1:]
    data = {}
    for j, name in enumerate(header):
        kind = KINDS.get(name, "json")
        decode = _csv_decoder(kind, nullable=name in NULLABLE)
        values = []
        for i, row in enumerate(body):
            cell = row[j] if j < len(row) else ""
            try:
                values.append(decode(cell))
            except (ValueError, KeyError):
                where = f"{path}: row {i + 1} ({name})"
                raise InvalidInput(where, cell, f"a {kind} cell as `ckik export` writes it") from None
        data[name] = _series(name, values, kind)
    return pd.DataFrame(data)


def _csv_decoder(kind: str, nullable: bool) -> Callable[[str], Any]:
    if kind == "text":
        return (lambda s: s or None) if nullable else (lambda s: s)
    if kind == "int":
        return int
    if kind == "float":
        return lambda s: float(s) if s else math.nan
    if kind == "bool":
        return {"True": True, "False": False}.__getitem__
    return lambda s: json.loads(s) if s else None
