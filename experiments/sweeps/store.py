"""The sweep result store: one embedded SQLite database per output folder.

``ckik sweep CONFIG --out DIR`` writes ``DIR/sweep.sqlite``. Only the process that
runs the sweep writes to it (workers return rows, they never open the file); each
batch of rows a worker returns is inserted in **one transaction**, so after a kill
the database holds exactly the batches that were committed, never half of one.
The journal is SQLite's write-ahead log (``PRAGMA journal_mode=WAL``), which is
durable across a killed process and lets ``ckik table`` read while a sweep writes.

Schema (``SCHEMA_VERSION`` 1; documented for users in ``docs/sweeps.md``)::

    meta(key TEXT PRIMARY KEY, value TEXT)                 -- 'schema_version'
    sweeps(name TEXT PRIMARY KEY,                          -- one row per sweep in the folder
           fingerprint TEXT,                               -- sha256 of robot, settings, grid, sampler, seed
           config TEXT,                                    -- JSON description of the sweep
           source TEXT, created TEXT)                      -- config path, UTC time of the first run
    sweep_strategies(sweep TEXT, label TEXT, name TEXT,    -- every strategy label ever run in a sweep,
                     parameters TEXT, position INTEGER,    -- with its configured parameters (JSON)
                     PRIMARY KEY (sweep, label))
    trials(key TEXT PRIMARY KEY, ...)                      -- one row per (trial, grid point, strategy),
                                                           -- columns of TrialRow, lists/dicts as JSON

A sweep is resumable because a row's ``key`` (``sweep/trial/grid_point/label``)
identifies its inputs: the pairs depend only on the sampler, its options and the
seed, the grid point on ``grid:``, and both are pinned by the fingerprint. A
strategy label is pinned by its stored name and parameters; new labels may be
added to an existing sweep later.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from ckik_qp.exceptions import CkikError, InvalidInput

SCHEMA_VERSION = 1
#: File name of the database inside the output folder.
DB_NAME = "sweep.sqlite"

#: Failure reasons a row can carry (``None`` when converged).
FAILURES = ("max_iterations", "stalled", "qp_failed", "non_finite", "error")


@dataclass(frozen=True)
class TrialRow:
    """One stored outcome: one trial at one grid point with one strategy.

    Physical quantities in mm and rad, times in s (``wall_time_s``) and
    microseconds (``time_per_iteration_us``). Lists are plain Python lists so
    rows pickle small and serialise to JSON exactly (``repr`` round trip).

    Attributes:
        key: ``"{sweep}/{trial}/{grid_point}/{strategy}"``, unique.
        sweep: Sweep name.
        trial: Pair index, 0-based.
        grid_point: Index of the grid point in the product of ``grid:``.
        strategy: Strategy label.
        strategy_name: Registered strategy name.
        parameters: Effective strategy parameters.
        settings: Effective loop settings (``LoopSettings.to_mapping()``).
        grid: Grid key -> value applied to this row.
        robot: Robot name.
        sampler: Sampler kind.
        seed: Sweep seed.
        pair: Pair name (file sampler) or ``None``.
        start: Start configuration.
        target_position: Target position (3).
        target_rotation: Target rotation (3x3).
        target_configuration: Configuration the target came from, or ``None``.
        converged: Both thresholds met.
        iterations: Updates applied.
        position_error: Final ``eps_p`` (NaN for ``failure == "error"``).
        orientation_error: Final ``eps_R`` (NaN for ``"error"``).
        divergence: Largest rise of ``eps_p`` above its running minimum (NaN for ``"error"``).
        limit_violations: Updates in which the loop's guard clipped.
        max_limit_violation: Largest distance clipped.
        failure: ``None`` or one of :data:`FAILURES`.
        status: Strategy/backend status; for ``"error"`` ``"Type: message"``.
        final_configuration: Final configuration (``None`` for ``"error"``).
        wall_time_s: Wall time of the IK loop.
        time_per_iteration_us: ``1e6 * wall_time_s / max(iterations, 1)``.
    """

    key: str
    sweep: str
    trial: int
    grid_point: int
    strategy: str
    strategy_name: str
    parameters: dict[str, Any]
    settings: dict[str, Any]
    grid: dict[str, Any]
    robot: str
    sampler: str
    seed: int
    pair: str | None
    start: list[float]
    target_position: list[float]
    target_rotation: list[list[float]]
    target_configuration: list[float] | None
    converged: bool
    iterations: int
    position_error: float
    orientation_error: float
    divergence: float
    limit_violations: int
    max_limit_violation: float
    failure: str | None
    status: str
    final_configuration: list[float] | None
    wall_time_s: float
    time_per_iteration_us: float


#: Columns of ``trials`` stored as JSON text.
JSON_COLUMNS = frozenset(
    {
        "parameters",
        "settings",
        "grid",
        "start",
        "target_position",
        "target_rotation",
        "target_configuration",
        "final_configuration",
    }
)
COLUMNS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TrialRow))
_FLOAT_COLUMNS = frozenset(
    {
        "position_error",
        "orientation_error",
        "divergence",
        "max_limit_violation",
        "wall_time_s",
        "time_per_iteration_us",
    }
)
_INT_COLUMNS = frozenset({"trial", "grid_point", "seed", "iterations", "limit_violations"})
#: Columns that are measured, not computed from the inputs: they differ between two runs of the same sweep.
TIMING_COLUMNS = ("wall_time_s", "time_per_iteration_us")


def _sql_type(name: str) -> str:
    if name in JSON_COLUMNS:
        return "TEXT"
    hint = str(TrialRow.__annotations__[name])
    for py, sql in (("bool", "INTEGER"), ("int", "INTEGER"), ("float", "REAL"), ("str", "TEXT")):
        if hint.startswith(py):
            return sql
    return "TEXT"


_DDL = [
    "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
    "CREATE TABLE IF NOT EXISTS sweeps (name TEXT PRIMARY KEY, fingerprint TEXT NOT NULL, config TEXT NOT NULL,"
    " source TEXT, created TEXT NOT NULL)",
    "CREATE TABLE IF NOT EXISTS sweep_strategies (sweep TEXT NOT NULL REFERENCES sweeps(name), label TEXT NOT NULL,"
    " name TEXT NOT NULL, parameters TEXT NOT NULL, position INTEGER NOT NULL, PRIMARY KEY (sweep, label))",
    "CREATE TABLE IF NOT EXISTS trials ("
    + ", ".join(
        f"{c} {_sql_type(c)}" + (" PRIMARY KEY" if c == "key" else "") + (" NOT NULL" if c in ("sweep",) else "")
        for c in COLUMNS
    )
    + ")",
    "CREATE INDEX IF NOT EXISTS trials_by_sweep ON trials (sweep, trial, grid_point, strategy)",
]


@dataclass(frozen=True)
class SweepInfo:
    """A sweep recorded in a store.

    Attributes:
        name: Sweep name.
        fingerprint: Hash of the inputs that pin its rows.
        config: JSON description (robot, settings, grid, sampler, seed, trials, ...).
        source: Config file it was run from.
        created: UTC time of its first run (ISO 8601).
        strategies: Labels in the order they were first run.
    """

    name: str
    fingerprint: str
    config: dict[str, Any]
    source: str | None
    created: str
    strategies: tuple[str, ...]

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """Full grid keys (``"strategy.damping"``, ...) of the sweep."""
        return tuple(a["key"] for a in self.config.get("grid", []))


def database_path(directory: str | Path) -> Path:
    """``DIR/sweep.sqlite``; a path to a ``.sqlite`` file is returned unchanged."""
    p = Path(directory)
    return p if p.suffix == ".sqlite" else p / DB_NAME


def _os_reason(e: OSError) -> str:
    """``"FileExistsError: File exists"``: the exception type and the system's text."""
    return f"{type(e).__name__}: {e.strerror or e}"


