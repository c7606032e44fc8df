"""Time grids of a run and the arrays its series are recorded into."""

from __future__ import annotations

import numpy as np

from .exceptions import ConfigError

__all__ = ["time_grid", "new_series"]


def _ratio(name: str, big: float, small: float, small_name: str) -> int:
    k = big / small
    kr = int(round(k))
    if kr < 1 or abs(k - kr) > 1e-6 * k:
        raise ConfigError(f"{name} ({big:g} s) must be a whole multiple of {small_name} ({small:g} s)")
    return kr


def time_grid(T: float, dt: float, dt_name: str, record_dt: float) -> tuple[int, int, int]:
    """(steps over [0, T], steps between records, records) for a step ``dt`` [s] and ``record_dt`` [s]."""
    n_steps = _ratio("duration", T, dt, dt_name)
    rec_every = _ratio("record_dt", record_dt, dt, dt_name)
    if n_steps % rec_every:
        raise ConfigError(f"duration ({T:g} s) must be a whole multiple of record_dt ({record_dt:g} s)")
    return n_steps, rec_every, n_steps // rec_every + 1


def new_series(k: int, n: int, m: int) -> dict[str, np.ndarray]:
    """Arrays for k recorded samples of N = n joints and M = m task rows (see ``SimulationResult``)."""
    return {
        "t": np.empty(k),
        "q": np.empty((k, n)),
        "dq": np.empty((k, n)),
        "ddq": np.empty((k, n)),
        "rd": np.empty((k, m)),
        "r": np.empty((k, m)),
        "lower": np.empty((k, n)),
        "upper": np.empty((k, n)),
        "residual": np.empty(k),
        "solver_error": np.empty(k),
        "iterations": np.zeros(k, dtype=np.int64),
        "crossed": np.zeros(k, dtype=np.int64),
        "infeasible": np.zeros(k, dtype=bool),
    }
