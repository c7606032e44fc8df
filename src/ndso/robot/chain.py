"""Serial chains: DH tables, URDF chains, any :class:`JointModel`, placed in the world (:class:`SerialChain`).

Every chain compiles to one :class:`JointModel`: per joint a constant transform before the
joint's motion, the motion about or along the local z axis (revolute or prismatic) and a
joint offset, and one constant tip transform. A DH row maps to it exactly,
``A_i = Rot_z(q_i + offset_i) · [Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)]``, the bracket being
the next joint's constant transform; a URDF joint with origin O and axis u maps to
``O · R_u`` before the motion and ``R_uᵀ`` folded into the next constant transform, where the
constant rotation R_u takes z onto u (so the compiled axis is always z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array
from ..exceptions import ConfigError, ShapeError
from .kernels import (
    chain_frame,
    chain_kinematics,
    chain_position,
)

__all__ = ["DHTable", "JointModel", "SerialChain", "transform_from_xyz_rpy", "REVOLUTE", "PRISMATIC"]

REVOLUTE = 0
PRISMATIC = 1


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
        """The number of joints (rows)."""
        return int(self.a.shape[0])

    def rows(self) -> np.ndarray:
        """The table as an (n, 4) array of rows ``[a, alpha, d, offset]``."""
        return np.column_stack([self.a, self.alpha, self.d, self.offset])

    def joint_model(self) -> JointModel:
        """The same chain as a :class:`JointModel` (exact: the same products, grouped differently)."""
        n = self.n_joints
        tails = np.empty((n, 4, 4))
        for i in range(n):
            ca, sa = np.cos(self.alpha[i]), np.sin(self.alpha[i])
            tails[i] = [[1.0, 0.0, 0.0, self.a[i]], [0.0, ca, -sa, 0.0], [0.0, sa, ca, self.d[i]], [0, 0, 0, 1.0]]
        pre = np.concatenate([np.eye(4)[None], tails[:-1]])
        names = tuple(f"joint{i + 1}" for i in range(n))
        return JointModel(pre, np.zeros(n, np.int64), self.offset.copy(), tails[-1], names, self.source)


def _axis_frame(u: np.ndarray) -> np.ndarray:
    """A rotation R with R·e_z = u (unit); a signed permutation when u lies along a world axis."""
    e = np.zeros(3)
    e[int(np.argmin(np.abs(u)))] = 1.0  # the axis least aligned with u
    x = e - (e @ u) * u
    x /= np.linalg.norm(x)
    y = np.cross(u, x)
    return np.column_stack([x, y, u])


@dataclass(frozen=True)
class JointModel:
    """A serial chain as the compiled kernels take it (see :class:`ndso.robot.kernels.Chains`).

    ``pre`` (n, 4, 4): the constant transform before joint i's motion (from the previous
    joint's moved frame, or from the chain's base); ``kind`` (n,): 0 revolute (Rot_z) or 1
    prismatic (Trans_z); ``offset`` (n,): added to q_i before the motion [rad] or [m]; ``tip``
    (4, 4): from the last joint's moved frame to the end-effector point.
    """

    pre: np.ndarray
    kind: np.ndarray
    offset: np.ndarray
    tip: np.ndarray
    joint_names: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        pre = finite_array("joint transforms", self.pre)
        if pre.ndim != 3 or pre.shape[1:] != (4, 4) or pre.shape[0] < 1:
            raise ShapeError(f"joint transforms must have shape (n, 4, 4), n >= 1, got {pre.shape}")
        n = pre.shape[0]
        for i in range(n):
            _check_transform(f"constant transform of joint {i + 1}", pre[i])
        kind = np.asarray(self.kind)
        if kind.shape != (n,) or not np.all((kind == REVOLUTE) | (kind == PRISMATIC)):
            raise ShapeError(f"joint kinds must be {n} values, 0 (revolute) or 1 (prismatic)")
        object.__setattr__(self, "pre", np.ascontiguousarray(pre))
        object.__setattr__(self, "kind", kind.astype(np.int64))
        object.__setattr__(self, "offset", finite_array("joint offsets", self.offset, (n,)))
        object.__setattr__(self, "tip", _check_transform("tip transform", self.tip))
        names = tuple(self.joint_names) or tuple(f"joint{i + 1}" for i in range(n))
        if len(names) != n:
            raise ShapeError(f"{len(names)} joint names for {n} joints")
        object.__setattr__(self, "joint_names", names)

    @property
    def n_joints(self) -> int:
        """The number of moving joints."""
        return int(self.pre.shape[0])

    @classmethod
    def from_joints(
        cls,
        origins: object,
        axes: object,
        kinds: object,
        tip: object,
        joint_names: Sequence[str] = (),
        source: str = "",
    ) -> JointModel:
        """Compile joints given as (origin, axis): the URDF form.

        ``origins`` (n, 4, 4): joint i's frame in the previous joint's moved frame (the chain's
        base for i = 0), fixed joints in between already multiplied in; ``axes`` (n, 3): joint
        axis in joint i's frame (normalised here); ``kinds`` (n,): 0 revolute, 1 prismatic;
        ``tip`` (4, 4): the end-effector in the last joint's moved frame.
        """
        O = finite_array("joint origins", origins)
        U = finite_array("joint axes", axes)
        if O.ndim != 3 or O.shape[1:] != (4, 4) or U.shape != (O.shape[0], 3):
            raise ShapeError(f"joint origins (n, 4, 4) and axes (n, 3) expected, got {O.shape}, {U.shape}")
        pre = np.empty_like(O)
        back = np.eye(4)  # R_uᵀ of the previous joint
        for i in range(O.shape[0]):
            norm = np.linalg.norm(U[i])
            if norm < 1e-12:
                raise ConfigError(f"joint {i + 1} ({(list(joint_names) + ['?'] * (i + 1))[i]}) has a zero axis")
            R = np.eye(4)
            R[:3, :3] = _axis_frame(U[i] / norm)
            pre[i] = back @ O[i] @ R
            back = R.T
        return cls(pre, np.asarray(kinds), np.zeros(O.shape[0]), back @ finite_array("tip", tip, (4, 4)),
                   tuple(joint_names), source)  # fmt: skip

    def rows(self) -> np.ndarray:
        """The model as (n + 1, 14) rows ``[pre[:3, :4] row by row (12), kind, offset]``.

        The last row is the tip transform with kind −1 (what ``setup.json`` stores;
        :meth:`from_rows` reads it back).
        """
        out = np.zeros((self.n_joints + 1, 14))
        out[:-1, :12] = self.pre[:, :3, :].reshape(self.n_joints, 12)
        out[:-1, 12] = self.kind
        out[:-1, 13] = self.offset
        out[-1, :12] = self.tip[:3, :].ravel()
        out[-1, 12] = -1
        return out

    @classmethod
    def from_rows(cls, rows: object, source: str = "") -> JointModel:
        """Inverse of :meth:`rows`."""
        arr = finite_array("joint rows", rows)
        if arr.ndim != 2 or arr.shape[1] != 14 or arr.shape[0] < 2 or arr[-1, 12] != -1:
            raise ShapeError(f"joint rows must be (n + 1, 14) with a tip row last, got {arr.shape}")
        T = np.tile(np.eye(4), (arr.shape[0], 1, 1))
        T[:, :3, :] = arr[:, :12].reshape(-1, 3, 4)
        return cls(T[:-1], arr[:-1, 12].astype(np.int64), arr[:-1, 13], T[-1], source=source)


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


def _rigid(R: object) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = finite_array("rotation", R, (3, 3))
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
    """One arm: a DH table or a :class:`JointModel` placed in the world by ``transform_base_to_world``.

    All methods take joint positions ``q`` [rad or m] and velocities ``dq`` of shape (n,)
    and return world-frame quantities: ``position`` f(q) (3,) [m], ``jacobian`` J (3, n),
    ``jacobian_derivative`` J̇ (3, n). ``joints`` is the compiled :class:`JointModel`.
    """

    model: DHTable | JointModel
    transform_base_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "arm"
    joints: JointModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "transform_base_to_world",
            _check_transform(f"base transform of arm {self.name!r}", self.transform_base_to_world),
        )
        if not isinstance(self.model, DHTable | JointModel):
            raise ConfigError(f"arm {self.name!r}: a chain needs a DHTable or a JointModel")
        joints = self.model if isinstance(self.model, JointModel) else self.model.joint_model()
        object.__setattr__(self, "joints", joints)

    @classmethod
    def from_dict(cls, arm: dict) -> SerialChain:
        """The chain of one entry of a run's ``setup.json`` ``system.arms``: name, dh rows, base transform.

        Rows of 4 numbers are a DH table, longer rows a :class:`JointModel`. Raises
        :class:`ConfigError` when the entry does not describe an arm.
        """
        try:
            rows = np.asarray(arm["dh"], dtype=float)
            model = DHTable.from_rows(rows) if rows.shape[1] == 4 else JointModel.from_rows(rows)
            return cls(model, np.asarray(arm["transform_base_to_world"], dtype=float), arm["name"])
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ConfigError(f"setup.json does not describe the arms ({type(exc).__name__}: {exc})") from None

    @property
    def dh(self) -> DHTable | JointModel:
        """The model the chain was built from: its DHTable, or its JointModel (both have ``rows()``, ``source``)."""
        return self.model

    @property
    def n_joints(self) -> int:
        """The number of moving joints of this arm."""
        return self.joints.n_joints

    def _args(self) -> tuple:
        j = self.joints
        return j.pre, j.kind, j.tip, j.offset, self.transform_base_to_world

    def _q(self, q: object, label: str = "q") -> np.ndarray:
        return finite_array(f"{label} of arm {self.name!r}", q, (self.n_joints,))

    def position(self, q: object) -> np.ndarray:
        """End-effector position f(q) in the world frame [m], shape (3,)."""
        out = np.empty(3)
        chain_position(*self._args(), self._q(q), out)
        return out

    def kinematics(self, q: object, dq: object | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f, J, J̇)`` at ``(q, dq)``; ``dq=None`` means zero velocity."""
        qv = self._q(q)
        dqv = np.zeros(self.n_joints) if dq is None else self._q(dq, "dq")
        p = np.empty(3)
        J = np.empty((3, self.n_joints))
        Jd = np.empty((3, self.n_joints))
        chain_kinematics(*self._args(), qv, dqv, p, J, Jd)
        return p, J, Jd

    def frame(self, q: object) -> np.ndarray:
        """The end-effector frame (4, 4) in the world: rotation [:3, :3], position [:3, 3] [m]."""
        out = np.empty((4, 4))
        chain_frame(*self._args(), self._q(q), out)
        return out

    def frame_origins(self, q: object) -> np.ndarray:
        """World positions [m] of every joint origin, then f(q): (n + 1, 3).

        For drawing; not used on the simulation's hot path.
        """
        from .kernels import _frames

        qv = self._q(q)
        z = np.empty((self.n_joints, 3))
        o = np.empty((self.n_joints, 3))
        p = _frames(*self._args(), qv, z, o)
        return np.vstack([o, p])

    def jacobian(self, q: object) -> np.ndarray:
        """Position Jacobian J(q) = ∂f/∂q, shape (3, n)."""
        return self.kinematics(q)[1]

    def jacobian_derivative(self, q: object, dq: object) -> np.ndarray:
        """Time derivative J̇(q, q̇) = Σ_i ∂J/∂q_i q̇_i, shape (3, n)."""
        return self.kinematics(q, dq)[2]