def _dumps(value: Any) -> str | None:
    if value is None:
        return None
    return json.dumps(value, allow_nan=False, separators=(",", ":"))


def _float_or_none(x: float) -> float | None:
    return None if isinstance(x, float) and math.isnan(x) else x


#: Primary SQLite result codes of a write the file system refused: SQLITE_IOERR (10), SQLITE_FULL (13).
_WRITE_FAILURES = (10, 13)


#: Exception names, at the start of an error row's status, that say the trial never ran: its future was
#: cancelled or its connection lost (Dask). Such a row is not a result (docs/reliability.md).
INFRASTRUCTURE_ERRORS = (
    "CancelledError",
    "FutureCancelledError",
    "FuturesCancelledError",
    "ClosedClientError",
    "CommClosedError",
)


def _infrastructure_status(status: str | None) -> bool:
    """Whether an error row's status names an infrastructure failure (:data:`INFRASTRUCTURE_ERRORS`)."""
    name = (status or "").partition(":")[0].strip().rpartition(".")[2]
    return name in INFRASTRUCTURE_ERRORS


class StoreError(CkikError):
    """SQLite could not write the store (disk full, I/O error); every transaction committed before is intact.

    Attributes:
        path: The database file.
        reason: SQLite's message and result code name.
    """

    def __init__(self, path: Path, error: sqlite3.OperationalError) -> None:
        self.path = path
        self.reason = f"{error} ({getattr(error, 'sqlite_errorname', 'SQLITE_ERROR')})"
        super().__init__(
            f"cannot write {path}: {self.reason}; the rows stored before are intact: "
            "free some space and run the same command to resume"
        )


