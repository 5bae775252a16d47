"""Progress of a sweep, in rows: a bar on a terminal, plain lines at a bounded rate in a log.

On a terminal the bar is tqdm's. Anywhere else (a CI log, ``nohup``, a batch
job's output file) a bar would be one long line of carriage returns, so
:class:`ProgressLog` prints a line such as::

    sweep 'strategies_uniform': 120/600 rows (20.0 %), 3.4 rows/s, ETA 2 min 21 s

at most once every ``interval_s`` seconds, and a last one when the sweep ends.
Both count stored rows (trial x grid point x strategy), the unit of the store
and of ``--trials`` x grid x strategies.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Protocol, TextIO

from tqdm import tqdm

#: Seconds between two progress lines outside a terminal.
LOG_INTERVAL_S = 30.0


class Progress(Protocol):
    """What the sweep driver tells its progress display."""

    def update(self, rows: int, errors: int) -> None:
        """``rows`` more rows are stored; ``errors`` error rows in all so far."""
        ...

    def close(self) -> None:
        """The sweep ended (finished or interrupted)."""
        ...


def duration(seconds: float) -> str:
    """``seconds`` as ``"42 s"``, ``"2 min 21 s"`` or ``"3 h 05 min"``."""
    s = max(round(seconds), 0)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class ProgressLog:
    """Progress lines at a bounded rate (see the module docstring).

    Args:
        name: The sweep's name.
        total: Rows of the whole sweep.
        initial: Rows already stored before this run (not counted in the rate).
        interval_s: Least seconds between two lines.
        stream: Where to print (default: standard error).
        clock: Seconds of a monotonic clock (tests pass their own).
    """

    def __init__(
        self,
        name: str,
        total: int,
        initial: int = 0,
        *,
        interval_s: float = LOG_INTERVAL_S,
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name, self.total, self.initial = name, total, initial
        self.done, self.errors = initial, 0
        self.interval_s, self.stream, self.clock = interval_s, stream, clock
        self.start = self.last = clock()
        self.printed_at = initial  # rows done at the last line

    def line(self) -> str:
        """The progress line of now."""
        elapsed = self.clock() - self.start
        computed = self.done - self.initial
        rate = computed / elapsed if elapsed > 0 else 0.0
        share = 100.0 * self.done / self.total if self.total else 100.0
        text = f"sweep {self.name!r}: {self.done}/{self.total} rows ({share:.1f} %)"
        if computed:
            text += f", {rate:.3g} rows/s"
            if self.done < self.total:
                text += f", ETA {duration((self.total - self.done) / rate)}"
        if self.errors:
            text += f", {self.errors} errors"
        return text

    def _print(self) -> None:
        print(self.line(), file=self.stream or sys.stderr, flush=True)
        self.printed_at = self.done
        self.last = self.clock()

    def update(self, rows: int, errors: int) -> None:
        """Count ``rows`` more rows; print a line if ``interval_s`` has passed since the last."""
        self.done += rows
        self.errors = errors
        if self.clock() - self.last >= self.interval_s:
            self._print()

    def close(self) -> None:
        """Print the last line, unless no row was computed since the last one."""
        if self.done > self.printed_at:
            self._print()


class ProgressBar:
    """tqdm's bar on standard error, in rows."""

    def __init__(self, name: str, total: int, initial: int = 0) -> None:
        self.bar = tqdm(total=total, initial=initial, unit="row", desc=name, file=sys.stderr, dynamic_ncols=True)

    def update(self, rows: int, errors: int) -> None:
        """Advance by ``rows``; show the error count once there is one."""
        self.bar.update(rows)
        if errors:
            self.bar.set_postfix(errors=errors, refresh=False)

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


class NoProgress:
    """No display (``--quiet``)."""

    def update(self, rows: int, errors: int) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


def progress_for(name: str, total: int, initial: int, *, quiet: bool) -> Progress:
    """The display of a sweep: none when ``quiet``, a bar on a terminal, else a :class:`ProgressLog`."""
    if quiet:
        return NoProgress()
    if sys.stderr.isatty():
        return ProgressBar(name, total, initial)
    return ProgressLog(name, total, initial)
