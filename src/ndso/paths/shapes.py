"""The paper's task paths, each built relative to the arm's start point.

Choices (the paper gives no formulas; see the README's "Choices the paper leaves open"):

* **Pentagram** — a regular five-pointed star drawn as 5 straight cycloidal strokes
  (vertex order 0 → 2 → 4 → 1 → 3 → 0), T = 4 s (0.8 s per stroke). The start point is the
  top vertex; the star lies in the plane spanned by ``u_axis`` and ``v_axis``. The default
  plane (``DEFAULT_U_AXIS``, ``DEFAULT_V_AXIS``) contains the world x axis (towards the other
  arm) and is tilted 45° between the horizontal y axis and the vertical: of the planes we
  measured (x–z, y–z, x–y, three tilted ones) it leaves the widest window in which the scheme
  without limits (set 2) exceeds ±6 rad/s² while full NDSO (set 4) stays feasible, and it has
  the smallest drift. The default circumradius (``PENTAGRAM_RADIUS_M`` = 0.182 m) sits inside
  that window, which is narrow (≈0.180–0.185 m with the LVI-PDNN, λ_v = 20, λ_p = 400);
  ``examples/sweeps/pentagram_feasibility.yaml`` (``ndso sweep``) maps it over scale and duration.
* **Number "47"** — the strokes of a 4 and a 7 and a closing stroke back to the start,
  T = 2 s, stroke times ∝ √length (equal peak acceleration on every stroke).
* **Circle** — φ(t) = 2π sin²(πt/(2T)); its acceleration is not zero at t = 0 and T.
"""

from __future__ import annotations

import numpy as np

from .._validate import finite_array, positive
from ..exceptions import PathError
from .base import Path
from .strokes import WaypointPath

__all__ = [
    "pentagram",
    "number_47",
    "circle",
    "CirclePath",
    "plane_axes",
    "PENTAGRAM_RADIUS_M",
    "NUMBER_47_HEIGHT_M",
    "DEFAULT_U_AXIS",
    "DEFAULT_V_AXIS",
]

#: Default pentagram circumradius [m] (see module docstring for how it was chosen).
PENTAGRAM_RADIUS_M = 0.182
#: Default height of the "47" [m]: its peak joint accelerations reach ≈6 rad/s² at T = 2 s.
NUMBER_47_HEIGHT_M = 0.041
#: Default drawing plane: world x and the 45° diagonal between world y and z.
DEFAULT_U_AXIS = (1.0, 0.0, 0.0)
DEFAULT_V_AXIS = (0.0, 0.5**0.5, 0.5**0.5)

_U = DEFAULT_U_AXIS
_V = DEFAULT_V_AXIS


def plane_axes(u_axis: object = _U, v_axis: object = _V) -> tuple[np.ndarray, np.ndarray]:
    """Validate two orthonormal in-plane axes (world frame) and return them as arrays."""
    u = finite_array("u_axis", u_axis, (3,))
    v = finite_array("v_axis", v_axis, (3,))
    if abs(np.linalg.norm(u) - 1) > 1e-9 or abs(np.linalg.norm(v) - 1) > 1e-9 or abs(u @ v) > 1e-9:
        raise PathError(f"u_axis {u.tolist()} and v_axis {v.tolist()} must be orthonormal unit vectors")
    return u, v


def _place(points_2d: np.ndarray, start: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    rel = points_2d - points_2d[0]
    return start + rel[:, :1] * u + rel[:, 1:2] * v


def pentagram(
    start: object, radius: float = PENTAGRAM_RADIUS_M, duration: float = 4.0, u_axis: object = _U, v_axis: object = _V
) -> WaypointPath:
    """Five-pointed star of circumradius ``radius`` [m] starting at its top vertex ``start``."""
    p0 = finite_array("start", start, (3,))
    R = positive("pentagram radius [m]", radius)
    u, v = plane_axes(u_axis, v_axis)
    angles = np.pi / 2 + 2 * np.pi * np.arange(5) / 5
    verts = R * np.column_stack([np.cos(angles), np.sin(angles)])
    order = [0, 2, 4, 1, 3, 0]
    return WaypointPath(_place(verts[order], p0, u, v), duration=duration)


def number_47(
    start: object, height: float = NUMBER_47_HEIGHT_M, duration: float = 2.0, u_axis: object = _U, v_axis: object = _V
) -> WaypointPath:
    """The digits "4" and "7" (height ``height`` [m]) as one closed chain of strokes.

    Starts at the foot of the 4's vertical bar: up the bar, down its diagonal, across its
    bar, over to the top-left of the 7, along the 7's top, down its leg, back to the start.
    """
    p0 = finite_array("start", start, (3,))
    h = positive("height of the 47 [m]", height)
    u, v = plane_axes(u_axis, v_axis)
    unit = np.array([[0.6, 0.0], [0.6, 1.0], [0.0, 0.35], [0.8, 0.35], [1.1, 1.0], [1.8, 1.0], [1.3, 0.0], [0.6, 0.0]])
    return WaypointPath(_place(h * unit, p0, u, v), duration=duration)


class CirclePath(Path):
    """Circle through ``start`` with centre ``start − radius·u_axis``, φ(t) = 2π sin²(πt/(2T))."""

    def __init__(self, start: object, radius: float, duration: float, u_axis: object = _U, v_axis: object = _V):
        super().__init__(duration)
        self.start_point = finite_array("start", start, (3,))
        self.radius = positive("circle radius [m]", radius)
        self.u, self.v = plane_axes(u_axis, v_axis)
        self.centre = self.start_point - self.radius * self.u
        self._check_closed()

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.duration
        w = np.pi / (2 * T)
        phi = 2 * np.pi * np.sin(w * t) ** 2
        dphi = 2 * np.pi * w * np.sin(2 * w * t)
        ddphi = 4 * np.pi * w**2 * np.cos(2 * w * t)
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        R = self.radius
        r = self.centre + R * (c * self.u + s * self.v)
        dr = R * dphi[:, None] * (-s * self.u + c * self.v)
        ddr = R * ddphi[:, None] * (-s * self.u + c * self.v) - R * (dphi**2)[:, None] * (c * self.u + s * self.v)
        return r, dr, ddr


def circle(
    start: object, radius: float = 0.1, duration: float = 4.0, u_axis: object = _U, v_axis: object = _V
) -> CirclePath:
    """A :class:`CirclePath`."""
    return CirclePath(start, radius, duration, u_axis, v_axis)
