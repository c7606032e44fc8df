"""The solver contract: a QP (56)–(58) in, joint accelerations x = θ̈ out."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..scheme import QP

if TYPE_CHECKING:
    from ..collision.monitor import Collision
    from ..scheme import SchemeSettings
    from ..task import Task

__all__ = ["Solver", "ContinuousSolver", "QPSolution", "SolveStatus", "Violation"]


class SolveStatus(StrEnum):
    """How a solver's answer came about.

    SOLVED: the solver's own criterion of a solution was met. NOT_CONVERGED: it stopped at its
    iteration cap (see ``detail``). INFEASIBLE: no x satisfies Cx = h, Ax ≤ b and the box
    together; the box is kept, then the inequalities are met as nearly as the box allows
    (least ‖max(Ax − b, 0)‖₂), then ‖Cx − h‖ is minimised, and x is the QP's solution for
    those relaxed b and reachable h (:attr:`QPSolution.violations` names what was given up).
    LEAST_VIOLATION: as INFEASIBLE, but the backend could not refine the least-violation
    point, so there are no multipliers.
    """

    SOLVED = "solved"
    NOT_CONVERGED = "not-converged"
    INFEASIBLE = "infeasible"
    LEAST_VIOLATION = "least-violation"


class Violation(NamedTuple):
    """A constraint an infeasible QP's answer could not meet: its label and by how much.

    ``constraint``: the inequality's label (``QP.labels``) or ``"task row k"``; ``amount``:
    (Ax − b)_k ≥ 0 in the row's units, or |Cx − h|_k [m/s²] for a task row.
    """

    constraint: str
    amount: float


def _no_rows() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class QPSolution:
    """What a solver returns for one QP.

    x: θ̈ [rad/s²] (inside the box whenever the box is non-empty); eta: multipliers of
    Cx = h in the LVI sign convention (Wx + d − Cᵀη + box terms = 0), NaN where a solver has
    none; iterations: solver iterations or network steps; infeasible: True when no x satisfies
    both Cx = h and the box, in which case x minimises ‖Cx − h‖ over the box; kkt: the QP's
    KKT residual at (x, eta) (NaN when eta is unknown); status, detail: how the answer came
    about; fell_back: answered by a fallback solver, not by the one asked; mu: multipliers
    (P,) ≥ 0 of the inequalities Ax ≤ b (empty when the QP has none, NaN where a solver has
    none); violations: for an infeasible QP, the constraints not met and by how much.
    """

    x: np.ndarray
    eta: np.ndarray
    iterations: int
    infeasible: bool
    kkt: float
    status: SolveStatus = SolveStatus.SOLVED
    detail: str = ""
    fell_back: bool = False
    mu: np.ndarray = field(default_factory=_no_rows)
    violations: tuple[Violation, ...] = ()

    def primal_residual(self, qp: QP) -> float:
        """``qp.primal_residual(x)``: max(‖Cx − h‖∞, box violation, max(Ax − b, 0)), zero for a feasible answer."""
        return qp.primal_residual(self.x)

    def kkt_residual(self, qp: QP) -> float:
        """``qp.kkt_residual(x, eta, mu)``: primal feasibility and stationarity together (NaN without multipliers)."""
        return qp.kkt_residual(self.x, self.eta, self.mu if qp.n_ineq else None)


class Solver(ABC):
    """A method that turns the scheme's QP into θ̈: one :meth:`solve` per control period.

    A solver used in the sampled-data loop of the simulator answers each QP on its own (warm
    started from the previous answer if it likes). ``supports_inequalities``: whether
    :meth:`solve` honours the QP's rows Ax ≤ b; a caller must not hand a QP with rows to a
    solver without it.
    """

    name: str = "solver"
    supports_inequalities: bool = False

    @abstractmethod
    def solve(self, qp: QP, warm_start: np.ndarray | None = None) -> QPSolution:
        """Solve one QP."""

    def options(self) -> dict:
        """The settings that, with :attr:`name`, rebuild this solver exactly."""
        return {}


class ContinuousSolver(Solver):
    """A solver that is a dynamical system (the neural networks): integrated together with the robot.

    :meth:`integrate` runs the robot and the solver's own state over [0, T] and owns how that
    integration is done (its integrator and step are among its :meth:`options`);
    :meth:`solve` runs the solver on one frozen QP.
    """

    @abstractmethod
    def integrate(
        self,
        task: Task,
        settings: SchemeSettings,
        duration: float,
        record_dt: float,
        progress: Callable[[float, float], None] | None = None,
        collision: Collision | None = None,
    ) -> dict[str, np.ndarray]:
        """The recorded series of the coupled run over [0, duration] [s], sampled every record_dt [s].

        ``collision`` (avoiding): the barrier rows join the run; a solver whose
        ``supports_inequalities`` is False is never handed one.
        """
