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

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "Chains",
    "KinematicsScratch",
    "kinematics_scratch",
    "chain_kinematics",
    "chain_kinematics_into",
    "chain_position",
    "multi_kinematics",
    "multi_kinematics_into",
]


class Chains(NamedTuple):
    """The constant data of K stacked serial chains, as the compiled kernels take them.

    a, alpha, d, offset (N,): the DH parameters of every joint, the chains one after another
    ([m], [rad], [m], [rad]); bases (K, 4, 4): transform_base_to_world of each chain;
    starts (K+1,): chain k owns joints starts[k]:starts[k+1] and task rows 3k:3k+3.
    """

    a: np.ndarray
    alpha: np.ndarray
    d: np.ndarray
    offset: np.ndarray
    bases: np.ndarray
    starts: np.ndarray


class KinematicsScratch(NamedTuple):
    """Caller-owned scratch of the kinematics: joint axes z and origins o (N, 3), T and tmp (4, 4)."""

    z: np.ndarray
    o: np.ndarray
    T: np.ndarray
    tmp: np.ndarray


@njit(cache=True)
def kinematics_scratch(n):
    """A :class:`KinematicsScratch` for n joints."""
    return KinematicsScratch(np.empty((n, 3)), np.empty((n, 3)), np.empty((4, 4)), np.empty((4, 4)))


@njit(cache=True)
def _scratch(n):
    """Scratch for n joints: joint axes z and origins o (n, 3), transforms T and tmp (4, 4)."""
    return np.empty((n, 3)), np.empty((n, 3)), np.empty((4, 4)), np.empty((4, 4))


@njit(cache=True)
def _frames(a, alpha, d, offset, base, q, z_out, o_out):
    """Fill z_out (n,3), o_out (n,3) with joint axes/origins; return end-effector position."""
    T = base.copy()
    tmp = np.empty((4, 4))
    p = np.empty(3)
    _frames_into(a, alpha, d, offset, base, q, z_out, o_out, T, tmp, p)
    return p


@njit(cache=True)
def _frames_into(a, alpha, d, offset, base, q, z_out, o_out, T, tmp, p):
    """As :func:`_frames`, with scratch T, tmp (4,4) and the end-effector position into p (3,)."""
    _frames_block(a, alpha, d, offset, base, q, 0, q.shape[0], z_out, o_out, T, tmp, p, 0)


@njit(cache=True)
def _frames_block(a, alpha, d, offset, base, q, s, e, z_out, o_out, T, tmp, f_out, row):
    """Frames of the chain owning entries s:e of the stacked arrays; its f into f_out[row:row+3].

    Indexes the stacked arrays directly (no sliced views: Numba's strided 2-D views cost more
    than the arithmetic here).
    """
    for r in range(4):
        for c in range(4):
            T[r, c] = base[r, c]
    for i in range(s, e):
        for k in range(3):
            z_out[i, k] = T[k, 2]
            o_out[i, k] = T[k, 3]
        th = q[i] + offset[i]
        ct = np.cos(th)
        st = np.sin(th)
        ca = np.cos(alpha[i])
        sa = np.sin(alpha[i])
        ai = a[i]
        di = d[i]
        # A = [[ct, -st*ca, st*sa, a*ct], [st, ct*ca, -ct*sa, a*st], [0, sa, ca, d], [0,0,0,1]]
        for r in range(3):
            t0 = T[r, 0]
            t1 = T[r, 1]
            t2 = T[r, 2]
            tmp[r, 0] = t0 * ct + t1 * st
            tmp[r, 1] = -t0 * st * ca + t1 * ct * ca + t2 * sa
            tmp[r, 2] = t0 * st * sa - t1 * ct * sa + t2 * ca
            tmp[r, 3] = t0 * ai * ct + t1 * ai * st + t2 * di + T[r, 3]
        for r in range(3):
            for c in range(4):
                T[r, c] = tmp[r, c]
    for k in range(3):
        f_out[row + k] = T[k, 3]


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
    z, o, T, tmp = _scratch(q.shape[0])
    chain_kinematics_into(a, alpha, d, offset, base, q, dq, p_out, J_out, Jd_out, z, o, T, tmp)


@njit(cache=True)
def chain_kinematics_into(a, alpha, d, offset, base, q, dq, p, J_out, Jd_out, z, o, T, tmp):
    """As :func:`chain_kinematics` with caller-owned scratch z, o (n,3) and T, tmp (4,4)."""
    scratch = KinematicsScratch(z, o, T, tmp)
    _chain_block(a, alpha, d, offset, base, q, dq, 0, q.shape[0], 0, (p, J_out, Jd_out), scratch)


