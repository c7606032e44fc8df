"""Run a sweep on Dask: a local cluster by default, or the user's scheduler, unchanged."""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable

import numpy as np

from ..exceptions import ConfigError
from .spec import SweepSpec, apply_params
from .store import RowStore

__all__ = ["run_one", "run_sweep"]


def run_one(base: dict, run: str, params: dict, seed: int | None) -> dict:
    """Run one point of a sweep and return its row; any error is caught and recorded."""
    from ..config import build_experiment

    row: dict = {"run_id": run, "params": params, "seed": seed, "status": "ok", "error": None}
    t0 = time.perf_counter()
    try:
        res = build_experiment(apply_params(base, params, seed)).run()
        m = res.metrics
        drift = np.concatenate([m["drift_rad"][a] for a in res.arm_names])
        row |= {
            "drift_rad": drift.tolist(),
            "drift_norm_rad": float(np.linalg.norm(drift)),
            "max_abs_drift_rad": float(np.max(np.abs(drift))),
            "max_error_m": max(m["max_position_error_m"].values()),
            "final_error_m": max(m["final_position_error_m"].values()),
            "excess_angle": m["max_limit_excess"]["angle"],
            "excess_velocity": m["max_limit_excess"]["velocity"],
            "excess_acceleration": m["max_limit_excess"]["acceleration"],
            "infeasible_steps": m["infeasible_steps"],
        }
    except Exception as exc:  # a failing run is a row, not the end of the sweep
        row |= {"status": "error", "error": f"{type(exc).__name__}: {exc}".splitlines()[0][:500]}
        if not str(exc):
            row["error"] = traceback.format_exc().splitlines()[-1][:500]
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _client(scheduler: str | None, workers: int | None, timeout_s: float):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=timeout_s), None
        except (OSError, TimeoutError) as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {scheduler!r} within {timeout_s:g} s: {exc}"
            ) from exc
    cluster = LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=40)  # fmt: skip
    return Client(cluster), cluster


def run_sweep(spec: SweepSpec, out: str, scheduler: str | None = None, workers: int | None = None,
              progress: Callable[[int, int, dict], None] | None = None, timeout_s: float = 5.0) -> dict:  # fmt: skip
    """Compute the runs of ``spec`` not yet stored in ``out``; store each row as it finishes.

    Returns ``{"total", "already_done", "computed", "errors"}``.
    """
    from dask.distributed import as_completed

    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    store = RowStore(out, spec.name, spec.hash)
    try:
        tasks = spec.tasks()
        done = store.done_ids()
        todo = [t for t in tasks if t[0] not in done]
        stats = {"total": len(tasks), "already_done": len(tasks) - len(todo), "computed": 0, "errors": 0}
        if not todo:
            return stats
        invocation = store.next_invocation()
        client, cluster = _client(scheduler, workers, timeout_s)
        try:
            base = client.scatter(spec.base, broadcast=True)
            futures = [client.submit(run_one, base, rid, p, s, key=f"ndso-{spec.hash}-{rid}", pure=False)
                       for rid, p, s in todo]  # fmt: skip
            for fut in as_completed(futures):
                row = fut.result()
                store.add(row, invocation)
                stats["computed"] += 1
                stats["errors"] += row["status"] != "ok"
                if progress is not None:
                    progress(stats["already_done"] + stats["computed"], stats["total"], row)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return stats
    finally:
        store.close()
