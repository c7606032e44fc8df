"""Orientation paths of pose tasks: R_d(t) with its world-frame angular velocity ω_d and acceleration ω̇_d.

A waypoint path turns from one orientation to the next along the shortest great arc of the
unit quaternions (slerp) with a quintic time scaling, so ω_d and ω̇_d are zero at every
waypoint and continuous everywhere::

    R_d(t) = Exp(s(τ) φ_i) R_i,   φ_i = log(R_{i+1} R_iᵀ),   τ = (t − t_i)/(t_{i+1} − t_i)
    s(τ) = 10τ³ − 15τ⁴ + 6τ⁵,     ω_d = ṡ φ_i,   ω̇_d = s̈ φ_i     (world frame)

(ω_d is along φ_i, which Exp(sφ_i) keeps fixed, so ω_d = ṡφ_i exactly.)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from .._validate import finite_array, positive
from ..exceptions import PathError
from ..robot.orientation import as_rotation, orientation_error, quat_from_matrix, quat_multiply, rotation_log

__all__ = ["OrientationPath", "ConstantOrientation", "SlerpOrientation", "START_TOL_RAD", "CLOSURE_TOL_RAD"]

#: Largest angle [rad] between an orientation path's start and its arm's initial orientation.
START_TOL_RAD = 1e-6
#: Largest angle |log(R_d(T) R_d(0)ᵀ)| [rad] of a closed orientation path in a task (the value
#: of :data:`ndso.paths.CLOSURE_TOL_M` for positions).
CLOSURE_TOL_RAD = 1e-9


class OrientationPath(ABC):
    """A desired end-effector orientation of one arm in the world frame over [0, T].

    Contract: :meth:`evaluate` returns the quaternion of R_d(t) (w, x, y, z), ω_d(t) [rad/s] and
    ω̇_d(t) [rad/s²], with Ṙ_d = [ω_d]× R_d and ω̇_d = dω_d/dt exactly. Outside [0, T] the
    orientation is held at rest.
    """

    def __init__(self, duration: float):
        self.duration = positive("orientation path duration T [s]", duration)

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """t (k,) inside [0, T] → quaternions (k, 4), ω_d (k, 3), ω̇_d (k, 3)."""

    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(quat, ω_d, ω̇_d)`` at time(s) t [s]: shapes (4,), (3,), (3,) for a scalar, (k, ·) for k times."""
        tt = np.asarray(t, dtype=float)
        tv = np.atleast_1d(tt)
        if not np.all(np.isfinite(tv)):
            raise PathError("path times must be finite")
        qt, w, dw = (np.array(x, dtype=float) for x in self._evaluate(np.clip(tv, 0.0, self.duration)))
        hold = (tv < 0.0) | (tv > self.duration)
        w[hold] = 0.0
        dw[hold] = 0.0
        if tt.ndim == 0:
            return qt[0], w[0], dw[0]
        return qt, w, dw

    @property
    def start(self) -> np.ndarray:
        """R_d(0) (3, 3)."""
        from ..robot.orientation import matrix_from_quat

        return matrix_from_quat(self.evaluate(0.0)[0])

    def check_closed(self, tol: float = CLOSURE_TOL_RAD, arm: str = "arm") -> None:
        """Raise :class:`PathError` unless R_d(T) is within ``tol`` [rad] of R_d(0) (the angle between them).

        A task's drift θ(T) − θ(0) measures something only when every path returns to its start.
        """
        from ..robot.orientation import matrix_from_quat

        gap = float(np.linalg.norm(orientation_error(matrix_from_quat(self.evaluate(self.duration)[0]), self.start)))
        if not np.isfinite(gap) or gap > tol:
            raise PathError(
                f"the orientation path of arm {arm!r} is not closed: its last orientation is {gap:.3e} rad from its "
                f"first (at most {tol:g} rad); end it where it starts (last waypoint = first)"
            )

    def check_fits(self, duration: float, arm: str = "arm") -> None:
        """Raise :class:`PathError` if this path lasts longer than ``duration`` [s] (its arm's position path).

        After its last time an orientation path holds its last orientation at rest, so a closed
        one that ends earlier holds its start: ending at or before the position path is fine,
        later would leave the arm turned when the position path (and the run) ends.
        """
        if self.duration > duration * (1.0 + 1e-12):
            raise PathError(
                f"the orientation path of arm {arm!r} lasts {self.duration:g} s, longer than its position path "
                f"({duration:g} s): the run would end before it returns; end its times at {duration:g} s at the latest "
                "(after its last time it holds its last orientation, so it may end earlier)"
            )

    def check_starts_at(self, rotation: object, tol: float = START_TOL_RAD, arm: str = "arm") -> None:
        """Raise :class:`PathError` unless R_d(0) is within ``tol`` [rad] of ``rotation`` (3, 3)."""
        gap = float(np.linalg.norm(orientation_error(self.start, np.asarray(rotation, dtype=float))))
        if gap > tol:
            raise PathError(
                f"orientation path of arm {arm!r} starts {gap:.3e} rad away from the arm's initial "
                f"orientation (at most {tol:g}); start it at the arm's initial orientation"
            )


