"""``ckik bench --figure DIR``, ``--segments`` and the memory column of the batch section."""

from __future__ import annotations

import json

import pytest

from experiments.bench.loop import batch_throughput, chain_robot
from experiments.cli import main


def test_batch_and_scaling_sections_write_their_figures_and_memory(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="the plots extra is not installed")
    args = ["bench", "--section", "batch", "--section", "scaling", "--strategy", "crmrc", "--strategy", "drm"]
    args += ["--batch", "1", "--batch", "4", "--segments", "1", "--segments", "3", "--max-iterations", "3"]
    assert main([*args, "--figure", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("bench-batch.png", "bench-scaling.png"):
        path = tmp_path / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"figure: {path}" in out
    assert "Peak memory of solve_batch, MiB:" in out and "<= 3 iterations" in out
    assert main([*args, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["batch"] for r in rows["batch"]} == {1, 4} and {r["segments"] for r in rows["scaling"]} == {1, 3}
    assert all(r["peak_mb"] > 0 for r in rows["batch"]) and all(r["trial_iterations"] <= 3 * 4 for r in rows["batch"])


@pytest.mark.parametrize("engine", ["loop", "lanes"])
def test_the_memory_of_a_batch_grows_with_its_size(engine):
    small, large = (
        batch_throughput("crmrc", chain_robot(2), b, max_iterations=2, repeats=1, engine=engine) for b in (10, 2000)
    )
    assert small.engine == large.engine == engine
    if engine == "loop":
        assert large.peak_mb > 5 * small.peak_mb
    else:  # the lanes arrays (~0.2 MiB) are there for any batch; the trials' own arrays grow as in the loop
        assert large.peak_mb - small.peak_mb > 0.4


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--segments", "9"], "--segments: got 9, expected an integer <= 8"),
        (["--segments", "0"], "--segments: got 0, expected an integer >= 1"),
    ],
)
def test_bad_segments_are_one_line(capsys, argv, message):
    assert main(["bench", "--section", "scaling", *argv]) == 2
    assert message in capsys.readouterr().err
