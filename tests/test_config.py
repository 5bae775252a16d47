"""Case files and robot descriptions: valid files load, bad ones name the field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ckik_qp import InvalidInput, Robot, paper
from experiments.config.cases import parse_case_file
from experiments.config.yamlio import parse_yaml
from experiments.runner import config_path

GOOD = """
robot: paper
settings: {damping: 1e-4, max_iterations: 50}
strategies: [crmrc, {name: drm, label: drm-always, priority: always}]
cases:
  - name: a
    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]
    target: {configuration: [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679]}
  - name: b
    start: [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]
    target: {position: [0, 0, 140], axis_angle: [0, 0, 0.1]}
"""


def _load(text: str):
    return parse_case_file(parse_yaml(text))


def test_good_file_loads_with_yaml12_floats():
    cf = _load(GOOD)
    assert cf.settings.damping == 1e-4  # "1e-4" is a float, not YAML 1.1's string
    assert [s.label for s in cf.strategies] == ["crmrc", "drm-always"]
    assert cf.strategies[0].build(cf.settings).damping == 1e-4
    assert cf.cases[1].target.rotation.shape == (3, 3)


def test_shipped_table3_config_loads():
    from experiments.config.cases import load_case_file

    cf = load_case_file(config_path("paper_table3.yaml"))
    assert [c.name for c in cf.cases] == ["#1", "#2"] and cf.settings.damping == 1e-6


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "settings: {damping: 1e-4, max_iterations: 50}",
            "settings: {dampnig: 1e-4}",
            r"settings\.dampnig: got 'dampnig', expected one of .*'damping'",
        ),
        (
            "settings: {damping: 1e-4, max_iterations: 50}",
            "settings: {dt: -1}",
            r"settings\.dt: got -1, expected a real number > 0",
        ),
        (
            "settings: {damping: 1e-4, max_iterations: 50}",
            "settings: {max_iterations: 1.5}",
            r"settings\.max_iterations: got 1\.5, expected an integer >= 0",
        ),
        (
            "settings: {damping: 1e-4, max_iterations: 50}",
            "settings: {twist: literal}",
            r"settings\.twist: got 'literal', expected one of 'saturated', 'constant'",
        ),
        ("robot: paper", "robot: papr", r"robot: got 'papr', expected one of 'one_segment', 'paper'"),
        ("robot: paper", "robot: {segments: []}", r"robot\.segments: got \[\], expected a non-empty list"),
        (
            "robot: paper",
            "robot: {segments: [{length: -4}]}",
            r"robot\.segments\[0\]\.length: got -4, expected a real number > 0",
        ),
        (
            "robot: paper",
            "robot: {segments: [{length: 4, theta_limits: [1, 0]}]}",
            r"robot\.segments\[0\]\.theta_limits: got \[1\.0, 0\.0\], expected \[low, high\] with low < high",
        ),
        ("strategies: [crmrc", "strategies: [crmr", r"strategies\[0\]: got 'crmr', expected one of 'crmrc', 'drm'"),
        (
            "    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]",
            "    start: [62.7827, 0.4484]",
            r"cases\[0\]\.start: got .*expected a list of 6 real numbers \(got length 2\)",
        ),
        (
            "    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]",
            "    start: [62.7827, .nan, 1.4036, 1.9846, 2.0943, -1.0885]",
            r"cases\[0\]\.start\[1\]: got nan",
        ),
        (
            "    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]",
            "    start: [62.7827, 0.4484, 1.7, 1.9846, 2.0943, -1.0885]",
            r"cases\[0\]\.start\[2\] \(theta1\): got 1\.7, expected a value within the limits \[0, 1\.5708\]",
        ),
        (
            "    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]",
            "    start: [62.7827, '0.4484', 1.4036, 1.9846, 2.0943, -1.0885]",
            r"cases\[0\]\.start\[1\]: got '0\.4484', expected input should be a valid number",
        ),
        (
            "    target: {position: [0, 0, 140], axis_angle: [0, 0, 0.1]}",
            "    target: {position: [0, 0, 140]}",
            r"cases\[1\]\.target: got \['position'\], expected either",
        ),
        ("  - name: b", "  - nam: b", r"cases\[1\]\.nam: got 'nam', expected one of 'name', 'start', 'target'"),
    ],
)
def test_bad_files_name_the_field(old, new, message):
    assert old in GOOD
    with pytest.raises(InvalidInput, match=message):
        _load(GOOD.replace(old, new, 1))


def test_unknown_top_level_key_and_syntax_errors():
    with pytest.raises(InvalidInput, match=r"cases_: got 'cases_', expected one of .*'cases'"):
        _load(GOOD.replace("cases:", "cases_:"))
    with pytest.raises(InvalidInput, match=r"<string>:\d+: got '<YAML syntax>', expected valid YAML"):
        parse_yaml("a: [1, 2")


def test_clip_start_option():
    text = GOOD.replace(
        "    start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]",
        "    start: [62.7827, 0.4484, 1.7, 1.9846, 2.0943, -1.0885]",
    )
    cf = _load(text.replace("robot: paper", "robot: paper\nclip_start: true"))
    assert cf.cases[0].start[2] == pytest.approx(math.pi / 2)


def test_robot_round_trips_through_a_mapping():
    r = paper()
    back = Robot.from_mapping(r.to_mapping())
    assert back.names == r.names
    np.testing.assert_array_equal(back.lower, r.lower)
    np.testing.assert_array_equal(back.qd_max, r.qd_max)
    custom = Robot.from_mapping({"preset": "paper", "gripper": 30, "revolute_velocity": 1.0})
    assert custom.gripper == 30 and custom.qd_max[1] == 1.0 and custom.qd_max[0] == 100.0


def test_robot_constructor_messages():
    from ckik_qp import Segment

    with pytest.raises(InvalidInput, match=r"stems: got .*expected a list of 1 real numbers"):
        Robot(segments=(Segment(1.0), Segment(1.0)), stems=())
    with pytest.raises(InvalidInput, match=r"feed_limits: got \[5\.0, 5\.0\], expected \[low, high\] with low < high"):
        Robot(segments=(Segment(1.0),), feed_limits=(5.0, 5.0))
    with pytest.raises(InvalidInput, match=r"velocity_limits\[2\] \(theta1\): got 0\.0, expected a real number > 0"):
        Robot(segments=(Segment(1.0),), velocity_limits=(1.0, 1.0, 0.0, 1.0))
