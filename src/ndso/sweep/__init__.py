"""Parameter sweeps and Monte Carlo studies on Dask, resumable, stored in SQLite.

The public names are loaded on first use: ``ndso run --set`` needs :func:`apply_params`, not
Matplotlib (the summaries' figures) nor Dask (the runner's cluster).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: public name -> the module of this package that defines it
_LAZY = {
    "summarise": "report", "write_sweep_report": "report", "run_one": "runner", "run_sweep": "runner",
    "SweepInterrupted": "runner", "PARAMS": "spec", "SweepSpec": "spec", "apply_params": "spec",
    "load_sweep": "spec", "run_id": "spec", "parse_override": "spec", "replay_command": "spec",
    "RowStore": "store",
}  # fmt: skip

__all__ = list(_LAZY)


def __getattr__(name: str) -> object:
    if name not in _LAZY:
        raise AttributeError(f"module 'ndso.sweep' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # the names above, for type checkers and editors
    from .report import summarise, write_sweep_report  # noqa: F401
    from .runner import SweepInterrupted, run_one, run_sweep  # noqa: F401
    from .spec import PARAMS, SweepSpec, apply_params, load_sweep, parse_override, replay_command, run_id  # noqa: F401
    from .store import RowStore  # noqa: F401
