"""Samplers: deterministic for a seed, within the limits, angles on the circle, files read exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ckik_qp import InvalidInput, Target, forward, paper, three_segment
from experiments.sweeps import samplers
from experiments.sweeps.samplers import fold, wrap_angle

from .problems import TABLE3

ROBOT = paper()


def _arrays(pairs):
    starts = np.array([p.start for p in pairs])
    targets = np.array([p.target_configuration for p in pairs])
    return starts, targets


def _within(robot, q):
    b = robot.bounded
    ok = (q[:, b] >= robot.lower[b]).all() and (q[:, b] <= robot.upper[b]).all()
    return ok and (q[:, ~b] >= -math.pi).all() and (q[:, ~b] < math.pi).all()


SPECS = [
    {"kind": "uniform"},
    {"kind": "uniform", "ranges": {"L0": [20.0, 30.0], "phi": [-0.5, 0.5]}},
    {"kind": "near_limit"},
    {"kind": "near_limit", "count": [1, 3], "side": "upper", "spread": {"length": 2.0, "angle": 0.05}},
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: str(s))
def test_deterministic_for_a_seed_and_independent_of_the_count(spec):
    s = samplers.create(spec, ROBOT)
    a, b = s.pairs(50, 7), s.pairs(50, 7)
    sa, ta = _arrays(a)
    sb, tb = _arrays(b)
    np.testing.assert_array_equal(sa, sb)
    np.testing.assert_array_equal(ta, tb)
    # a fresh sampler gives the same pairs; the first 10 of 50 are the pairs of a 10-trial sweep
    s10, t10 = _arrays(samplers.create(spec, ROBOT).pairs(10, 7))
    np.testing.assert_array_equal(s10, sa[:10])
    np.testing.assert_array_equal(t10, ta[:10])
    other, _ = _arrays(s.pairs(50, 8))
    assert not np.array_equal(other, sa)
    # the target pose is the forward kinematics of the target configuration
    for p in a[:5]:
        pose = forward(ROBOT, p.target_configuration)
        np.testing.assert_allclose(p.target.position, pose.position, atol=1e-12)


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: str(s))
@pytest.mark.parametrize("robot", [paper(), three_segment()], ids=["paper", "three_segment"])
def test_within_limits_and_angles_on_the_circle(spec, robot):
    starts, targets = _arrays(samplers.create(spec, robot).pairs(400, 3))
    assert _within(robot, starts) and _within(robot, targets)


def test_uniform_covers_the_box_and_the_whole_circle():
    starts, targets = _arrays(samplers.create({"kind": "uniform"}, ROBOT).pairs(1000, 0))
    for q in (starts, targets):
        for i in np.flatnonzero(ROBOT.bounded):  # within 2 % of both ends of the range
            width = ROBOT.upper[i] - ROBOT.lower[i]
            assert q[:, i].min() < ROBOT.lower[i] + 0.02 * width and q[:, i].max() > ROBOT.upper[i] - 0.02 * width
        for i in np.flatnonzero(~ROBOT.bounded):  # uniform on the circle: each quadrant ~ 1/4
            counts = np.histogram(q[:, i], bins=4, range=(-math.pi, math.pi))[0] / len(q)
            assert np.all(np.abs(counts - 0.25) < 0.05), counts  # 3.6 standard deviations at n = 1000


def test_uniform_ranges_are_respected():
    spec = {"kind": "uniform", "ranges": {"L0": [20.0, 30.0], "phi": [-0.5, 0.5], "theta2": [1.0, 1.1]}}
    starts, targets = _arrays(samplers.create(spec, ROBOT).pairs(300, 1))
    for q in (starts, targets):
        assert q[:, 0].min() >= 20 and q[:, 0].max() <= 30
        assert q[:, 1].min() >= -0.5 and q[:, 1].max() <= 0.5
        assert q[:, 4].min() >= 1.0 and q[:, 4].max() <= 1.1


@pytest.mark.parametrize(("count", "side"), [(1, "both"), ([1, 2], "lower"), ([2, 3], "upper"), (3, "both")])
def test_near_limit_puts_count_variables_exactly_at_a_limit(count, side):
    spec = {"kind": "near_limit", "count": count, "side": side, "spread": {"length": 3.0, "angle": 0.1}}
    pairs = samplers.create(spec, ROBOT).pairs(300, 5)
    starts, targets = _arrays(pairs)
    b = ROBOT.bounded
    at_lower = starts[:, b] == ROBOT.lower[b]
    at_upper = starts[:, b] == ROBOT.upper[b]
    k = (at_lower | at_upper).sum(axis=1)
    lo, hi = (count, count) if isinstance(count, int) else count
    assert k.min() == lo and k.max() == hi  # every count in range occurs (300 draws)
    if side == "lower":
        assert not at_upper.any()
    elif side == "upper":
        assert not at_lower.any()
    else:
        assert at_lower.any() and at_upper.any()
    # the target is nearby: within the spread per variable (reflection only shortens; angles on the circle)
    spread = np.where(ROBOT.prismatic, 3.0, 0.1)
    d = np.abs(targets - starts)
    d[:, ~b] = np.abs(wrap_angle(targets[:, ~b] - starts[:, ~b]))
    assert (d <= spread + 1e-12).all()
    assert d.max() > 0.5 * spread.min()  # and not all on top of the start


def test_near_limit_candidates_default_to_every_bounded_variable():
    robot = three_segment()
    starts, _ = _arrays(samplers.create({"kind": "near_limit"}, robot).pairs(400, 2))
    hit = (starts == robot.lower) | (starts == robot.upper)
    names = [n for n, h in zip(robot.names, hit.any(axis=0), strict=True) if h]
    assert names == ["L0", "theta1", "theta2", "theta3"]
    starts, _ = _arrays(samplers.create({"kind": "near_limit", "variables": ["theta3"]}, robot).pairs(50, 2))
    assert ((starts[:, 6] == robot.lower[6]) | (starts[:, 6] == robot.upper[6])).all()


@given(st.floats(-1e3, 1e3), st.floats(-10, 10), st.floats(0.01, 50))
def test_fold_reflects_into_the_interval(x, low, width):
    high = low + width
    y = float(fold(np.array([x]), np.array([low]), np.array([high]))[0])
    assert low <= y <= high
    if low <= x <= high:
        assert y == pytest.approx(x, abs=1e-9)
    elif low - width <= x < low:
        assert y == pytest.approx(2 * low - x, abs=1e-9)


# ------------------------------------------------------------------- file
def _file_sampler(tmp_path, name, text, **options):
    (tmp_path / name).write_text(text)
    return samplers.create({"kind": "file", "path": name, **options}, ROBOT, base_dir=tmp_path)


CSV_CONF = """# Table III as a pair file
name,start_L0,start_phi,start_theta1,start_delta1,start_theta2,start_delta2,target_L0,target_phi,target_theta1,target_delta1,target_theta2,target_delta2
{a}
{b}
"""


def _row(name, start, target):
    return ",".join([name, *map(repr, start), *map(repr, target)])


def test_file_csv_with_configuration_targets(tmp_path):
    text = CSV_CONF.format(a=_row("#1", *TABLE3["#1"]), b=_row("#2", *TABLE3["#2"]))
    s = _file_sampler(tmp_path, "pairs.csv", text)
    assert s.available() == 2
    pairs = s.pairs(2, 0)
    assert [p.name for p in pairs] == ["#1", "#2"]
    np.testing.assert_array_equal(pairs[0].start, TABLE3["#1"][0])
    np.testing.assert_array_equal(pairs[1].target_configuration, TABLE3["#2"][1])
    np.testing.assert_allclose(pairs[1].target.position, forward(ROBOT, TABLE3["#2"][1]).position, atol=1e-12)
    assert s.pairs(2, 0)[0].start.tolist() == s.pairs(2, 99)[0].start.tolist()  # the seed plays no role
    with pytest.raises(InvalidInput, match=r"^trials: got 3, expected at most 2, the number of pairs sampler"):
        s.pairs(3, 0)


def test_file_csv_with_pose_targets_any_column_order(tmp_path):
    text = (
        "target_rz,target_ry,target_rx,target_z,target_y,target_x,"
        "start_delta2,start_theta2,start_delta1,start_theta1,start_phi,start_L0\n"
        "0.3,0.0,0.1,150,-40,10," + ",".join(map(str, TABLE3["#2"][0][::-1])) + "\n"
    )
    (p,) = _file_sampler(tmp_path, "pose.csv", text).pairs(1, 0)
    want = Target.from_axis_angle([10, -40, 150], [0.1, 0.0, 0.3])
    np.testing.assert_array_equal(p.start, TABLE3["#2"][0])
    np.testing.assert_allclose(p.target.rotation, want.rotation, atol=1e-15)
    np.testing.assert_array_equal(p.target.position, [10, -40, 150])
    assert p.target_configuration is None and p.name is None


def test_file_yaml(tmp_path):
    text = f"""
