"""The points a 3-D view of a run must hold: both paths and the arms at a few instants."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: drawing a scene worked out beforehand needs no kinematics
    from ..result import SimulationResult
    from ..robot import MultiArm

__all__ = ["scene_points", "pedestal"]


def scene_points(res: SimulationResult, system: MultiArm, n_poses: int = 10) -> np.ndarray:
    """(k, 3) world points [m]: desired and tracked paths, every arm's frame origins at ``n_poses``
    instants spread over the run, and the feet of the pedestals (enough to bound a view's axes)."""
    idx = np.unique(np.linspace(0, len(res.t) - 1, max(2, n_poses)).astype(int))
    arms = [arm.frame_origins(res.q[i, system.arm_slice(k)]) for i in idx for k, arm in enumerate(system.arms)]
    feet = [pedestal(arm)[0] for arm in system.arms]
    return np.vstack([res.rd.reshape(-1, 3), res.r.reshape(-1, 3), *arms, np.array(feet).reshape(-1, 3)])


def pedestal(arm) -> np.ndarray:
    """(2, 3) the foot (on the floor z = 0, or at the base when it is below the floor) and the top
    (the base) [m] of the pedestal under an arm's base, from its base-to-world transform."""
    base = np.asarray(arm.transform_base_to_world, dtype=float)[:3, 3]
    return np.array([[base[0], base[1], min(0.0, base[2])], base])
