"""A strategy defined outside the package: the damped Jacobian transpose with the optimal gain.

The Jacobian-transpose step (W. A. Wolovich and H. Elliott, "A computational
technique for inverse kinematics", IEEE CDC 1984; S. R. Buss, "Introduction to
inverse kinematics with Jacobian transpose, pseudoinverse and damped least
squares methods", 2004) moves along the gradient ``g = J^T x`` of
``||x - J qd||^2 / 2`` at ``qd = 0``, with the gain that is best along that line:

.. math::

    x = [v; \\omega], \\quad g = J^T x, \\quad h = J g, \\quad
    \\alpha = \\frac{x \\cdot h}{h \\cdot h + \\lambda}, \\quad \\dot q = \\alpha g

(``alpha = 0`` when the denominator is 0). ``alpha`` minimises
``||x - alpha h||^2 + lambda alpha^2``: the damping ``lambda`` plays the part it
plays in eq. (11) of "Dimension Reduced Instantaneous Inverse Kinematics for
Configuration Variable Limits of Continuum Manipulators", keeping the gain finite
when ``J J^T x`` vanishes. Optionally the velocity is then scaled down uniformly
by eq. (12) of that paper. Like CRMRC (``solvers/crmrc.py``) the step holds no
variable at a limit: the loop's guard clamps after the update.

Units: ``q`` in mm (``L0``) and rad (angles), ``v`` in mm/s, ``w`` in rad/s,
``qd`` in mm/s and rad/s, ``dt`` in s.

Use it as ``solvers.create("my_strategies:DampedJacobianTranspose")`` with this
folder on ``PYTHONPATH``, or install it under the entry-point name ``jt`` (see
the README next to this file).
"""

from __future__ import annotations

from ckik_qp import CompiledStep, Strategy, step_kernel
from ckik_qp import validation as val
from ckik_qp.compiled import jit


@jit
def jt_velocity(
    J: val.FloatArray,
    v: val.FloatArray,
    w: val.FloatArray,
    damping: float,
    qd_max: val.FloatArray,
    scaling: bool,
    out: val.FloatArray,
    ws: val.FloatArray,
) -> float:
    """The damped Jacobian-transpose velocity, then eq. (12) when ``scaling``; returns the scale.

    Args:
        J: ``(6, n)`` world Jacobian at the tip, linear rows first.
        v: ``(3,)`` commanded linear velocity, mm/s.
        w: ``(3,)`` commanded angular velocity, rad/s.
        damping: ``lambda >= 0``, in the units of ``h . h``.
        qd_max: ``(n,)`` velocity limits, mm/s and rad/s.
        scaling: Apply the uniform scale ``s = min(1, min_i qd_max_i / |qd_i|)`` of eq. (12).
        out: ``(n,)`` receives ``qd = s alpha J^T x``, mm/s and rad/s.
        ws: Workspace of at least 6 entries (``x`` is carved from it).

    Returns:
        The scale ``s`` that was applied (1 when not scaling).
    """
    n = J.shape[1]
    x = ws[0:6]
    for i in range(3):
        x[i] = v[i]
        x[3 + i] = w[i]
    for j in range(n):  # g = J^T x, kept in out
        g = 0.0
        for i in range(6):
            g += J[i, j] * x[i]
        out[j] = g
    xh = 0.0
    hh = 0.0
    for i in range(6):  # h_i = (J g)_i, accumulated into x . h and h . h
        h = 0.0
        for j in range(n):
            h += J[i, j] * out[j]
        xh += x[i] * h
        hh += h * h
    denominator = hh + damping
    alpha = xh / denominator if denominator > 0.0 else 0.0
    for j in range(n):  # qd = alpha g
        out[j] *= alpha
    scale = 1.0
    if scaling:  # eq. (12)
        for j in range(n):
            a = abs(out[j])
            if a > 0.0 and qd_max[j] / a < scale:
                scale = qd_max[j] / a
        for j in range(n):
            out[j] *= scale
    return scale


def jt_workspace(n: int) -> int:
    """Workspace entries of :func:`jt_step` for ``n`` variables: the 6 of ``x``."""
    return 6


@step_kernel(workspace_size=jt_workspace)
def jt_step(
    q: val.FloatArray,
    J: val.FloatArray,
    v: val.FloatArray,
    w: val.FloatArray,
    lower: val.FloatArray,
    upper: val.FloatArray,
    qd_max: val.FloatArray,
    dt: float,
    params: val.FloatArray,
    state: val.FloatArray,
    ws: val.FloatArray,
    qd: val.FloatArray,
    held: val.BoolArray,
) -> float:
    """The compiled step (the ABI of ``ckik_qp/ik/compiled_step.py``); ``params = (damping, scaling)``.

    Stateless (the status entry ``state[0]`` stays 0, "ok") and holds nothing:
    the loop's guard clamps after the update. Returns the scale of eq. (12).
    """
    s = jt_velocity(J, v, w, params[0], qd_max, params[1] != 0.0, qd, ws)
    held[:] = False
    return s


class DampedJacobianTranspose(Strategy):
    """Jacobian transpose with the optimal damped gain along ``J^T x``; limits handled by the loop's clamp.

    Args:
        damping: ``lambda >= 0`` of the gain ``alpha = x.h / (h.h + lambda)``.
        scaling: Scale the velocity down uniformly by eq. (12) so that no
            velocity limit is exceeded (default ``True``).
    """

    name = "jt"
    summary = "Jacobian transpose with the optimal damped gain, scaled by eq. (12), clamped at the limits"

    def __init__(self, *, damping: float = 1e-6, scaling: bool = True) -> None:
        super().__init__(damping=damping)
        self.scaling = val.flag("scaling", scaling)

    def compiled_step(self) -> CompiledStep:
        return CompiledStep(jt_step, (self.damping, float(self.scaling)))
