"""Figures: geometry from the model, data equal to the traces, files written headless."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.lines import Line2D
from PIL import Image

from ckik_qp import forward, frames
from ckik_qp.exceptions import InvalidInput
from experiments.cli import main
from experiments.config.cases import parse_case_file
from experiments.config.yamlio import load_yaml
from experiments.plots import draw_manipulator, plot_errors, plot_poses, plot_trajectories, save
from experiments.plots.case import KINDS, case_records, plot_case_overview
from experiments.plots.errors import largest_rise_of
from experiments.plots.style import new_figure, runs, slug
from experiments.plots.trajectories import line_gid
from experiments.runner import run_case_file

from .problems import ROBOTS, TABLE3, random_configurations

# Table III #2 cut to 400 iterations: DRM converges (189 iterations), CRMRC sits
# clamped at the theta2 limit and its position error rises.
CASES = f"""
robot: paper
settings: {{max_iterations: 400}}
strategies: [crmrc, drm]
cases:
  - name: "#2"
    start: {TABLE3["#2"][0]}
    target: {{configuration: {TABLE3["#2"][1]}}}
  - name: "pose target"
    start: {TABLE3["#1"][0]}
    target: {{position: [10, -40, 150], axis_angle: [0.1, 0.0, 0.3]}}
"""

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "svg": b"<svg", "pdf": b"%PDF-"}


@pytest.fixture(scope="module")
def case_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cases") / "cases.yaml"
    path.write_text(CASES)
    return path


@pytest.fixture(scope="module")
def runs_2(case_file: Path):
    cf = parse_case_file(load_yaml(case_file))
    cf = type(cf)(cf.robot, cf.settings, cf.strategies, cf.cases[:1], cf.source)
    return cf, run_case_file(cf, record_trace=True)


def _line(fig, gid: str):
    found = [a for a in fig.findobj(lambda a: a.get_gid() == gid)]
    assert len(found) == 1, gid
    return found[0]


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_drawn_tip_equals_fk_tip_for_random_configurations(name):
    robot = ROBOTS[name]
    fig = new_figure(4, 4)
    ax = fig.add_subplot(projection="3d")
    for i, q in enumerate(random_configurations(robot, 12, seed=7)):
        d = draw_manipulator(ax, robot, q, color="k", panel=f"p{i}")
        pose = forward(robot, q)
        np.testing.assert_allclose(d.tip, pose.position, atol=1e-9)
        np.testing.assert_allclose(d.tip_rotation, pose.rotation, atol=1e-12)
        # What was actually drawn: the last point of the gripper line is FK's tip,
        # the first point of the base stem is the world origin.
        xs, ys, zs = _line(fig, d.gids[-1]).get_data_3d()
        np.testing.assert_allclose([xs[-1], ys[-1], zs[-1]], pose.position, atol=1e-9)
        xs, ys, zs = _line(fig, d.gids[0]).get_data_3d()
        np.testing.assert_allclose([xs[0], ys[0], zs[0]], [0.0, 0.0, 0.0], atol=1e-12)
        # Every bent segment is drawn as an arc from its base frame to its end frame
        # whose points are all at the same distance from the arc's centre... and whose
        # ends are the model's frames.
        fr = frames(robot, q)
        arcs = [p for p, k in zip(d.parts, d.kinds, strict=True) if k == "segment"]
        assert len(arcs) == robot.n_segments
        for t, arc in enumerate(arcs):
            np.testing.assert_allclose(arc[0], fr.segment_bases[t, :3, 3], atol=1e-9)
            np.testing.assert_allclose(arc[-1], fr.segment_ends[t, :3, 3], atol=1e-9)
            length = np.sum(np.linalg.norm(np.diff(arc, axis=0), axis=1))
            assert length == pytest.approx(robot.segments[t].length, rel=2e-3)  # chord sum of a 32-point arc


def test_drawing_rejects_bad_configuration():
    fig = new_figure(3, 3)
    ax = fig.add_subplot(projection="3d")
    with pytest.raises(InvalidInput, match=r"configuration: got \[1.0, 2.0\], expected"):
        draw_manipulator(ax, ROBOTS["paper"], np.array([1.0, 2.0]), color="k")


def test_trajectory_data_equals_trace(runs_2):
    cf, records = runs_2
    case = cf.cases[0]
    plot = plot_trajectories(cf.robot, records, cf.settings.dt, target_configuration=case.target_configuration)
    assert len(plot.axes) == cf.robot.n
    assert len(plot.series) == cf.robot.n * len(records)
    for rec in records:
        tr = rec.result.trace
        t = np.arange(tr.q.shape[0]) * cf.settings.dt
        for i, var in enumerate(cf.robot.names):
            s = plot.get(rec.label, var)
            np.testing.assert_array_equal(s.values, tr.q[:, i])
            np.testing.assert_allclose(s.time, t)
            np.testing.assert_array_equal(s.clamped[1:], tr.clamped[:, i])
            np.testing.assert_array_equal(s.held[1:], tr.held[:, i])
            assert not s.clamped[0] and not s.held[0]
            line = _line(plot.figure, line_gid(rec.label, var))
            assert isinstance(line, Line2D)
            np.testing.assert_array_equal(line.get_ydata(), tr.q[:, i])
            np.testing.assert_allclose(line.get_xdata(), t)
    # The limits of the bounded variables are drawn in their panels.
    for i, ax in enumerate(plot.axes):
        ys = {round(float(ln.get_ydata()[0]), 9) for ln in ax.get_lines() if ln.get_linestyle() == "--"}
        expected = {round(float(v), 9) for v in (cf.robot.lower[i], cf.robot.upper[i]) if np.isfinite(v)}
        assert ys == expected
    # CRMRC sits clamped at the theta2 limit; DRM holds theta2 there but is never clamped.
    crmrc, drm = plot.get("crmrc", "theta2"), plot.get("drm", "theta2")
    assert crmrc.clamped.any() and np.allclose(crmrc.values[crmrc.clamped], cf.robot.upper[4])
    assert drm.held.any() and not any(plot.get("drm", v).clamped.any() for v in cf.robot.names)


def test_error_plot_marks_the_divergence_of_crmrc_only(runs_2):
    cf, records = runs_2
    plot = plot_errors(records, cf.settings, log=True)
    assert plot.log and plot.position_axes.get_yscale() == "log"
    by = {s.strategy: s for s in plot.series}
    for rec in records:
        s = by[rec.label]
        tr = rec.result.trace
        np.testing.assert_array_equal(s.position_error, tr.position_error)
        np.testing.assert_array_equal(s.orientation_error, tr.orientation_error)
        np.testing.assert_array_equal(_line(plot.figure, f"position:{rec.label}").get_ydata(), tr.position_error)
        assert s.rise.amount == pytest.approx(rec.result.divergence, abs=1e-12)
        assert s.rise.peak_error - s.rise.start_error == pytest.approx(s.rise.amount)
    assert by["crmrc"].rise_marked and by["crmrc"].rise.amount > 1.0 and by["crmrc"].converged_time is None
    assert not by["drm"].rise_marked and by["drm"].converged_time == pytest.approx(
        records[1].result.iterations * cf.settings.dt
    )
    assert by["crmrc"].clamped.all() and not by["drm"].clamped.any()
    assert any("crmrc diverges" in t.get_text() for t in plot.position_axes.texts)
    assert not any("drm diverges" in t.get_text() for t in plot.position_axes.texts)
    assert plot_errors(records, cf.settings).position_axes.get_yscale() == "linear"


def test_largest_rise_locates_minimum_and_peak():
    r = largest_rise_of(np.array([5.0, 3.0, 4.0, 1.0, 6.0, 2.0]), dt=0.5)
    assert (r.amount, r.start_index, r.peak_index, r.start_time, r.peak_time) == (5.0, 3, 4, 1.5, 2.0)
    assert largest_rise_of(np.array([3.0, 2.0, 1.0]), dt=1.0).amount == 0.0


def test_poses_draw_start_target_final_per_strategy(runs_2):
    cf, records = runs_2
    case = cf.cases[0]
    plot = plot_poses(cf.robot, records, case.start, case.target, target_configuration=case.target_configuration)
    assert len(plot.axes) == len(records)
    for rec in records:
        roles = {d.role: d for d in plot.drawings if d.panel == rec.label}
        assert set(roles) == {"start", "target", "final"}
        np.testing.assert_allclose(roles["final"].tip, forward(cf.robot, rec.result.configuration).position)
        np.testing.assert_allclose(roles["target"].tip, case.target.position, atol=1e-9)
        np.testing.assert_array_equal(roles["start"].configuration, case.start)
    for ax in plot.axes:  # one common cube: strategies are comparable side by side
        np.testing.assert_allclose([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()], plot.limits)
        widths = np.diff(plot.limits, axis=1)
        assert np.allclose(widths, widths[0])


def test_overview_and_save(runs_2, tmp_path):
    cf, records = runs_2
    ov = plot_case_overview(cf.robot, cf.settings, cf.cases[0], records, log=True)
    assert ov.errors.log and len(ov.poses.axes) == 2 and len(ov.trajectories.axes) == cf.robot.n
    assert ov.trajectories.figure.get_figure(root=True) is ov.figure
    path = save(ov.figure, tmp_path / "sub" / "o.png")
    assert path.read_bytes().startswith(MAGIC["png"])
    with Image.open(path) as image:  # a palette PNG of the whole figure
        assert image.mode == "P" and image.size == (1200, round(100 * ov.figure.get_figheight()))
    rgba = save(ov.trajectories.figure, tmp_path / "rgba.png", palette=False)
    with Image.open(rgba) as image:
        assert image.mode == "RGBA" and image.size[0] == 1200
    with pytest.raises(InvalidInput, match=r"--format: got 'jpg', expected one of 'png', 'svg', 'pdf'"):
        save(ov.figure, tmp_path / "o.jpg", "jpg")


def test_case_records_and_helpers():
    with pytest.raises(InvalidInput, match=r"case: got 'nope'"):
        case_records([], "nope")
    assert runs(np.array([True, True, False, True])) == [(0, 2), (3, 1)]
    assert runs(np.zeros(0, bool)) == []
    assert (slug("#1"), slug("pose target"), slug("///")) == ("1", "pose-target", "case")


def test_cli_plot_every_case_headless_without_pyplot(case_file, tmp_path):
    """A subprocess without a display, with an interactive backend requested: the
    figures must still be written, because plotting never goes through pyplot."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MPLBACKEND"] = "tkagg"
    code = (
        "import sys\n"
        "from experiments.cli import main\n"
        f"args = ['plot', {str(case_file)!r}, '--case', '#2', '--out', {str(tmp_path)!r}, '--format', 'pdf', '--log',"
        " '--kind', 'overview', '--kind', 'poses']\n"
        "rc = main(args)\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
        "sys.exit(rc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    printed = out.stdout.split()
    expected = [str(tmp_path / "case-2.pdf"), str(tmp_path / "case-2-poses.pdf")]
    assert printed == expected
    for p in expected:
        assert Path(p).read_bytes().startswith(MAGIC["pdf"])


@pytest.mark.parametrize(("fmt", "case", "kind"), [("png", "#2", "errors"), ("svg", "pose target", "poses")])
def test_cli_plot_one_case_one_kind(case_file, tmp_path, capsys, fmt, case, kind):
    rc = main(["plot", str(case_file), "--case", case, "--kind", kind, "--out", str(tmp_path), "--format", fmt])
    assert rc == 0
    path = tmp_path / f"case-{slug(case)}-{kind}.{fmt}"
    assert capsys.readouterr().out.split() == [str(path)]
    data = path.read_bytes()
    assert len(data) > 1000 and MAGIC[fmt] in data[:400]


def test_cli_plot_errors_are_one_line(case_file, tmp_path, capsys):
    assert main(["plot", str(case_file), "--case", "#9", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--case: got '#9', expected one of '#2', 'pose target'" in err
    assert main(["plot", str(case_file), "--format", "gif", "--out", str(tmp_path)]) == 2
    assert "--format: got 'gif'" in capsys.readouterr().err
    assert main(["plot", str(case_file), "--kind", "movie", "--out", str(tmp_path)]) == 2
    assert "--kind: got 'movie', expected one of 'overview'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_plot_help_lists_every_kind(capsys):
    with pytest.raises(SystemExit):
        main(["plot", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert all(k in help_text for k in KINDS)
    # The CLI names its kinds without importing matplotlib; they must stay the plotting modules' kinds.
    from experiments.commands.plot import KIND_NAMES
    from experiments.commands.plot_sweep import SWEEP_KIND_NAMES
    from experiments.plots.sweep import SWEEP_KINDS

    assert (KIND_NAMES, SWEEP_KIND_NAMES) == (KINDS, SWEEP_KINDS)


def test_reproduce_figures_prints_the_same_table(tmp_path, capsys, monkeypatch):
    """``--figures`` adds files and leaves the printed table as it was (timings aside)."""
    small = tmp_path / "table3.yaml"
    small.write_text(
        "robot: paper\nsettings: {max_iterations: 300}\ncases:\n"
        + "".join(
            f'  - name: "{n}"\n    start: {s}\n    target: {{configuration: {t}}}\n' for n, (s, t) in TABLE3.items()
        )
    )
    import solvers
    from experiments import runner

    monkeypatch.setattr(runner, "config_path", lambda name: small)
    monkeypatch.setattr(solvers, "available", lambda: ["crmrc", "drm"])  # fast ones only

    def table(text: str) -> list[list[str]]:
        rows = [ln.split("|")[1:-2] for ln in text.splitlines() if ln.startswith("|")]  # drop us/iter
        return [[c.strip() for c in r] for r in rows]

    assert main(["reproduce"]) == 0
    plain = capsys.readouterr().out
    figures = tmp_path / "figs"
    assert main(["reproduce", "--figures", str(figures)]) == 0
    captured = capsys.readouterr()
    assert table(captured.out) == table(plain) and len(table(plain)) >= 4
    assert plain.splitlines()[0] == captured.out.splitlines()[0]
    names = sorted(p.name for p in figures.iterdir())
    assert names == sorted(
        (f"case-{c}.png" if k == "overview" else f"case-{c}-{k}.png") for c in ("1", "2") for k in KINDS
    )
    assert all((figures / n).stat().st_size > 1000 for n in names)
    assert f"wrote 8 figures to {figures}" in captured.err


# ----------------------------------------------------------------------------- sweeps

SWEEP = """
name: small
robot: paper
settings: {max_iterations: 300}
strategies: [crmrc, drm]
grid:
  strategy.damping: [1.0e-6, 1.0e-2]
sampler:
  kind: near_limit
  variables: [L0, theta1, theta2]
  count: [1, 2]
  side: both
  spread: {length: 10.0, angle: 0.3}
seed: 5
trials: 10
"""


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real small sweep, run through the CLI: 10 pairs x 2 dampings x 2 strategies."""
    root = tmp_path_factory.mktemp("sweep")
    cfg = root / "small.yaml"
    cfg.write_text(SWEEP)
    assert main(["sweep", str(cfg), "--out", str(root / "runs"), "--workers", "0", "--quiet"]) == 0
    return root / "runs"


@pytest.fixture(scope="module")
def sweep_rows(sweep_dir: Path):
    from experiments.sweeps.store import load_sweeps, load_trials

    return load_trials(sweep_dir), load_sweeps(sweep_dir)


def test_sweep_convergence_rates_and_wilson_bars(sweep_rows):
    from experiments.plots.sweep import plot_convergence, sweep_frame
    from experiments.reports.sweep import wilson_interval

    df, sweeps = sweep_rows
    assert len(df) == 40
    sf = sweep_frame(df, "damping", sweeps)
    assert sf.strategies == ("crmrc", "drm") and sf.values == (1e-6, 1e-2)
    plot = plot_convergence(sf)
    assert len(plot.rates) == 4
    for r in plot.rates:
        g = df[(df["strategy"] == r.strategy) & (df["damping"] == r.value)]
        k = int(g["converged"].sum())
        assert (r.trials, r.converged) == (len(g), k) == (10, k)
        assert (r.low, r.high) == pytest.approx(wilson_interval(k, 10))
        assert r.low <= r.rate <= r.high
    heights = [p.get_height() for p in plot.axes.patches]
    assert heights == pytest.approx([100 * r.rate for r in plot.rates])
    pooled = plot_convergence(sweep_frame(df, None, sweeps))
    assert [r.trials for r in pooled.rates] == [20, 20]


def test_sweep_cdf_errors_and_outcomes_match_the_rows(sweep_rows):
    from experiments.plots.sweep import (
        OUTCOMES,
        plot_final_errors,
        plot_iteration_cdf,
        plot_outcomes,
        sweep_frame,
    )

    df, sweeps = sweep_rows
    sf = sweep_frame(df, "damping", sweeps)
    cdf = plot_iteration_cdf(sf)
    assert len(cdf.axes) == 2
    for c in cdf.cdfs:
        g = df[(df["strategy"] == c.strategy) & (df["damping"] == c.value)]
        its = np.sort(g.loc[g["converged"], "iterations"].to_numpy(float))
        np.testing.assert_array_equal(c.iterations, its)
        if its.size:  # the curve ends at the convergence rate
            assert c.fraction[-1] == pytest.approx(g["converged"].mean())
            assert np.all(np.diff(c.fraction) > 0) and np.all(its <= 300)
    scatter = plot_final_errors(sf)
    for p in scatter.points:
        g = df[df["strategy"] == p.strategy]
        assert p.position_error.size == len(g) == 20
        assert p.converged.sum() == g["converged"].sum()
        assert np.all(p.position_error[p.converged] < 0.01)
    outcomes = plot_outcomes(sf)
    for c in outcomes.counts:
        assert set(c.counts) == set(OUTCOMES) and sum(c.counts.values()) == c.trials == 10
        g = df[(df["strategy"] == c.strategy) & (df["damping"] == c.value)]
        assert c.counts["max_iterations"] == int((g["failure"] == "max_iterations").sum())


def test_sweep_by_parameter_and_unknown_by(sweep_rows):
    from experiments.plots.sweep import sweep_frame

    df, sweeps = sweep_rows
    assert sweep_frame(df, "scaling", sweeps).values == (True,)  # a strategy parameter, not a column
    with pytest.raises(InvalidInput, match=r"--by: got 'nope', expected one of .*'damping'"):
        sweep_frame(df, "nope", sweeps)
    with pytest.raises(InvalidInput, match=r"DIR: got '\(no rows\)'"):
        sweep_frame(df.iloc[:0], None, sweeps)


def test_cli_plot_sweep_writes_every_figure(sweep_dir, tmp_path, capsys):
    from experiments.plots.sweep import SWEEP_KINDS

    assert main(["plot-sweep", str(sweep_dir), "--out", str(tmp_path / "a")]) == 0  # --by defaults to damping
    paths = capsys.readouterr().out.split()
    assert [Path(p).name for p in paths] == ["sweep.png" if k == "overview" else f"sweep-{k}.png" for k in SWEEP_KINDS]
    for p in paths:
        assert Path(p).read_bytes().startswith(MAGIC["png"])
    assert (
        main(
            [
                "plot-sweep",
                str(sweep_dir),
                "--out",
                str(tmp_path / "b"),
                "--by",
                "none",
                "--kind",
                "convergence",
                "--format",
                "svg",
                "--sweep",
                "small",
            ]
        )
        == 0
    )
    assert capsys.readouterr().out.split() == [str(tmp_path / "b" / "sweep-convergence.svg")]


def test_cli_plot_sweep_errors_are_one_line(sweep_dir, tmp_path, capsys):
    for argv, text in [
        (["--by", "nope"], "--by: got 'nope'"),
        (["--sweep", "other"], "--sweep: got 'other', expected one of 'small'"),
        (["--kind", "pie"], "--kind: got 'pie'"),
        (["--format", "bmp"], "--format: got 'bmp'"),
    ]:
        assert main(["plot-sweep", str(sweep_dir), "--out", str(tmp_path), *argv]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and text in err, err
    assert main(["plot-sweep", str(tmp_path / "empty"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("ckik plot-sweep: error:")
    assert not any(tmp_path.glob("*.png"))


def test_different_case_names_never_write_the_same_figure_file(tmp_path):
    """``a/b`` and ``a-b`` used to share ``case-a-b.png`` (one silently overwrote the other)."""
    import warnings

    from experiments.commands.plot import write_figures
    from experiments.config.cases import parse_case_file
    from experiments.plots.style import file_stems

    names = ["a/b", "a-b", "\u03b2", "中文", "#1"]  # beta, and two CJK characters
    assert len(set(file_stems(names))) == len(names)
    assert file_stems(["#1", "#2"]) == ["1", "2"]  # the shipped figure names stay
    cases = [
        {"name": n, "start": [100, 0, 0.5, 0, 0.5, 0], "target": {"configuration": [101, 0, 0.5, 0, 0.5, 0]}}
        for n in names
    ]
    cf = parse_case_file({"robot": "paper", "settings": {"max_iterations": 20}, "strategies": ["drm"], "cases": cases})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "Glyph ... missing from font(s)" for 中文
        paths = write_figures(cf, tmp_path, kinds=["overview"])
    assert len(paths) == len(names) == len({p.name for p in paths}) == len(list(tmp_path.iterdir()))
