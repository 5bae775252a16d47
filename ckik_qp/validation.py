"""Input checks shared by every constructor.

Each check raises :class:`~ckik_qp.exceptions.InvalidInput` naming the field,
quoting the value and saying what was expected, so a bad input never surfaces as
a traceback from deep inside numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import StrEnum
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from ckik_qp.exceptions import InvalidInput, UnknownName

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def real(
    field: str,
    value: Any,
    *,
    minimum: float | None = None,
    strict: bool = False,
    maximum: float | None = None,
    allow_inf: bool = False,
) -> float:
    """Return ``value`` as a float after checking type, finiteness and range.

    Args:
        field: Name used in the error message.
        value: Candidate value.
        minimum: Lower bound, inclusive unless ``strict``.
        strict: Whether ``minimum`` is excluded.
        maximum: Inclusive upper bound.
        allow_inf: Accept ``+inf`` (for "no limit").
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInput(field, value, _range_text("a real number", minimum, strict, maximum))
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise InvalidInput(field, value, _range_text("a finite real number", minimum, strict, maximum))
    if minimum is not None and (x < minimum or (strict and x == minimum)):
        raise InvalidInput(field, value, _range_text("a real number", minimum, strict, maximum))
    if maximum is not None and x > maximum:
        raise InvalidInput(field, value, _range_text("a real number", minimum, strict, maximum))
    return x


def integer(field: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as an int (bools and non-integral floats are refused), within ``[minimum, maximum]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInput(field, value, "an integer" + (f" >= {minimum}" if minimum is not None else ""))
    if minimum is not None and value < minimum:
        raise InvalidInput(field, value, f"an integer >= {minimum}")
    if maximum is not None and value > maximum:
        raise InvalidInput(field, value, f"an integer <= {maximum}")
    return int(value)


def vector(field: str, value: Any, length: int | None = None, *, allow_inf: bool = False) -> FloatArray:
    """Return ``value`` as a 1-D float array of the given length, all entries finite."""
    what = f"a list of {length} real numbers" if length is not None else "a list of real numbers"
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise InvalidInput(field, value, what)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(field, value, what) from None
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        got = f"shape {arr.shape}" if arr.ndim != 1 else f"length {arr.shape[0]}"
        raise InvalidInput(field, value, f"{what} (got {got})")
    bad = np.isnan(arr) | (np.isinf(arr) if not allow_inf else np.zeros(arr.shape, bool))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidInput(f"{field}[{i}]", float(arr[i]), "a finite real number")
    return arr


def matrix(field: str, value: Any, shape: tuple[int, int]) -> FloatArray:
    """Return ``value`` as a finite float array of exactly ``shape``."""
    what = f"a {shape[0]}x{shape[1]} matrix of real numbers"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(field, value, what) from None
    if arr.shape != shape:
        raise InvalidInput(field, value, f"{what} (got shape {arr.shape})")
    if not np.isfinite(arr).all():
        raise InvalidInput(field, value, f"{what} with finite entries")
    return arr


def interval(field: str, value: Any, *, allow_inf: bool = False) -> tuple[float, float]:
    """Return ``value`` as a ``(low, high)`` pair with ``low < high``."""
    arr = vector(field, value, 2, allow_inf=allow_inf)
    low, high = float(arr[0]), float(arr[1])
    if not low < high:
        raise InvalidInput(field, [low, high], "[low, high] with low < high (inverted or empty limits)")
    return low, high


def _range_text(base: str, minimum: float | None, strict: bool, maximum: float | None) -> str:
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if strict else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"<= {maximum:g}")
    return base + (" " + " and ".join(parts) if parts else "")


def flag(field: str, value: Any) -> bool:
    """Return ``value`` if it is a bool (``0``/``1`` and strings are refused)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidInput(field, value, "true or false")
    return bool(value)


def choice(field: str, value: Any, options: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``options``."""
    if not isinstance(value, str) or value not in options:
        raise UnknownName(field, value, list(options))
    return value


def instance(field: str, value: Any, cls: type, expected: str) -> None:
    """Check that ``value`` is an instance of ``cls`` (``expected`` describes it in the message)."""
    if not isinstance(value, cls):
        raise InvalidInput(field, value, expected)


class Option(StrEnum):
    """A string-valued option whose parser names the valid values on error."""

    @classmethod
    def parse(cls, value: Any, field: str) -> Self:
        """Return the member named ``value``.

        Raises:
            UnknownName: ``value`` names no member; the message lists the valid names.
        """
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            raise UnknownName(field, value, [m.value for m in cls]) from None
