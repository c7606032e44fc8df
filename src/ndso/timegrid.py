"""Time grids of a run and the arrays its series are recorded into.

A run over [0, T] takes uniform steps and records every k-th state. When T is a whole multiple
of the record spacing and that of the step, the grid is exactly the one asked for. Otherwise
the grid is adjusted, never coarsened: the record spacing becomes T / ⌈T / record_dt⌉ and the
step the largest value ≤ the one asked for that divides it, so the last record falls on T.
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

from .exceptions import ConfigError

__all__ = [
    "TimeGrid", "time_grid", "new_series", "MAX_SAMPLES", "MAX_STEPS", "sample_ceiling", "step_ceiling", "check_budget",
]  # fmt: skip

#: most recorded samples (and path nodes, control instants) one run may allocate: 1,000 s at
#: 1 kHz, about 0.8 GB for the dual PA10. Raise it with the environment variable NDSO_MAX_SAMPLES.
MAX_SAMPLES = 1_000_000
#: most integration steps of one run: 50 s of the 1 µs Euler reference, about ten minutes of
#: BDF2 at 200 µs. Raise it with the environment variable NDSO_MAX_STEPS.
MAX_STEPS = 50_000_000


def _ceiling(env: str, default: int) -> int:
    raw = os.environ.get(env)
    if raw is None:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise ConfigError(f"{env} must be a positive integer, got {raw!r}") from None
    if value < 1:
        raise ConfigError(f"{env} must be a positive integer, got {raw!r}")
    return value


def sample_ceiling() -> int:
    """:data:`MAX_SAMPLES`, or the environment variable ``NDSO_MAX_SAMPLES`` when set."""
    return _ceiling("NDSO_MAX_SAMPLES", MAX_SAMPLES)


def step_ceiling() -> int:
    """:data:`MAX_STEPS`, or the environment variable ``NDSO_MAX_STEPS`` when set."""
    return _ceiling("NDSO_MAX_STEPS", MAX_STEPS)


def check_budget(T: float, record_dt: float, step_dt: float, what: str = "the run", steps: bool = True) -> None:
    """Refuse (:class:`ConfigError`) a run over T [s] that would record more than
    :func:`sample_ceiling` samples or integrate more than :func:`step_ceiling` steps.
    """
    try:
        T, record_dt, step_dt = float(T), float(record_dt), float(step_dt)
    except (TypeError, ValueError):
        raise ConfigError(f"{what}: duration, record_dt and step must be numbers") from None
    for name, v in (("duration", T), ("record_dt", record_dt), ("step", step_dt)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{what}: {name} must be a positive finite number, got {v!r}")
    check_steps = steps
    samples, n_steps = T / record_dt, T / step_dt
    if samples > sample_ceiling():
        raise ConfigError(
            f"{what} would record {samples:.3g} samples ({T:g} s every {record_dt:g} s), above the ceiling "
            f"of {sample_ceiling():,}: raise simulation.record_dt, shorten simulation.duration, or set "
            "NDSO_MAX_SAMPLES"
        )
    if check_steps and n_steps > step_ceiling():
        raise ConfigError(
            f"{what} would integrate {n_steps:.3g} steps ({T:g} s at {step_dt:g} s), above the ceiling of "
            f"{step_ceiling():,}: lengthen the step, shorten simulation.duration, or set NDSO_MAX_STEPS"
        )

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
    Refuses, before any allocation, a grid that records more than :data:`MAX_SAMPLES` samples
    (the steps, which allocate nothing, are budgeted by ``ndso.config.check_before_running``).
    """
    check_budget(T, record_dt, dt, "the time grid", steps=False)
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
