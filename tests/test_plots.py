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
from experiments.identity import strategy_style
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
    assert plot_errors(records, cf.settings).position_axes.get_yscale() == "log"  # the default
    assert plot_errors(records, cf.settings, log=False).position_axes.get_yscale() == "linear"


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
    assert main(["reproduce", "--figures", str(figures)]) == 0  # log error axes, auto time axis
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
    from experiments.plots.sweep import format_value, plot_convergence, sweep_frame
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
    for r in plot.rates:  # a marker at the rate, with the Wilson interval as its error bar
        (marker,) = [ln for ln in plot.axes.lines if ln.get_gid() == f"rate:{r.strategy}:{format_value(r.value)}"]
        assert marker.get_ydata()[0] == pytest.approx(100 * r.rate)
        assert marker.get_color() == strategy_style(r.strategy).color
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
    assert len(scatter.axes) == len(sf.values) == 2  # one panel per damping: groups are not mixed
    for p in scatter.points:
        g = df[(df["strategy"] == p.strategy) & (df["damping"] == p.value)]
        assert p.position_error.size == len(g) == 10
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


# ----------------------------------------------------------------------------- issue 17: what a reviewer sees


def _colors_by_gid(fig, prefix: str) -> dict[str, str]:
    """``gid -> colour`` of every line or collection whose gid starts with ``prefix``."""
    from matplotlib.colors import to_hex

    out = {}
    for a in fig.findobj(lambda a: isinstance(a.get_gid(), str) and a.get_gid().startswith(prefix)):
        if isinstance(a, Line2D):
            out[a.get_gid()] = to_hex(a.get_color())
        else:  # a scatter: its edge colour (hollow variants have no face)
            out[a.get_gid()] = to_hex(a.get_edgecolor()[0])
    return out


@pytest.fixture(scope="module")
def table3_2_full():
    """Table III #2 with the paper's 10000 iterations: DRM converges at 0.189 s, CRMRC runs all 10 s."""
    from experiments.commands.plot import select_cases
    from experiments.config.cases import load_case_file
    from experiments.runner import with_strategies

    cf = select_cases(with_strategies(load_case_file(runner_config("paper_table3.yaml")), ["crmrc", "drm"]), ["#2"])
    return cf, run_case_file(cf, record_trace=True)


def runner_config(name: str) -> Path:
    from experiments.runner import config_path

    return config_path(name)


def test_a_strategy_has_the_same_colour_in_every_figure_type(runs_2, sweep_rows):
    """drm is drm's blue in the trajectories, errors, poses, sweep panels and the tracking figure."""
    import solvers
    from ckik_qp import LoopSettings
    from ckik_qp.ik.tracking import track
    from ckik_qp.model.paths import line
    from experiments.plots.sweep import plot_sweep_overview, sweep_frame
    from experiments.plots.tracking import plot_tracking

    cf, records = runs_2
    case = cf.cases[0]
    ov = plot_case_overview(cf.robot, cf.settings, case, records)
    sw = plot_sweep_overview(sweep_frame(sweep_rows[0], "damping", sweep_rows[1]))
    robot = cf.robot
    q0 = np.array([75.0, 0.3, 0.8, 0.4, 1.0, -0.8])
    pose = forward(robot, q0)
    tr = line(pose.position, pose.rotation, pose.position + np.array([0.0, 0.0, 2.0]), 20.0, 1e-3)
    results = [(n, track(robot, solvers.create(n), q0, tr, LoopSettings())) for n in ("drm", "crmrc")]
    tp = plot_tracking(robot, "up", tr, results, LoopSettings())
    for label in ("crmrc", "drm"):
        want = strategy_style(label).color.lower()
        found = {
            **_colors_by_gid(ov.figure, f"trajectory:{label}:"),
            **_colors_by_gid(ov.figure, f"position:{label}"),
            **_colors_by_gid(ov.figure, f"manipulator:{label}:final"),
            **_colors_by_gid(sw.figure, f"rate:{label}:"),
            **_colors_by_gid(sw.figure, f"cdf:{label}:"),
            **_colors_by_gid(sw.figure, f"ok:{label}:"),
            **_colors_by_gid(tp.figure, f"tip:{label}"),
            **_colors_by_gid(tp.figure, f"position:{label}"),
            **_colors_by_gid(tp.figure, f"trajectory:{label}:"),
        }
        kinds = {g.split(":")[0] for g in found}
        assert kinds >= {"trajectory", "position", "manipulator", "rate", "cdf", "ok", "tip"}, kinds
        assert set(found.values()) == {want}, (label, found)
    # and the two strategies do not share a colour
    assert strategy_style("crmrc").color != strategy_style("drm").color


