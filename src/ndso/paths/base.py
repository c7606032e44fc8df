"""The path contract: desired end-effector position, velocity and acceleration over [0, T]."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .._validate import finite_array, positive
from ..exceptions import PathError

__all__ = ["Path", "CLOSURE_TOL_M"]

#: Largest |r(T) − r(0)| [m] accepted for a closed path.
CLOSURE_TOL_M = 1e-9


class Path(ABC):
    """A desired end-effector trajectory of one arm in the world frame.

    Contract: for t in [0, T] (``duration``), :meth:`evaluate` returns
    ``r_d(t)`` [m], ``ṙ_d(t)`` [m/s] and ``r̈_d(t)`` [m/s²] from formulas, with
    ``ṙ_d = d r_d/dt`` and ``r̈_d = d ṙ_d/dt`` exactly. Outside [0, T] the path holds
    its end point at rest. A closed path has ``r_d(T) = r_d(0)`` (checked at construction by
    :meth:`_check_closed`).
    """

    def __init__(self, duration: float):
        self.duration = positive("path duration T [s]", duration)

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised formulas: t (k,) inside [0, T] → three arrays (k, 3)."""

    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, ṙ, r̈)`` at time(s) ``t`` [s]; shape (3,) for a scalar t, (k, 3) for k times."""
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        tv = np.atleast_1d(tt)
        if not np.all(np.isfinite(tv)):
            raise PathError("path times must be finite")
        inside = np.clip(tv, 0.0, self.duration)
        r, dr, ddr = (np.array(x, dtype=float) for x in self._evaluate(inside))
        hold = (tv < 0.0) | (tv > self.duration)
        if np.any(hold):
            dr[hold] = 0.0
            ddr[hold] = 0.0
        if scalar:
            return r[0], dr[0], ddr[0]
        return r, dr, ddr

    @property
    def start(self) -> np.ndarray:
        """r_d(0) [m]."""
        return self.evaluate(0.0)[0]

    def _check_closed(self) -> None:
        r0 = self.evaluate(0.0)[0]
        rT = self.evaluate(self.duration)[0]
        gap = float(np.linalg.norm(rT - r0))
        if not np.isfinite(gap) or gap > CLOSURE_TOL_M:
            raise PathError(
                f"{type(self).__name__} is not closed: |r(T) - r(0)| = {gap:.3e} m "
                f"(at most {CLOSURE_TOL_M:g} m); end the path where it starts"
            )

    def check_starts_at(self, position: object, tol: float = 1e-6, arm: str = "arm") -> None:
        """Raise :class:`PathError` unless ``r_d(0)`` is within ``tol`` [m] of ``position``."""
        p = finite_array(f"start position of arm {arm!r}", position, (3,))
        gap = float(np.linalg.norm(self.start - p))
        if gap > tol:
            raise PathError(
                f"path of arm {arm!r} starts at {np.round(self.start, 6).tolist()} m but the arm's "
                f"end-effector is at {np.round(p, 6).tolist()} m ({gap:.3e} m apart, at most {tol:g}); "
                f"build the path from the arm's initial position"
            )
