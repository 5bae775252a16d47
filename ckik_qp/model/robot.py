"""Description of a constant-curvature continuum manipulator.

The manipulator (paper Sec. III, Fig. 4) is a base stem that feeds along and rotates
about the world z axis, followed by ``N`` bending segments joined by rigid stems,
and a gripper. Its configuration vector is

.. math::

    \\psi = [L_0,\\ \\varphi,\\ \\theta_1,\\ \\delta_1,\\ \\dots,\\ \\theta_N,\\ \\delta_N]^T

with ``L0`` in mm and the angles in rad. ``L0`` and every ``theta_t`` have
position limits; ``phi`` and every ``delta_t`` are angles on the circle and have
none. Every variable has a velocity limit (mm/s or rad/s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.validation import BoolArray, FloatArray

#: Sec. IV: 100 mm/s for prismatic variables.
PAPER_PRISMATIC_VELOCITY = 100.0
#: Sec. IV: pi/2 rad/s for revolute variables.
PAPER_REVOLUTE_VELOCITY = math.pi / 2


@dataclass(frozen=True)
class Segment:
    """One constant-curvature bending segment.

    Attributes:
        length: Length of the virtual central backbone ``L_t`` in mm (> 0).
        theta_limits: ``(low, high)`` limits of the bending angle ``theta_t`` in rad.
    """

    length: float
    theta_limits: tuple[float, float] = (0.0, math.pi / 2)

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", val.real("length", self.length, minimum=0.0, strict=True))
        object.__setattr__(self, "theta_limits", val.interval("theta_limits", self.theta_limits))


@dataclass(frozen=True)
class Robot:
    """A constant-curvature manipulator: base stem, segments, rigid stems, gripper.

    Attributes:
        segments: The bending segments, from base to tip.
        stems: Rigid stem lengths ``L_r`` between consecutive segments, in mm
            (``len(segments) - 1`` values, each >= 0).
        gripper: Gripper length ``L_g`` in mm (>= 0); the task point is its tip.
        feed_limits: ``(low, high)`` limits of the base feed ``L0`` in mm.
        velocity_limits: Per-variable velocity limit, in configuration order
            (mm/s for ``L0``, rad/s for the angles). ``None`` gives
            ``prismatic_velocity`` for ``L0`` and ``revolute_velocity`` for the rest.
        prismatic_velocity: Default velocity limit of ``L0`` in mm/s.
        revolute_velocity: Default velocity limit of every angle in rad/s.
        name: A label used in reports.
    """

    segments: tuple[Segment, ...]
    stems: tuple[float, ...] = ()
    gripper: float = 0.0
    feed_limits: tuple[float, float] = (0.0, 150.0)
    velocity_limits: tuple[float, ...] | None = None
    prismatic_velocity: float = PAPER_PRISMATIC_VELOCITY
    revolute_velocity: float = PAPER_REVOLUTE_VELOCITY
    name: str = "custom"
    _lower: FloatArray = field(init=False, repr=False, compare=False)
    _upper: FloatArray = field(init=False, repr=False, compare=False)
    _qd_max: FloatArray = field(init=False, repr=False, compare=False)
    _lengths: FloatArray = field(init=False, repr=False, compare=False)
    _offsets: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        segs = tuple(self.segments) if isinstance(self.segments, (list, tuple)) else None
        if not segs:
            raise InvalidInput("segments", self.segments, "a non-empty list of segments")
        for i, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise InvalidInput(f"segments[{i}]", s, "a Segment")
        set_ = object.__setattr__
        set_(self, "segments", segs)
        n_seg = len(segs)
        stems = tuple(float(x) for x in val.vector("stems", self.stems, n_seg - 1))
        for i, x in enumerate(stems):
            val.real(f"stems[{i}]", x, minimum=0.0)
        set_(self, "stems", stems)
        val.instance("name", self.name, str, "a string")
        set_(self, "gripper", val.real("gripper", self.gripper, minimum=0.0))
        set_(self, "feed_limits", val.interval("feed_limits", self.feed_limits))
        set_(
            self,
            "prismatic_velocity",
            val.real("prismatic_velocity", self.prismatic_velocity, minimum=0.0, strict=True),
        )
        set_(self, "revolute_velocity", val.real("revolute_velocity", self.revolute_velocity, minimum=0.0, strict=True))
        n = 2 + 2 * n_seg
        if self.velocity_limits is None:
            qd = np.full(n, self.revolute_velocity)
            qd[0] = self.prismatic_velocity
        else:
            qd = val.vector("velocity_limits", self.velocity_limits, n)
            for i, x in enumerate(qd):
                val.real(f"velocity_limits[{i}] ({self.names[i]})", x, minimum=0.0, strict=True)
            set_(self, "velocity_limits", tuple(float(x) for x in qd))
        lower = np.full(n, -np.inf)
        upper = np.full(n, np.inf)
        lower[0], upper[0] = self.feed_limits
        for t, s in enumerate(segs):
            lower[2 + 2 * t], upper[2 + 2 * t] = s.theta_limits
        lengths = np.array([s.length for s in segs])
        offsets = np.array([*stems, self.gripper])
        for a in (lower, upper, qd, lengths, offsets):
            a.setflags(write=False)
        set_(self, "_lengths", lengths)
        set_(self, "_offsets", offsets)
        set_(self, "_lower", lower)
        set_(self, "_upper", upper)
        set_(self, "_qd_max", qd)

    # ------------------------------------------------------------------ sizes
    @property
    def n_segments(self) -> int:
        """Number of bending segments ``N``."""
        return len(self.segments)

    @property
    def n(self) -> int:
        """Number of configuration variables, ``2 + 2 N``."""
        return 2 + 2 * len(self.segments)

    @property
    def names(self) -> tuple[str, ...]:
        """Variable names in configuration order: ``L0, phi, theta1, delta1, ...``."""
        out = ["L0", "phi"]
        for t in range(1, len(self.segments) + 1):
            out += [f"theta{t}", f"delta{t}"]
        return tuple(out)

    @property
    def units(self) -> tuple[str, ...]:
        """Unit of every variable: ``mm`` for ``L0``, ``rad`` for the angles."""
        return ("mm",) + ("rad",) * (self.n - 1)

    # ----------------------------------------------------------------- limits
    @property
    def lower(self) -> FloatArray:
        """Lower position limits (``-inf`` for unbounded angles), read-only."""
        return self._lower

    @property
    def upper(self) -> FloatArray:
        """Upper position limits (``+inf`` for unbounded angles), read-only."""
        return self._upper

    @property
    def qd_max(self) -> FloatArray:
        """Velocity limit of every variable (mm/s, rad/s), read-only."""
        return self._qd_max

    @property
    def lengths(self) -> FloatArray:
        """Segment lengths ``L_t`` in mm, read-only."""
        return self._lengths

    @property
    def offsets(self) -> FloatArray:
        """Straight length after each segment (rigid stem, then gripper) in mm, read-only."""
        return self._offsets

    @property
    def bounded(self) -> BoolArray:
        """Boolean mask of the variables that have position limits."""
        return np.isfinite(self._lower) | np.isfinite(self._upper)

    @property
    def prismatic(self) -> BoolArray:
        """Boolean mask of the prismatic variables (only ``L0``)."""
        m = np.zeros(self.n, bool)
        m[0] = True
        return m

    def check_configuration(self, q: Any, field: str = "configuration", *, within_limits: bool = True) -> FloatArray:
        """Validate a configuration and return it as a float array.

        Args:
            q: Candidate configuration (``n`` values; mm and rad).
            field: Name used in error messages.
            within_limits: Also require ``lower <= q <= upper``.

        Raises:
            InvalidInput: Wrong length, non-finite entry, or a bounded variable
                outside its limits (the message names the variable and its limits).
        """
        arr = val.vector(field, q, self.n)
        if within_limits:
            bad = (arr < self._lower) | (arr > self._upper)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise InvalidInput(
                    f"{field}[{i}] ({self.names[i]})",
                    float(arr[i]),
                    f"a value within the limits [{self._lower[i]:g}, {self._upper[i]:g}]",
                )
        return arr

    def clip(self, q: FloatArray) -> FloatArray:
        """Return ``q`` clipped into the position limits (leading axes allowed)."""
        return np.clip(q, self._lower, self._upper)

    # --------------------------------------------------------- (de)serialise
    def to_mapping(self) -> dict[str, Any]:
        """A plain mapping that :meth:`from_mapping` turns back into this robot."""
        return {
            "name": self.name,
            "feed_limits": list(self.feed_limits),
            "segments": [{"length": s.length, "theta_limits": list(s.theta_limits)} for s in self.segments],
            "stems": list(self.stems),
            "gripper": self.gripper,
            "velocity_limits": [float(x) for x in self._qd_max],
        }

    @classmethod
    def from_mapping(cls, data: Any, field: str = "robot") -> Robot:
        """Build a robot from a preset name or a mapping (as read from YAML).

        Accepted forms::

            robot: paper                  # a preset name
            robot: {preset: paper, gripper: 30}   # a preset with overrides
            robot:                        # a full description
              feed_limits: [0, 150]       # mm
              segments:
                - {length: 40, theta_limits: [0, 1.5708]}
                - {length: 60, theta_limits: [0, 2.0944]}
              stems: [20]                 # mm, one per joint between segments
              gripper: 20                 # mm
              prismatic_velocity: 100     # mm/s (or velocity_limits: [..n..])
              revolute_velocity: 1.5708   # rad/s

        Raises:
            InvalidInput: Unknown key, wrong type or invalid value; the message
                names the key path.
        """
        if isinstance(data, str):
            return preset(data, field)
        if isinstance(data, Robot):
            return data
        if not isinstance(data, Mapping):
            raise InvalidInput(field, data, "a preset name or a mapping describing the robot")
        data = dict(data)
        base: dict[str, Any] = {}
        if "preset" in data:
            base = preset(data.pop("preset"), f"{field}.preset").to_mapping()
            base.pop("velocity_limits")
        allowed = {
            "name",
            "feed_limits",
            "segments",
            "stems",
            "gripper",
            "velocity_limits",
            "prismatic_velocity",
            "revolute_velocity",
        }
        for key in data:
            if key not in allowed:
                raise UnknownName(f"{field}.{key}", key, sorted(allowed | {"preset"}), "unknown key")
        base.update(data)
        if "segments" not in base:
            raise InvalidInput(f"{field}.segments", None, "a non-empty list of segments")
        raw_segments = base["segments"]
        if not isinstance(raw_segments, list) or not raw_segments:
            raise InvalidInput(f"{field}.segments", raw_segments, "a non-empty list of segments")
        segments = []
        for i, s in enumerate(raw_segments):
            where = f"{field}.segments[{i}]"
            if not isinstance(s, Mapping):
                raise InvalidInput(where, s, "a mapping with 'length' and 'theta_limits'")
            for key in s:
                if key not in ("length", "theta_limits"):
                    raise UnknownName(f"{where}.{key}", key, ["length", "theta_limits"], "unknown key")
            if "length" not in s:
                raise InvalidInput(f"{where}.length", None, "a length in mm > 0")
            try:
                segments.append(Segment(s["length"], tuple(s.get("theta_limits", (0.0, math.pi / 2)))))
            except InvalidInput as e:
                raise InvalidInput(f"{where}.{e.field}", e.value, e.expected) from None
            except TypeError:
                raise InvalidInput(f"{where}.theta_limits", s.get("theta_limits"), "[low, high] in rad") from None
        kwargs: dict[str, Any] = {"segments": tuple(segments)}
        for key in ("name", "gripper", "feed_limits", "prismatic_velocity", "revolute_velocity"):
            if key in base:
                kwargs[key] = base[key]
        if "stems" in base:
            stems = base["stems"]
            if not isinstance(stems, list):
                raise InvalidInput(f"{field}.stems", stems, f"a list of {len(segments) - 1} lengths in mm")
            kwargs["stems"] = tuple(stems)
        elif len(segments) > 1:
            raise InvalidInput(f"{field}.stems", None, f"a list of {len(segments) - 1} rigid stem lengths in mm")
        if "velocity_limits" in base:
            kwargs["velocity_limits"] = base["velocity_limits"]
        if "feed_limits" in kwargs and isinstance(kwargs["feed_limits"], list):
            kwargs["feed_limits"] = tuple(kwargs["feed_limits"])
        if "name" in kwargs and not isinstance(kwargs["name"], str):
            raise InvalidInput(f"{field}.name", kwargs["name"], "a string")
        try:
            return cls(**kwargs)
        except InvalidInput as e:
            raise InvalidInput(f"{field}.{e.field}", e.value, e.expected) from None


def paper() -> Robot:
    """The 6-DoF two-segment manipulator of the paper (Table II, Sec. IV).

    ``L1 = 40, Lr = 20, L2 = 60, Lg = 20`` mm; ``L0 in [0, 150]`` mm,
    ``theta1 in [0, pi/2]``, ``theta2 in [0, 2 pi / 3]``; velocity limits
    100 mm/s and pi/2 rad/s.
    """
    return Robot(
        segments=(Segment(40.0, (0.0, math.pi / 2)), Segment(60.0, (0.0, 2 * math.pi / 3))),
        stems=(20.0,),
        gripper=20.0,
        feed_limits=(0.0, 150.0),
        name="paper",
    )


def three_segment() -> Robot:
    """An 8-DoF three-segment variant of the paper's robot.

    Segments of 40, 50 and 60 mm with 20 mm rigid stems, bending limits
    ``pi/2, 2 pi / 3, 2 pi / 3`` rad, 20 mm gripper, same velocity limits.
    """
    return Robot(
        segments=(
            Segment(40.0, (0.0, math.pi / 2)),
            Segment(50.0, (0.0, 2 * math.pi / 3)),
            Segment(60.0, (0.0, 2 * math.pi / 3)),
        ),
        stems=(20.0, 20.0),
        gripper=20.0,
        feed_limits=(0.0, 150.0),
        name="three_segment",
    )


def one_segment() -> Robot:
    """A 4-DoF single-segment robot (60 mm, ``theta in [0, 2 pi / 3]``, 20 mm gripper)."""
    return Robot(segments=(Segment(60.0, (0.0, 2 * math.pi / 3)),), gripper=20.0, name="one_segment")


#: Preset name -> function building that robot (``robot: NAME`` in YAML, ``ckik fk --robot NAME``).
PRESETS: dict[str, Callable[[], Robot]] = {
    "paper": paper,
    "three_segment": three_segment,
    "one_segment": one_segment,
}


def preset(name: Any, field: str = "robot") -> Robot:
    """Return the preset robot called ``name`` (see :data:`PRESETS`)."""
    if not isinstance(name, str) or name not in PRESETS:
        raise UnknownName(field, name, sorted(PRESETS), "robot presets")
    return PRESETS[name]()
