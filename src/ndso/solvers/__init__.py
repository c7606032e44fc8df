"""QP solvers behind one interface: LVI-PDNN (61), its perturbed form (62), exact QP, pseudo-inverse."""

from ..network.perturbation import Perturbation
from .base import ContinuousSolver, QPSolution, Solver, SolveStatus
from .dual_newton import DualNewtonSolver, dual_newton_solve
from .exact import INFEASIBLE_TOL, ExactQPSolver, is_infeasible, least_violation
from .lvi_pdnn import LVIPDNNSolver, PerturbedLVIPDNNSolver
from .pinv import PseudoInverseSolver
from .registry import available_solvers, get_solver

__all__ = [
    "DualNewtonSolver",
    "dual_newton_solve",
    "QPSolution",
    "Solver",
    "ContinuousSolver",
    "SolveStatus",
    "ExactQPSolver",
    "least_violation",
    "is_infeasible",
    "INFEASIBLE_TOL",
    "LVIPDNNSolver",
    "Perturbation",
    "PerturbedLVIPDNNSolver",
    "PseudoInverseSolver",
    "available_solvers",
    "get_solver",
]
