"""Paths made of straight strokes between waypoints, each with a cycloidal time profile."""

from __future__ import annotations

import numpy as np

from .._validate import finite_array, positive
from ..exceptions import PathError
from .base import Path

__all__ = ["WaypointPath", "cycloidal"]


def cycloidal(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cycloidal profile s(τ) = τ − sin(2πτ)/(2π) on τ ∈ [0, 1] and its τ-derivatives.

    s(0) = 0, s(1) = 1 and s' = s'' = 0 at both ends, so a stroke starts and ends at rest
    with zero acceleration.
    """
    two_pi = 2.0 * np.pi
    s = tau - np.sin(two_pi * tau) / two_pi
    ds = 1.0 - np.cos(two_pi * tau)
    dds = two_pi * np.sin(two_pi * tau)
    return s, ds, dds


class WaypointPath(Path):
    """Straight strokes through ``waypoints`` (k, 3) [m], one cycloidal profile per stroke.

    Velocity and acceleration are zero at every waypoint. ``durations`` [s] gives each
    stroke's time; if omitted, ``duration`` T is split in proportion to the square root of
    each stroke's length, so every stroke reaches the same peak acceleration (2π L / T_s²).
    A zero-length stroke holds its point. The path must be closed (last waypoint = first);
    pass ``close=True`` to append the first waypoint.
    """

    def __init__(
        self, waypoints: object, duration: float | None = None, durations: object | None = None, close: bool = False
    ):
        pts = finite_array("waypoints", waypoints)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise PathError(f"waypoints must have shape (k >= 2, 3) in m, got {pts.shape}")
        if close and np.linalg.norm(pts[-1] - pts[0]) > 0:
            pts = np.vstack([pts, pts[:1]])
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        n_strokes = lengths.shape[0]
        if durations is not None:
            ds = finite_array("stroke durations", durations, (n_strokes,))
            if np.any(ds <= 0):
                raise PathError(f"stroke durations must be positive, got {ds.tolist()}")
            if duration is not None and abs(float(np.sum(ds)) - float(duration)) > 1e-9:
                raise PathError(f"stroke durations sum to {np.sum(ds)} s, not duration {duration} s")
        else:
            if duration is None:
                raise PathError("give either the total duration T or one duration per stroke")
            T = positive("path duration T [s]", duration)
            w = np.sqrt(lengths)
            if np.sum(w) == 0.0:
                w = np.ones(n_strokes)
            ds = T * w / np.sum(w)
            # strokes of zero length still get a share so the path keeps its rhythm
            ds = np.where(ds > 0, ds, T / n_strokes)
            ds *= T / np.sum(ds)
        self.waypoints = pts
        self.stroke_durations = ds
        self.stroke_starts = np.concatenate([[0.0], np.cumsum(ds)])
        super().__init__(float(self.stroke_starts[-1]))
        self._check_closed()

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self.stroke_starts, t, side="right") - 1, 0, len(self.stroke_durations) - 1)
        Ts = self.stroke_durations[k]
        tau = np.clip((t - self.stroke_starts[k]) / Ts, 0.0, 1.0)
        s, ds, dds = cycloidal(tau)
        delta = self.waypoints[k + 1] - self.waypoints[k]
        r = self.waypoints[k] + delta * s[:, None]
        dr = delta * (ds / Ts)[:, None]
        ddr = delta * (dds / Ts**2)[:, None]
        return r, dr, ddr
