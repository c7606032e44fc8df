"""Runs of a sweep in batches: one Dask task computes several runs, each row exactly as alone.

A batch is a list of (run id, parameters, seed); :func:`run_batch` computes them one after the
other in the worker and returns their rows in order, each from :func:`ndso.sweep.runner.run_one`
(a failing run is its own error row; the others go on). :func:`simulate_experiment` is how
each run is simulated: as :meth:`ndso.config.Experiment.run`, but the infeasible-instant check
of a network run is decided in compiled code (:func:`ndso.network.feasibility.decide_instants`,
the same flags as the Python check, without one SciPy call per recorded instant).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..solvers.base import ContinuousSolver, QPSolution

if TYPE_CHECKING:
    from ..result import SimulationResult
    from ..scheme import SchemeSettings
    from ..task import Task

__all__ = ["run_batch", "batches", "batch_size", "simulate_experiment", "MAX_BATCH"]

#: the largest automatic batch: a lost or interrupted batch costs at most this many runs again
MAX_BATCH = 16


class _DecidedFlags(ContinuousSolver):
    """A network solver whose runs come back with their recorded instants already decided feasible or not.

    Same name, options, runs and answers as the solver it wraps; only the infeasible-instant
    check moves into compiled code (:func:`ndso.network.feasibility.decide_instants`).
    """

    def __init__(self, inner: ContinuousSolver):
        self.inner = inner
        self.name = inner.name
        self.supports_inequalities = inner.supports_inequalities

    def options(self) -> dict:
        """The wrapped solver's options."""
        return self.inner.options()

    def solve(self, qp, warm_start: np.ndarray | None = None) -> QPSolution:
        """The wrapped solver's answer to one QP."""
        return self.inner.solve(qp, warm_start)

    def integrate(self, task: Task, settings: SchemeSettings, duration: float, record_dt: float,
                  progress: Callable[[float, float], None] | None = None) -> dict[str, np.ndarray]:  # fmt: skip
        """The wrapped solver's run, its suspect recorded instants decided."""
        from ..network.feasibility import decide_instants

        series = self.inner.integrate(task, settings, duration, record_dt, progress)
        decide_instants(task, settings, series)
        return series


def simulate_experiment(exp) -> SimulationResult:
    """The result of ``exp.run()`` (:class:`ndso.config.Experiment`), a network run's instants decided compiled."""
    from ..simulation import simulate
    from ..solvers import get_solver

    slv = get_solver(exp.solver, **exp.solver_options)
    if isinstance(slv, ContinuousSolver):
        slv = _DecidedFlags(slv)
    res = simulate(exp.task, exp.settings, slv, exp.options, None, exp.disturbances, exp.plant, exp.estimator,
                   exp.collision)  # fmt: skip
    res.config["experiment"] = {k: v for k, v in exp.spec.items() if not k.startswith("_")}
    return res


def batch_size(n_runs: int, n_workers: int, batch: int | None = None) -> int:
    """Runs per task: ``batch`` if given, else enough for about 4 tasks per worker, at most :data:`MAX_BATCH`."""
    if batch is not None:
        return int(batch)
    return max(1, min(MAX_BATCH, math.ceil(n_runs / (4 * max(1, n_workers)))))


def batches(todo: list, size: int) -> list[list]:
    """``todo`` cut into consecutive lists of ``size`` (the last one shorter)."""
    return [todo[i : i + size] for i in range(0, len(todo), size)]


def run_batch(base: dict, runs: list[tuple[str, dict, int | None]]) -> list[dict]:
    """The rows of ``runs`` (run id, parameters, seed), in order, each computed as :func:`run_one` alone."""
    from .runner import run_one

    return [run_one(base, rid, params, seed) for rid, params, seed in runs]
