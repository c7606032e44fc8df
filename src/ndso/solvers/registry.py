"""Solvers chosen by name, with their options checked against what each solver takes."""

from __future__ import annotations

import inspect

from .._lazy import lazy_module
from ..exceptions import ConfigError
from .base import ContinuousSolver, Solver
from .dual_newton import DualNewtonSolver
from .exact import ExactQPSolver
from .lvi_pdnn import LVIPDNNSolver, PerturbedLVIPDNNSolver
from .pinv import PseudoInverseSolver

qpsolvers = lazy_module("qpsolvers")  # loaded when a backend is named or listed

__all__ = ["get_solver", "available_solvers", "solver_option_names", "check_solver_options", "RANDOM_SOLVERS",
           "is_continuous", "refuse_disturbed_continuous"]  # fmt: skip

_NAMED: dict[str, type[Solver]] = {
    "lvi-pdnn": LVIPDNNSolver,
    "lvi-pdnn-perturbed": PerturbedLVIPDNNSolver,
    "pinv": PseudoInverseSolver,
    "exact": ExactQPSolver,
    "dual-newton": DualNewtonSolver,
}
#: the solvers that draw random numbers (and so take a ``seed``)
RANDOM_SOLVERS = ("lvi-pdnn-perturbed",)


def available_solvers() -> list[str]:
    """Every name :func:`get_solver` accepts on this machine."""
    return list(_NAMED) + [f"exact:{b}" for b in sorted(qpsolvers.available_solvers)]


def _class(name: object) -> type[Solver]:
    if not isinstance(name, str):
        raise ConfigError(f"solver must be a name, got {name!r}; available: {', '.join(available_solvers())}")
    if name.startswith("exact:"):
        return ExactQPSolver
    if name not in _NAMED:
        raise ConfigError(f"unknown solver {name!r}; available: {', '.join(available_solvers())}")
    return _NAMED[name]


def is_continuous(name: str | Solver) -> bool:
    """True for a solver that integrates itself with the robot in continuous time (the networks)."""
    return isinstance(name, ContinuousSolver) or (isinstance(name, str) and issubclass(_class(name), ContinuousSolver))


def refuse_disturbed_continuous(name: str, where: str = "") -> None:
    """Raise the one error for disturbances or a plant given to a continuous-time solver."""
    if is_continuous(name):
        raise ConfigError(
            f"{where + ': ' if where else ''}disturbances and a plant act on the sampled-data loop; solver "
            f"{name!r} runs in continuous time: use dual-newton, exact or pinv"
        )


def _init_params(cls: type) -> list[str]:
    """Keyword parameters of ``cls.__init__``, following ``**kwargs`` passed on to the parent class."""
    names: list[str] = []
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = list(inspect.signature(init).parameters.values())[1:]
        names += [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in names]
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    return names


def solver_option_names(name: str) -> list[str]:
    """The options solver ``name`` takes (``exact:<backend>`` names its backend, so takes no ``backend``)."""
    names = _init_params(_class(name))
    if name.startswith("exact:"):
        names = [n for n in names if n != "backend"]
    return names


def check_solver_options(name: str, options: dict, field_hints: bool = False) -> None:
    """Refuse (:class:`ConfigError`) an option that solver ``name`` does not take, listing those it takes.

    ``field_hints`` (keyword options of a Python call): name the settings class where such an option
    belongs (``record_dt`` → :class:`ndso.SimulationOptions`)."""
    valid = solver_option_names(name)
    backend = name.split(":", 1)[1] if name.startswith("exact:") else options.get("backend")
    if backend is not None and backend not in qpsolvers.available_solvers:
        raise ConfigError(
            f"unknown qpsolvers backend {backend!r}; installed: {', '.join(sorted(qpsolvers.available_solvers))}"
        )
    for key in options:
        if key in valid:
            continue
        listed = ", ".join(valid) or "none"
        if key == "seed":
            raise ConfigError(
                f"bad options: solver {name!r} has no randomness, so it takes no seed (only "
                f"{', '.join(RANDOM_SOLVERS)} does); its options: {listed}"
            )
        raise ConfigError(f"bad options: solver {name!r} takes no option {key!r}; its options: {listed}"
                          f"{_field_hint(key) if field_hints else ''}")  # fmt: skip


def _field_hint(key: str) -> str:
    """Where an option that is not a solver's belongs, if it is a field of the run's settings."""
    from dataclasses import fields

    from ..scheme import SchemeSettings
    from ..simulation.options import SimulationOptions

    for cls, arg in ((SimulationOptions, "options"), (SchemeSettings, "settings")):
        if key in {f.name for f in fields(cls)}:
            return f" ({key} is a field of {cls.__name__}: pass {arg}={cls.__name__}({key}=...))"
    return ""


def get_solver(name: str | Solver, **options: object) -> Solver:
    """A solver by name, with its options.

    ``lvi-pdnn`` (default of the paper), ``lvi-pdnn-perturbed``, ``pinv``, ``exact`` (DAQP),
    ``exact:<backend>`` for any installed qpsolvers backend, or ``dual-newton`` (compiled, exact,
    for W diagonal; falls back to DAQP). An option the solver does not take is refused with the
    list of those it takes (see :func:`solver_option_names`).
    """
    if isinstance(name, Solver):
        if options:
            raise ConfigError("options cannot be given together with a solver instance")
        return name
    cls = _class(name)
    check_solver_options(name, options, field_hints=True)
    if name.startswith("exact:"):
        options = {"backend": name.split(":", 1)[1], **options}
    try:
        return cls(**options)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"bad options for solver {name!r}: {exc}") from exc
