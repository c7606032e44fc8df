"""The chain points of every arm (joint origins, then the end-effector) with their Jacobians and J̇θ̇.

Point j of an arm with n joints is o_j, the origin of joint j's frame before its motion
(j = 0..n−1), and f, the end-effector (j = n). o_j is the end-effector of the same chain cut
after joint j−1 with ``pre[j]`` as its tip, so the compiled kinematics of
:mod:`ndso.robot.kernels` give its position, Jacobian and J̇ directly; o_0 does not move.
Points are stacked arm after arm: arm k's point j has index starts[k] + k + j.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..robot.kernels import chain_kinematics_into, kinematics_scratch
from .distance import LinkPoints

__all__ = ["link_points_buffers", "link_points", "point_index"]


def point_index(starts: np.ndarray, arm: int, j: int) -> int:
    """Index of arm ``arm``'s point j in the stacked :class:`ndso.collision.distance.LinkPoints`."""
    return int(starts[arm]) + arm + j


@njit(cache=True)
def link_points_buffers(n, n_arms):
    """An uninitialised :class:`ndso.collision.distance.LinkPoints` for n joints in n_arms arms."""
    k = n + n_arms
    return LinkPoints(np.empty((k, 3)), np.zeros((k, 3, n)), np.empty((k, 3)))


@njit(cache=True)
def link_points(chains, q, dq, pts):
    """Fill ``pts`` with every arm's points, their Jacobians (3, N) and J̇θ̇ at (q, dq) (stacked)."""
    n = q.shape[0]
    z, o, T, tmp = kinematics_scratch(n)
    p = np.empty(3)
    Jb = np.empty((3, n))
    Jdb = np.empty((3, n))
    pts.J[:, :, :] = 0.0
    for arm in range(chains.bases.shape[0]):
        s, e = chains.starts[arm], chains.starts[arm + 1]
        first = s + arm
        F = chains.bases[arm] @ chains.pre[s]
        for r in range(3):
            pts.P[first, r] = F[r, 3]
            pts.c[first, r] = 0.0
        for j in range(1, e - s + 1):
            tip = chains.pre[s + j] if s + j < e else chains.tip[arm]
            J = Jb[:, :j]
            Jd = Jdb[:, :j]
            chain_kinematics_into(chains.pre[s : s + j], chains.kind[s : s + j], tip, chains.offset[s : s + j],
                                  chains.bases[arm], q[s : s + j], dq[s : s + j], p, J, Jd, z[:j], o[:j], T,
                                  tmp)  # fmt: skip
            idx = first + j
            for r in range(3):
                pts.P[idx, r] = p[r]
                acc = 0.0
                for c in range(j):
                    pts.J[idx, r, s + c] = J[r, c]
                    acc += Jd[r, c] * dq[s + c]
                pts.c[idx, r] = acc
