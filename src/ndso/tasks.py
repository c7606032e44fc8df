"""Reference tasks shipped with ndso: the paper's dual-arm pentagram, built in one place.

README, tests, benchmarks and examples all start from :func:`paper_pentagram`, so a change of
the reference task is one edit.
"""

from __future__ import annotations

import numpy as np

from .paths import PENTAGRAM_RADIUS_M, MirroredPath, pentagram
from .robot import dual_arm, paper_initial_state, paper_limits
from .task import Task

__all__ = ["paper_pentagram"]


def paper_pentagram(radius: float = PENTAGRAM_RADIUS_M, duration: float = 4.0) -> Task:
    """The §4.1 task: two PA10s facing each other, the left drawing a pentagram, the right its mirror image.

    radius [m]: the star's circumradius; duration [s]: T. Initial state θ(0) of §4.1, joint
    limits of Table 1, the layout of :func:`ndso.robot.dual_arm`. Each path starts at its arm's
    initial end-effector position and closes there.
    """
    arms = dual_arm()
    q0 = paper_initial_state("s4.1")
    start = arms.positions(np.concatenate([q0["L"], q0["R"]]))
    left = pentagram(start[:3], radius, duration)
    return Task(arms, {"L": left, "R": MirroredPath(left, start[3:])}, paper_limits("table1"), q0)
