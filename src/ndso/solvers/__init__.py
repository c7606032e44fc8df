"""QP solvers behind one interface: LVI-PDNN (61), its perturbed form (62), exact QP, pseudo-inverse."""

from .base import QPSolution, Solver
from .dual_newton import DualNewtonSolver, dual_newton_solve
from .exact import INFEASIBLE_TOL, ExactQPSolver, is_infeasible, least_violation
from .lvi_pdnn import LVIPDNNSolver, Perturbation, PerturbedLVIPDNNSolver, network_step_size
from .pinv import PseudoInverseSolver
from .registry import available_solvers, get_solver

__all__ = [
    "DualNewtonSolver",
    "dual_newton_solve",
    "QPSolution",
    "Solver",
    "ExactQPSolver",
    "least_violation",
    "is_infeasible",
    "INFEASIBLE_TOL",
    "LVIPDNNSolver",
    "Perturbation",
    "PerturbedLVIPDNNSolver",
    "network_step_size",
    "PseudoInverseSolver",
    "available_solvers",
    "get_solver",
]
