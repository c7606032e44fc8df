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

:func:`start_painter` forks earlier, before a command's heavy imports: the child (the painter)
imports the plotting library while this process imports Numba and runs the simulation, then waits
for one job (:func:`paint`: a function of this module's caller and its arguments, sent pickled) and
runs it. The contract is :func:`beside`'s: the painter only writes files, atomically; where it fails
in any way, its stray temporary files are removed and the job runs here (:meth:`Painting.wait`).
A painter given no job is stopped (:func:`stop_painter`) when the command ends.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

__all__ = ["beside", "can_fork", "spare_core", "start_painter", "paint", "stop_painter", "Painting"]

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


def _fork() -> int:
    """``os.fork()``, with SIGINT and SIGTERM blocked across it and, in the child, back at their
    defaults before they are unblocked: a signal in the instant after the fork ends the child
    outright instead of unwinding it through the parent's frames (removing the parent's staging
    folder, printing the command's line a second time). The parent's mask is as before."""
    if not hasattr(signal, "pthread_sigmask"):
        return os.fork()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        pid = os.fork()
        if pid == 0:
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    return pid


def beside(job: Callable[[], object], here: Callable[[], T], outputs: Sequence[os.PathLike | str] = (),
           busy: bool = False) -> T:  # fmt: skip
    """``here()``, with ``job()`` run meanwhile in a forked child; returns ``here()``'s value once both are done.

    ``job`` must only write files, atomically (:func:`ndso.result.atomic_write`); ``outputs`` are
    those files (their stray temporaries are removed where the child fails). See the module's docstring.
    ``busy``: fork even where no core is free now (the painter, whose parent's own work is short).
    """
    if not (can_fork() and (busy or spare_core())):
        value = here()
        job()
        return value
    # the objects made so far are left out of garbage collections in both processes meanwhile: a
    # collection writes to every object it visits, which would copy the pages the two processes share
    gc.freeze()
    try:
        pid = _fork()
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
        _remove_strays(outputs)
        job()  # here: its error, if any, is raised as it would be without the child
    return value


def _remove_strays(outputs: Sequence[os.PathLike | str]) -> None:
    """Remove the temporary files (``.NAME.*``, as :func:`ndso.result.atomic_write` names them) that a
    child stopped mid-write leaves beside ``outputs``."""
    for out in map(Path, outputs):
        for stray in out.parent.glob(f".{out.name}.*"):
            stray.unlink(missing_ok=True)


class _Painter:
    """The painter process: its pid and the write end of the pipe its one job comes through."""

    def __init__(self, pid: int, pipe: int):
        self.pid, self.pipe = pid, pipe


#: the painter started by :func:`start_painter` and not yet given its job or stopped
_painter: _Painter | None = None


def start_painter(warm: Callable[[], object]) -> bool:
    """Fork the painter now where a fork may be made and a core is free: it runs ``warm()`` (its
    imports) and then waits for the job of :func:`paint`. Returns whether a painter runs.

    To be called before the imports ``warm`` does not need (Numba's: the painter never loads them),
    at most once per command; the command ends with :func:`stop_painter`.
    """
    global _painter
    if _painter is not None or not (can_fork() and spare_core()):
        return False
    read, write = os.pipe()
    try:
        pid = _fork()
    except OSError:  # no process to be had: no painter, the figures are drawn as without one
        os.close(read)
        os.close(write)
        return False
    if pid == 0:  # the painter: imports, then its one job (none where the pipe closes first), then out at once
        code = 1
        try:
            os.setpgid(0, 0)  # its own process group: stopping it stops the child it forks for its job too
            os.close(write)
            warm()
            with os.fdopen(read, "rb") as fh:
                where = fh.read().decode()  # the file the job is in; nothing: the command ended without one
            if where:
                with open(where, "rb") as fh:
                    job, args = pickle.load(fh)
                os.unlink(where)
                job(*args)
            code = 0
        except BaseException:  # noqa: BLE001 (reported by the parent, which runs the job again)
            code = 1
        finally:
            os._exit(code)
    os.close(read)
    try:
        os.setpgid(pid, pid)  # here too, as the painter does: its group exists whichever runs first
    except OSError:  # the painter made it already, or is gone: nothing to do
        pass
    _painter = _Painter(pid, write)
    return True


class Painting:
    """A job handed to the painter: :meth:`wait` for it (and run it here where the painter failed),
    or :meth:`stop` it."""

    def __init__(self, pid: int, job: Callable[..., object], args: tuple, outputs: Sequence[os.PathLike | str],
                 sent: str):  # fmt: skip
        self.pid, self.job, self.args, self.outputs, self.sent = pid, job, args, tuple(outputs), sent

    def wait(self) -> None:
        """Wait for the painter; where it failed (exit status not 0, a signal), remove its stray
        temporary files and run the job here (its error, if any, is raised here)."""
        try:
            _, status = os.waitpid(self.pid, 0)
        except BaseException:
            self.stop()
            raise
        Path(self.sent).unlink(missing_ok=True)  # a painter that failed before reading it leaves it
        if os.waitstatus_to_exitcode(status) != 0:
            _remove_strays(self.outputs)
            self.job(*self.args)

    def stop(self) -> None:
        """Stop the painter and the child it forked, and reap it (their files, if any, are the
        caller's staging folder's)."""
        _stop(self.pid, group=True)
        Path(self.sent).unlink(missing_ok=True)


def paint(job: Callable[..., object], args: tuple, outputs: Sequence[os.PathLike | str] = ()) -> Painting | None:
    """Hand ``job(*args)`` to the painter (``job`` a module-level function, ``args`` picklable; ``job``
    only writes ``outputs``, atomically); None where no painter waits (then run the job here).

    The job goes pickled into a temporary file whose name goes through the pipe: sending never waits
    for a painter still busy with its imports.
    """
    global _painter
    painter, _painter = _painter, None
    if painter is None:
        return None
    try:
        fd, sent = tempfile.mkstemp(prefix="ndso-painter-", suffix=".pickle")
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump((job, args), fh, protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException:
            os.unlink(sent)
            raise
    except BaseException as exc:  # something that cannot be sent or stored, or Ctrl-C: the painter is stopped
        os.close(painter.pipe)
        _stop(painter.pid, group=True)
        if not isinstance(exc, Exception):
            raise  # Ctrl-C and the like reach the command
        return None  # the job runs here
    try:
        os.write(painter.pipe, sent.encode())  # a short path: the pipe's buffer holds it at once
    except OSError:  # the painter is gone (it failed on its imports): its exit status says so to wait()
        pass
    finally:
        os.close(painter.pipe)
    return Painting(painter.pid, job, args, outputs, sent)


def stop_painter() -> None:
    """Stop a painter that was given no job (the command ended before its figures: an error, or none)."""
    global _painter
    painter, _painter = _painter, None
    if painter is not None:
        os.close(painter.pipe)
        _stop(painter.pid, group=True)


def _stop(pid: int, group: bool = False) -> None:
    """Stop the child ``pid`` (with ``group``: its process group, of which it is the leader) and reap it."""
    try:
        if group:
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:  # the child had not made its group yet (or is gone): the child alone
                os.kill(pid, signal.SIGKILL)
        else:
            os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
