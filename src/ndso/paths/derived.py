"""Paths derived from other paths: user functions, scaled (coupled), mirrored and repeated copies."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._validate import finite_array
from ..exceptions import PathError
from .base import Path

__all__ = ["FunctionPath", "ScaledPath", "MirroredPath", "RepeatedPath"]

Vectorised = Callable[[np.ndarray], object]


class FunctionPath(Path):
    """A path from the user's own functions ``r(t)``, ``dr(t)``, ``ddr(t)``.

    Each function takes a 1-D array of k times [s] and returns a (k, 3) array (or (3, k),
    which is transposed). The functions are the truth; ndso does not differentiate them,
    but checks closure at construction.
    """

    def __init__(self, r: Vectorised, dr: Vectorised, ddr: Vectorised, duration: float):
        for name, fn in (("r", r), ("dr", dr), ("ddr", ddr)):
            if not callable(fn):
                raise PathError(f"FunctionPath: {name} must be callable, got {fn!r}")
        self._fns = (r, dr, ddr)
        super().__init__(duration)
        self._check_closed()

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = []
        for name, fn in zip(("r", "dr", "ddr"), self._fns, strict=True):
            try:
                val = np.asarray(fn(t), dtype=float)
            except Exception as exc:  # a user function failed: say which
                raise PathError(f"FunctionPath: {name}(t) raised {type(exc).__name__}: {exc}") from exc
            if val.shape == (3, t.shape[0]) and t.shape[0] != 3:
                val = val.T
            out.append(finite_array(f"FunctionPath {name}(t)", val, (t.shape[0], 3)))
        return out[0], out[1], out[2]


class ScaledPath(Path):
    """``r(t) = start + S (r_base(t) − r_base(0))`` with S = diag(scale).

    Its accelerations are S times the base path's: the coupled task of §4.3 uses
    scale (1, 0.5, 0.5) so that r̈_R = (r̈_Lx, 0.5 r̈_Ly, 0.5 r̈_Lz).
    """

    def __init__(self, base: Path, scale: object, start: object):
        if not isinstance(base, Path):
            raise PathError(f"ScaledPath needs a Path to derive from, got {type(base).__name__}")
        self.base = base
        self.scale = finite_array("scale", scale, (3,))
        self.start_point = finite_array("start", start, (3,))
        self._r0 = base.start
        super().__init__(base.duration)
        self._check_closed()

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, dr, ddr = self.base._evaluate(t)
        return self.start_point + self.scale * (r - self._r0), self.scale * dr, self.scale * ddr


class MirroredPath(ScaledPath):
    """The base path's displacement mirrored through the plane normal to world ``axis``."""

    def __init__(self, base: Path, start: object, axis: int = 0):
        if axis not in (0, 1, 2):
            raise PathError(f"mirror axis must be 0 (x), 1 (y) or 2 (z), got {axis!r}")
        s = np.ones(3)
        s[axis] = -1.0
        super().__init__(base, s, start)


class RepeatedPath(Path):
    """A closed path run ``n`` times in a row, then its end point held at rest for ``settle`` [s].

    Contract: r(t) = r_b(t − kT_b) with k = min(⌊t/T_b⌋, n − 1) for 0 ≤ t ≤ nT_b (ṙ, r̈ alike);
    for nT_b < t ≤ nT_b + settle, r(t) = r_b(T_b) and ṙ = r̈ = 0.

    Duration n·T_b + settle. r_d is periodic with period T_b; ṙ_d and r̈_d are continuous at the
    joins kT_b when the base path starts and ends at rest (the cycloidal strokes and the shipped
    shapes do: ṙ_d = r̈_d = 0 at every vertex), which :attr:`join_jump` measures. The base path
    must be closed (checked).
    """

    def __init__(self, base: Path, n: int, settle: float = 0.0):
        if not isinstance(base, Path):
            raise PathError(f"RepeatedPath needs a Path to repeat, got {type(base).__name__}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise PathError(f"RepeatedPath: the number of cycles n must be a positive integer, got {n!r}")
        settle = float(settle)
        if not np.isfinite(settle) or settle < 0.0:
            raise PathError(f"RepeatedPath: settle [s] must be zero or positive, got {settle!r}")
        base._check_closed()
        self.base = base
        self.n = int(n)
        self.settle = settle
        self.period = float(base.duration)
        super().__init__(self.n * self.period + settle)

    @property
    def join_jump(self) -> tuple[float, float, float]:
        """Largest jump (‖Δr‖ [m], ‖Δṙ‖ [m/s], ‖Δr̈‖ [m/s²]) of the base path from its end to its start."""
        end = self.base.evaluate(np.array([self.period]))
        start = self.base.evaluate(np.array([0.0]))
        return tuple(float(np.linalg.norm(a[0] - b[0])) for a, b in zip(end, start, strict=True))  # type: ignore[return-value]  # three numbers

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.period
        k = np.clip(np.floor(t / T), 0, self.n - 1)
        tau = np.minimum(t - k * T, T)
        r, dr, ddr = (np.array(x, dtype=float) for x in self.base._evaluate(tau))
        rest = t > self.n * T
        if np.any(rest):
            dr[rest] = 0.0
            ddr[rest] = 0.0
        return r, dr, ddr