pairs:
  - name: t1
    start: {TABLE3["#1"][0]}
    target: {{configuration: {TABLE3["#1"][1]}}}
  - start: {TABLE3["#2"][0]}
    target: {{position: [10, -40, 150], axis_angle: [0.1, 0.0, 0.3]}}
"""
    pairs = _file_sampler(tmp_path, "pairs.yaml", text).pairs(2, 0)
    assert pairs[0].name == "t1" and pairs[1].name is None
    np.testing.assert_array_equal(pairs[0].target_configuration, TABLE3["#1"][1])
    assert pairs[1].target_configuration is None


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        (
            "bad.csv",
            "start_L0,start_phi\n1,2\n",
            r"bad\.csv:1 \(header\): got \['start_L0', 'start_phi'\], expected columns start_L0, start_phi, "
            r"start_theta1",
        ),
        (
            "bad.csv",
            CSV_CONF.format(a=_row("#1", *TABLE3["#1"]), b=_row("#2", *TABLE3["#2"]).replace("29.003", "nan")),
            r"bad\.csv:4 \(start_L0\): got 'nan', expected a finite real number$",
        ),
        (
            "bad.csv",
            CSV_CONF.format(a=_row("#1", *TABLE3["#1"]).replace("62.7827", "abc"), b=""),
            r"bad\.csv:3 \(start_L0\): got 'abc', expected a real number$",
        ),
        (
            "bad.csv",
            CSV_CONF.format(a=_row("#1", *TABLE3["#1"]).replace("62.7827", "162.7827"), b=""),
            r"bad\.csv:3 start\[0\] \(L0\): got 162\.7827, expected a value within the limits \[0, 150\]$",
        ),
        (
            "bad.csv",
            CSV_CONF.format(a=_row("#1", *TABLE3["#1"]) + ",7", b=""),
            r"bad\.csv:3: got .*, expected 13 comma-separated values \(got 14\)$",
        ),
        (
            "bad.yaml",
            "pairs:\n  - start: [1, 2, 3]\n    target: {configuration: [1, 2, 3, 4, 5, 6]}\n",
            r"bad\.yaml: pairs\[0\]\.start: got \[1\.0, 2\.0, 3\.0\], expected a list of 6 real numbers "
            r"\(got length 3\)$",
        ),
        (
            "bad.yaml",
            "pairs:\n  - start: [1, 0, 0, 0, 0, .nan]\n    target: {configuration: [1, 2, 3, 4, 5, 6]}\n",
            r"bad\.yaml: pairs\[0\]\.start\[5\]: got nan, expected input should be a finite number$",
        ),
        (
            "bad.yaml",
            "pairs:\n  - strat: [1, 0, 0, 0, 0, 0]\n",
            r"bad\.yaml: pairs\[0\]\.strat: got 'strat', expected one of 'name', 'start', 'target' \(unknown key\)$",
        ),
        ("bad.txt", "x", r"^sampler\.path: got 'bad\.txt', expected a \.csv, \.yaml or \.yml file"),
    ],
)
def test_file_errors_name_the_file_line_and_column(tmp_path, name, text, message):
    with pytest.raises(InvalidInput, match=message):
        _file_sampler(tmp_path, name, text)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(InvalidInput, match=r"^sampler\.path: got 'nope\.csv', expected a readable pair file"):
        samplers.create({"kind": "file", "path": "nope.csv"}, ROBOT, base_dir=tmp_path)
