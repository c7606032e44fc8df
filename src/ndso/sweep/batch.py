"""Runs of a sweep in batches: one Dask task computes several runs, each row exactly as alone.

A batch is a list of (run id, parameters, seed); :func:`run_batch` computes them one after the
other in the worker and returns their rows in order, each from :func:`ndso.sweep.runner.run_one`
(a failing run is its own error row; the others go on).
"""

from __future__ import annotations

import math

__all__ = ["run_batch", "batches", "batch_size", "MAX_BATCH"]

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

    return [run_one(base, rid, params, seed) for rid, params, seed in runs]
