"""Runs of a sweep in batches: one Dask task computes several runs, each row exactly as alone.

A batch is a list of (run id, parameters, seed); :func:`run_batch` computes them one after the
other in the worker and returns their rows in order, each from :func:`ndso.sweep.runner.run_one`
(a failing run is its own error row; the others go on). Runs of a batch whose documents differ
only in the seed (the seeds of a Monte Carlo study) share one built experiment
(:func:`experiment_for`): the seed reaches only the solver's options, so the robot, the task and
its sampled paths are built once per batch.
"""

from __future__ import annotations

import dataclasses
import json
import math

__all__ = ["run_batch", "batches", "batch_size", "experiment_for", "MAX_BATCH"]

#: the largest automatic batch: a lost or interrupted batch costs at most this many runs again
MAX_BATCH = 16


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

    built: dict = {}
    return [run_one(base, rid, params, seed, built) for rid, params, seed in runs]


def experiment_for(spec: dict, built: dict | None = None):
    """The :class:`ndso.config.Experiment` of the document ``spec``: built, or taken from ``built``.

    ``built`` maps a document less its top-level ``seed`` to the experiment built from it. A
    document found there gets that experiment with its own ``spec`` and solver options (the
    seed is read only by the solver's options, :func:`ndso.config.build._solver`); otherwise it
    is built and, with ``built`` given, kept there. None: always built.
    """
    from ..config import build_experiment
    from ..config.build import _solver

    if built is None:
        return build_experiment(spec)
    key = json.dumps({k: v for k, v in spec.items() if k != "seed"}, sort_keys=True, default=repr)
    if key not in built:
        built[key] = build_experiment(spec)
        return built[key]
    exp = built[key]
    solver, options = _solver(spec)
    if solver != exp.solver:  # the seed cannot change the solver; built again if it ever did
        return build_experiment(spec)
    return dataclasses.replace(exp, spec=spec, solver_options=options)
