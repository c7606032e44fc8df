"""ndso: drift-free, limit-respecting acceleration-level motion planning of redundant arms.

Implements the neural-dynamic synchronous-optimization (NDSO) scheme of Zhang, Zhou and Fan
(Frontiers in Neurorobotics, 2018) with its LVI-PDNN solver, exact-QP and pseudo-inverse
baselines, for one arm or several. The pipeline's public names are importable from here::

    import ndso
    result = ndso.simulate(ndso.tasks.paper_pentagram(), ndso.SchemeSettings())

They are loaded on first use, so ``import ndso`` (and the command line's ``--help``) stays
fast; the exceptions are loaded at once. Every public submodule is an attribute too, imported
on first use (``ndso.outcome.classify``, ``ndso.collision.Collision``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .exceptions import (
    ConfigError,
    IntegrationError,
    LimitError,
    NDSOError,
    PathError,
    ShapeError,
    SolverError,
)

__version__ = "0.1.0"

#: public name -> the module that defines it
_LAZY = {
    "JointLimits": "ndso.limits",
    "DHTable": "ndso.robot",
    "SerialChain": "ndso.robot",
    "MultiArm": "ndso.robot",
    "dual_arm": "ndso.robot",
    "pa10_chain": "ndso.robot",
    "paper_initial_state": "ndso.robot",
    "paper_limits": "ndso.robot",
    "transform_from_xyz_rpy": "ndso.robot",
    "Path": "ndso.paths",
    "WaypointPath": "ndso.paths",
    "FunctionPath": "ndso.paths",
    "MirroredPath": "ndso.paths",
    "ScaledPath": "ndso.paths",
    "pentagram": "ndso.paths",
    "number_47": "ndso.paths",
    "circle": "ndso.paths",
    "Task": "ndso.task",
    "SchemeSettings": "ndso.scheme",
    "TABLE2_SETS": "ndso.scheme",
    "QP": "ndso.scheme",
    "build_qp": "ndso.scheme",
    "Solver": "ndso.solvers",
    "QPSolution": "ndso.solvers",
    "SolveStatus": "ndso.solvers",
    "get_solver": "ndso.solvers",
    "available_solvers": "ndso.solvers",
    "LVIPDNNSolver": "ndso.solvers",
    "PerturbedLVIPDNNSolver": "ndso.solvers",
    "ExactQPSolver": "ndso.solvers",
    "simulate": "ndso.simulation",
    "SimulationOptions": "ndso.simulation",
    "SimulationResult": "ndso.result",
    "Controller": "ndso.controller",
    "load_experiment": "ndso.config",
    "reproduce": "ndso.report.reproduce",
}
#: every public submodule, an attribute of ``ndso`` imported on first use (``ndso.outcome.classify``)
_SUBMODULES = (
    "cli", "collision", "config", "controller", "data", "disturbance", "estimation", "exceptions", "experiments",
    "limits", "metrics", "network", "outcome", "paths", "report", "result", "robot", "scheme", "simulation",
    "solvers", "sweep", "task", "tasks", "timegrid",
)  # fmt: skip

__all__ = [
    "__version__",
    "NDSOError",
    "ConfigError",
    "ShapeError",
    "LimitError",
    "PathError",
    "SolverError",
    "IntegrationError",
    *_LAZY,
    *_SUBMODULES,
]


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"ndso.{name}")
    else:
        raise AttributeError(f"module 'ndso' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:  # the public names and the module's dunders, not its helpers (importlib, _LAZY)
    return sorted(set(__all__) | {n for n in globals() if n.startswith("__") and n.endswith("__")})


if TYPE_CHECKING:  # the names above, for type checkers and editors
    from . import (  # noqa: F401
        cli,
        collision,
        config,
        controller,
        data,
        disturbance,
        estimation,
        experiments,
        limits,
        metrics,
        network,
        outcome,
        paths,
        report,
        result,
        robot,
        scheme,
        simulation,
        solvers,
        sweep,
        task,
        tasks,
        timegrid,
    )
    from .config import load_experiment  # noqa: F401
    from .controller import Controller  # noqa: F401
    from .limits import JointLimits  # noqa: F401
    from .paths import FunctionPath, MirroredPath, Path, ScaledPath, WaypointPath, circle, number_47, pentagram  # noqa: F401
    from .report.reproduce import reproduce  # noqa: F401
    from .result import SimulationResult  # noqa: F401
    from .robot import (  # noqa: F401
        DHTable,
        MultiArm,
        SerialChain,
        dual_arm,
        pa10_chain,
        paper_initial_state,
        paper_limits,
        transform_from_xyz_rpy,
    )
    from .scheme import QP, TABLE2_SETS, SchemeSettings, build_qp  # noqa: F401
    from .simulation import SimulationOptions, simulate  # noqa: F401
    from .solvers import (  # noqa: F401
        ExactQPSolver,
        LVIPDNNSolver,
        PerturbedLVIPDNNSolver,
        QPSolution,
        Solver,
        SolveStatus,
        available_solvers,
        get_solver,
    )
    from .task import Task  # noqa: F401
