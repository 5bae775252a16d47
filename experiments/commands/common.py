"""Helpers shared by several sub-commands."""

from __future__ import annotations

import contextlib
import json
import math
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from ckik_qp.exceptions import InvalidInput

if TYPE_CHECKING:
    from ckik_qp.model.robot import Robot


def robot_argument(value: str) -> Robot:
    """``--robot``: a preset name, or a YAML file holding a robot description."""
    from ckik_qp.model.robot import PRESETS, Robot
    from experiments.config.yamlio import load_yaml

    if value in PRESETS:
        return Robot.from_mapping(value, "--robot")
    if value.endswith((".yaml", ".yml")) or Path(value).is_file():
        data = load_yaml(value)
        if isinstance(data, dict) and "robot" in data:
            data = data["robot"]
        return Robot.from_mapping(data, f"--robot {value}")
    raise InvalidInput("--robot", value, "a preset (" + ", ".join(sorted(PRESETS)) + ") or a YAML file")


def output_folder(value: str | Path, field: str = "--out") -> Path:
    """An output folder for figures: created if missing (with its parents).

    Raises:
        InvalidInput: The path, or a parent of it, is a file, or cannot be created.
    """
    p = Path(value)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InvalidInput(
            field, str(value), f"a folder that can be created ({type(e).__name__}: {e.strerror or e})"
        ) from None
    return p


def finite_json(obj: Any) -> Any:
    """``obj`` with every non-finite float (``inf``, ``-inf``, ``nan``) replaced by ``None``.

    JSON has no Infinity or NaN (RFC 8259); ``json.dump`` would write them as the
    non-standard tokens ``Infinity`` and ``NaN``, which strict parsers reject. A
    non-finite number is printed as ``null``, as JavaScript's ``JSON.stringify`` does.
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_json(v) for v in obj]
    return obj


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented, strict JSON to stdout (non-finite numbers as ``null``: :func:`finite_json`)."""
    json.dump(finite_json(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def settings_overrides(items: list[str]) -> dict[str, Any]:
    """``--set KEY=VALUE`` options as a mapping; values are read as YAML (``1e-3`` is a float)."""
    from experiments.config.yamlio import parse_yaml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InvalidInput("--set", item, "KEY=VALUE, e.g. theta_boundary=reflect")
        out[key.strip()] = parse_yaml(value, f"--set {key.strip()}")
    return out


def add_set_option(parser: Any) -> None:
    """The repeatable ``--set KEY=VALUE`` option of the commands that run a file (see :func:`settings_overrides`)."""
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a settings key, e.g. --set theta_boundary=reflect (repeatable)",
    )


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, ``kill PID`` (SIGTERM) raises ``KeyboardInterrupt``: it stops as cleanly as Ctrl-C."""
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
