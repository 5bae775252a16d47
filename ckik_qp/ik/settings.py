"""Settings of the IK loop (paper Sec. IV defaults)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.model.task import TwistMode

#: Most updates one run may take: the bound of ``max_iterations`` and of the control
#: periods of a tracked trajectory. The loop allocates its per-iteration history up
#: front (``10 n + 24`` bytes per update with a trace, ``n`` variables), so a larger
#: value would end in ``MemoryError`` instead of a run; 10^7 updates are 10^4 s at 1 ms.
MAX_ITERATIONS_LIMIT = 10_000_000


class ThetaBoundary(val.Option):
    """How the loop treats ``theta_t = 0`` for segments whose lower bending limit is 0.

    ``(theta, delta)`` and ``(-theta, delta + pi)`` describe the same arc, and at
    ``theta = 0`` the ``delta`` column of the Jacobian vanishes.
    """

    LIMIT = "limit"  #: 0 is a hard lower limit, as in the paper (default)
    REFLECT = "reflect"  #: a step may cross 0; the loop maps theta -> -theta, delta -> delta + pi

    @classmethod
    def parse(cls, value: Any, field: str = "theta_boundary") -> ThetaBoundary:
        """Return the option named ``value`` or raise with the valid names."""
        return super().parse(value, field)


@dataclass(frozen=True)
class LoopSettings:
    """Parameters of the iteration of Fig. 2 / eq. (6).

    Attributes:
        dt: Time step ``Delta t`` in s (1 ms).
        v_lim: Largest commanded linear speed ``v_xlim`` in mm/s (100).
        w_lim: Largest commanded angular speed ``omega_xlim`` in rad/s (pi/2).
        position_tolerance: Convergence threshold on ``eps_p`` in mm (0.01).
        orientation_tolerance: Convergence threshold on ``eps_R`` in rad (0.01).
        max_iterations: Most updates before failing with ``max_iterations``
            (10 000, i.e. 10 s of simulated time at 1 ms; at most
            :data:`MAX_ITERATIONS_LIMIT`).
        damping: Default damping ``lambda`` of every strategy (eq. 11).
        twist: ``"saturated"`` (default) or ``"constant"`` (eq. 5 literally); see
            :mod:`ckik_qp.model.task`.
        stall_iterations: Fail with ``stalled`` after this many consecutive
            updates that move no variable by more than ``stall_step``; 0 disables.
        stall_step: Largest per-update change (mm or rad) that counts as no motion.
        theta_boundary: ``"limit"`` (default, the paper) or ``"reflect"``: for every
            segment whose lower bending limit is 0, strategies see the lower limit
            ``-theta_max`` and the loop reflects a negative ``theta`` into
            ``(-theta, delta + pi)`` (``delta`` wrapped into ``(-pi, pi]``) after the
            update: the same arc, without losing a degree of freedom at 0.
    """

    dt: float = 1e-3
    v_lim: float = 100.0
    w_lim: float = math.pi / 2
    position_tolerance: float = 0.01
    orientation_tolerance: float = 0.01
    max_iterations: int = 10_000
    damping: float = 1e-6
    twist: TwistMode = TwistMode.SATURATED
    stall_iterations: int = 200
    stall_step: float = 1e-12
    theta_boundary: ThetaBoundary = ThetaBoundary.LIMIT

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "dt", val.real("settings.dt", self.dt, minimum=0.0, strict=True))
        s(self, "v_lim", val.real("settings.v_lim", self.v_lim, minimum=0.0, strict=True))
        s(self, "w_lim", val.real("settings.w_lim", self.w_lim, minimum=0.0, strict=True))
        s(
            self,
            "position_tolerance",
            val.real("settings.position_tolerance", self.position_tolerance, minimum=0.0, strict=True),
        )
        s(
            self,
            "orientation_tolerance",
            val.real("settings.orientation_tolerance", self.orientation_tolerance, minimum=0.0, strict=True),
        )
        s(
            self,
            "max_iterations",
            val.integer("settings.max_iterations", self.max_iterations, minimum=0, maximum=MAX_ITERATIONS_LIMIT),
        )
        s(self, "damping", val.real("settings.damping", self.damping, minimum=0.0))
        s(self, "twist", TwistMode.parse(self.twist, "settings.twist"))
        s(self, "stall_iterations", val.integer("settings.stall_iterations", self.stall_iterations, minimum=0))
        s(self, "stall_step", val.real("settings.stall_step", self.stall_step, minimum=0.0))
        s(self, "theta_boundary", ThetaBoundary.parse(self.theta_boundary, "settings.theta_boundary"))

    def to_mapping(self) -> dict[str, Any]:
        """Plain mapping (the twist mode as its string)."""
        d = asdict(self)
        d["twist"] = self.twist.value
        d["theta_boundary"] = self.theta_boundary.value
        return d

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names accepted in a ``settings:`` block."""
        return tuple(cls.__dataclass_fields__)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], field: str = "settings") -> LoopSettings:
        """Settings from a mapping of some fields (the others keep their defaults).

        Raises:
            UnknownName: A key that is no field, named ``<field>.<key>`` with the valid ones.
            InvalidInput: A bad value, named ``<field>.<key>``.
        """
        for key in data:
            if key not in cls.field_names():
                raise UnknownName(f"{field}.{key}", key, sorted(cls.field_names()), "unknown key")
        try:
            return cls(**dict(data))
        except InvalidInput as e:
            raise InvalidInput(f"{field}.{e.field.removeprefix('settings.')}", e.value, e.expected) from None
