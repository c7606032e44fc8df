"""The solver contract: a QP (56)–(58) in, joint accelerations x = θ̈ out."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..scheme import QP

__all__ = ["Solver", "QPSolution"]


@dataclass(frozen=True)
class QPSolution:
    """What a solver returns for one QP.

    x: θ̈ [rad/s²] (inside the box whenever the box is non-empty); eta: multipliers of
    Cx = h in the LVI sign convention (Wx + d − Cᵀη + box terms = 0), NaN where a solver has
    none; iterations: solver iterations or network steps; infeasible: True when no x satisfies
    both Cx = h and the box, in which case x minimises ‖Cx − h‖ over the box; kkt: the QP's
    KKT residual at (x, eta) (NaN when eta is unknown).
    """

    x: np.ndarray
    eta: np.ndarray
    iterations: int
    infeasible: bool
    kkt: float
    status: str = "ok"


class Solver(ABC):
    """A method that turns the scheme's QP into θ̈.

    ``continuous`` solvers (the neural networks) are integrated in continuous time together
    with the robot by the simulator; their :meth:`solve` runs the network to equilibrium on a
    frozen QP. Others are used in a sampled-data loop, one :meth:`solve` per control period.
    """

    name: str = "solver"
    continuous: bool = False

    @abstractmethod
    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP."""

    def options(self) -> dict:
        """The settings that, with :attr:`name`, rebuild this solver exactly."""
        return {}
