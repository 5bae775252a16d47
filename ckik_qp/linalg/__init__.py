"""Linear algebra of the strategies: numpy forms (:mod:`.dense`) and compiled kernels (:mod:`.kernels`)."""

from ckik_qp.linalg.dense import PINV_RCOND_SV, damped_pinv, damped_solve, prioritized_solve, uniform_scale
from ckik_qp.linalg.kernels import PINV_RCOND

__all__ = ["PINV_RCOND", "PINV_RCOND_SV", "damped_pinv", "damped_solve", "prioritized_solve", "uniform_scale"]
