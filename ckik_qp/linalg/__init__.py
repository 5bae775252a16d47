"""Linear algebra of the strategies: compiled solves of eqs. (10)-(12) (:mod:`.kernels`) and eq. (12) for arrays."""

from ckik_qp.linalg.dense import uniform_scale
from ckik_qp.linalg.kernels import PINV_RCOND

__all__ = ["PINV_RCOND", "uniform_scale"]
