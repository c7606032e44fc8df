"""Two pieces of file-writing work at once: one in a forked child process, one here (2 cores, one run).

:func:`beside` runs ``job`` in a child made by ``os.fork`` (it shares everything already imported
and computed: the run's result, Matplotlib) while ``here`` runs in this process. The child's only
effect is the files ``job`` writes, each atomically (a temporary file renamed into place), so a
reader never sees a half-written one. What the caller sees is what running ``here()`` then ``job()``
in this process would give:

- the child succeeds (exit status 0): its files are complete, ``here``'s value is returned;
- the child fails in any way (an exception: exit status 1; a signal; a crash): its stray temporary
  files are removed and ``job`` runs again here, so its error, if it has one, is raised here with
  its own type and message (the command line turns it into its one line and exit code);
- ``here`` raises (or Ctrl-C arrives): the child is stopped and waited for, and the error goes on
  (the caller's staging folder, with whatever the child wrote, is then removed).

Where a fork is not safe or cannot help (not Linux, one usable core, other Python threads running,
no core free at the moment: :func:`spare_core`), ``here()`` then ``job()`` run in this process.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

__all__ = ["beside", "can_fork", "spare_core"]

T = TypeVar("T")


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def can_fork() -> bool:
    """Whether :func:`beside` may fork: on Linux (macOS's system libraries are not safe to use in a
    forked child; Windows has no fork), at least two usable cores, no other Python thread running."""
    if not sys.platform.startswith("linux") or threading.active_count() != 1:
        return False
    return _cores() >= 2


def spare_core() -> bool:
    """Whether a core is free now: fewer runnable tasks than usable cores, this process counted
    (``/proc/loadavg``'s running count; True where it cannot be read). Where every core is busy a
    child only takes turns with this process: no less wall time, and ≈0.2 s more CPU (measured:
    pages copied after the fork, Matplotlib's font caches filled twice)."""
    try:
        with open("/proc/loadavg", encoding="ascii") as fh:
            text = fh.read()
    except OSError:
        return True
    return _spare(text, _cores())


def _spare(loadavg: str, cores: int) -> bool:
    """From ``/proc/loadavg``'s text ("0.52 0.58 0.59 2/480 12345": running/total tasks fourth)."""
    try:
        running = int(loadavg.split()[3].split("/")[0])
    except (ValueError, IndexError):
        return True
    return running < cores


def beside(job: Callable[[], object], here: Callable[[], T], outputs: Sequence[os.PathLike | str] = ()) -> T:
    """``here()``, with ``job()`` run meanwhile in a forked child; returns ``here()``'s value once both are done.

    ``job`` must only write files, atomically (:func:`ndso.result.atomic_write`); ``outputs`` are
    those files (their stray temporaries are removed where the child fails). See the module's docstring.
    """
    if not (can_fork() and spare_core()):
        value = here()
        job()
        return value
    # the objects made so far are left out of garbage collections in both processes meanwhile: a
    # collection writes to every object it visits, which would copy the pages the two processes share
    gc.freeze()
    try:
        pid = os.fork()
    except OSError:  # no process to be had (memory, process limits): both here, as without a core free
        gc.unfreeze()
        value = here()
        job()
        return value
    if pid == 0:  # the child: job, then out at once (no atexit handlers, no flushing the parent's buffers)
        code = 1
        try:
            job()
            code = 0
        except BaseException:  # noqa: BLE001 (reported by the parent, which runs job again)
            code = 1
        finally:
            os._exit(code)
    try:
        try:
            value = here()
        except BaseException:
            _stop(pid)
            raise
        try:
            _, status = os.waitpid(pid, 0)
        except BaseException:
            _stop(pid)
            raise
    finally:
        gc.unfreeze()
    if os.waitstatus_to_exitcode(status) != 0:
        for out in map(Path, outputs):  # a child stopped mid-write leaves its temporary file
            for stray in out.parent.glob(f".{out.name}.*"):
                stray.unlink(missing_ok=True)
        job()  # here: its error, if any, is raised as it would be without the child
    return value


def _stop(pid: int) -> None:
    """Stop the child ``pid`` and reap it."""
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
