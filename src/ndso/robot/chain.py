"""Serial chains (DH tables, URDF chains, any :class:`JointModel`) and several of them in one world.

Every chain compiles to one :class:`JointModel`: per joint a constant transform before the
joint's motion, the motion about or along the local z axis (revolute or prismatic) and a
joint offset, and one constant tip transform. A DH row maps to it exactly,
``A_i = Rot_z(q_i + offset_i) · [Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)]``, the bracket being
the next joint's constant transform; a URDF joint with origin O and axis u maps to
``O · R_u`` before the motion and ``R_uᵀ`` folded into the next constant transform, where the
constant rotation R_u takes z onto u (so the compiled axis is always z).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array
from ..exceptions import ConfigError, ShapeError
from .kernels import (
    POSITION_AXES,
    Chains,
    TaskRows,
    chain_frame,
    chain_kinematics,
    chain_position,
    pose_scratch,
    task_kinematics,
    task_kinematics_into,
    task_rows,
)
from .orientation import quat_from_matrix

__all__ = [
    "DHTable",
    "JointModel",
    "SerialChain",
    "MultiArm",
    "transform_from_xyz_rpy",
    "parse_task_axes",
    "REVOLUTE",
    "PRISMATIC",
    "TASK_AXIS_NAMES",
]

#: The names of the 12 task axes of an arm, in the order of :class:`ndso.robot.kernels.TaskRows`:
#: position x, y, z [m], orientation about world x, y, z [rad], then the same of the arm's hand
#: relative to its partner's (a relative task, world-frame components).
TASK_AXIS_NAMES = ("x", "y", "z", "rx", "ry", "rz", "rel_x", "rel_y", "rel_z", "rel_rx", "rel_ry", "rel_rz")
#: The relative axes: hold the hand's pose relative to the partner's hand.
RELATIVE_AXES = tuple(range(6, 12))


def parse_task_axes(spec: object, arm: str = "arm") -> tuple[int, ...]:
    """The task axes of one arm from ``"position"`` (x, y, z), ``"pose"`` (x … rz), ``"relative"``
    (rel_x … rel_rz: the pose relative to a partner arm) or a list of axis names.

    Axis names: :data:`TASK_AXIS_NAMES`; a list is returned in that order, each axis once.
    """
    if spec is None or spec == "position":
        return POSITION_AXES
    if spec == "pose":
        return tuple(range(6))
    if spec == "relative":
        return RELATIVE_AXES
    if isinstance(spec, str) or not isinstance(spec, Sequence) or not spec:
        raise ConfigError(
            f"task of arm {arm!r} must be 'position', 'pose' or a list of axes from {list(TASK_AXIS_NAMES)}, "
            f"got {spec!r}"
        )
    out = set()
    for a in spec:
        if isinstance(a, str) and a in TASK_AXIS_NAMES:
            out.add(TASK_AXIS_NAMES.index(a))
        elif isinstance(a, int) and not isinstance(a, bool) and 0 <= a < 12:
            out.add(a)
        else:
            raise ConfigError(f"task of arm {arm!r}: unknown axis {a!r}; axes: {', '.join(TASK_AXIS_NAMES)}")
    if len(out) != len(spec):
        raise ConfigError(f"task of arm {arm!r} names an axis twice: {list(spec)!r}")
    return tuple(sorted(out))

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


class MultiArm:
    """Several serial chains in one world frame, seen as one stacked system.

    The stacked joint vector is ``q = [q_arm0; q_arm1; ...]`` (N = Σ n_k joints), the task
    vector stacks each arm's task rows (M,), and J, J̇ are block-diagonal (M, N) (one block per
    arm, or per pair of arms in a relative task: :attr:`blocks`). This is the form the NDSO
    scheme (53)–(58) uses. ``task_axes`` (one entry per arm, see :func:`parse_task_axes`; None:
    position for every arm, M = 3K) says which of the arm's axes :data:`TASK_AXIS_NAMES` are task
    rows; ``rows`` (:class:`ndso.robot.kernels.TaskRows`) is that layout as the kernels take it.
    ``relative``: arm name → (partner name, c (3,) [m], R_c (3, 3)) for arms with relative axes:
    the hand's pose to keep in the partner hand's frame (see :meth:`relative_pose`); the partner
    must be the arm just before it. J then couples the two arms' columns (one block per pair).
    """

    def __init__(
        self,
        arms: Sequence[SerialChain],
        task_axes: Sequence[object] | None = None,
        relative: Mapping[str, tuple[str, object, object]] | None = None,
    ):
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
        specs = [None] * len(arms) if task_axes is None else list(task_axes)
        if len(specs) != len(arms):
            raise ConfigError(f"task_axes has {len(specs)} entries for {len(arms)} arms")
        self.task_axes: tuple[tuple[int, ...], ...] = tuple(
            parse_task_axes(sp, a.name) for sp, a in zip(specs, arms, strict=True)
        )
        partner = [-1] * len(arms)
        rel = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (len(arms), 1))
        self.relative = dict(relative or {})
        for k, (a, ax) in enumerate(zip(arms, self.task_axes, strict=True)):
            wants = any(x >= 6 for x in ax)
            if wants != (a.name in self.relative):
                raise ConfigError(
                    f"arm {a.name!r}: relative axes need a partner arm and its relative pose, and the other way round"
                )
            if not wants:
                continue
            other, c, Rc = self.relative[a.name]
            if other not in names or names.index(other) != k - 1:
                raise ConfigError(
                    f"arm {a.name!r} holds its pose relative to {other!r}: that must be the arm just before it "
                    f"(arms in order: {', '.join(names)})"
                )
            partner[k] = k - 1
            rel[k, :3] = finite_array(f"relative position of arm {a.name!r}", c, (3,))
            rel[k, 3:] = quat_from_matrix(_check_transform(f"relative rotation of arm {a.name!r}", _rigid(Rc))[:3, :3])
        self.rows = task_rows(self.starts, list(self.task_axes), partner, rel)
        """The task layout as the kernels take it: one definition, used by every stage."""
        self.task_starts = self.rows.tstarts
        self.n_task = int(self.task_starts[-1])
        self.has_orientation = bool(np.any(self.rows.axis >= 3))
        """True when some task row is not a position row (orientation or relative)."""
        self._position_rows = task_rows(self.starts, [POSITION_AXES] * len(arms))
        self.chains = Chains(
            np.ascontiguousarray(np.concatenate([a.joints.pre for a in arms])),
            np.concatenate([a.joints.kind for a in arms]).astype(np.int64),
            np.ascontiguousarray(np.stack([a.joints.tip for a in arms])),
            np.concatenate([a.joints.offset for a in arms]),
            np.ascontiguousarray(np.stack([a.transform_base_to_world for a in arms])),
            self.starts,
        )
        """The arms' constant data as the compiled kernels take it (:class:`ndso.robot.kernels.Chains`)."""

    @property
    def n_arms(self) -> int:
        """K, the number of arms."""
        return len(self.arms)

    def arm_slice(self, k: int) -> slice:
        """Slice of the stacked joint vector owned by arm ``k``."""
        return slice(int(self.starts[k]), int(self.starts[k + 1]))

    def task_slice(self, k: int) -> slice:
        """Slice of the stacked task vector owned by arm ``k``."""
        return slice(int(self.task_starts[k]), int(self.task_starts[k + 1]))

    def index(self, name: str) -> int:
        """Index of the arm called ``name``."""
        if name not in self.names:
            raise ConfigError(f"unknown arm {name!r}; arms: {', '.join(self.names)}")
        return self.names.index(name)

    def kinematics(
        self, q: object, dq: object | None = None, quat_d: object | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked task ``(f (M,), J (M, N), J̇ (M, N))`` at stacked ``(q, dq)``.

        ``quat_d`` (K, 4): desired orientations (quaternions w, x, y, z) for the orientation
        rows, whose f is −log(R_d Rᵀ) (see :func:`ndso.robot.kernels.task_kinematics_into`);
        None means R_d = R(q), so those f are 0.
        """
        return self._kinematics(self.rows, q, dq, quat_d)

    def _kinematics(self, rows: TaskRows, q: object, dq: object | None, quat_d: object | None) -> tuple:
        qv = finite_array("stacked q", q, (self.n_joints,))
        dqv = np.zeros(self.n_joints) if dq is None else finite_array("stacked dq", dq, (self.n_joints,))
        if quat_d is None:
            qd = self.orientations(qv)
        else:
            qd = finite_array("desired orientations quat_d", quat_d, (self.n_arms, 4))
        m = int(rows.tstarts[-1])
        f = np.empty(m)
        J = np.empty((m, self.n_joints))
        Jd = np.empty((m, self.n_joints))
        task_kinematics(self.chains, rows, qv, dqv, np.ascontiguousarray(qd), f, J, Jd)
        return f, J, Jd

    def positions(self, q: object) -> np.ndarray:
        """Stacked end-effector positions (3K,) [m], whatever the task axes."""
        qv = finite_array("stacked q", q, (self.n_joints,))
        f = np.empty(3 * self.n_arms)
        J = np.zeros((3 * self.n_arms, self.n_joints))
        task_kinematics_into(self.chains, self._position_rows, qv, np.zeros(self.n_joints), np.zeros((self.n_arms, 4)),
                             f, J, J.copy(), pose_scratch(self.n_joints, self.n_arms))  # fmt: skip
        return f

    def pose_kinematics(self, q: object, dq: object | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All 6 rows of every arm: ``(f (6K,), J (6K, N), J̇ (6K, N))``, the 6×n geometric Jacobians.

        f stacks per arm [p [m]; 0 0 0] (orientation rows relative to the current orientation).
        """
        K = self.n_arms
        return self._kinematics(task_rows(self.starts, [tuple(range(6))] * K), q, dq, None)

    @property
    def blocks(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(first joint, first task row) of each block of C: an arm, or an arm with its relative partner."""
        return tuple(self.rows.gstarts.tolist()), tuple(self.rows.gtstarts.tolist())

    def relative_pose(self, q: object, arm: str, partner: str) -> tuple[np.ndarray, np.ndarray]:
        """(c (3,) [m], R_c (3, 3)): the pose of ``arm``'s hand in ``partner``'s hand frame at q."""
        qv = finite_array("stacked q", q, (self.n_joints,))
        Ta = self.arms[self.index(arm)].frame(qv[self.arm_slice(self.index(arm))])
        Tp = self.arms[self.index(partner)].frame(qv[self.arm_slice(self.index(partner))])
        Rp = Tp[:3, :3]
        return Rp.T @ (Ta[:3, 3] - Tp[:3, 3]), Rp.T @ Ta[:3, :3]

    def with_tasks(self, task_axes: Sequence[object], relative_to: dict[str, str] | None = None,
                   q: object | None = None) -> MultiArm:  # fmt: skip
        """The same arms with other task axes; ``relative_to`` (arm → partner) keeps the relative poses at q."""
        rel = {a: (p, *self.relative_pose(q, a, p)) for a, p in (relative_to or {}).items()}
        return MultiArm(self.arms, task_axes, rel)

    def orientations(self, q: object) -> np.ndarray:
        """End-effector orientations of every arm as quaternions (K, 4) (w, x, y, z)."""
        qv = finite_array("stacked q", q, (self.n_joints,))
        return np.stack([quat_from_matrix(a.frame(qv[self.arm_slice(k)])[:3, :3]) for k, a in enumerate(self.arms)])