class Store:
    """The SQLite database of one output folder.

    Args:
        directory: The output folder (created when ``create``), or a ``.sqlite`` path.
        create: Create the folder and the schema if missing; otherwise a missing
            database raises :class:`InvalidInput`.
    """

    def __init__(self, directory: str | Path, *, create: bool = True) -> None:
        self.path = database_path(directory)
        field = "--out" if create else "DIR"  # the folder a sweep writes, or one a report reads
        if not self.path.exists():
            if not create:
                raise InvalidInput(
                    "DIR", str(directory), f"a folder holding {DB_NAME} (written by `ckik sweep ... --out DIR`)"
                )
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:  # e.g. the path (or a parent) is a file
                raise InvalidInput(field, str(directory), f"a folder that can be created ({_os_reason(e)})") from None
        try:
            # Autocommit mode: every transaction is an explicit BEGIN ... COMMIT (see transaction()).
            self.conn = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable across a killed process
            self.conn.execute("PRAGMA foreign_keys=ON")
            if create:
                with self.transaction() as c:
                    for stmt in _DDL:
                        c.execute(stmt)
                    c.execute(
                        "INSERT OR IGNORE INTO meta (key, value) VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
                    )
        except sqlite3.DatabaseError as e:  # not a database, a folder, read-only, ...
            expected = f"a folder whose {DB_NAME} SQLite can open and write ({e})"
            raise InvalidInput(field, str(directory), expected) from None
        version = self._meta("schema_version")
        if version is None:
            raise InvalidInput("DIR", str(directory), f"a sweep database ({self.path} has no ckik schema)")
        if int(version) != SCHEMA_VERSION:
            raise InvalidInput(str(self.path), int(version), f"schema version {SCHEMA_VERSION}")

    # --------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Close the connection."""
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _meta(self, key: str) -> str | None:
        try:
            row = self.conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        except sqlite3.OperationalError:
            return None
        return None if row is None else str(row[0])

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One ``BEGIN IMMEDIATE ... COMMIT`` (rolled back if the block raises).

        Raises:
            StoreError: SQLite could not write the file (disk full, I/O error);
                nothing of this transaction is stored, everything before it is.
        """
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            try:
                yield self.conn
            except BaseException:
                if self.conn.in_transaction:  # SQLite already rolled back after some errors
                    self.conn.execute("ROLLBACK")
                raise
            self.conn.execute("COMMIT")
        except sqlite3.OperationalError as e:
            if getattr(e, "sqlite_errorcode", None) is not None and e.sqlite_errorcode & 0xFF in _WRITE_FAILURES:
                if self.conn.in_transaction:
                    self.conn.execute("ROLLBACK")
                raise StoreError(self.path, e) from None
            raise

    # ------------------------------------------------------------ sweeps
    def register_sweep(
        self,
        name: str,
        fingerprint: str,
        config: Mapping[str, Any],
        strategies: Sequence[tuple[str, str, Mapping[str, Any]]],
        source: str | None = None,
    ) -> None:
        """Record a sweep (first run) or check that a rerun matches it.

        Args:
            name: Sweep name.
            fingerprint: Hash of robot, settings, grid, sampler and seed.
            config: JSON-friendly description.
            strategies: ``(label, name, parameters)`` of every strategy of this run.
            source: Config file path.

        Raises:
            InvalidInput: The folder holds a sweep of this name with another
                fingerprint, or a label with other name or parameters.
        """
        with self.transaction() as c:
            row = c.execute("SELECT fingerprint FROM sweeps WHERE name = ?", (name,)).fetchone()
            if row is None:
                created = datetime.now(UTC).isoformat(timespec="seconds")
                c.execute(
                    "INSERT INTO sweeps (name, fingerprint, config, source, created) VALUES (?, ?, ?, ?, ?)",
                    (name, fingerprint, _dumps(dict(config)), source, created),
                )
            elif row[0] != fingerprint:
                raise InvalidInput(
                    f"--out {self.path.parent}",
                    name,
                    "a sweep name not used in this folder with another configuration (the stored sweep of this "
                    "name has other robot, settings, grid, sampler or seed): use another --out or another name:",
                )
            known = {
                r[0]: (r[1], json.loads(r[2]))
                for r in c.execute("SELECT label, name, parameters FROM sweep_strategies WHERE sweep = ?", (name,))
            }
            position = len(known)
            for label, sname, params in strategies:
                if label in known:
                    if known[label] != (sname, json.loads(_dumps(dict(params)) or "{}")):
                        raise InvalidInput(
                            f"strategies[{label}]",
                            {"name": sname, **params},
                            f"the name and parameters this label had in {self.path} "
                            f"({known[label][0]} {known[label][1]}); give the changed strategy a new label",
                        )
                    continue
                c.execute(
                    "INSERT INTO sweep_strategies (sweep, label, name, parameters, position) VALUES (?, ?, ?, ?, ?)",
                    (name, label, sname, _dumps(dict(params)), position),
                )
                position += 1

    def sweeps(self) -> list[SweepInfo]:
        """Every sweep in the store, in the order they were first run."""
        out = []
        for name, fp, config, source, created in self.conn.execute(
            "SELECT name, fingerprint, config, source, created FROM sweeps ORDER BY rowid"
        ):
            labels = tuple(
                r[0]
                for r in self.conn.execute(
                    "SELECT label FROM sweep_strategies WHERE sweep = ? ORDER BY position", (name,)
                )
            )
            out.append(SweepInfo(name, fp, json.loads(config), source, created, labels))
        return out

    # -------------------------------------------------------------- rows
    def done_keys(self, sweep: str) -> set[str]:
        """Keys of the rows already stored for ``sweep``."""
        return {r[0] for r in self.conn.execute("SELECT key FROM trials WHERE sweep = ?", (sweep,))}

    def stored_settings(self, sweep: str) -> dict[tuple[str, int], dict[str, Any]]:
        """The loop settings of one stored row per (strategy label, grid point) of ``sweep``.

        Every row of a label at a grid point is run with the same settings, so one row tells them.
        """
        query = "SELECT strategy, grid_point, MIN(settings) FROM trials WHERE sweep = ? GROUP BY strategy, grid_point"
        return {(str(label), int(point)): json.loads(text) for label, point, text in self.conn.execute(query, (sweep,))}

    def write(self, rows: Iterable[TrialRow]) -> int:
        """Insert ``rows`` in one transaction; returns how many were new.

        A key already present is left as it is (the same key always carries the
        same inputs, and a rerun of a deterministic trial gives the same outcome).

        Raises:
            InvalidInput: A row is an ``error`` whose status is an infrastructure
                failure (:data:`INFRASTRUCTURE_ERRORS`): its trial never ran, so it is
                not a result. Nothing of ``rows`` is stored.
        """
        rows = list(rows)
        lost = [r for r in rows if r.failure == "error" and _infrastructure_status(r.status)]
        if lost:  # a second line of defence: the executors never emit such rows
            raise InvalidInput(
                "rows",
                [r.key for r in lost[:3]],
                f"rows of trials that ran (not stored: {lost[0].status.splitlines()[0]!r}, an infrastructure "
                "failure; a resume computes them)",
            )
        records = [self._record(r) for r in rows]
        if not records:
            return 0
        sql = f"INSERT OR IGNORE INTO trials ({', '.join(COLUMNS)}) VALUES ({', '.join('?' * len(COLUMNS))})"
        with self.transaction() as c:
            before = c.total_changes
            c.executemany(sql, records)
            return c.total_changes - before

    @staticmethod
    def _record(row: TrialRow) -> tuple[Any, ...]:
        out: list[Any] = []
        for name in COLUMNS:
            v = getattr(row, name)
            if name in JSON_COLUMNS:
                v = _dumps(v)
            elif isinstance(v, bool):
                v = int(v)
            elif isinstance(v, float):
                v = _float_or_none(v)
            out.append(v)
        return tuple(out)

    def count(self, sweep: str | None = None) -> int:
        """Number of stored rows (of one sweep, or all)."""
        if sweep is None:
            return int(self.conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0])
        return int(self.conn.execute("SELECT COUNT(*) FROM trials WHERE sweep = ?", (sweep,)).fetchone()[0])

    def frame(self, sweep: str | None = None, columns: Sequence[str] | None = None) -> pd.DataFrame:
        """The rows as a DataFrame (see :func:`load_trials`).

        Args:
            sweep: Only this sweep.
            columns: Only these columns of :data:`COLUMNS` (``grid`` is always read, for
                the grid columns), in storage order rather than sorted. Reading the
                few columns a summary needs, and not the configurations of every
                row, is what keeps ``ckik table`` on a million rows within seconds.
                The decoded JSON values of such a frame are shared between rows
                with the same text: read them, do not change them in place.
        """
        wanted = COLUMNS if columns is None else tuple(c for c in COLUMNS if c in columns or c == "grid")
        unknown = sorted(set(columns or ()) - set(COLUMNS))
        if unknown:
            raise InvalidInput("columns", unknown, f"names of stored columns: {', '.join(COLUMNS)}")
        sql = f"SELECT {', '.join(wanted)} FROM trials"
        params: tuple[Any, ...] = ()
        if sweep is not None:
            sql += " WHERE sweep = ?"
            params = (sweep,)
        if columns is None:  # a summary's order is its own: a sequential scan reads faster than the index
            sql += " ORDER BY sweep, trial, grid_point, strategy"
        records = self.conn.execute(sql, params).fetchall()
        data: dict[str, pd.Series] = {}
        for j, c in enumerate(wanted):
            values = [r[j] for r in records]
            if c in JSON_COLUMNS and columns is not None:
                decoded: dict[str, Any] = {}
                data[c] = pd.Series(
                    [None if v is None else decoded[v] if v in decoded else decoded.setdefault(v, json.loads(v))
                     for v in values],
                    dtype=object,
                )  # fmt: skip
            elif c in JSON_COLUMNS:
                data[c] = pd.Series([None if v is None else json.loads(v) for v in values], dtype=object)
            elif c in _FLOAT_COLUMNS:
                data[c] = pd.Series([math.nan if v is None else float(v) for v in values], dtype=float)
            elif c == "converged":
                data[c] = pd.Series([bool(v) for v in values], dtype=bool)
            elif c in _INT_COLUMNS:
                data[c] = pd.Series(values, dtype="int64")
            else:  # text; object dtype keeps None as None (failure, pair)
                data[c] = pd.Series(values, dtype=object)
        df = pd.DataFrame(data)
        # Grid columns from the distinct grid texts (a sweep has a handful), mapped onto the rows.
        texts = pd.Series([r[wanted.index("grid")] for r in records], dtype=object)
        grids = {t: json.loads(t) for t in texts.dropna().unique()}
        keys: list[str] = []
        for info in self.sweeps():
            keys += [k for k in info.grid_keys if k not in keys]
        for g in grids.values():
            keys += [k for k in g if k not in keys]
        by_column: dict[str, list[str]] = {}
        for k in keys:
            by_column.setdefault(grid_column(k), []).append(k)
        for col, ks in by_column.items():
            if col in COLUMNS:
                raise InvalidInput(f"grid.{ks[0]}", ks[0], f"a grid key whose last component is not the column {col!r}")
            # sweeps of one folder may name the same column by different keys (settings.damping, strategy.damping)
            value = {t: next((g[k] for k in ks if k in g), None) for t, g in grids.items()}
            df[col] = pd.Series([value.get(t) if t is not None else None for t in texts], dtype=object)
        return df


def grid_column(key: str) -> str:
    """Column name of a grid key: its last component (``strategy.damping`` -> ``damping``)."""
    return key.rsplit(".", 1)[-1]


def load_trials(directory: str | Path, sweep: str | None = None) -> pd.DataFrame:
    """Every stored row of a sweep folder as a DataFrame.

    One row per (trial, grid point, strategy), sorted by sweep, trial, grid point
    and label; the columns of :class:`TrialRow` (JSON columns decoded into lists
    and dicts, ``converged`` as bool, NaN where a float is missing) plus one column
    per grid key, named by :func:`grid_column`, ``None`` where the key does not
    apply to the row's strategy.

    Args:
        directory: The ``--out`` folder of ``ckik sweep`` (or the ``.sqlite`` file).
        sweep: Only this sweep (default: all sweeps in the folder).

    Raises:
        InvalidInput: No sweep database there.
    """
    with Store(directory, create=False) as store:
        return store.frame(sweep)


def load_sweeps(directory: str | Path) -> list[SweepInfo]:
    """The sweeps recorded in a folder (names, configs, strategy labels in run order)."""
    with Store(directory, create=False) as store:
        return store.sweeps()