class ConstantOrientation(OrientationPath):
    """R_d(t) = R for all t (ω_d = ω̇_d = 0): e.g. keep the gripper pointing down."""

    def __init__(self, rotation: object, duration: float = 1.0):
        super().__init__(duration)
        self.rotation = as_rotation("orientation", rotation)
        self._q = quat_from_matrix(self.rotation)

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = t.shape[0]
        return np.tile(self._q, (k, 1)), np.zeros((k, 3)), np.zeros((k, 3))


class SlerpOrientation(OrientationPath):
    """Slerp between waypoint orientations ``rotations`` reached at ``times`` [s] (times[0] = 0).

    Each waypoint: a 3×3 matrix, a quaternion [w, x, y, z] or roll-pitch-yaw [rad]. Between
    waypoints the turn follows a quintic time scaling (module docstring); each turn takes the
    shorter way round and must be less than π.
    """

    def __init__(self, times: Sequence[float], rotations: Sequence[object]):
        tv = finite_array("orientation waypoint times", times)
        if tv.ndim != 1 or len(tv) < 2 or tv[0] != 0.0 or np.any(np.diff(tv) <= 0):
            raise PathError(f"orientation waypoint times must start at 0 and increase, got {list(times)!r}")
        if len(rotations) != len(tv):
            raise PathError(f"{len(rotations)} orientations for {len(tv)} waypoint times")
        super().__init__(float(tv[-1]))
        self.times = tv
        self.rotations = [as_rotation(f"orientation waypoint {i}", r) for i, r in enumerate(rotations)]
        self._q = np.stack([quat_from_matrix(R) for R in self.rotations])
        self._phi = np.stack([rotation_log(b @ a.T) for a, b in zip(self.rotations, self.rotations[1:], strict=False)])
        if np.any(np.linalg.norm(self._phi, axis=1) > np.pi - 1e-6):
            raise PathError("a turn between two orientation waypoints is a half turn: its direction is ambiguous; "
                            "add a waypoint between them")  # fmt: skip

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        T = self.times[seg + 1] - self.times[seg]
        tau = (t - self.times[seg]) / T
        s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        phi = self._phi[seg]
        v = s[:, None] * phi
        th = np.linalg.norm(v, axis=1)
        half = 0.5 * th
        k = np.where(th > 1e-12, np.sin(half) / np.where(th > 1e-12, th, 1.0), 0.5)
        dq = np.column_stack([np.cos(half), k[:, None] * v])  # the quaternion of Exp(s φ)
        return quat_multiply(dq, self._q[seg]), ds[:, None] * phi, dds[:, None] * phi
