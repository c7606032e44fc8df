"""A run's files moved into its output folder in one step: all of them, or none.

A command builds its files in a staging folder inside the output folder (same file system), then
:func:`commit` swaps them in: the items the new ones replace, and the stale items the run no
longer writes, are first renamed aside into a hidden folder, then the new items are renamed into
place, ``summary.json`` last, and only then is the old content removed. Renames within one file
system are atomic and take microseconds whatever a folder holds, so the swap is short; SIGINT
(Ctrl-C) and SIGTERM are ignored while it and the removal run (one sent meanwhile is dropped, and
the command ends as it would have), so that neither can stop them halfway, and an error halfway
(a permission) puts every item back where it was before it is raised; where even that fails, the
old items not yet back are kept, in the hidden folder the error names. What a reader of the
folder sees is the old results or the new ones, never a mixture.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import tempfile
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

__all__ = ["commit", "new_stage", "SUMMARY", "COMMITTED"]

#: the file that says what the folder holds: moved in last, so it never describes files not yet there
SUMMARY = "summary.json"


#: the staging folders' prefix: ``.staging-<host>.<pid>-<random>``, the machine (its host name) and
#: pid of the process that writes it
STAGE_PREFIX = ".staging-"


def _owner() -> str:
    """``<host>.<pid>`` of this process: the host name keeps apart the pids of other machines, and
    of containers, that write into a shared folder (each its own name and its own pids)."""
    host = "".join(c if c.isalnum() else "_" for c in socket.gethostname()) or "host"
    return f"{host}.{os.getpid()}"


def new_stage(out: Path) -> Path:
    """A new staging folder inside ``out`` (``.staging-<host>.<pid>-…``), after removing those that a
    process of this machine no longer running left there (killed before it could clean up:
    SIGKILL, a power cut). Another machine's, or one whose name says no owner, is never touched;
    nor is a folder aside after a failed put-back (``.replaced-*``, named by its error)."""
    host = _owner().rsplit(".", 1)[0]
    for old in out.glob(f"{STAGE_PREFIX}{host}.*-*"):
        pid = old.name[len(STAGE_PREFIX) + len(host) + 1 :].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _running(int(pid)):
            shutil.rmtree(old, ignore_errors=True)
    return Path(tempfile.mkdtemp(dir=out, prefix=f"{STAGE_PREFIX}{_owner()}-"))


def _running(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user's counts: it may be writing)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: it exists
        return True
    return True


@contextmanager
def _uninterrupted() -> Iterator[None]:
    """SIGINT and SIGTERM ignored in the block (in the main thread, the only one Python delivers
    signals to; elsewhere the block runs as it is). A Ctrl-C pressed meanwhile is dropped: the
    swap it would have cut takes milliseconds, and the command then ends as it would have."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {}
    try:  # each handler put back, also where a signal came between the two swaps
        for s in (signal.SIGINT, signal.SIGTERM):
            held[s] = signal.signal(s, signal.SIG_IGN)
        yield
    finally:
        for s, handler in held.items():
            signal.signal(s, handler)


def commit(out: Path, stage: Path, stale: Sequence[str] = ()) -> None:
    """Replace ``out``'s items by the items of ``stage`` (a folder inside ``out``), all at once.

    Every item of ``stage`` takes the place of ``out``'s item of the same name (a file or a
    folder, replaced whole), :data:`SUMMARY` last; the names in ``stale`` that ``stage`` lacks are
    removed from ``out`` (an earlier run's report, which this run does not write). ``stage`` is
    left empty. Raises what a rename raised, with ``out`` as it was before the call.
    """
    items = sorted(stage.iterdir(), key=lambda p: (p.name == SUMMARY, p.name))
    names = [n for n in stale if not (stage / n).exists()] + [p.name for p in items]
    moved: list[tuple[Path, Path]] = []  # (from, to), in the order made
    with _uninterrupted():  # the old content's removal too: an interrupted one would leave it half there
        aside = Path(tempfile.mkdtemp(dir=out, prefix=".replaced-"))
        try:
            for name in names:
                old = out / name
                if old.exists() or old.is_symlink():
                    os.replace(old, aside / name)
                    moved.append((old, aside / name))
            for item in items:
                os.replace(item, out / item.name)
                moved.append((item, out / item.name))
        except BaseException as exc:
            _put_back(moved, aside, exc)
            raise
        shutil.rmtree(aside, ignore_errors=True)
        COMMITTED.append(out)


#: the folders :func:`commit` filled in this process, in order: a Ctrl-C that comes after is not
#: reported as having left the previous results untouched (ndso.cli)
COMMITTED: list[Path] = []


def _put_back(moved: Sequence[tuple[Path, Path]], aside: Path, exc: BaseException) -> None:
    """Undo the renames ``moved`` after ``exc``: the new items back into the stage (latest first),
    then the old ones back from ``aside``, :data:`SUMMARY` last; then remove the emptied ``aside``.

    Where a rename back fails, the others are still tried, but the old summary stays aside with
    what did not come back, so that no summary describes a folder missing some of its items; the
    error names ``aside`` (raised from ``exc``).
    """
    new = [m for m in moved if m[1].parent != aside]
    old = sorted((m for m in moved if m[1].parent == aside), key=lambda m: m[0].name == SUMMARY)
    failed: list[str] = []
    for src, dst in [*reversed(new), *old]:
        if failed and src.name == SUMMARY and dst.parent == aside:
            continue  # the old summary stays aside: the folder is not as it describes
        try:
            os.replace(dst, src)
        except OSError as undo:
            failed.append(f"{src.name} ({undo.strerror or undo})")
    if failed:
        raise OSError(f"could not put back {', '.join(failed)} after {type(exc).__name__}: {exc}; "
                      f"the previous results not yet back are in {aside}") from exc  # fmt: skip
    shutil.rmtree(aside, ignore_errors=True)