def _artists(fig) -> list[tuple[str, str, bytes]]:
    """``(gid, colour, data)`` of every artist with a gid, in drawing order (a scatter's points as a set)."""
    from matplotlib.colors import to_hex

    out = []
    for a in fig.findobj(lambda a: isinstance(a.get_gid(), str)):
        if isinstance(a, Line2D):
            color, data = to_hex(a.get_color()), np.asarray(a.get_xydata(), float)
        elif hasattr(a, "get_offsets"):
            edges = a.get_edgecolor()
            color = to_hex(edges[0]) if len(edges) else ""
            data = np.asarray(a.get_offsets(), float).reshape(-1, 2)
            data = data[np.lexsort(data.T[::-1])] if data.size else data
        else:
            color, data = "", np.zeros(0)
        out.append((a.get_gid(), color, np.round(data, 12).tobytes()))
    return out


def test_shuffled_rows_and_records_give_the_same_picture(runs_2, sweep_rows):
    """The store's row order, the sweeps' and the records' order change nothing drawn."""
    from experiments.plots.sweep import plot_sweep_overview, sweep_frame

    df, sweeps = sweep_rows
    shuffled = df.sample(frac=1.0, random_state=3).reset_index(drop=True)
    assert not shuffled["strategy"].equals(df["strategy"])  # the shuffle did move rows
    a = sweep_frame(df, "damping", sweeps)
    b = sweep_frame(shuffled, "damping", list(reversed(sweeps)))
    assert a.strategies == b.strategies == ("crmrc", "drm")
    assert _artists(plot_sweep_overview(a).figure) == _artists(plot_sweep_overview(b).figure)
    # a label first run later, or stored first, still gets its place by name
    swapped = df.assign(strategy=df["strategy"].map({"crmrc": "wln", "drm": "crmrc"}))
    assert sweep_frame(swapped, "damping", ()).strategies == ("crmrc", "wln")
    cf, records = runs_2
    one = plot_case_overview(cf.robot, cf.settings, cf.cases[0], records)
    other = plot_case_overview(cf.robot, cf.settings, cf.cases[0], list(reversed(records)))
    assert _artists(one.figure) == _artists(other.figure)
    assert [ax.get_title() for ax in one.poses.axes] == [ax.get_title() for ax in other.poses.axes]


def test_error_axes_are_log_with_the_thresholds_inside(table3_2_full):
    cf, records = table3_2_full
    plot = plot_errors(records, cf.settings)
    for ax, thr in ((plot.position_axes, cf.settings.position_tolerance), (plot.orientation_axes, 0.01)):
        assert ax.get_yscale() == "log"
        low, high = ax.get_ylim()
        assert low < thr / 2 and high > thr * 2, (low, high)
        assert any(ln.get_gid() and ln.get_gid().startswith("threshold") for ln in ax.lines)
    # the legend is outside the data: a figure legend, none on the axes
    assert plot.position_axes.get_legend() is None and plot.figure.legends


def _pixels(ax, t0: float, t1: float) -> float:
    y = ax.get_ylim()[1]
    return float(ax.transData.transform((t1, y))[0] - ax.transData.transform((t0, y))[0])


def test_the_time_axis_shows_a_strategy_converging_at_0_19_s(table3_2_full):
    """Fig. 6: DRM converges at 0.189 s of CRMRC's 10 s. On a linear axis that is 2 % of the width."""
    cf, records = table3_2_full
    drm = next(r for r in records if r.label == "drm")
    assert drm.result.converged and drm.result.iterations == 189
    ov = plot_case_overview(cf.robot, cf.settings, cf.cases[0], records)
    assert ov.errors.time_scale == ov.trajectories.time_scale == "log"
    ov.figure.canvas.draw()
    for ax in (ov.errors.position_axes, ov.trajectories.axes[0]):
        width = ax.get_window_extent().width
        assert _pixels(ax, 0.0, 0.189) > 0.3 * width, (_pixels(ax, 0.0, 0.189), width)
    linear = plot_errors(records, cf.settings, time_axis="linear")
    linear.figure.canvas.draw()
    ax = linear.position_axes
    assert _pixels(ax, 0.0, 0.189) < 0.03 * ax.get_window_extent().width  # the defect this guards against


