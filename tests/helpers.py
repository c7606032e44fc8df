"""Shared builders for the tests."""

import numpy as np

from ndso.paths import MirroredPath, pentagram
from ndso.robot import dual_arm, paper_initial_state, paper_limits
from ndso.task import Task


def pentagram_task(radius: float = 0.182, duration: float = 4.0) -> Task:
    sys = dual_arm()
    q0 = paper_initial_state("s4.1")
    f0 = sys.positions(np.concatenate([q0["L"], q0["R"]]))
    left = pentagram(f0[:3], radius, duration)
    return Task(sys, {"L": left, "R": MirroredPath(left, f0[3:])}, paper_limits("table1"), q0)
