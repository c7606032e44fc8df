"""A task: which arms, where they start, their limits and the path each end-effector follows."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ._validate import finite_array
from .exceptions import ConfigError, ShapeError
from .limits import JointLimits
from .paths import Path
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
    starts at its arm's initial end-effector position.
    """

    def __init__(
        self,
        system: MultiArm,
        paths: Sequence[Path] | Mapping[str, Path],
        limits: Sequence[JointLimits] | Mapping[str, JointLimits],
        q0: object,
        dq0: object | None = None,
    ):
        self.system = system
        self.paths: tuple[Path, ...] = tuple(self._per_arm("path", paths))
        self.limits: tuple[JointLimits, ...] = tuple(self._per_arm("limits", limits))
        for arm, lim in zip(system.arms, self.limits, strict=True):
            if not isinstance(lim, JointLimits):
                raise ConfigError(f"limits of arm {arm.name!r} must be JointLimits, got {type(lim).__name__}")
            if lim.n_joints != arm.n_joints:
                raise ShapeError(f"limits of arm {arm.name!r} cover {lim.n_joints} joints, the arm has {arm.n_joints}")
        for arm, p in zip(system.arms, self.paths, strict=True):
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
            p.check_starts_at(f0[3 * k : 3 * k + 3], START_TOL_M, arm.name)
        self.stacked_limits = JointLimits.concatenate(self.limits)

    def _per_arm(self, what: str, values: Mapping | Sequence) -> list:
        names = self.system.names
        if isinstance(values, Mapping):
            unknown = sorted(set(values) - set(names))
            if unknown:
                raise ConfigError(f"{what} given for unknown arms {unknown}; arms: {', '.join(names)}")
            return [self._arm_value(what, values, n) for n in names]
        listed = list(values)
        if len(listed) != len(names):
            raise ConfigError(f"expected one {what} per arm ({len(names)}: {', '.join(names)}), got {len(listed)}")
        return listed

    @staticmethod
    def _arm_value(what: str, values: Mapping, name: str):
        if name not in values:
            raise ConfigError(f"no {what} given for arm {name!r}")
        return values[name]

    @property
    def duration(self) -> float:
        """The longest path duration T [s]."""
        return max(p.duration for p in self.paths)

    def sample_paths(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked ``(r_d, ṙ_d, r̈_d)`` at times t (k,) → three (k, 3K) arrays."""
        parts = [p.evaluate(np.asarray(t, dtype=float).reshape(-1)) for p in self.paths]
        return tuple(np.concatenate([pp[i] for pp in parts], axis=1) for i in range(3))  # type: ignore[return-value]  # three arrays: mypy cannot count a generator