def test_titles_name_the_paper_figure_and_the_case(table3_2_full):
    cf, records = table3_2_full
    ov = plot_case_overview(cf.robot, cf.settings, cf.cases[0], records)
    title = ov.figure._suptitle.get_text()
    assert "Fig. 6" in title and "case #2" in title and "theta_boundary = limit" in title
    assert "Fig. 5" in load_yaml(runner_config("paper_table3.yaml"))["cases"][0]["title"]


def test_activity_shading_is_one_colour_per_kind_everywhere(runs_2):
    """'clamped' is the same grey in the trajectory strips and the error strip, 'held' the same yellow."""
    from matplotlib.colors import to_hex

    from experiments.plots.style import CLAMPED_COLOR, HELD_COLOR

    cf, records = runs_2
    ov = plot_case_overview(cf.robot, cf.settings, cf.cases[0], records)
    strips = [s for s in ov.trajectories.strips if s is not None] + [ov.errors.activity_axes]
    faces = set()
    for ax in strips:
        for c in ax.collections:
            faces |= {to_hex(f, keep_alpha=True) for f in c.get_facecolor()}
    assert faces == {to_hex(CLAMPED_COLOR, keep_alpha=True), to_hex(HELD_COLOR, keep_alpha=True)}
    # two strategies at one limit at the same time stay apart: theta2's strip has a row per strategy
    theta2 = ov.trajectories.strips[cf.robot.names.index("theta2")]
    assert [t.get_text() for t in theta2.get_yticklabels()] == ["drm", "crmrc"]


def test_sweep_rate_axis_is_fitted_to_the_intervals(sweep_rows):
    from experiments.plots.sweep import plot_convergence, sweep_frame

    df, sweeps = sweep_rows
    high = df.copy()
    high["converged"] = True
    first = high.groupby(["strategy", "damping"]).head(1).index[:1]
    high.loc[first, "converged"] = False  # every rate is 90 % or more
    plot = plot_convergence(sweep_frame(high, "damping", sweeps))
    assert min(r.rate for r in plot.rates) >= 0.9
    low, top = plot.axes.get_ylim()
    assert 0 < low <= 100 * min(r.low for r in plot.rates) and top > 100
    none = df.copy()
    none.loc[none["strategy"] == "crmrc", "converged"] = False
    assert plot_convergence(sweep_frame(none, "damping", sweeps)).axes.get_ylim()[0] == 0


def test_exact_zero_errors_sit_on_a_labelled_floor(sweep_rows):
    from experiments.plots.sweep import plot_final_errors, sweep_frame

    df, sweeps = sweep_rows
    zeros = df.copy()
    zeros.loc[zeros.index[:3], "position_error"] = 0.0
    plot = plot_final_errors(sweep_frame(zeros, "damping", sweeps))
    r = plot.position_range
    assert r.zeros == r.below == 3 and r.floor_label == "0"
    ax = plot.axes[0]
    ax.figure.canvas.draw()
    labels = {t.get_text() for t in ax.get_xticklabels()}
    assert "0" in labels  # the floor is labelled as what it holds
    assert ax.get_xlim()[0] < r.low  # and it is inside the view
    drawn = np.concatenate([c.get_offsets()[:, 0] for c in ax.collections if c.get_offsets().size])
    assert np.sum(drawn == r.low) >= 1 and drawn.min() == r.low  # zeros drawn on the floor, nothing below it
    assert "on the floor: " in " ".join(a.get_title() for a in plot.axes)


def test_sweep_overview_title_carries_the_grid(sweep_rows):
    from experiments.plots.sweep import sweep_title

    _, sweeps = sweep_rows
    assert sweep_title(sweeps, 40) == (
        "sweep 'small': 2 strategies x damping in {1e-06, 0.01} x 10 near_limit pairs (seed 5) = 40 rows"
    )


def test_outcomes_keep_each_group_together_under_a_heading(sweep_rows):
    from experiments.plots.sweep import plot_outcomes, sweep_frame

    df, sweeps = sweep_rows
    plot = plot_outcomes(sweep_frame(df, "damping", sweeps))
    heads = [t.get_text() for t in plot.axes.texts if t.get_fontweight() == "bold"]
    assert heads == ["damping = 1e-06", "damping = 0.01"]


