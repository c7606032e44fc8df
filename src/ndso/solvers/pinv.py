"""The pseudo-inverse baseline (63): θ̈ = J⁺ r̈_af − (I − J⁺J) b."""

from __future__ import annotations

import numpy as np

from ..scheme import QP
from .base import QPSolution, Solver

__all__ = ["PseudoInverseSolver"]


class PseudoInverseSolver(Solver):
    """Minimum-norm task solution plus the repetitive criterion projected into the null space.

    Ignores the box: it does not know the physical limits (that is the point of §4.4).
    ``rcond`` is NumPy's cut-off for small singular values.
    """

    name = "pinv"

    def __init__(self, rcond: float = 1e-12):
        self.rcond = float(rcond)

    def options(self) -> dict:
        """The settings that, with the name, rebuild this solver exactly."""
        return {"rcond": self.rcond}

    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP (see :meth:`ndso.solvers.Solver.solve`)."""
        Jp = np.linalg.pinv(qp.C, rcond=self.rcond)
        x = Jp @ qp.h - (qp.d - Jp @ (qp.C @ qp.d))
        return QPSolution(x, np.full(qp.n_eq, np.nan), 1, False, float("nan"))
