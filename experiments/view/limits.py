"""Which configuration variables sit at a limit, per trace entry, and how.

Every bounded variable (``L0`` and each ``theta_t``; ``phi`` and ``delta_t`` have
no limits) of every trace entry gets one state, the strongest that applies:

=============  =====  ==================================================================
state          code   meaning
=============  =====  ==================================================================
``free``       0      strictly inside its limits
``at_limit``   1      on a limit (within :data:`TOLERANCE` of the range), neither below
``held``       2      the update into this entry held it at a limit (``trace.held``: DRM's
                      dropped variables, the QP's and SNS's active bounds, WLN's held ones)
``clamped``    3      the loop's guard clipped it back into its limits in the update into
                      this entry (``trace.clamped``; CRMRC relies on this)
=============  =====  ==================================================================

Entry 0 (the start) has no update before it, so it is ``free`` or ``at_limit``.
The colours are those of the matplotlib figures (``experiments.plots.style``):
held yellow, clamped dark.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ckik_qp.ik.results import Trace
from ckik_qp.model.robot import Robot
from experiments.identity import CLAMPED_COLOR, HELD_COLOR

#: State code: strictly inside the limits.
FREE = 0
#: State code: on a limit.
AT_LIMIT = 1
#: State code: held at a limit by the strategy in the update into the entry.
HELD = 2
#: State code: clipped into the limits by the loop's guard in the update into the entry.
CLAMPED = 3
#: Name of every state code.
STATE_NAMES: tuple[str, ...] = ("free", "at a limit", "held by the strategy", "clamped by the loop's guard")
#: Colour of every state code (``HELD`` and ``CLAMPED`` those of every figure, :mod:`experiments.identity`).
STATE_COLORS: tuple[str, ...] = ("#FFFFFF", "#A6A6A6", HELD_COLOR, CLAMPED_COLOR)
#: A variable within this fraction of its range of a limit is on it (Table III gives starts such as
#: theta2 = 2.0943 "at its limit" 2pi/3, which is 4.5e-5 of the range away).
TOLERANCE = 1e-4

StateArray = NDArray[np.int8]


@dataclass(frozen=True)
class LimitStates:
    """Limit states of the bounded variables of one run.

    Attributes:
        variables: Indices of the bounded variables in the configuration.
        names: Their names (``L0``, ``theta1``, ...).
        states: ``(entries, len(variables))`` state codes (:data:`FREE` ... :data:`CLAMPED`).
    """

    variables: tuple[int, ...]
    names: tuple[str, ...]
    states: StateArray

    def describe(self, entry: int) -> str:
        """The variables not free at ``entry``, e.g. ``"theta2 clamped, L0 at a limit"``, or ``""``."""
        row = self.states[entry]
        short = ("", "at a limit", "held", "clamped")
        return ", ".join(f"{name} {short[s]}" for name, s in zip(self.names, row, strict=True) if s != FREE)


def limit_states(robot: Robot, trace: Trace) -> LimitStates:
    """The :class:`LimitStates` of every trace entry of one run of ``robot``."""
    bounded = np.flatnonzero(robot.bounded)
    lower, upper = robot.lower[bounded], robot.upper[bounded]
    width = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
    q = trace.q[:, bounded]
    tol = TOLERANCE * np.maximum(width, 1.0)
    on = (np.abs(q - lower) <= tol) | (np.abs(q - upper) <= tol)
    states = np.where(on, AT_LIMIT, FREE).astype(np.int8)
    if trace.q.shape[0] > 1:
        held = np.asarray(trace.held, dtype=bool)[:, bounded]
        clamped = np.asarray(trace.clamped, dtype=bool)[:, bounded]
        tail = states[1:]
        tail[held] = np.maximum(tail[held], HELD)
        tail[clamped] = CLAMPED
    return LimitStates(tuple(int(i) for i in bounded), tuple(robot.names[i] for i in bounded), states)
