"""Serial chains described by standard DH tables, and several of them placed in one world."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array
from ..exceptions import ConfigError, ShapeError
from .kernels import Chains, chain_kinematics, chain_position, multi_kinematics

__all__ = ["DHTable", "SerialChain", "MultiArm", "transform_from_xyz_rpy"]


@dataclass(frozen=True)
class DHTable:
    """Standard Denavit-Hartenberg parameters of a revolute serial chain.

    Each row i is ``(a_i [m], alpha_i [rad], d_i [m], offset_i [rad])`` and defines
    ``A_i = Rot_z(q_i + offset_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)``.
    """

    a: np.ndarray
    alpha: np.ndarray
    d: np.ndarray
    offset: np.ndarray
    source: str = ""

    @classmethod
    def from_rows(cls, rows: object, source: str = "") -> DHTable:
        """Build from an (n, 4) table of rows ``[a, alpha, d, offset]``."""
        arr = finite_array("DH table", rows)
        if arr.ndim != 2 or arr.shape[1] != 4 or arr.shape[0] < 1:
            raise ShapeError(f"DH table must have shape (n, 4) with rows [a, alpha, d, offset], got {arr.shape}")
        return cls(arr[:, 0].copy(), arr[:, 1].copy(), arr[:, 2].copy(), arr[:, 3].copy(), source)

    def __post_init__(self) -> None:
        n = np.asarray(self.a).shape
        for name in ("a", "alpha", "d", "offset"):
            arr = finite_array(f"DH column {name}", getattr(self, name))
            if arr.ndim != 1 or arr.shape != n:
                raise ShapeError(f"DH column {name} must have shape {n}, got {arr.shape}")
            object.__setattr__(self, name, arr)

    @property
    def n_joints(self) -> int:
        return int(self.a.shape[0])

    def rows(self) -> np.ndarray:
        """The table as an (n, 4) array of rows ``[a, alpha, d, offset]``."""
        return np.column_stack([self.a, self.alpha, self.d, self.offset])


def transform_from_xyz_rpy(xyz: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous 4×4 transform from a translation [m] and roll-pitch-yaw angles [rad].

    The rotation is ``Rz(yaw) · Ry(pitch) · Rx(roll)`` (URDF convention).
    """
    x = finite_array("xyz", xyz, (3,))
    r, p, y = finite_array("rpy", rpy, (3,))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = x
    return T