def test_tracking_figure_draws_the_tip_path_the_joints_and_log_errors():
    import solvers
    from ckik_qp import LoopSettings
    from ckik_qp.ik.tracking import track
    from ckik_qp.model.paths import circle

    robot = ROBOTS["paper"]
    q0 = np.array([75.0, 0.3, 0.8, 0.4, 1.0, -0.8])
    settings = LoopSettings(theta_boundary="reflect")
    pose = forward(robot, q0)
    tr = circle(pose.position, pose.rotation, 5.0, np.array([0.0, 0.0, 1.0]), 20.0, 1e-3, turns=0.25)
    results = [(n, track(robot, solvers.create(n), q0, tr, settings)) for n in ("crmrc", "drm")]
    from experiments.plots.tracking import plot_tracking

    plot = plot_tracking(robot, "arc", tr, results, settings)
    assert "theta_boundary = reflect" in plot.title and "'arc'" in plot.title
    np.testing.assert_array_equal(plot.desired, tr.positions)
    assert plot.projection == (0, 1)  # a circle about z is seen in the x-y plane
    for s, (_, res) in zip(plot.series, results, strict=True):
        np.testing.assert_allclose(s.tip, forward(robot, res.trace.q).position)
        gap = np.linalg.norm(s.tip - tr.positions[: s.tip.shape[0]], axis=1)
        np.testing.assert_allclose(gap, res.trace.position_error, atol=1e-9)  # the drawn path is what eps_p measures
        xs, ys, zs = _line(plot.figure, f"tip:{s.label}").get_data_3d()
        np.testing.assert_allclose(np.c_[xs, ys, zs], s.tip)
    assert plot.position_axes.get_yscale() == plot.orientation_axes.get_yscale() == "log"
    assert len(plot.trajectories.axes) == robot.n
    theta = plot.trajectories.axes[robot.names.index("theta1")]
    limits = {round(float(ln.get_ydata()[0]), 9) for ln in theta.get_lines() if ln.get_linestyle() == "--"}
    assert limits == {0.0, round(float(robot.upper[2]), 9)}


def test_documented_tracking_figures_are_the_files_the_command_writes():
    """Every tracking image in the docs is ``DIR/track-<path>.png`` of a ``ckik track ... --plot DIR`` next to it."""
    import re
    import shlex

    from experiments.config.tracking import load_tracking_file
    from experiments.plots.style import file_stems
    from experiments.plots.tracking import figure_name

    root = Path(__file__).resolve().parents[1]
    seen = 0
    for doc in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        text = doc.read_text()
        for m in re.finditer(r"!\[[^\]]*\]\(([^)]*track[^)]*\.png)\)", text):
            image = (doc.parent / m.group(1)).resolve()
            before = text[: m.start()]
            commands = [shlex.split(c) for c in re.findall(r"^ckik track .*$", before, flags=re.M)]
            assert commands, f"{doc.name}: no ckik track command before {m.group(1)}"
            written = set()
            for argv in commands:
                folder = root / argv[argv.index("--plot") + 1]
                tf = load_tracking_file(root / argv[2])
                written |= {folder / figure_name(s, "png") for s in file_stems([c.name for c in tf.cases])}
            assert image in {w.resolve() for w in written}, (doc.name, m.group(1))
            assert image.exists(), image
            seen += 1
    assert seen >= 3


def test_every_embedded_figure_has_its_command_next_to_it():
    import re

    root = Path(__file__).resolve().parents[1]
    for doc in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        text = doc.read_text()
        for m in re.finditer(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
            image = (doc.parent / m.group(1)).resolve()
            assert image.exists(), (doc.name, m.group(1))
            folder = image.parent.relative_to(root).as_posix()
            window = text[max(0, m.start() - 2500) : m.start()]
            cmd = [ln for ln in window.splitlines() if re.match(r"^`?ckik (plot|plot-sweep|track|reproduce|bench)", ln)]
            assert any(folder in ln for ln in cmd), (doc.name, m.group(1), cmd)


def test_cli_plot_linear_and_time_axis_flags(case_file, tmp_path, capsys):
    out = tmp_path / "f"
    base = ["plot", str(case_file), "--case", "#2", "--kind", "errors", "--out", str(out)]
    assert main([*base, "--linear"]) == 0
    assert main([*base, "--time-axis", "log"]) == 0
    assert (out / "case-2-errors.png").stat().st_size > 1000
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["plot", str(case_file), "--out", str(out), "--log", "--linear"])
    assert "not allowed with argument" in capsys.readouterr().err
