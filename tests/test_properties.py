"""Property-based tests (hypothesis): kinematics, rotations, bounded strategies, fuzzed config files.

Settings (:data:`FAST`, :data:`FUZZ`): ``derandomize=True`` (examples derive from
each test's name, not from a random seed or the example database, so CI sees
the same examples on every run), ``deadline=None`` (the first call of a numba
kernel compiles it; no test asserts time), a modest ``max_examples`` per test
(100 for the numerical properties, 120 for the strategies, 300 for each
fuzzer) so that the whole file runs in about 20 s on two cores, and the ``too_slow`` / ``filter_too_much``
health checks off for the QP-backed strategy. ``python -m pytest
tests/test_properties.py --hypothesis-show-statistics`` prints how many examples
each test tried.

* FK and Jacobian are finite and agree with central differences
  (``tests/jacobian_check.py``) over the whole configuration box, its
  boundaries (every bounded variable at a limit), the delicate bending angles
  (0, 1e-9, the series switch at 0.5) and straight configurations, for the
  1-, 2- and 3-segment presets and for random 1..3-segment geometries.
* ``log_so3(exp_so3(r))`` returns ``r`` (the same rotation at ``pi``) for angles
  up to and including ``pi``, and the scalar kernel ``log_so3_scalar`` agrees.
* DRM, HQP and SNS never return a velocity outside
  :meth:`~ckik_qp.ik.strategy.StepProblem.step_bounds`, and
  ``integrate(q, qd, dt)`` stays within the limits exactly, from any
  configuration of the box (limits included) and any commanded twist.
* The case, sweep and tracking loaders, fed random YAML documents and mutated
  valid files (dropped keys, wrong types, extra keys, NaN, huge numbers), either
  load or raise a project exception (:class:`~ckik_qp.exceptions.CkikError`);
  anything else fails the test.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import solvers
from ckik_qp import Robot, Segment, StepProblem, forward, forward_and_jacobian, integrate
from ckik_qp.exceptions import CkikError
from ckik_qp.model.kernels import log_so3_scalar
from ckik_qp.model.rotations import exp_so3, log_so3
from experiments.config.cases import parse_case_file
from experiments.config.sweep import parse_sweep
from experiments.config.tracking import parse_tracking_file
from experiments.config.yamlio import load_yaml, parse_yaml
from experiments.runner import config_path

from .jacobian_check import assert_jacobian_matches
from .problems import DELICATE_THETAS, ROBOTS

FAST = settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
FUZZ = settings(FAST, max_examples=300)

PRESETS = {1: ROBOTS["one_segment"], 2: ROBOTS["paper"], 3: ROBOTS["three_segment"]}


# ============================================================ configurations of the box
def configurations(robot: Robot) -> st.SearchStrategy[np.ndarray]:
    """Configurations in the box: each bounded variable at a limit, at a delicate value or anywhere inside."""
    parts = []
    for i in range(robot.n):
        if robot.bounded[i]:
            lo, hi = float(robot.lower[i]), float(robot.upper[i])
            special = [lo, hi] + ([t for t in DELICATE_THETAS if lo <= t <= hi] if i >= 2 else [])
            parts.append(st.one_of(st.sampled_from(special), st.floats(lo, hi)))
        else:  # phi, delta: on the circle, with the values where cos/sin are exact
            parts.append(
                st.one_of(st.sampled_from([0.0, math.pi / 2, -math.pi, math.pi]), st.floats(-math.pi, math.pi))
            )
    return st.tuples(*parts).map(lambda t: np.array(t, dtype=float))


@st.composite
def robots(draw: st.DrawFn) -> Robot:
    """A preset, or a random robot of 1..3 segments (lengths 5..120 mm, bending limits within [0, 2.5] rad)."""
    if draw(st.booleans()):
        return PRESETS[draw(st.sampled_from([1, 2, 3]))]
    k = draw(st.integers(1, 3))
    segments = []
    for _ in range(k):
        lo = draw(st.sampled_from([0.0, 0.0, 0.2]))
        hi = draw(st.floats(lo + 0.1, 2.5))
        segments.append(Segment(draw(st.floats(5.0, 120.0)), (lo, hi)))
    stems = tuple(draw(st.floats(0.0, 40.0)) for _ in range(k - 1))
    return Robot(tuple(segments), stems=stems, gripper=draw(st.floats(0.0, 30.0)), name="random")


@st.composite
def robot_and_configuration(draw: st.DrawFn) -> tuple[Robot, np.ndarray]:
    robot = draw(robots())
    q = draw(configurations(robot))
    if draw(st.integers(0, 9)) == 0:
        q[2::2] = 0.0  # straight
    return robot, q


@FAST
@given(robot_and_configuration())
def test_fk_and_jacobian_are_finite_and_consistent_over_the_box(rq):
    robot, q = rq
    pose = forward(robot, q)
    assert np.isfinite(pose.position).all() and np.isfinite(pose.rotation).all()
    np.testing.assert_allclose(pose.rotation @ pose.rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(pose.rotation) > 0
    kin = forward_and_jacobian(robot, q)  # the compiled kernel
    np.testing.assert_allclose(kin.position, pose.position, rtol=0, atol=1e-9)
    assert_jacobian_matches(lambda x: tuple(forward(robot, x)), lambda x: forward_and_jacobian(robot, x).jacobian, q)


@FAST
@given(st.sampled_from([1, 2, 3]), st.data())
def test_jacobian_at_every_corner_of_the_box(k, data):
    """All bounded variables at once at a limit (a corner of the box), angles anywhere."""
    robot = PRESETS[k]
    corner = [data.draw(st.sampled_from([robot.lower[i], robot.upper[i]])) for i in np.flatnonzero(robot.bounded)]
    q = data.draw(configurations(robot))
    q[robot.bounded] = corner
    assert_jacobian_matches(lambda x: tuple(forward(robot, x)), lambda x: forward_and_jacobian(robot, x).jacobian, q)


# ====================================================================== rotations
NEAR_PI = [math.pi, math.pi - 1e-15, math.pi - 1e-12, math.pi - 1e-9, math.pi - 1e-6, math.pi - 1e-3, 3.0]
NEAR_ZERO = [0.0, 1e-300, 1e-15, 1e-12, 1e-8, 1e-4]


@st.composite
def rotation_vectors(draw: st.DrawFn) -> np.ndarray:
    axis = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 3)))
    assume(np.linalg.norm(axis) > 1e-3)
    axis = axis / np.linalg.norm(axis)
    angle = draw(st.one_of(st.sampled_from(NEAR_PI + NEAR_ZERO), st.floats(0.0, math.pi)))
    return axis * angle


@FAST
@given(rotation_vectors())
def test_log_exp_round_trip_including_near_pi(r):
    R = exp_so3(r)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    back = log_so3(R)
    angle = float(np.linalg.norm(r))
    assert abs(float(np.linalg.norm(back)) - angle) <= 1e-9
    np.testing.assert_allclose(exp_so3(back), R, atol=1e-12)  # the same rotation, always
    if angle < math.pi - 1e-6:  # below pi the vector itself is unique
        np.testing.assert_allclose(back, r, atol=1e-9)
    out = np.empty(3)
    got = log_so3_scalar(np.ascontiguousarray(R), out)
    assert abs(got - float(np.linalg.norm(back))) <= 1e-12
    np.testing.assert_allclose(out, back, atol=1e-12)


@FAST
@given(st.lists(rotation_vectors(), min_size=1, max_size=5))
def test_log_of_a_product_is_the_composed_rotation(rs):
    """``log`` of a product of rotations (what the pose error of eq. 4 takes) is a valid rotation vector."""
    R = np.eye(3)
    for r in rs:
        R = exp_so3(r) @ R
    back = log_so3(R)
    assert float(np.linalg.norm(back)) <= math.pi + 1e-12
    np.testing.assert_allclose(exp_so3(back), R, atol=1e-10)


# ================================================================ bounded strategies
BOUNDED = ["drm", "hqp", "sns"]


@st.composite
def step_problems(draw: st.DrawFn) -> StepProblem:
    """The problem the loop would hand a strategy: real Jacobian, any twist up to the limits, any dt."""
    robot = draw(st.sampled_from(list(PRESETS.values())))
    q = draw(configurations(robot))
    J = forward_and_jacobian(robot, q).jacobian
    speed = st.one_of(st.sampled_from([0.0, 1e-9, 100.0]), st.floats(-100.0, 100.0))
    v = np.array(draw(st.tuples(speed, speed, speed)))
    w = np.array(draw(st.tuples(*[st.floats(-math.pi / 2, math.pi / 2)] * 3)))
    dt = draw(st.sampled_from([1e-3, 5e-4, 1e-2, 0.1]))
    return StepProblem.for_robot(robot, q, J, v, w, dt)


@settings(FAST, max_examples=120)
@given(st.sampled_from(BOUNDED), step_problems(), st.sampled_from([0.0, 1e-6, 1e-2]))
def test_bounded_strategies_never_return_a_velocity_that_breaks_a_bound(name, problem, damping):
    if name == "hqp" and damping == 0.0:
        damping = 1e-9  # HQP's level 2 wants a definite Hessian with some backends; 0 is DRM/SNS's case
    strategy = solvers.create({"name": name, "damping": damping})
    strategy.reset(_robot_of(problem))
    step = strategy.compute(problem)
    qd = step.qd
    assert qd.shape == (problem.n,) and np.isfinite(qd).all()
    lo, hi = problem.step_bounds()
    slack = 1e-12 * problem.qd_max  # the velocity limit, up to the rounding of eq. (12)'s scaling
    assert (qd >= lo - slack).all() and (qd <= hi + slack).all(), (qd, lo, hi)
    q_next = integrate(problem.q, qd, problem.dt)
    assert (q_next >= problem.lower).all() and (q_next <= problem.upper).all()  # exactly: the loop's guard is idle


def _robot_of(problem: StepProblem) -> Robot:
    return next(r for r in PRESETS.values() if r.n == problem.n)


# ====================================================================== fuzzed loaders
def _valid(name: str) -> dict[str, Any]:
    data = load_yaml(config_path(name))
    assert isinstance(data, dict)
    return data


TRACK_DOC = {
    "robot": "paper",
    "settings": {"dt": 1e-3},
    "strategies": ["drm"],
    "paths": [
        {
            "name": "up",
            "start": [75.0, 0.3, 0.8, 0.4, 1.0, -0.8],
            "path": {"type": "line", "by": [0, 0, 2], "speed": 20},
        },
        {
            "name": "circle",
            "start": [75.0, 0.3, 0.8, 0.4, 1.0, -0.8],
            "path": {"type": "circle", "radius": 2, "normal": [0, 0, 1], "speed": 20, "turns": 0.5},
        },
    ],
}
SWEEP_DOC = {
    "name": "fuzz",
    "robot": "paper",
    "settings": {"max_iterations": 50},
    "strategies": ["crmrc", {"name": "drm", "priority": "always", "label": "drm-always"}],
    "grid": {"strategy.damping": [1e-6, 1e-3], "settings.dt": [1e-3]},
    "sampler": {"kind": "near_limit", "variables": ["L0", "theta1"], "count": [1, 2], "spread": {"length": 5.0}},
    "seed": 3,
    "trials": 4,
}
#: Valid documents: the shipped case and sweep files and small tracking/sweep files.
VALID = {
    "case": [_valid("paper_table3.yaml")],
    "sweep": [_valid("sweep_near_limit.yaml"), _valid("sweep_uniform.yaml"), SWEEP_DOC],
    "track": [_valid("track_paper.yaml"), TRACK_DOC],
}
KEYS = sorted(
    {"robot", "settings", "strategies", "cases", "paths", "sampler", "grid", "seed", "trials", "name", "start",
     "target", "configuration", "position", "rotation", "axis_angle", "segments", "length", "theta_limits", "stems",
     "gripper", "feed_limits", "preset", "kind", "path", "type", "speed", "by", "to", "radius", "dt", "damping",
     "max_iterations", "clip_start", "count", "variables", "ranges", "label", "backend", "L0", "phi"}
)  # fmt: skip
WORDS = ["paper", "drm", "hqp", "uniform", "near_limit", "file", "line", "circle", "reflect", "saturated", "1e-6"]
#: Values a mutation puts in: wrong types, non-finite and huge numbers, empty containers.
NASTY = [None, True, False, 0, -1, 1, 3, 2**63, 10**30, -(10**30), 0.5, -0.5, 1e308, -1e308, 1e-308,
         math.nan, math.inf, -math.inf, "", "x", "paper", [], {}, [1, 2, 3], [[1, 2], [3]], {"a": 1},
         [math.nan] * 6]  # fmt: skip

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.sampled_from(WORDS),
    st.sampled_from(NASTY[:18]),
)
documents = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(st.sampled_from(KEYS), st.text(max_size=5)), inner, max_size=5),
    ),
    max_leaves=20,
)


def _nodes(doc: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Paths of every node of a nested document (``()`` is the root)."""
    out = [path]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _nodes(v, (*path, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _nodes(v, (*path, i))
    return out


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        doc = doc[p]
    return doc


@st.composite
def mutated(draw: st.DrawFn, kind: str) -> Any:
    """A valid document of ``kind`` with one to three mutations."""
    doc = copy.deepcopy(draw(st.sampled_from(VALID[kind])))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_nodes(doc)))
        op = draw(st.sampled_from(["drop", "replace", "replace", "extra", "wrap", "duplicate"]))
        value = draw(st.one_of(st.sampled_from(NASTY), scalars, documents))
        if not path:  # the root
            doc = value if op == "replace" else [doc] if op == "wrap" else doc
            continue
        parent, key = _get(doc, path[:-1]), path[-1]
        if op == "drop":
            del parent[key]
        elif op == "replace":
            parent[key] = value
        elif op == "extra" and isinstance(parent, dict):
            parent[draw(st.sampled_from(KEYS))] = value
        elif op == "extra":
            parent.append(value)
        elif op == "wrap":
            parent[key] = [parent[key]]
        elif isinstance(parent, list):  # duplicate a list entry
            parent.append(copy.deepcopy(parent[key]))
    return doc


