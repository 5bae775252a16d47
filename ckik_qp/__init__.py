"""ckik-qp: constrained inverse kinematics of constant-curvature continuum manipulators.

ckik-qp implements "Dimension Reduced Instantaneous Inverse Kinematics for
Configuration Variable Limits of Continuum Manipulators" (2019, IEEE; "the
paper" in these docstrings, whose section, table and equation numbers they use).

The common model (:mod:`ckik_qp.model`), the IK loop with its engines and the
contract every strategy sees (:mod:`ckik_qp.ik`), the QP layer (:mod:`ckik_qp.qp`),
shared linear algebra (:mod:`ckik_qp.linalg`) and compiled-code support
(:mod:`ckik_qp.compiled`). The strategies themselves are in the ``solvers`` package
(``solvers.create("drm")``); the experiment runner and the ``ckik`` CLI are in
``experiments``.
"""

from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: Where each public name is defined; importing ``ckik_qp`` imports none of them
#: (so ``ckik --help`` and ``import ckik_qp.exceptions`` stay fast): the first
#: access of ``ckik_qp.NAME`` imports its module (PEP 562).
_WHERE = {
    "CkikError": "ckik_qp.exceptions",
    "InvalidInput": "ckik_qp.exceptions",
    "QPError": "ckik_qp.exceptions",
    "StepFailed": "ckik_qp.exceptions",
    "UnknownName": "ckik_qp.exceptions",
    "BatchResult": "ckik_qp.ik.batch",
    "solve_batch": "ckik_qp.ik.batch",
    "CompiledStep": "ckik_qp.ik.compiled_step",
    "Controller": "ckik_qp.ik.control",
    "StepResult": "ckik_qp.ik.control",
    "step": "ckik_qp.ik.control",
    "StepKernel": "ckik_qp.ik.compiled_step",
    "step_kernel": "ckik_qp.ik.compiled_step",
    "solve": "ckik_qp.ik.loop",
    "StrategyRegistry": "ckik_qp.ik.registry",
    "Failure": "ckik_qp.ik.results",
    "IKResult": "ckik_qp.ik.results",
    "Trace": "ckik_qp.ik.results",
    "LoopSettings": "ckik_qp.ik.settings",
    "ThetaBoundary": "ckik_qp.ik.settings",
    "TrackingResult": "ckik_qp.ik.tracking",
    "track": "ckik_qp.ik.tracking",
    "Step": "ckik_qp.ik.strategy",
    "StepProblem": "ckik_qp.ik.strategy",
    "Strategy": "ckik_qp.ik.strategy",
    "integrate": "ckik_qp.ik.strategy",
    "Kinematics": "ckik_qp.model.kinematics",
    "Pose": "ckik_qp.model.kinematics",
    "backbone": "ckik_qp.model.kinematics",
    "forward": "ckik_qp.model.kinematics",
    "forward_and_jacobian": "ckik_qp.model.kinematics",
    "frames": "ckik_qp.model.kinematics",
    "jacobian": "ckik_qp.model.kinematics",
    "PRESETS": "ckik_qp.model.robot",
    "Robot": "ckik_qp.model.robot",
    "Segment": "ckik_qp.model.robot",
    "one_segment": "ckik_qp.model.robot",
    "paper": "ckik_qp.model.robot",
    "preset": "ckik_qp.model.robot",
    "three_segment": "ckik_qp.model.robot",
    "PoseError": "ckik_qp.model.task",
    "Target": "ckik_qp.model.task",
    "TwistMode": "ckik_qp.model.task",
    "commanded_twist": "ckik_qp.model.task",
    "pose_error": "ckik_qp.model.task",
}

if TYPE_CHECKING:  # the same names, eagerly, for type checkers
    from ckik_qp.exceptions import CkikError, InvalidInput, QPError, StepFailed, UnknownName
    from ckik_qp.ik.batch import BatchResult, solve_batch
    from ckik_qp.ik.compiled_step import CompiledStep, StepKernel, step_kernel
    from ckik_qp.ik.control import Controller, StepResult, step
    from ckik_qp.ik.loop import solve
    from ckik_qp.ik.registry import StrategyRegistry
    from ckik_qp.ik.results import Failure, IKResult, Trace
    from ckik_qp.ik.settings import LoopSettings, ThetaBoundary
    from ckik_qp.ik.strategy import Step, StepProblem, Strategy, integrate
    from ckik_qp.ik.tracking import TrackingResult, track
    from ckik_qp.model.kinematics import Kinematics, Pose, backbone, forward, forward_and_jacobian, frames, jacobian
    from ckik_qp.model.robot import PRESETS, Robot, Segment, one_segment, paper, preset, three_segment
    from ckik_qp.model.task import PoseError, Target, TwistMode, commanded_twist, pose_error


def __getattr__(name: str) -> object:
    """Import the module that defines ``name`` and return it (PEP 562)."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'ckik_qp' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


__all__ = [
    "PRESETS",
    "BatchResult",
    "CkikError",
    "CompiledStep",
    "Controller",
    "Failure",
    "IKResult",
    "InvalidInput",
    "Kinematics",
    "LoopSettings",
    "Pose",
    "PoseError",
    "QPError",
    "Robot",
    "Segment",
    "Step",
    "StepFailed",
    "StepKernel",
    "StepProblem",
    "StepResult",
    "Strategy",
    "StrategyRegistry",
    "Target",
    "ThetaBoundary",
    "Trace",
    "TrackingResult",
    "TwistMode",
    "UnknownName",
    "__version__",
    "backbone",
    "commanded_twist",
    "forward",
    "forward_and_jacobian",
    "frames",
    "integrate",
    "jacobian",
    "one_segment",
    "paper",
    "pose_error",
    "preset",
    "solve",
    "solve_batch",
    "step",
    "step_kernel",
    "three_segment",
    "track",
]
