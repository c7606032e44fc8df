"""Set-up of each worker process of a sweep's local Dask cluster: a Dask worker preload."""

from __future__ import annotations

import signal

__all__ = ["dask_setup"]


def dask_setup(worker) -> None:
    """Ignore SIGINT in this worker process (Dask calls this in the worker's main thread, at its start).

    A terminal's Ctrl-C goes to the whole foreground group: the client process stops the sweep
    and closes the cluster; a worker that took it would only print a KeyboardInterrupt traceback.
    Until this runs, the worker holds SIGINT blocked, as inherited (:func:`ndso._interrupts.stops_held`);
    ignoring it also drops one pending since. SIGTERM, held too where the command stops on it, is
    unblocked at its default here: the nanny ends its worker with it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
