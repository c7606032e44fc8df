"""Several serial chains in one world, seen as one stacked system, and the task axes of each arm."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .._validate import finite_array
from ..exceptions import ConfigError
from .chain import SerialChain, _check_transform, _rigid
from .kernels import POSITION_AXES, Chains, TaskRows, multi_kinematics, task_kinematics, task_rows
from .orientation import quat_from_matrix

__all__ = ["MultiArm", "parse_task_axes", "TASK_AXIS_NAMES", "RELATIVE_AXES"]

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
        multi_kinematics(self.chains, qv, np.zeros(self.n_joints), f, J, J.copy())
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
        """The same arms with other task axes; ``relative_to`` (arm → partner) keeps the relative poses
        at the stacked joint angles ``q`` [rad], which a relative task needs."""
        if relative_to and q is None:
            raise ConfigError(
                f"with_tasks: a relative task (relative_to) needs q, the stacked joint angles "
                f"({self.n_joints}) at which each arm's pose relative to its partner is kept"
            )
        rel = {a: (p, *self.relative_pose(q, a, p)) for a, p in (relative_to or {}).items()}
        return MultiArm(self.arms, task_axes, rel)

    def orientations(self, q: object) -> np.ndarray:
        """End-effector orientations of every arm as quaternions (K, 4) (w, x, y, z)."""
        qv = finite_array("stacked q", q, (self.n_joints,))
        return np.stack([quat_from_matrix(a.frame(qv[self.arm_slice(k)])[:3, :3]) for k, a in enumerate(self.arms)])