def _check_transform(name: str, T: object) -> np.ndarray:
    arr = finite_array(name, T, (4, 4))
    R = arr[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or not np.allclose(arr[3], [0, 0, 0, 1]):
        raise ConfigError(f"{name} must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    if np.linalg.det(R) < 0:
        raise ConfigError(f"{name} must be a proper rotation (det +1); mirror an arm through its joints")
    return arr


@dataclass(frozen=True)
class SerialChain:
    """One arm: a DH table placed in the world by ``transform_base_to_world``.

    All methods take joint angles ``q`` [rad] and velocities ``dq`` [rad/s] of shape (n,)
    and return world-frame quantities: ``position`` f(q) (3,) [m], ``jacobian`` J (3, n)
    [m/rad], ``jacobian_derivative`` J̇ (3, n) [m/(rad·s)].
    """

    dh: DHTable
    transform_base_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "arm"

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "transform_base_to_world",
            _check_transform(f"base transform of arm {self.name!r}", self.transform_base_to_world),
        )

    @property
    def n_joints(self) -> int:
        return self.dh.n_joints

    def _q(self, q: object, label: str = "q") -> np.ndarray:
        return finite_array(f"{label} of arm {self.name!r}", q, (self.n_joints,))

    def position(self, q: object) -> np.ndarray:
        """End-effector position f(q) in the world frame [m], shape (3,)."""
        out = np.empty(3)
        chain_position(
            self.dh.a, self.dh.alpha, self.dh.d, self.dh.offset, self.transform_base_to_world, self._q(q), out
        )
        return out

    def kinematics(self, q: object, dq: object | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f, J, J̇)`` at ``(q, dq)``; ``dq=None`` means zero velocity."""
        qv = self._q(q)
        dqv = np.zeros(self.n_joints) if dq is None else self._q(dq, "dq")
        p = np.empty(3)
        J = np.empty((3, self.n_joints))
        Jd = np.empty((3, self.n_joints))
        chain_kinematics(
            self.dh.a, self.dh.alpha, self.dh.d, self.dh.offset, self.transform_base_to_world, qv, dqv, p, J, Jd
        )
        return p, J, Jd

    def frame_origins(self, q: object) -> np.ndarray:
        """World positions [m] of the base and of every frame origin, (n + 1, 3); the last row is f(q).

        For drawing; not used on the simulation's hot path.
        """
        from .kernels import _frames

        qv = self._q(q)
        z = np.empty((self.n_joints, 3))
        o = np.empty((self.n_joints, 3))
        p = _frames(self.dh.a, self.dh.alpha, self.dh.d, self.dh.offset, self.transform_base_to_world, qv, z, o)
        return np.vstack([o, p])

    def jacobian(self, q: object) -> np.ndarray:
        """Position Jacobian J(q) = ∂f/∂q [m/rad], shape (3, n)."""
        return self.kinematics(q)[1]

    def jacobian_derivative(self, q: object, dq: object) -> np.ndarray:
        """Time derivative J̇(q, q̇) = Σ_i ∂J/∂q_i q̇_i [m/(rad·s)], shape (3, n)."""
        return self.kinematics(q, dq)[2]


class MultiArm:
    """Several serial chains in one world frame, seen as one stacked system.

    The stacked joint vector is ``q = [q_arm0; q_arm1; ...]`` (N = Σ n_k joints), the task
    vector stacks each arm's end-effector position (3K,), and J, J̇ are block-diagonal
    (3K, N). This is the form the NDSO scheme (53)–(58) uses.
    """

    def __init__(self, arms: Sequence[SerialChain]):
        arms = list(arms)
        if not arms:
            raise ConfigError("a MultiArm needs at least one arm")
        names = [a.name for a in arms]
        if len(set(names)) != len(names):
            raise ConfigError(f"arm names must be unique, got {names}")
        self.arms: tuple[SerialChain, ...] = tuple(arms)
        self.names: tuple[str, ...] = tuple(names)
        counts = [a.n_joints for a in arms]
        self.starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.n_joints = int(self.starts[-1])
        self.n_task = 3 * len(arms)
        self.chains = Chains(
            np.concatenate([a.dh.a for a in arms]),
            np.concatenate([a.dh.alpha for a in arms]),
            np.concatenate([a.dh.d for a in arms]),
            np.concatenate([a.dh.offset for a in arms]),
            np.stack([a.transform_base_to_world for a in arms]),
            self.starts,
        )
        """The arms' constant data as the compiled kernels take it (:class:`ndso.robot.kernels.Chains`)."""

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    def arm_slice(self, k: int) -> slice:
        """Slice of the stacked joint vector owned by arm ``k``."""
        return slice(int(self.starts[k]), int(self.starts[k + 1]))

    def index(self, name: str) -> int:
        """Index of the arm called ``name``."""
        if name not in self.names:
            raise ConfigError(f"unknown arm {name!r}; arms: {', '.join(self.names)}")
        return self.names.index(name)

    def kinematics(self, q: object, dq: object | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked ``(f (3K,), J (3K, N), J̇ (3K, N))`` at stacked ``(q, dq)``."""
        qv = finite_array("stacked q", q, (self.n_joints,))
        dqv = np.zeros(self.n_joints) if dq is None else finite_array("stacked dq", dq, (self.n_joints,))
        f = np.empty(self.n_task)
        J = np.empty((self.n_task, self.n_joints))
        Jd = np.empty((self.n_task, self.n_joints))
        multi_kinematics(self.chains, qv, dqv, f, J, Jd)
        return f, J, Jd

    def positions(self, q: object) -> np.ndarray:
        """Stacked end-effector positions (3K,) [m]."""
        return self.kinematics(q)[0]
