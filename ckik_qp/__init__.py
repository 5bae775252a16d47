"""ckik-qp: constrained inverse kinematics of constant-curvature continuum manipulators.

The common model (:mod:`ckik_qp.model`), the IK loop with its engines and the
contract every strategy sees (:mod:`ckik_qp.ik`), the QP layer (:mod:`ckik_qp.qp`),
shared linear algebra (:mod:`ckik_qp.linalg`) and compiled-code support
(:mod:`ckik_qp.compiled`). The strategies themselves are in the ``solvers`` package
(``solvers.create("drm")``); the experiment runner and the ``ckik`` CLI are in
``experiments``.
"""

from ckik_qp.exceptions import CkikError, InvalidInput, QPError, StepFailed, UnknownName
from ckik_qp.ik.batch import BatchResult, solve_batch
from ckik_qp.ik.compiled_step import CompiledStep, StepKernel, step_kernel
from ckik_qp.ik.loop import solve
from ckik_qp.ik.registry import StrategyRegistry
from ckik_qp.ik.results import Failure, IKResult, Trace
from ckik_qp.ik.settings import LoopSettings, ThetaBoundary
from ckik_qp.ik.strategy import Step, StepProblem, Strategy, integrate
from ckik_qp.model.kinematics import Kinematics, Pose, backbone, forward, forward_and_jacobian, frames, jacobian
from ckik_qp.model.robot import PRESETS, Robot, Segment, one_segment, paper, preset, three_segment
from ckik_qp.model.task import PoseError, Target, TwistMode, commanded_twist, pose_error

__version__ = "0.1.0"

__all__ = [
    "PRESETS",
    "BatchResult",
    "CkikError",
    "CompiledStep",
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
    "Strategy",
    "StrategyRegistry",
    "Target",
    "ThetaBoundary",
    "Trace",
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
    "step_kernel",
    "three_segment",
]
