"""The points a 3-D view of a run must hold: both paths and the arms at a few instants."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: drawing a scene worked out beforehand needs no kinematics
    from ..result import SimulationResult
    from ..robot import MultiArm

__all__ = ["scene_points", "drawn_paths", "pedestal", "MAX_DRAWN_FK"]


#: at most this many instants of a run are computed by forward kinematics for an untracked axis;
#: the others are interpolated linearly between them (a drawing needs no more)
MAX_DRAWN_FK = 4000


def drawn_paths(res: SimulationResult, system: MultiArm) -> tuple[np.ndarray, np.ndarray]:
    """(r_d, r) (k, 3K) [m]: the desired and tracked end-effector paths as a figure draws them.

    An axis the task does not track (``task: [x, y]``, or orientation only) has no recorded value
    (NaN in ``res.rd``, ``res.r``): the end-effector's comes from θ by forward kinematics, at
    most :data:`MAX_DRAWN_FK` instants spread over the run and linear in between, and the desired
    path takes it on that axis (drawn where the arm put it, since nothing asked otherwise).
    Instants where θ itself is not finite stay NaN. A run with every axis recorded is returned
    as it is (the same arrays).
    """
    rd, r = res.rd, res.r
    if not (np.isnan(rd).any() or np.isnan(r).any()):
        return rd, r
    finite = np.flatnonzero(np.isfinite(res.q).all(axis=1))
    ee = np.full(r.shape, np.nan)
    if finite.size:
        at = finite[np.unique(np.linspace(0, finite.size - 1, min(finite.size, MAX_DRAWN_FK)).astype(int))]
        sampled = np.array([system.positions(res.q[i]) for i in at])
        for c in range(r.shape[1]):
            ee[finite, c] = np.interp(res.t[finite], res.t[at], sampled[:, c])
    r = np.where(np.isnan(r), ee, r)
    return np.where(np.isnan(rd), r, rd), r


def scene_points(res: SimulationResult, system: MultiArm, n_poses: int = 10,
                 paths: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:  # fmt: skip
    """(k, 3) world points [m]: desired and tracked paths (``paths``, else :func:`drawn_paths`), every
    arm's frame origins at ``n_poses`` instants spread over the run, and the feet of the pedestals
    (enough to bound a view's axes); no NaN."""
    rd, r = paths if paths is not None else drawn_paths(res, system)
    idx = np.unique(np.linspace(0, len(res.t) - 1, max(2, n_poses)).astype(int))
    arms = [arm.frame_origins(res.q[i, system.arm_slice(k)]) for i in idx for k, arm in enumerate(system.arms)
            if np.isfinite(res.q[i]).all()]  # fmt: skip
    feet = [pedestal(arm)[0] for arm in system.arms]
    pts = np.vstack([rd.reshape(-1, 3), r.reshape(-1, 3), *arms, np.array(feet).reshape(-1, 3)])
    return pts[np.isfinite(pts).all(axis=1)]


def pedestal(arm) -> np.ndarray:
    """(2, 3) the foot (on the floor z = 0, or at the base when it is below the floor) and the top
    (the base) [m] of the pedestal under an arm's base, from its base-to-world transform."""
    base = np.asarray(arm.transform_base_to_world, dtype=float)[:3, 3]
    return np.array([[base[0], base[1], min(0.0, base[2])], base])
