"""The folders a command makes for its output, and their removal where nothing came into them."""

from __future__ import annotations

import errno
from collections.abc import Sequence
from pathlib import Path

__all__ = ["missing_dirs", "remove_empty"]


def missing_dirs(folder: Path) -> list[Path]:
    """``folder`` and those of its parents that do not exist yet, innermost first."""
    out = []
    p = Path(folder).absolute()
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def remove_empty(dirs: Sequence[Path]) -> None:
    """Remove ``dirs`` (innermost first, as :func:`missing_dirs` lists them) while each is empty: one
    that holds anything stays, and so do its parents; one never made (its ``mkdir`` failed: a name
    too long, no permission) is passed over. Best effort: never raises."""
    for d in dirs:
        try:
            d.rmdir()
        except OSError as exc:
            if exc.errno in (errno.ENOTEMPTY, errno.EEXIST):  # holds something: so do its parents
                return
