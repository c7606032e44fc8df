"""Parameter sweeps and Monte Carlo studies on Dask, resumable, stored in SQLite."""

from .report import summarise, write_sweep_report
from .runner import SweepInterrupted, run_one, run_sweep
from .spec import PARAMS, SweepSpec, apply_params, load_sweep, parse_override, replay_command, run_id
from .store import RowStore

__all__ = [
    "summarise", "write_sweep_report", "run_one", "run_sweep", "PARAMS", "SweepSpec", "apply_params",
    "load_sweep", "run_id", "RowStore", "SweepInterrupted", "parse_override", "replay_command",
]  # fmt: skip