@njit(cache=True)
def _chain_block(a, alpha, d, offset, base, q, dq, s, e, row, out, scratch):
    """f, J, J̇ of the chain owning joints s:e of the stacked arrays, into rows row:row+3 of ``out`` = (f, J, J̇).

    ``scratch``: :class:`KinematicsScratch`.
    """
    f_out, J_out, Jd_out = out
    z, o, T, tmp = scratch
    _frames_block(a, alpha, d, offset, base, q, s, e, z, o, T, tmp, f_out, row)
    p0 = f_out[row]
    p1 = f_out[row + 1]
    p2 = f_out[row + 2]
    # Jacobian columns
    for i in range(s, e):
        rx = p0 - o[i, 0]
        ry = p1 - o[i, 1]
        rz = p2 - o[i, 2]
        J_out[row, i] = z[i, 1] * rz - z[i, 2] * ry
        J_out[row + 1, i] = z[i, 2] * rx - z[i, 0] * rz
        J_out[row + 2, i] = z[i, 0] * ry - z[i, 1] * rx
    # end-effector velocity ḟ = J q̇
    fd0 = 0.0
    fd1 = 0.0
    fd2 = 0.0
    for i in range(s, e):
        fd0 += J_out[row, i] * dq[i]
        fd1 += J_out[row + 1, i] * dq[i]
        fd2 += J_out[row + 2, i] * dq[i]
    w0 = w1 = w2 = 0.0  # angular velocity of frame i (sum over joints before i)
    od0 = od1 = od2 = 0.0  # velocity of origin o_i
    for i in range(s, e):
        if i > s:
            # ȯ_i = ȯ_{i-1} + ω_{i} × (o_i − o_{i-1}) where ω_i includes joint i-1
            dx = o[i, 0] - o[i - 1, 0]
            dy = o[i, 1] - o[i - 1, 1]
            dz = o[i, 2] - o[i - 1, 2]
            n0 = od0 + w1 * dz - w2 * dy
            n1 = od1 + w2 * dx - w0 * dz
            n2 = od2 + w0 * dy - w1 * dx
            od0 = n0
            od1 = n1
            od2 = n2
        # ż_i = ω_i × z_i
        zx = z[i, 0]
        zy = z[i, 1]
        zz = z[i, 2]
        zdx = w1 * zz - w2 * zy
        zdy = w2 * zx - w0 * zz
        zdz = w0 * zy - w1 * zx
        rx = p0 - o[i, 0]
        ry = p1 - o[i, 1]
        rz = p2 - o[i, 2]
        vx = fd0 - od0
        vy = fd1 - od1
        vz = fd2 - od2
        Jd_out[row, i] = (zdy * rz - zdz * ry) + (zy * vz - zz * vy)
        Jd_out[row + 1, i] = (zdz * rx - zdx * rz) + (zz * vx - zx * vz)
        Jd_out[row + 2, i] = (zdx * ry - zdy * rx) + (zx * vy - zy * vx)
        # add joint i's rotation for the next frame
        w0 += dq[i] * zx
        w1 += dq[i] * zy
        w2 += dq[i] * zz


@njit(cache=True)
def multi_kinematics(chains, q, dq, f_out, J_out, Jd_out):
    """Stacked kinematics of the K :class:`Chains`.

    Chain k owns q[starts[k]:starts[k+1]] and rows 3k:3k+3 of f_out (3K,), J_out and Jd_out
    (3K, N). J_out and Jd_out are block-diagonal; entries outside the blocks are set to zero.
    """
    J_out[:, :] = 0.0
    Jd_out[:, :] = 0.0
    multi_kinematics_into(chains, q, dq, f_out, J_out, Jd_out, kinematics_scratch(q.shape[0]))


@njit(cache=True)
def multi_kinematics_into(chains, q, dq, f_out, J_out, Jd_out, scratch):
    """As :func:`multi_kinematics` with a caller-owned :class:`KinematicsScratch`.

    Writes only the diagonal blocks of J_out and Jd_out: the caller keeps the rest at zero.
    """
    c = chains
    for k in range(c.bases.shape[0]):
        _chain_block(c.a, c.alpha, c.d, c.offset, c.bases[k], q, dq, c.starts[k], c.starts[k + 1], 3 * k,
                     (f_out, J_out, Jd_out), scratch)  # fmt: skip
