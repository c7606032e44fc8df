"""Solvers chosen by name."""

from __future__ import annotations

import qpsolvers

from ..exceptions import ConfigError
from .base import Solver
from .dual_newton import DualNewtonSolver
from .exact import ExactQPSolver
from .lvi_pdnn import LVIPDNNSolver, PerturbedLVIPDNNSolver
from .pinv import PseudoInverseSolver

__all__ = ["get_solver", "available_solvers"]

_NAMED = {
    "lvi-pdnn": LVIPDNNSolver,
    "lvi-pdnn-perturbed": PerturbedLVIPDNNSolver,
    "pinv": PseudoInverseSolver,
    "exact": ExactQPSolver,
    "dual-newton": DualNewtonSolver,
}


def available_solvers() -> list[str]:
    """Every name :func:`get_solver` accepts on this machine."""
    return list(_NAMED) + [f"exact:{b}" for b in sorted(qpsolvers.available_solvers)]


def get_solver(name: str | Solver, **options: object) -> Solver:
    """A solver by name, with its options.

    ``lvi-pdnn`` (default of the paper), ``lvi-pdnn-perturbed``, ``pinv``, ``exact`` (DAQP),
    ``exact:<backend>`` for any installed qpsolvers backend, or ``dual-newton`` (compiled, exact,
    for W diagonal; falls back to DAQP).
    """
    if isinstance(name, Solver):
        if options:
            raise ConfigError("options cannot be given together with a solver instance")
        return name
    if not isinstance(name, str):
        raise ConfigError(f"solver must be a name, got {name!r}; available: {', '.join(available_solvers())}")
    if name.startswith("exact:"):
        return ExactQPSolver(backend=name.split(":", 1)[1], **options)  # type: ignore[arg-type]
    if name not in _NAMED:
        raise ConfigError(f"unknown solver {name!r}; available: {', '.join(available_solvers())}")
    try:
        return _NAMED[name](**options)  # type: ignore[arg-type]
    except TypeError as exc:
        raise ConfigError(f"bad options for solver {name!r}: {exc}") from exc