def _load(kind: str, doc: Any) -> None:
    """Run the loader of ``kind`` on ``doc``; a sweep also draws its first pairs and expands its grid."""
    if kind == "case":
        parse_case_file(doc)
    elif kind == "sweep":
        cfg = parse_sweep(doc, "fuzz.yaml", base_dir=config_path("."))
        cfg.runs()
        cfg.sampler.pairs(min(cfg.trials, 3), cfg.seed)
    else:
        parse_tracking_file(doc, config_path("."))


def _only_project_errors(kind: str, doc: Any) -> None:
    try:
        _load(kind, doc)
    except CkikError as e:
        text = str(e)
        assert text and "\n" not in text, text  # one line for the CLI
    # anything else propagates and fails the test: a crash


def _via_yaml(doc: Any) -> Any:
    """``doc`` written as YAML and read back with the project's loader (NaN, inf and big ints survive)."""
    return parse_yaml(yaml.safe_dump(doc, allow_unicode=True), "fuzz.yaml")


@FUZZ
@given(st.sampled_from(["case", "sweep", "track"]), documents)
def test_random_yaml_documents_raise_only_project_errors(kind, doc):
    _only_project_errors(kind, doc)
    try:
        again = _via_yaml(doc)  # reading the text back may itself refuse it (a control character)
    except CkikError as e:
        assert str(e).startswith("fuzz.yaml") and "\n" not in str(e)
        return
    _only_project_errors(kind, again)


@FUZZ
@given(st.sampled_from(["case", "sweep", "track"]), st.data())
def test_mutated_valid_files_raise_only_project_errors(kind, data):
    doc = data.draw(mutated(kind))
    _only_project_errors(kind, doc)


@FUZZ
@given(st.text(max_size=200))
def test_random_text_is_valid_yaml_or_one_project_error(text):
    try:
        doc = parse_yaml(text, "fuzz.yaml")
    except CkikError as e:
        assert str(e).startswith("fuzz.yaml") and "\n" not in str(e)
        return
    for kind in ("case", "sweep", "track"):
        _only_project_errors(kind, doc)


def test_the_valid_documents_load():
    """The fuzzers start from files that load (so a mutation, not the base, is what breaks them)."""
    for kind, docs in VALID.items():
        for doc in docs:
            _load(kind, copy.deepcopy(doc))
