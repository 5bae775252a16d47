"""Trajectories, the tracking loop and ``ckik track``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import solvers
from ckik_qp import InvalidInput, LoopSettings, forward
from ckik_qp.ik.tracking import track
from ckik_qp.model.paths import circle, from_samples, line
from ckik_qp.model.rotations import exp_so3, log_so3
from experiments.cli import main
from experiments.runner import config_path

from .problems import ROBOTS

INTERIOR = np.array([75.0, 0.3, 0.8, 0.4, 1.0, -0.8])


def test_line_is_straight_at_the_requested_speed_and_turns_the_orientation():
    p0, R0 = np.array([1.0, 2.0, 3.0]), np.eye(3)
    tr = line(p0, R0, [31.0, 2.0, 3.0], 20.0, 1e-3, rotate=[0, 0, 0.5])
    np.testing.assert_allclose(tr.positions[0], p0)
    np.testing.assert_allclose(tr.positions[-1], [31.0, 2.0, 3.0])
    np.testing.assert_allclose(tr.speeds, 20.0, rtol=1e-9)
    assert tr.duration == pytest.approx(1.5)
    np.testing.assert_allclose(log_so3(tr.rotations[-1]), [0, 0, 0.5], atol=1e-12)


def test_circle_passes_through_the_start_with_constant_radius_and_speed():
    p0 = np.array([10.0, -5.0, 100.0])
    tr = circle(p0, np.eye(3), 8.0, [0, 0, 1], 16.0, 1e-3)
    np.testing.assert_allclose(tr.positions[0], p0, atol=1e-12)
    center = p0 + np.array([-8.0, 0.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(tr.positions - center, axis=1), 8.0, atol=1e-9)
    np.testing.assert_allclose(tr.speeds, 16.0, rtol=1e-6)
    assert tr.duration == pytest.approx(2 * math.pi * 8 / 16, abs=1e-3)
    np.testing.assert_allclose(tr.positions[:, 2], 100.0)


def test_timed_samples_are_interpolated_exactly_between_rows():
    t = [0.0, 0.5, 1.0]
    P = np.array([[0.0, 0, 0], [10.0, 0, 0], [10.0, 10.0, 0]])
    A = np.array([[0.0, 0, 0], [0, 0, 0.4], [0, 0, 0.4]])
    tr = from_samples(t, P, A, 0.25)
    np.testing.assert_allclose(tr.positions, [[0, 0, 0], [5, 0, 0], [10, 0, 0], [10, 5, 0], [10, 10, 0]], atol=1e-12)
    np.testing.assert_allclose(tr.rotations[1], exp_so3([0, 0, 0.2]), atol=1e-12)
    with pytest.raises(InvalidInput, match=r"path\.t: .*strictly increasing times starting at 0"):
        from_samples([0.0, 0.0], P[:2], A[:2], 0.1)


def test_tracking_inside_the_limits_lags_one_period_for_every_strategy():
    # With the saturated twist the error of a feedback-only tracker is the target's
    # motion in one period: v dt = 20 mm/s * 1 ms = 0.02 mm (plus curvature terms).
    robot = ROBOTS["paper"]
    pose = forward(robot, INTERIOR)
    tr = circle(pose.position, pose.rotation, 10.0, [0, 0, 1], 20.0, 1e-3, turns=0.25)
    for name in solvers.available():
        res = track(robot, solvers.create(name), INTERIOR, tr, LoopSettings())
        assert res.completed and res.periods == tr.times.shape[0] - 1
        assert res.max_position_error < 0.0201, name
        assert res.limit_contact_periods == 0 and res.clamped_periods == 0


def test_tracking_counts_limit_contacts_and_clamps():
    robot = ROBOTS["paper"]
    start = np.array([29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215])  # theta2 at its limit
    pose = forward(robot, start)
    tr = circle(pose.position, pose.rotation, 5.0, [0, 0, 1], 20.0, 1e-3, turns=0.5)
    crmrc = track(robot, solvers.create("crmrc"), start, tr, LoopSettings())
    drm = track(robot, solvers.create("drm"), start, tr, LoopSettings())
    assert crmrc.clamped_periods > 0 and crmrc.limit_contact_periods == crmrc.clamped_periods
    assert drm.clamped_periods == 0 and drm.limit_contact_periods > 0
    assert drm.max_position_error < crmrc.max_position_error


def test_track_rejects_a_trajectory_sampled_at_another_period():
    robot = ROBOTS["paper"]
    pose = forward(robot, INTERIOR)
    tr = line(pose.position, pose.rotation, pose.position + 1.0, 10.0, 2e-3)
    with pytest.raises(InvalidInput, match=r"trajectory: got 'sampled every 0\.002 s', expected samples every"):
        track(robot, solvers.create("drm"), INTERIOR, tr, LoopSettings())


def test_ckik_track_cli(tmp_path, capsys):
    csv_file = tmp_path / "poses.csv"
    pose = forward(ROBOTS["paper"], INTERIOR)
    r = log_so3(pose.rotation)
    rows = ["t,x,y,z,rx,ry,rz"] + [
        ",".join(map(str, [t, *(pose.position + np.array([5 * t, 0.0, 0.0])), *r])) for t in (0.0, 0.2, 0.4)
    ]
    csv_file.write_text("\n".join(rows) + "\n")
    f = tmp_path / "track.yaml"
    f.write_text(
        "robot: paper\nstrategies: [crmrc, drm]\npaths:\n"
        f"  - {{name: rec, start: {INTERIOR.tolist()}, path: {{type: file, file: poses.csv}}}}\n"
        f"  - {{name: up, start: {INTERIOR.tolist()}, path: {{type: line, by: [0, 0, 2], speed: 10}}}}\n"
    )
    assert main(["track", str(f), "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert [(r["path"], r["strategy"]) for r in records] == [
        ("rec", "crmrc"),
        ("rec", "drm"),
        ("up", "crmrc"),
        ("up", "drm"),
    ]
    assert all(r["completed"] and r["max_position_error"] < 0.011 for r in records)
    f.write_text(f.read_text().replace("speed: 10", "sped: 10"))
    assert main(["track", str(f)]) == 2
    assert "paths[1].path.sped: got 'sped', expected one of" in capsys.readouterr().err
    assert main(["track", str(config_path("track_paper.yaml")), "--set", "theta_boundary=sideways"]) == 2
    assert "settings.theta_boundary: got 'sideways'" in capsys.readouterr().err


def test_tracking_plot_draws_the_trace_and_ckik_track_writes_figures(tmp_path, capsys):
    from experiments.plots.tracking import plot_tracking

    robot = ROBOTS["paper"]
    pose = forward(robot, INTERIOR)
    tr = line(pose.position, pose.rotation, pose.position + np.array([0.0, 0.0, 3.0]), 20.0, 1e-3)
    results = [(n, track(robot, solvers.create(n), INTERIOR, tr, LoopSettings())) for n in ("crmrc", "drm")]
    plot = plot_tracking(robot, "up", tr, results, LoopSettings())
    for s, (_, res) in zip(plot.series, results, strict=True):
        np.testing.assert_array_equal(s.position_error, res.trace.position_error)
        np.testing.assert_array_equal(s.orientation_error, res.trace.orientation_error)
    drawn = next(ln for ln in plot.position_axes.lines if ln.get_gid() == "position:crmrc").get_ydata()
    np.testing.assert_array_equal(drawn, plot.ranges[0].clip(results[0][1].trace.position_error))
    f = tmp_path / "t.yaml"
    f.write_text(
        f"robot: paper\nstrategies: [drm]\npaths:\n  - {{name: a b, start: {INTERIOR.tolist()}, "
        "path: {type: line, by: [0, 0, 1], speed: 10}}\n"
    )
    assert main(["track", str(f), "--plot", str(tmp_path / "figs"), "--format", "svg"]) == 0
    assert (tmp_path / "figs" / "track-a-b.svg").stat().st_size > 1000
    capsys.readouterr()
    assert main(["track", str(f), "--plot", str(tmp_path / "figs"), "--format", "gif"]) == 2
    assert "--format: got 'gif', expected one of 'png', 'svg', 'pdf'" in capsys.readouterr().err
