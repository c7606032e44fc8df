"""A task: which arms, where they start, their limits and the path each end-effector follows."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from ._validate import finite_array
from .exceptions import ConfigError, ShapeError
from .limits import JointLimits
from .paths import ConstantOrientation, OrientationPath, Path
from .robot import MultiArm

__all__ = ["Task", "START_TOL_M"]

#: Largest distance [m] between a path's start and its arm's initial end-effector position.
START_TOL_M = 1e-6


class Task:
    """Arms, initial state, limits and one path per arm, checked for consistency.

    ``paths`` and ``limits`` are given per arm, as sequences in arm order or mappings from arm
    name. ``q0`` is the stacked initial joint vector [rad] (or a mapping arm name → angles);
    the initial velocity is zero. On construction: every arm has a path and limits of its
    size, q0 lies inside the angle limits (naming the arm and joint otherwise), and each path
    starts at its arm's initial end-effector position. An arm whose task has no position axis
    (one that only holds its pose relative to another) takes None as its path.

    ``orientations`` (per arm, as ``paths``; None entries allowed): the
    :class:`ndso.paths.OrientationPath` of arms whose task axes (``system.task_axes``) include
    orientation; such an arm without one holds its initial orientation. It must start at the
    arm's initial orientation, end there (:data:`ndso.paths.CLOSURE_TOL_RAD`) and end no later
    than the arm's position path (it holds its last orientation after its last time); else
    :class:`ndso.exceptions.PathError`.
    """

    def __init__(
        self,
        system: MultiArm,
        paths: Sequence[Path | None] | Mapping[str, Path | None],
        limits: Sequence[JointLimits] | Mapping[str, JointLimits],
        q0: object,
        dq0: object | None = None,
        orientations: Sequence[OrientationPath | None] | Mapping[str, OrientationPath | None] | None = None,
    ):
        self.system = system
        self.paths: tuple[Path | None, ...] = tuple(self._per_arm("path", paths))
        given = tuple(self._per_arm("limits", limits))
        for arm, lim in zip(system.arms, given, strict=True):
            if not isinstance(lim, JointLimits):
                raise ConfigError(f"limits of arm {arm.name!r} must be JointLimits, got {type(lim).__name__}")
            if lim.n_joints != arm.n_joints:
                raise ShapeError(f"limits of arm {arm.name!r} cover {lim.n_joints} joints, the arm has {arm.n_joints}")
        # each arm's limits carry its name, so that a message about them names the arm they bound
        self.limits: tuple[JointLimits, ...] = tuple(
            lim if lim.name == arm.name else dataclasses.replace(lim, name=arm.name)
            for arm, lim in zip(system.arms, given, strict=True)
        )
        for k, (arm, p) in enumerate(zip(system.arms, self.paths, strict=True)):
            if p is None and not any(a < 3 for a in system.task_axes[k]):
                continue  # an arm that only holds its pose relative to another needs no path
            if not isinstance(p, Path):
                raise ConfigError(f"path of arm {arm.name!r} must be a Path, got {type(p).__name__}")
        if isinstance(q0, Mapping):
            q0 = np.concatenate([self._arm_value("q0", q0, a.name) for a in system.arms])
        self.q0 = finite_array("initial joint angles q0", q0, (system.n_joints,))
        self.dq0 = (
            np.zeros(system.n_joints)
            if dq0 is None
            else finite_array("initial joint velocities dq0", dq0, (system.n_joints,))
        )
        for k, lim in enumerate(self.limits):
            s = system.arm_slice(k)
            lim.check_state(self.q0[s], self.dq0[s])
        f0 = system.positions(self.q0)
        for k, (arm, p) in enumerate(zip(system.arms, self.paths, strict=True)):
            if p is not None:
                p.check_starts_at(f0[3 * k : 3 * k + 3], START_TOL_M, arm.name)
        self.stacked_limits = JointLimits.concatenate(self.limits)
        self.orientations: tuple[OrientationPath | None, ...] = self._orientation_paths(orientations)

    def _orientation_paths(self, given: object) -> tuple[OrientationPath | None, ...]:
        sys = self.system
        if given is None:
            listed: list = [None] * sys.n_arms
        elif isinstance(given, Mapping | Sequence):
            listed = self._per_arm("orientation", given, optional=True)
        else:
            raise ConfigError(f"orientations must be a sequence or a mapping by arm name, got {type(given).__name__}")
        out: list[OrientationPath | None] = []
        for k, (arm, o) in enumerate(zip(sys.arms, listed, strict=True)):
            rotates = any(3 <= a < 6 for a in sys.task_axes[k])
            R0 = arm.frame(self.q0[sys.arm_slice(k)])[:3, :3]
            if o is None:
                out.append(ConstantOrientation(R0, self.duration_of_paths()) if rotates else None)
                continue
            if not isinstance(o, OrientationPath):
                raise ConfigError(f"orientation of arm {arm.name!r} must be an OrientationPath, got {type(o).__name__}")
            if not rotates:
                raise ConfigError(f"arm {arm.name!r} has an orientation path but its task has no orientation axis; "
                                  "use task 'pose' or list rx, ry, rz")  # fmt: skip
            o.check_starts_at(R0, arm=arm.name)
            o.check_closed(arm=arm.name)  # as positions: the drift of a path that does not return means nothing
            if self.paths[k] is not None:
                o.check_fits(self.paths[k].duration, arm.name)  # type: ignore[union-attr]
            out.append(o)
        return tuple(out)

    def _per_arm(self, what: str, values: Mapping | Sequence, optional: bool = False) -> list:
        """One value per arm, from a sequence in arm order or a mapping by name (``optional``: None where missing)."""
        names = self.system.names
        if isinstance(values, Mapping):
            unknown = sorted(set(values) - set(names))
            if unknown:
                raise ConfigError(f"{what} given for unknown arms {unknown}; arms: {', '.join(names)}")
            return [values.get(n) if optional else self._arm_value(what, values, n) for n in names]
        listed = list(values)
        if len(listed) != len(names):
            raise ConfigError(f"expected one {what} per arm ({len(names)}: {', '.join(names)}), got {len(listed)}")
        return listed

    @staticmethod
    def _arm_value(what: str, values: Mapping, name: str):
        if name not in values:
            raise ConfigError(f"no {what} given for arm {name!r}")
        return values[name]

    def duration_of_paths(self) -> float:
        """The longest position-path duration [s] (1 s when no arm has a position path)."""
        return max([p.duration for p in self.paths if p is not None], default=1.0)

    @property
    def duration(self) -> float:
        """The longest path duration T [s] (position and orientation paths)."""
        return max([p.duration for p in self.paths if p is not None]
                   + [o.duration for o in self.orientations if o is not None])  # fmt: skip

    def sample_paths(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked ``(r_d, ṙ_d, r̈_d)`` of the task rows at times t (k,) → three (k, M) arrays.

        Position rows: the path's r_d [m], ṙ_d, r̈_d; orientation rows: 0, ω_d [rad/s], ω̇_d
        [rad/s²] (the orientation itself is :meth:`sample_orientations`; see
        :func:`ndso.robot.kernels.task_kinematics_into` for why r_d is 0 there); relative rows:
        0 (the relative pose is held).
        """
        tv = np.asarray(t, dtype=float).reshape(-1)
        sys = self.system
        out = [np.zeros((tv.shape[0], sys.n_task)) for _ in range(3)]
        for k, p in enumerate(self.paths):
            axes = np.asarray(sys.task_axes[k])
            cols = np.arange(sys.task_starts[k], sys.task_starts[k + 1])
            pos = axes < 3
            if np.any(pos) and p is not None:
                for i, x in enumerate(p.evaluate(tv)):
                    out[i][:, cols[pos]] = x[:, axes[pos]]
            o = self.orientations[k]
            rot = (axes >= 3) & (axes < 6)
            if o is not None and np.any(rot):
                _, w, dw = o.evaluate(tv)
                out[1][:, cols[rot]] = w[:, axes[rot] - 3]
                out[2][:, cols[rot]] = dw[:, axes[rot] - 3]
        return out[0], out[1], out[2]

    def sample_orientations(self, t: np.ndarray) -> np.ndarray:
        """Desired orientations of every arm at times t (k,) as quaternions (k, K, 4).

        Arms without an orientation path get the identity (their kinematics do not read it).
        """
        tv = np.asarray(t, dtype=float).reshape(-1)
        out = np.zeros((tv.shape[0], self.system.n_arms, 4))
        out[:, :, 0] = 1.0
        for k, o in enumerate(self.orientations):
            if o is not None:
                out[:, k] = o.evaluate(tv)[0]
        return out
