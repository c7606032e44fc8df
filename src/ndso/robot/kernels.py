"""Compiled forward kinematics, Jacobian and Jacobian derivative of serial chains.

Arrays in, arrays out, no Python objects per call: these are the hot path of every
simulation and are compiled with Numba (cached on disk between runs).

Conventions (standard Denavit-Hartenberg, revolute joints)::

    A_i(q_i) = Rot_z(q_i + offset_i) · Trans_z(d_i) · Trans_x(a_i) · Rot_x(alpha_i)
    T_0 = transform_base_to_world,  T_i = T_{i-1} · A_i
    f(q) = origin of T_n (world frame)                                  [m]
    J[:, i] = z_i × (f − o_i)                                            [m/rad]
    J̇[:, i] = ż_i × (f − o_i) + z_i × (ḟ − ȯ_i)                          [m/(rad·s)]

with z_i, o_i the z axis and origin of frame i (i = 0 … n−1) in the world frame,
ż_i = ω_i × z_i, ω_i = Σ_{j<i} q̇_j z_j, ȯ_i = Σ_{j<i} q̇_j z_j × (o_i − o_j), ḟ = J q̇.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["chain_kinematics", "chain_position", "multi_kinematics"]


@njit(cache=True, fastmath=False)
def _frames(a, alpha, d, offset, base, q, z_out, o_out):
    """Fill z_out (n,3), o_out (n,3) with joint axes/origins; return end-effector position."""
    n = q.shape[0]
    T = base.copy()
    tmp = np.empty((4, 4))
    for i in range(n):
        for k in range(3):
            z_out[i, k] = T[k, 2]
            o_out[i, k] = T[k, 3]
        th = q[i] + offset[i]
        ct = np.cos(th)
        st = np.sin(th)
        ca = np.cos(alpha[i])
        sa = np.sin(alpha[i])
        # A = [[ct, -st*ca, st*sa, a*ct], [st, ct*ca, -ct*sa, a*st], [0, sa, ca, d], [0,0,0,1]]
        for r in range(3):
            t0 = T[r, 0]
            t1 = T[r, 1]
            t2 = T[r, 2]
            tmp[r, 0] = t0 * ct + t1 * st
            tmp[r, 1] = -t0 * st * ca + t1 * ct * ca + t2 * sa
            tmp[r, 2] = t0 * st * sa - t1 * ct * sa + t2 * ca
            tmp[r, 3] = t0 * a[i] * ct + t1 * a[i] * st + t2 * d[i] + T[r, 3]
        for r in range(3):
            for c in range(4):
                T[r, c] = tmp[r, c]
    p = np.empty(3)
    for k in range(3):
        p[k] = T[k, 3]
    return p


@njit(cache=True)
def chain_position(a, alpha, d, offset, base, q, p_out):
    """End-effector position f(q) [m] of one chain, written into p_out (3,)."""
    n = q.shape[0]
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    p = _frames(a, alpha, d, offset, base, q, z, o)
    for k in range(3):
        p_out[k] = p[k]


@njit(cache=True)
def chain_kinematics(a, alpha, d, offset, base, q, dq, p_out, J_out, Jd_out):
    """f(q) into p_out (3,), J(q) into J_out (3,n), J̇(q, q̇) into Jd_out (3,n)."""
    n = q.shape[0]
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    p = _frames(a, alpha, d, offset, base, q, z, o)
    for k in range(3):
        p_out[k] = p[k]
    # Jacobian columns
    for i in range(n):
        rx = p[0] - o[i, 0]
        ry = p[1] - o[i, 1]
        rz = p[2] - o[i, 2]
        J_out[0, i] = z[i, 1] * rz - z[i, 2] * ry
        J_out[1, i] = z[i, 2] * rx - z[i, 0] * rz
        J_out[2, i] = z[i, 0] * ry - z[i, 1] * rx
    # end-effector velocity ḟ = J q̇
    fd = np.zeros(3)
    for i in range(n):
        for k in range(3):
            fd[k] += J_out[k, i] * dq[i]
    w = np.zeros(3)  # angular velocity of frame i (sum over joints before i)
    od = np.zeros(3)  # velocity of origin o_i
    for i in range(n):
        if i > 0:
            # ȯ_i = ȯ_{i-1} + ω_{i} × (o_i − o_{i-1}) where ω_i includes joint i-1
            dx = o[i, 0] - o[i - 1, 0]
            dy = o[i, 1] - o[i - 1, 1]
            dz = o[i, 2] - o[i - 1, 2]
            od0 = od[0] + w[1] * dz - w[2] * dy
            od1 = od[1] + w[2] * dx - w[0] * dz
            od2 = od[2] + w[0] * dy - w[1] * dx
            od[0] = od0
            od[1] = od1
            od[2] = od2
        # ż_i = ω_i × z_i
        zx = z[i, 0]
        zy = z[i, 1]
        zz = z[i, 2]
        zdx = w[1] * zz - w[2] * zy
        zdy = w[2] * zx - w[0] * zz
        zdz = w[0] * zy - w[1] * zx
        rx = p[0] - o[i, 0]
        ry = p[1] - o[i, 1]
        rz = p[2] - o[i, 2]
        vx = fd[0] - od[0]
        vy = fd[1] - od[1]
        vz = fd[2] - od[2]
        Jd_out[0, i] = (zdy * rz - zdz * ry) + (zy * vz - zz * vy)
        Jd_out[1, i] = (zdz * rx - zdx * rz) + (zz * vx - zx * vz)
        Jd_out[2, i] = (zdx * ry - zdy * rx) + (zx * vy - zy * vx)
        # add joint i's rotation for the next frame
        w[0] += dq[i] * zx
        w[1] += dq[i] * zy
        w[2] += dq[i] * zz


@njit(cache=True)
def multi_kinematics(a, alpha, d, offset, bases, starts, q, dq, f_out, J_out, Jd_out):
    """Stacked kinematics of K chains.

    ``starts`` (K+1,) are the first joint index of each chain in the stacked q; chain k owns
    q[starts[k]:starts[k+1]] and rows 3k:3k+3 of f_out (3K,), J_out and Jd_out (3K, N).
    J_out and Jd_out are block-diagonal; entries outside the blocks are set to zero.
    """
    K = bases.shape[0]
    J_out[:, :] = 0.0
    Jd_out[:, :] = 0.0
    for k in range(K):
        s = starts[k]
        e = starts[k + 1]
        chain_kinematics(
            a[s:e], alpha[s:e], d[s:e], offset[s:e], bases[k], q[s:e], dq[s:e],
            f_out[3 * k : 3 * k + 3], J_out[3 * k : 3 * k + 3, s:e], Jd_out[3 * k : 3 * k + 3, s:e],
        )
