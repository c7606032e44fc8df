"""Ctrl-C while worker processes start: held back in this process, ignored or ended in the workers.

A terminal's Ctrl-C sends SIGINT to every process of the foreground group: the command itself
must stop and report it, in its one line; a worker that took it while still importing would only
print a ``KeyboardInterrupt`` traceback. A worker process started inside :func:`sigint_held`
inherits the blocked mask across ``exec`` and keeps the signal pending until its own set-up
handles it (:func:`ndso.sweep.worker.dask_setup`, :func:`ndso.report.reproduce`'s worker
initializer).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["sigint_held", "Terminated", "stop_on_sigterm", "was_terminated"]


class Terminated(KeyboardInterrupt):
    """SIGTERM to the command (``kill``, ``timeout``, a supervisor): it stops as Ctrl-C stops it,
    with the same clean-up (workers stopped, nothing partial left), and says so."""


_terminated: list[bool] = []


def _raise_terminated(signum, frame) -> None:
    _terminated.append(True)
    raise Terminated


def stop_on_sigterm() -> None:
    """From now on SIGTERM raises :class:`Terminated` in the main thread, where SIGTERM is at its
    default (which would end the process at once, leaving its staging folder and worker processes
    behind). Elsewhere, or where a handler is set already, nothing changes."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _raise_terminated)


def was_terminated() -> bool:
    """Whether a SIGTERM reached :func:`stop_on_sigterm`'s handler in this process."""
    return bool(_terminated)


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """Hold a Ctrl-C back for the block; raise it as ``KeyboardInterrupt`` on leaving.

    SIGINT is blocked in this thread meanwhile: the threads started in the block inherit the mask,
    and so do the processes they spawn. Python's resource tracker unblocks SIGINT in the thread that
    starts it (:mod:`multiprocessing.resource_tracker`), so it is started here first. A Ctrl-C that
    another thread of this process takes meanwhile (one started before, as NumPy's BLAS threads) is
    recorded, not raised inside the block. Either way it is raised on leaving, once the block
    finished or failed, so the caller holds what it started and can stop it.

    The block runs as it is where there is nothing to hold: outside the main thread (Python runs
    signal handlers there only), where the platform has no signal masks (Windows), or where SIGINT
    is ignored (a command started in the background by a non-interactive shell: the workers then
    ignore it too, as they inherit).
    """
    if (not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN):  # fmt: skip
        yield
        return
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a Ctrl-C held in the mask is recorded now
        signal.signal(signal.SIGINT, previous)
        if caught:
            raise KeyboardInterrupt
