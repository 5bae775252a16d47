"""Progress of a sweep in rows: plain lines at a bounded rate outside a terminal."""

from __future__ import annotations

import io

from experiments.sweeps.progress import NoProgress, ProgressBar, ProgressLog, duration, progress_for


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_duration_reads_like_a_person_would_write_it() -> None:
    assert duration(42.4) == "42 s"
    assert duration(141) == "2 min 21 s"
    assert duration(3 * 3600 + 5 * 60) == "3 h 05 min"
    assert duration(-3) == "0 s"


def test_progress_lines_are_rate_limited_and_count_rows() -> None:
    clock, out = Clock(), io.StringIO()
    log = ProgressLog("s", total=600, initial=100, interval_s=30.0, stream=out, clock=clock)
    for _ in range(10):  # 10 updates within 9 s: no line yet
        clock.t += 0.9
        log.update(10, 0)
    assert out.getvalue() == ""
    clock.t = 30.0
    log.update(20, 3)  # 100 stored before + 120 now, in 30 s: 4 rows/s, 380 left: 95 s
    assert out.getvalue() == "sweep 's': 220/600 rows (36.7 %), 4 rows/s, ETA 1 min 35 s, 3 errors\n"
    clock.t = 31.0
    log.update(1, 3)
    assert out.getvalue().count("\n") == 1  # 1 s after the last line: none
    clock.t = 40.0
    log.close()
    assert out.getvalue().splitlines()[-1].startswith("sweep 's': 221/600 rows")
    assert out.getvalue().count("\n") == 2


def test_close_prints_nothing_when_nothing_new_was_computed() -> None:
    clock, out = Clock(), io.StringIO()
    log = ProgressLog("s", total=10, initial=10, stream=out, clock=clock)
    log.close()
    assert out.getvalue() == ""


def test_the_display_is_chosen_by_quiet_and_terminal(monkeypatch) -> None:
    assert isinstance(progress_for("s", 1, 0, quiet=True), NoProgress)
    monkeypatch.setattr("sys.stderr.isatty", lambda: False, raising=False)
    assert isinstance(progress_for("s", 1, 0, quiet=False), ProgressLog)
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    bar = progress_for("s", 1, 0, quiet=False)
    assert isinstance(bar, ProgressBar) and bar.bar.unit == "row"
    bar.close()
