"""``file``: start/target pairs read from a CSV or YAML file.

The path is relative to the directory of the sweep config. Trial ``i`` is the
``i``-th pair of the file; ``trials`` (default: every pair) may not exceed their
number; the seed plays no role. Every start must lie within the robot's limits.

CSV: a header row, then one pair per row; blank lines are skipped, and so are
lines starting with ``#`` before the header (after it, ``#1`` is a pair name).
Columns (names from the robot's variables, in any order):

* ``name`` (optional): a label for the pair;
* ``start_L0, start_phi, start_theta1, start_delta1, ...``: the start (mm, rad);
* the target, either as a configuration, ``target_L0, target_phi, ...``, or as a
  pose, ``target_x, target_y, target_z`` (mm) with ``target_rx, target_ry,
  target_rz`` (rotation vector: axis times angle, rad).

YAML: a mapping with one key ``pairs``, a list of entries of the same form as the
cases of a case file (``name`` optional)::

    pairs:
      - name: table3-1
        start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]
        target: {configuration: [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679]}
      - start: [29.0, -1.0, 1.3, -1.3, 2.0, -1.5]
        target: {position: [10, -40, 150], axis_angle: [0.1, 0.0, 0.3]}   # or rotation: 3x3
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.task import Target
from experiments.config.cases import TargetSpec, build_target
from experiments.config.schema import Real, StrictModel, validate
from experiments.config.yamlio import parse_yaml
from experiments.sweeps.samplers.base import Pair, Sampler


class FileOptions(StrictModel):
    """Keys of ``sampler:`` for ``kind: file``."""

    path: str
    format: Literal["auto", "csv", "yaml"] = "auto"


class PairSpec(StrictModel):
    """One entry of ``pairs:`` in a YAML pair file."""

    name: str | None = None
    start: list[Real]
    target: TargetSpec


class PairFileSpec(StrictModel):
    """The top level of a YAML pair file."""

    pairs: list[PairSpec] = Field(min_length=1)


class FileSampler(Sampler):
    """Pairs read from a CSV or YAML file, in file order."""

    kind = "file"
    summary = "start/target pairs read from a CSV or YAML file"
    Options = FileOptions
    options: FileOptions

    def check(self) -> None:
        where = f"{self.field}.path"
        path = Path(self.options.path)
        if not path.is_absolute():
            path = self.base_dir / path
        try:
            raw = path.read_bytes()
        except OSError as e:
            raise InvalidInput(where, self.options.path, f"a readable pair file ({type(e).__name__}: {path})") from None
        fmt = self.options.format
        if fmt == "auto":
            suffix = path.suffix.lower()
            if suffix == ".csv":
                fmt = "csv"
            elif suffix in (".yaml", ".yml"):
                fmt = "yaml"
            else:
                raise InvalidInput(where, self.options.path, "a .csv, .yaml or .yml file (or set format: csv|yaml)")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InvalidInput(where, self.options.path, "a UTF-8 text file") from None
        self.path = path
        self.digest = hashlib.sha256(raw).hexdigest()
        try:
            self.items = self._read_csv(text) if fmt == "csv" else self._read_yaml(text)
        except csv.Error as e:  # e.g. a field over the csv module's size limit
            raise InvalidInput(where, self.options.path, f"a CSV file the csv module can read ({e})") from None
        if not self.items:
            raise InvalidInput(where, self.options.path, "a file with at least one pair")

    def available(self) -> int:
        return len(self.items)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "sha256": self.digest}

    def draw(self, rng: np.random.Generator, trial: int) -> Pair:
        return self.items[trial]

    # ------------------------------------------------------------ readers
    def _read_yaml(self, text: str) -> list[Pair]:
        src = str(self.path)
        try:
            spec = validate(PairFileSpec, parse_yaml(text, src))
        except InvalidInput as e:
            raise InvalidInput(f"{src}: {e.field}", e.value, e.expected) from None
        out = []
        for i, p in enumerate(spec.pairs):
            where = f"{src}: pairs[{i}]"
            start = self.robot.check_configuration(p.start, f"{where}.start")
            target, q = build_target(self.robot, p.target, f"{where}.target")
            out.append(Pair(start, target, q, p.name))
        return out

    def _read_csv(self, text: str) -> list[Pair]:
        src = str(self.path)
        names = self.robot.names
        lines = [(k + 1, line) for k, line in enumerate(text.splitlines()) if line.strip()]
        while lines and lines[0][1].lstrip().startswith("#"):
            lines.pop(0)
        if not lines:
            return []
        header_line, header_text = lines[0]
        header = [h.strip() for h in next(csv.reader(io.StringIO(header_text)))]
        start_cols = [f"start_{n}" for n in names]
        conf_cols = [f"target_{n}" for n in names]
        pose_cols = ["target_x", "target_y", "target_z", "target_rx", "target_ry", "target_rz"]
        if set(conf_cols) <= set(header):
            target_cols, pose = conf_cols, False
        elif set(pose_cols) <= set(header):
            target_cols, pose = pose_cols, True
        else:
            raise InvalidInput(
                f"{src}:{header_line} (header)",
                header,
                f"columns {', '.join(start_cols)} and either {', '.join(conf_cols)} or {', '.join(pose_cols)}",
            )
        allowed = {"name", *start_cols, *target_cols}
        for h in header:
            if h not in allowed:
                raise InvalidInput(f"{src}:{header_line} (header)", h, "one of " + ", ".join(sorted(allowed)))
        for c in start_cols:
            if c not in header:
                raise InvalidInput(f"{src}:{header_line} (header)", header, f"a column {c!r}")
        if len(set(header)) != len(header):
            raise InvalidInput(f"{src}:{header_line} (header)", header, "column names without repeats")
        out = []
        for lineno, line in lines[1:]:
            cells = [c.strip() for c in next(csv.reader(io.StringIO(line)))]
            if len(cells) != len(header):
                raise InvalidInput(f"{src}:{lineno}", line, f"{len(header)} comma-separated values (got {len(cells)})")
            row = dict(zip(header, cells, strict=True))
            values = {c: _number(f"{src}:{lineno} ({c})", row[c]) for c in (*start_cols, *target_cols)}
            start = self.robot.check_configuration([values[c] for c in start_cols], f"{src}:{lineno} start")
            t = np.array([values[c] for c in target_cols])
            name = row.get("name") or None
            if pose:
                try:
                    target = Target.from_axis_angle(t[:3], t[3:])
                except InvalidInput as e:
                    raise InvalidInput(f"{src}:{lineno} {e.field}", e.value, e.expected) from None
                out.append(Pair(start, target, None, name))
            else:
                q = self.robot.check_configuration(t, f"{src}:{lineno} target", within_limits=False)
                out.append(Pair(start, Target.from_configuration(self.robot, q), q, name))
        return out


def _number(field: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise InvalidInput(field, text, "a real number") from None
    if not math.isfinite(x):
        raise InvalidInput(field, text, "a finite real number")
    return x
