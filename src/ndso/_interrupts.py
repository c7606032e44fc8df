"""Ctrl-C while worker processes start: held back in this process, ignored or ended in the workers.

A terminal's Ctrl-C sends SIGINT to every process of the foreground group: the command itself
must stop and report it, in its one line; a worker that took it while still importing would only
print a ``KeyboardInterrupt`` traceback. A worker process started inside :func:`stops_held`
inherits the blocked mask across ``exec`` and keeps the signal pending until its own set-up
handles it (:func:`ndso.sweep.worker.dask_setup`, :func:`ndso.report.reproduce`'s worker
initializer).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["stops_held", "Terminated", "stop_on_sigterm", "was_terminated"]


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
def stops_held() -> Iterator[None]:
    """Hold a Ctrl-C (and the command's SIGTERM) back for the block; raise it on leaving.

    SIGINT, and SIGTERM where the command stops on it (:func:`stop_on_sigterm`), are blocked in
    this thread meanwhile: the threads started in the block inherit the mask, and so do the
    processes they spawn, until their own set-up unblocks it (:func:`ndso.sweep.worker.dask_setup`,
    ndso.report.reproduce's worker initializer). Python's resource tracker unblocks both in the
    thread that starts it (:mod:`multiprocessing.resource_tracker`), so it is started here first.
    A signal that another thread of this process takes meanwhile (one started before, as NumPy's
    BLAS threads) is recorded, not raised inside the block. Either way it is raised on leaving,
    once the block finished or failed, as ``KeyboardInterrupt`` (:class:`Terminated` for SIGTERM),
    so the caller holds what it started and can stop it.

    The block runs as it is where there is nothing to hold: outside the main thread (Python runs
    signal handlers there only), where the platform has no signal masks (Windows), or where SIGINT
    is ignored (a command started in the background by a non-interactive shell: the workers then
    ignore it too, as they inherit) and SIGTERM is not the command's.
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    held = [signal.SIGINT] if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN else []
    if signal.getsignal(signal.SIGTERM) is _raise_terminated:  # the command's: SIGTERM stops it
        held.append(signal.SIGTERM)
    if not held:
        yield
        return
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    caught: list[int] = []
    previous = {}
    try:
        for s in held:
            previous[s] = signal.signal(s, lambda signum, frame: caught.append(signum))
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(held))
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a signal held in the mask is recorded now
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if signal.SIGTERM in caught:
            _terminated.append(True)
            raise Terminated
        if caught:
            raise KeyboardInterrupt
