"""Run a sweep on Dask: a local cluster by default, or the user's scheduler, unchanged."""

from __future__ import annotations

import logging
import os
import sqlite3
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._folders import missing_dirs, remove_empty
from .._interrupts import stops_held
from ..exceptions import ConfigError
from ..outcome import classify, from_exception
from .batch import batch_size, batches, run_batch
from .spec import SweepSpec, apply_params
from .store import RowStore

__all__ = ["run_one", "run_sweep", "SweepInterrupted", "MAX_RESUBMITS"]

#: how many times a run the cluster lost (its worker killed, its future cancelled) is submitted again
MAX_RESUBMITS = 3


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the rows stored so far are kept; the same command resumes."""

    def __init__(self, stored: int, total: int):
        super().__init__(f"stopped: {stored} of {total} stored; the same command resumes")
        self.stored, self.total = stored, total


def run_one(base: dict, run: str, params: dict, seed: int | None, built: dict | None = None) -> dict:
    """Run one point of a sweep and return its row; any error is caught and recorded.

    ``built`` (optional, :func:`ndso.sweep.batch.run_batch`'s): the experiments built so far,
    by document less its seed; a run whose document differs from one of them only in the seed
    takes that experiment with its own seed and document (:func:`ndso.sweep.batch.experiment_for`)
    instead of building it again. The row is the same either way.
    """
    from .batch import experiment_for

    row: dict = {"run_id": run, "params": params, "seed": seed, "status": "ok", "error": None}
    t0 = time.perf_counter()
    try:
        res = experiment_for(apply_params(base, params, seed), built).run()
        m = res.metrics
        drift = np.concatenate([m.drift_rad[a] for a in res.arm_names])
        oc = classify(res)
        row |= {
            "drift_rad": drift.tolist(),
            "drift_norm_rad": float(np.linalg.norm(drift)),
            "max_abs_drift_rad": m.max_abs_drift_rad,
            "max_error_m": m.max_error_m,
            "final_error_m": m.final_error_m,
            "excess_angle": m.max_limit_excess.angle,
            "excess_velocity": m.max_limit_excess.velocity,
            "excess_acceleration": m.max_limit_excess.acceleration,
            "infeasible_steps": m.infeasible_steps,
            "limits_active_steps": m.limits_active_steps,
            "outcome": oc.name,
            "flags": list(oc.flags),
        }
    except Exception as exc:  # a failing run is a row, not the end of the sweep
        oc = from_exception(exc)
        row |= {"status": "error", "error": oc.message[:500], "outcome": oc.name, "flags": list(oc.flags)}
    row["wall_time_s"] = time.perf_counter() - t0
    return row


#: Dask settings of the workers of a local cluster (not of a cluster given by its scheduler address).
#: Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which also fixes glibc's mmap
#: threshold at 128 KiB: every array of 128 KiB or more (a run's recorded series, NumPy's
#: temporaries in the metrics) is then mapped fresh and faulted in page by page; with the mmap
#: threshold at 32 MiB they come from the heap (still trimmed above 64 KiB). With Dask's
#: statistical profiler off too (it samples each worker's stack every 10 ms), one §4.5 run took
#: 0.164 s in a worker instead of 0.219 s (0.18 s in a plain process). 32 MiB is the largest
#: value glibc takes for that threshold.
LOCAL_WORKER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": 32 * 1024 * 1024,
    "distributed.worker.profile.enabled": False,
}


#: the module each worker of a local cluster loads at its start (:func:`ndso.sweep.worker.dask_setup`)
WORKER_PRELOAD = "ndso.sweep.worker"


def _client(scheduler: str | None, workers: int | None, timeout_s: float):
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=timeout_s), None
        except (OSError, TimeoutError) as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {scheduler!r} within {timeout_s:g} s: {exc}"
            ) from exc
    cluster = None
    try:
        with stops_held(), warnings.catch_warnings(), dask.config.set(LOCAL_WORKER_CONFIG):
            # another local cluster holds the default dashboard port: no matter
            warnings.filterwarnings("ignore", message=r"Port \d+ is already in use", category=UserWarning)
            before = {k: os.environ.get(k) for k in dask.config.get("distributed.nanny.pre-spawn-environ")}
            preload = [*dask.config.get("distributed.worker.preload"), WORKER_PRELOAD]
            try:
                cluster = LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None, silence_logs=logging.CRITICAL,
                                       preload=preload)  # fmt: skip
            finally:  # Dask's nanny sets the workers' environment in this process too: put it back
                for k, v in before.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
        return Client(cluster), cluster
    except BaseException:  # a Ctrl-C held back during the start, or one while the client connects
        if cluster is not None:
            _quiet_close(None, cluster)
        raise


def _quiet_close(client, cluster) -> None:
    """Close the client and the local cluster without Dask's shutdown chatter."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    for closer in (client, cluster):
        if closer is not None:
            try:
                closer.close()
            except Exception:  # noqa: BLE001 - shutting down after an interrupt: nothing left to report
                pass


def run_sweep(spec: SweepSpec, out: str, scheduler: str | None = None, workers: int | None = None,
              progress: Callable[[int, int, dict], None] | None = None, timeout_s: float = 5.0,
              count: int | None = None, batch: int | None = None) -> dict:  # fmt: skip
    """Compute the runs of ``spec`` not yet stored in ``out``; store each row as its task finishes.

    ``count`` keeps only the first ``count`` runs of the sweep (the folder stays the sweep's: a
    later run without ``count`` adds the rest). Each Dask task computes ``batch`` runs one after
    the other (:func:`ndso.sweep.batch.run_batch`; None: the sweep file's ``batch``, else about
    four tasks per worker, at most :data:`ndso.sweep.batch.MAX_BATCH` runs); the rows are the
    same whatever the batch, and ``progress`` is called once per row. Returns ``{"total", "already_done", "computed",
    "errors", "failed", "stored", "sweep_runs"}``: ``total`` counts the runs this call covers (the
    first ``count``), ``errors`` runs that raised (outcome error or diverged), ``failed`` every run
    whose outcome is not a success (see :mod:`ndso.outcome`), ``stored`` the rows in ``out`` at the
    end and ``sweep_runs`` the runs the sweep defines (also stored as the folder's meta ``runs``,
    so its summary can say that a partial sweep is partial). Ctrl-C raises
    :class:`SweepInterrupted` after closing the cluster; every row stored so far is kept.
    """
    from dask.distributed import as_completed

    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    if count is not None and count < 1:
        raise ConfigError(f"--count must be at least 1, got {count}")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise ConfigError(f"batch must be a positive integer (runs per Dask task), got {batch!r}")
    new_dirs = missing_dirs(Path(out))
    had_store = (Path(out) / "rows.sqlite").exists()
    store = RowStore(out, spec.name, spec.hash)
    try:
        if spec.base_ref and store.meta.get("base") != spec.base_ref:
            store.set_meta("base", spec.base_ref)
        if store.meta.get("runs") != str(len(spec.runs)):
            store.set_meta("runs", str(len(spec.runs)))
        tasks = spec.tasks()[:count] if count is not None else spec.tasks()
        done = store.done_ids()
        todo = [t for t in tasks if t[0] not in done]
        stats = {"total": len(tasks), "already_done": len(tasks) - len(todo), "computed": 0, "errors": 0,
                 "failed": 0, "stored": len(done), "sweep_runs": len(spec.runs)}  # fmt: skip
        if not todo:
            return stats
        invocation = store.next_invocation()
        client = cluster = None
        try:
            client, cluster = _client(scheduler, workers, timeout_s)
            assert client is not None  # _client returns a connected client or raises
            # the base document goes with each task (a few KB), not scattered: data scattered to a
            # worker that dies cannot be recomputed, and its dependents would be cancelled
            n_workers = workers or len(client.scheduler_info().get("workers", {})) or 2
            size = batch_size(len(todo), n_workers, batch if batch is not None else spec.batch)
            groups = {g[0][0]: g for g in batches(todo, size)}  # a batch is named by its first run
            attempts = dict.fromkeys(groups, 0)

            def submit(first: str, client=client):  # bound now: the client is connected here
                group = groups[first]
                retry = f"-retry{attempts[first]}" if attempts[first] else ""
                key = f"ndso-{spec.hash}-{first}-x{len(group)}{retry}"
                fut = client.submit(run_batch, spec.base, group, key=key, pure=False)
                owner[fut.key] = first
                return fut

            owner: dict[str, str] = {}
            pending = as_completed([submit(first) for first in groups])
            for fut in pending:
                try:
                    rows = fut.result()
                except Exception as exc:  # the cluster lost the task (a killed worker): run it again
                    first = owner[fut.key]
                    attempts[first] += 1
                    if attempts[first] > MAX_RESUBMITS:
                        raise ConfigError(
                            f"the cluster lost the batch of run {first} {attempts[first]} times "
                            f"({type(exc).__name__}); rows stored so far are kept: the same command resumes"
                        ) from exc
                    pending.add(submit(first))
                    continue
                for row in rows:
                    _store(store, row, invocation, stats, progress)
        except KeyboardInterrupt:
            _quiet_close(client, cluster)
            client = cluster = None
            raise SweepInterrupted(stats["already_done"] + stats["computed"], stats["total"]) from None
        finally:
            if client is not None or cluster is not None:
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()
        stats["stored"] = len(store.done_ids())
        return stats
    except BaseException:  # an unreachable scheduler, a cluster that did not start, Ctrl-C, ...
        if not had_store:
            _discard_new_store(store, new_dirs)
        raise
    finally:
        store.close()


def _discard_new_store(store: RowStore, new_dirs: list[Path]) -> None:
    """Remove the store this call created, if it holds no run, and the folders made for it.

    A refusal or failure before any run is stored leaves nothing behind (docs/guarantees.md); a
    store that was there before the call, or one that holds a row, is never removed. Best effort:
    a file that cannot be removed stays, and the failure that got here is the one reported.
    """
    try:
        if store.done_ids():
            return
        store.close()
        for suffix in ("", "-wal", "-shm", "-journal"):
            (store.path.parent / f"rows.sqlite{suffix}").unlink(missing_ok=True)
        remove_empty(new_dirs)  # one that holds anything else stays, and so do its parents
    except (OSError, sqlite3.Error):
        pass


def _store(store: RowStore, row: dict, invocation: int, stats: dict, progress) -> None:
    """Commit one row, count it and report it."""
    from ..outcome import SUCCESS

    store.add(row, invocation)
    stats["computed"] += 1
    stats["errors"] += row["status"] != "ok"
    stats["failed"] += row.get("outcome") not in SUCCESS
    if progress is not None:
        progress(stats["already_done"] + stats["computed"], stats["total"], row)
