"""Time grids of a run and the arrays its series are recorded into.

A run over [0, T] takes uniform steps and records every k-th state. When T is a whole multiple
of the record spacing and that of the step, the grid is exactly the one asked for. Otherwise
the grid is adjusted, never coarsened: the record spacing becomes T / ⌈T / record_dt⌉ and the
step the largest value ≤ the one asked for that divides it, so the last record falls on T.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["TimeGrid", "time_grid", "new_series"]

#: slack, in units of the smaller spacing, when deciding whether one spacing is a whole multiple of another
_MULTIPLE_TOL = 1e-6


class TimeGrid(NamedTuple):
    """n_steps steps of ``dt`` [s] over [0, T]; a record every ``rec_every`` steps, n_rec records."""

    n_steps: int
    rec_every: int
    n_rec: int
    dt: float

    @property
    def record_dt(self) -> float:
        """Spacing of the records [s]."""
        return self.rec_every * self.dt


def _whole(big: float, small: float) -> int | None:
    k = big / small
    kr = int(round(k))
    return kr if kr >= 1 and abs(k - kr) <= _MULTIPLE_TOL else None


def time_grid(T: float, dt: float, record_dt: float) -> TimeGrid:
    """The grid of a run over [0, T] [s] with a step of at most ``dt`` [s], records every ``record_dt`` [s].

    Exactly the grid asked for when T is a whole multiple of record_dt and record_dt of dt;
    otherwise adjusted as the module says (the step only shrinks, so accuracy never suffers).
    """
    n_steps, rec_every = _whole(T, dt), _whole(record_dt, dt)
    if n_steps is not None and rec_every is not None and n_steps % rec_every == 0:
        return TimeGrid(n_steps, rec_every, n_steps // rec_every + 1, dt)
    n_intervals = max(1, math.ceil(T / record_dt * (1.0 - 1e-12)))
    spacing = T / n_intervals
    rec_every = max(1, math.ceil(spacing / dt * (1.0 - 1e-12)))
    return TimeGrid(n_intervals * rec_every, rec_every, n_intervals + 1, spacing / rec_every)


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
