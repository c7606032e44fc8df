"""Compiled forward kinematics, Jacobian and Jacobian derivative of serial chains.

Arrays in, arrays out, no Python objects per call: these are the hot path of every
simulation and are compiled with Numba (cached on disk between runs).

Joint model (see :class:`Chains`): joint i is a constant transform ``pre_i`` followed by its
motion M_i about (revolute) or along (prismatic) its local z axis; a DH row, a URDF joint with
any axis, origin and fixed joints in between all compile to this form once, so the per-step
work is only what depends on θ::

    T_0 = transform_base_to_world,  F_i = T_{i-1} · pre_i,  T_i = F_i · M_i(q_i + offset_i)
    f(q) = origin of T_n · tip (world frame)                             [m]
    J[:, i] = z_i × (f − o_i)  (revolute [m/rad]),   z_i  (prismatic [m/m])
    J̇[:, i] = ż_i × (f − o_i) + z_i × (ḟ − ȯ_i)  (revolute),   ż_i  (prismatic)

with z_i, o_i the z axis and origin of F_i in the world frame, ż_i = ω_i × z_i,
ω_i = Σ_{j<i, revolute} q̇_j z_j, ȯ_i = ȯ_{i-1} + ω_i × (o_i − o_{i-1}) (+ q̇_{i-1} z_{i-1} if
joint i−1 is prismatic), ḟ = J q̇.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .orientation import orientation_error_into, orientation_error_of, quat_from_matrix_into, quat_mul

__all__ = [
    "Chains",
    "KinematicsScratch",
    "kinematics_scratch",
    "chain_kinematics",
    "chain_kinematics_into",
    "chain_position",
    "chain_frame",
    "multi_kinematics",
    "multi_kinematics_into",
    "TaskRows",
    "task_rows",
    "PoseScratch",
    "pose_scratch",
    "task_kinematics",
    "task_kinematics_into",
    "POSITION_AXES",
]

#: The task axes of a position task: rows x, y, z of the arm's 6-vector [p; orientation].
POSITION_AXES = (0, 1, 2)


class Chains(NamedTuple):
    """The constant data of K stacked serial chains, as the compiled kernels take them.

    Every joint i is a constant transform followed by the joint's own motion about or along
    its local z axis (any URDF axis is rotated onto z when the chain is compiled, see
    :class:`ndso.robot.JointModel`)::

        T = base_k · pre[s] · M_s(q_s + offset_s) · pre[s+1] · M_{s+1}(…) ⋯ M_{e-1}(…) · tip[k]
        M_i(x) = Rot_z(x) (kind 0, revolute [rad])  or  Trans_z(x) (kind 1, prismatic [m])

    pre (N, 4, 4): the constant transform before joint i's motion; kind (N,) int64: 0
    revolute, 1 prismatic; tip (K, 4, 4): the constant transform from the last joint to the
    end-effector of chain k; offset (N,): added to q before the motion ([rad] or [m]);
    bases (K, 4, 4): transform_base_to_world of each chain; starts (K+1,): chain k owns joints
    starts[k]:starts[k+1]; which task rows each chain owns is :class:`TaskRows`. Only ``pre[i]``
    and ``tip[k]`` rows 0..2 are read (rigid transforms).
    """

    pre: np.ndarray
    kind: np.ndarray
    tip: np.ndarray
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
def _frames(pre, kind, tip, offset, base, q, z_out, o_out):
    """Fill z_out (n,3), o_out (n,3) with joint axes/origins; return end-effector position."""
    T = np.empty((4, 4))
    tmp = np.empty((4, 4))
    p = np.empty(3)
    _frames_block(pre, kind, tip, offset, base, q, 0, q.shape[0], z_out, o_out, T, tmp, p, 0)
    return p


@njit(cache=True, inline="always")
def _frames_block(pre, kind, tip, offset, base, q, s, e, z_out, o_out, T, tmp, f_out, row):
    """Frames of the chain owning entries s:e of the stacked arrays; its f into f_out[row:row+3].

    ``tip`` is this chain's (4, 4) tip transform. Indexes the stacked arrays directly (no sliced
    views: Numba's strided views cost more than the arithmetic here). Inlined into its callers
    (the controller step is ≈0.4 µs faster: its arrays' strides and references are known there).
    """
    for r in range(3):
        for c in range(4):
            T[r, c] = base[r, c]
    for i in range(s, e):
        # F = T · pre_i (rigid: the last rows are 0 0 0 1)
        for r in range(3):
            t0 = T[r, 0]
            t1 = T[r, 1]
            t2 = T[r, 2]
            for c in range(4):
                tmp[r, c] = t0 * pre[i, 0, c] + t1 * pre[i, 1, c] + t2 * pre[i, 2, c]
            tmp[r, 3] += T[r, 3]
        for k in range(3):
            z_out[i, k] = tmp[k, 2]
            o_out[i, k] = tmp[k, 3]
        th = q[i] + offset[i]
        if kind[i] == 0:  # T = F · Rot_z(th)
            ct = np.cos(th)
            st = np.sin(th)
            for r in range(3):
                x0 = tmp[r, 0]
                x1 = tmp[r, 1]
                T[r, 0] = x0 * ct + x1 * st
                T[r, 1] = x1 * ct - x0 * st
                T[r, 2] = tmp[r, 2]
                T[r, 3] = tmp[r, 3]
        else:  # T = F · Trans_z(th)
            for r in range(3):
                T[r, 0] = tmp[r, 0]
                T[r, 1] = tmp[r, 1]
                T[r, 2] = tmp[r, 2]
                T[r, 3] = tmp[r, 3] + tmp[r, 2] * th
    for r in range(3):
        f_out[row + r] = T[r, 0] * tip[0, 3] + T[r, 1] * tip[1, 3] + T[r, 2] * tip[2, 3] + T[r, 3]


@njit(cache=True)
def chain_position(pre, kind, tip, offset, base, q, p_out):
    """End-effector position f(q) [m] of one chain, written into p_out (3,)."""
    n = q.shape[0]
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    p = _frames(pre, kind, tip, offset, base, q, z, o)
    for k in range(3):
        p_out[k] = p[k]


@njit(cache=True)
def chain_frame(pre, kind, tip, offset, base, q, T_out):
    """The end-effector frame (4, 4) of one chain in the world, written into T_out."""
    n = q.shape[0]
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    T = np.empty((4, 4))
    tmp = np.empty((4, 4))
    p = np.empty(3)
    _frames_block(pre, kind, tip, offset, base, q, 0, n, z, o, T, tmp, p, 0)
    for r in range(3):
        for c in range(3):
            T_out[r, c] = T[r, 0] * tip[0, c] + T[r, 1] * tip[1, c] + T[r, 2] * tip[2, c]
        T_out[r, 3] = p[r]
    T_out[3, 0] = T_out[3, 1] = T_out[3, 2] = 0.0
    T_out[3, 3] = 1.0


@njit(cache=True)
def chain_kinematics(pre, kind, tip, offset, base, q, dq, p_out, J_out, Jd_out):
    """f(q) into p_out (3,), J(q) into J_out (3,n), J̇(q, q̇) into Jd_out (3,n)."""
    z, o, T, tmp = kinematics_scratch(q.shape[0])
    chain_kinematics_into(pre, kind, tip, offset, base, q, dq, p_out, J_out, Jd_out, z, o, T, tmp)


@njit(cache=True)
def chain_kinematics_into(pre, kind, tip, offset, base, q, dq, p, J_out, Jd_out, z, o, T, tmp):
    """As :func:`chain_kinematics` with caller-owned scratch z, o (n,3) and T, tmp (4,4)."""
    scratch = KinematicsScratch(z, o, T, tmp)
    _chain_block(pre, kind, tip, offset, base, q, dq, 0, q.shape[0], 0, (p, J_out, Jd_out), scratch)


@njit(cache=True, inline="always")
def _chain_block(pre, kind, tip, offset, base, q, dq, s, e, row, out, scratch):
    """f, J, J̇ of the chain owning joints s:e of the stacked arrays, into rows row:row+3 of ``out`` = (f, J, J̇).

    ``scratch``: :class:`KinematicsScratch`. Inlined into its callers, as :func:`_frames_block`
    (the tuples ``out`` and ``scratch`` then cost no reference counting).
    """
    f_out, J_out, Jd_out = out
    z, o, T, tmp = scratch
    _frames_block(pre, kind, tip, offset, base, q, s, e, z, o, T, tmp, f_out, row)
    p0 = f_out[row]
    p1 = f_out[row + 1]
    p2 = f_out[row + 2]
    # Jacobian columns and end-effector velocity ḟ = J q̇
    fd0 = 0.0
    fd1 = 0.0
    fd2 = 0.0
    for i in range(s, e):
        if kind[i] == 0:
            rx = p0 - o[i, 0]
            ry = p1 - o[i, 1]
            rz = p2 - o[i, 2]
            c0 = z[i, 1] * rz - z[i, 2] * ry
            c1 = z[i, 2] * rx - z[i, 0] * rz
            c2 = z[i, 0] * ry - z[i, 1] * rx
        else:
            c0 = z[i, 0]
            c1 = z[i, 1]
            c2 = z[i, 2]
        J_out[row, i] = c0
        J_out[row + 1, i] = c1
        J_out[row + 2, i] = c2
        fd0 += c0 * dq[i]
        fd1 += c1 * dq[i]
        fd2 += c2 * dq[i]
    w0 = w1 = w2 = 0.0  # angular velocity of frame i (sum over the revolute joints before i)
    od0 = od1 = od2 = 0.0  # velocity of origin o_i
    for i in range(s, e):
        if i > s:
            # ȯ_i = ȯ_{i-1} + ω_i × (o_i − o_{i-1}) (+ q̇_{i-1} z_{i-1} after a prismatic joint)
            dx = o[i, 0] - o[i - 1, 0]
            dy = o[i, 1] - o[i - 1, 1]
            dz = o[i, 2] - o[i - 1, 2]
            od0 = od0 + w1 * dz - w2 * dy
            od1 = od1 + w2 * dx - w0 * dz
            od2 = od2 + w0 * dy - w1 * dx
            if kind[i - 1] != 0:
                od0 += dq[i - 1] * z[i - 1, 0]
                od1 += dq[i - 1] * z[i - 1, 1]
                od2 += dq[i - 1] * z[i - 1, 2]
        # ż_i = ω_i × z_i
        zx = z[i, 0]
        zy = z[i, 1]
        zz = z[i, 2]
        zdx = w1 * zz - w2 * zy
        zdy = w2 * zx - w0 * zz
        zdz = w0 * zy - w1 * zx
        if kind[i] == 0:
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
        else:
            Jd_out[row, i] = zdx
            Jd_out[row + 1, i] = zdy
            Jd_out[row + 2, i] = zdz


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
        _chain_block(c.pre, c.kind, c.tip[k], c.offset, c.bases[k], q, dq, c.starts[k], c.starts[k + 1], 3 * k,
                     (f_out, J_out, Jd_out), scratch)  # fmt: skip


class TaskRows(NamedTuple):
    """Which task rows each arm owns and what each row is: the one definition of the task layout.

    tstarts (K+1,) int64: arm k owns task rows tstarts[k]:tstarts[k+1] (M = tstarts[K]); axis (M,)
    int64: row r is component axis[r] of its arm's 12-vector [p (0, 1, 2: x, y, z) [m];
    orientation (3, 4, 5: about world x, y, z) [rad]; relative position (6, 7, 8) [m]; relative
    orientation (9, 10, 11) [rad]]. A position task is axes 0, 1, 2 (rows 3k:3k+3 when every arm
    has one), a pose task 0…5. partner (K,) int64: for an arm with relative rows, the arm it
    holds its pose relative to (always the arm just before it), else −1. rel (K, 7): for such an
    arm, c (3,) [m], its hand's position in the partner's hand frame, and the quaternion (4,) of
    R_c = R_partnerᵀ R_arm: the relative pose to keep (docs/equations.md, "Relative tasks").
    gstarts, gtstarts (G+1,): the arms coupled by relative rows form groups (an arm with its
    partner), group g owns joints gstarts[g]:gstarts[g+1] and rows gtstarts[g]:gtstarts[g+1].
    """

    tstarts: np.ndarray
    axis: np.ndarray
    partner: np.ndarray
    rel: np.ndarray
    gstarts: np.ndarray
    gtstarts: np.ndarray


def task_rows(starts: np.ndarray, axes: list, partner: list | None = None, rel: np.ndarray | None = None) -> TaskRows:
    """The :class:`TaskRows` of arms owning joints starts[k]:starts[k+1] with task axes ``axes[k]``.

    ``partner`` (K,): −1 or the index k − 1 of the arm an arm's relative rows refer to; ``rel``
    (K, 7): the relative poses to keep (zeros and the identity where unused).
    """
    K = len(axes)
    st = np.asarray(starts, np.int64)
    tst = np.concatenate([[0], np.cumsum([len(a) for a in axes])]).astype(np.int64)
    part = np.full(K, -1, np.int64) if partner is None else np.asarray(partner, np.int64)
    r = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (K, 1)) if rel is None else np.asarray(rel, float)
    bounds = [0] + [k for k in range(1, K) if part[k] != k - 1] + [K]
    return TaskRows(tst, np.array([x for a in axes for x in a], np.int64), part, np.ascontiguousarray(r),
                    st[bounds].copy(), tst[bounds].copy())  # fmt: skip


class PoseScratch(NamedTuple):
    """Scratch of :func:`task_kinematics_into` for N joints and K arms.

    kin: :class:`KinematicsScratch`; P (K, 3), R (K, 3, 3): every arm's end-effector position
    and rotation; J6, Jd6 (6, N): every arm's 6-row geometric Jacobian and its derivative in its
    own columns; f3 (3,); e (3,); qt, qd (4,).
    """

    kin: KinematicsScratch
    P: np.ndarray
    R: np.ndarray
    J6: np.ndarray
    Jd6: np.ndarray
    f3: np.ndarray
    e: np.ndarray
    qt: np.ndarray
    qd: np.ndarray


@njit(cache=True)
def pose_scratch(n, k):
    """A :class:`PoseScratch` for n joints and k arms."""
    return PoseScratch(kinematics_scratch(n), np.empty((k, 3)), np.empty((k, 3, 3)), np.zeros((6, n)),
                       np.zeros((6, n)), np.empty(3), np.empty(3), np.empty(4), np.empty(4))  # fmt: skip


@njit(cache=True)
def task_kinematics(chains, rows, q, dq, quat_d, f_out, J_out, Jd_out):
    """The task rows ``rows`` (:class:`TaskRows`, or any bundle with its fields) of the K chains.

    As :func:`task_kinematics_into`; J_out and Jd_out are zeroed first.
    """
    J_out[:, :] = 0.0
    Jd_out[:, :] = 0.0
    task_kinematics_into(chains, rows, q, dq, quat_d, f_out, J_out, Jd_out, pose_scratch(q.shape[0], quat_d.shape[0]))


@njit(cache=True)
def _full_block(c, k, q, dq, scratch):
    """Arm k's position, rotation, 6-row J and J̇ into scratch.P[k], R[k], J6, Jd6 (its columns)."""
    s = c.starts[k]
    e = c.starts[k + 1]
    kin = scratch.kin
    J6 = scratch.J6
    Jd6 = scratch.Jd6
    _chain_block(c.pre, c.kind, c.tip[k], c.offset, c.bases[k], q, dq, s, e, 0, (scratch.f3, J6, Jd6), kin)
    for a in range(3):
        scratch.P[k, a] = scratch.f3[a]
    # R = T_n[:3, :3] · tip[:3, :3], T_n the last joint's moved frame (left in kin.T)
    T = kin.T
    tip = c.tip[k]
    for i in range(3):
        for j in range(3):
            scratch.R[k, i, j] = T[i, 0] * tip[0, j] + T[i, 1] * tip[1, j] + T[i, 2] * tip[2, j]
    z = kin.z
    w0 = w1 = w2 = 0.0  # ω_i: the sum of q̇_j z_j over the revolute joints j before i
    for i in range(s, e):
        if c.kind[i] == 0:
            zx = z[i, 0]
            zy = z[i, 1]
            zz = z[i, 2]
            J6[3, i] = zx
            J6[4, i] = zy
            J6[5, i] = zz
            Jd6[3, i] = w1 * zz - w2 * zy
            Jd6[4, i] = w2 * zx - w0 * zz
            Jd6[5, i] = w0 * zy - w1 * zx
            w0 += dq[i] * zx
            w1 += dq[i] * zy
            w2 += dq[i] * zz
        else:
            for a in range(3, 6):
                J6[a, i] = 0.0
                Jd6[a, i] = 0.0


@njit(cache=True, inline="always")
def _pose_block(pre, kind, tip, offset, base, q, dq, s, e, rows, qd, out, scratch, p):
    """The task rows rows[0]:rows[1] of the chain owning joints s:e, axes 0…5 only, straight into ``out`` = (f, J, J̇).

    ``rows`` = (r0, r1, axis): the chain's rows and the axis of every row (any subset of
    x, y, z, orientation about x, y, z, in any order); ``qd`` (4,): its desired orientation;
    ``scratch``: :class:`KinematicsScratch`; ``p`` (3,): scratch for the end-effector position.
    The numbers of :func:`_full_block` and the row copies of :func:`task_kinematics_into`, bit
    for bit, without the 6-row J and J̇ in between. Inlined into its callers.
    """
    f_out, J_out, Jd_out = out
    r0, r1, axis = rows
    z, o, T, tmp = scratch
    _frames_block(pre, kind, tip, offset, base, q, s, e, z, o, T, tmp, p, 0)
    # the row of each axis, −1 where the chain has none
    m0 = m1 = m2 = m3 = m4 = m5 = -1
    for r in range(r0, r1):
        a = axis[r]
        if a == 0:
            m0 = r
        elif a == 1:
            m1 = r
        elif a == 2:
            m2 = r
        elif a == 3:
            m3 = r
        elif a == 4:
            m4 = r
        else:
            m5 = r
    p0 = p[0]
    p1 = p[1]
    p2 = p[2]
    # Jacobian columns (linear c, angular z for a revolute joint) and ḟ = J_v q̇
    fd0 = fd1 = fd2 = 0.0
    for i in range(s, e):
        zx = z[i, 0]
        zy = z[i, 1]
        zz = z[i, 2]
        if kind[i] == 0:
            rx = p0 - o[i, 0]
            ry = p1 - o[i, 1]
            rz = p2 - o[i, 2]
            c0 = zy * rz - zz * ry
            c1 = zz * rx - zx * rz
            c2 = zx * ry - zy * rx
            a0 = zx
            a1 = zy
            a2 = zz
        else:
            c0 = zx
            c1 = zy
            c2 = zz
            a0 = a1 = a2 = 0.0
        if m0 >= 0:
            J_out[m0, i] = c0
        if m1 >= 0:
            J_out[m1, i] = c1
        if m2 >= 0:
            J_out[m2, i] = c2
        if m3 >= 0:
            J_out[m3, i] = a0
        if m4 >= 0:
            J_out[m4, i] = a1
        if m5 >= 0:
            J_out[m5, i] = a2
        fd0 += c0 * dq[i]
        fd1 += c1 * dq[i]
        fd2 += c2 * dq[i]
    # J̇ columns: as :func:`_chain_block`, with ż_i = ω_i × z_i the angular rows' (0 for a prismatic joint)
    w0 = w1 = w2 = 0.0
    od0 = od1 = od2 = 0.0
    for i in range(s, e):
        if i > s:
            dx = o[i, 0] - o[i - 1, 0]
            dy = o[i, 1] - o[i - 1, 1]
            dz = o[i, 2] - o[i - 1, 2]
            od0 = od0 + w1 * dz - w2 * dy
            od1 = od1 + w2 * dx - w0 * dz
            od2 = od2 + w0 * dy - w1 * dx
            if kind[i - 1] != 0:
                od0 += dq[i - 1] * z[i - 1, 0]
                od1 += dq[i - 1] * z[i - 1, 1]
                od2 += dq[i - 1] * z[i - 1, 2]
        zx = z[i, 0]
        zy = z[i, 1]
        zz = z[i, 2]
        zdx = w1 * zz - w2 * zy
        zdy = w2 * zx - w0 * zz
        zdz = w0 * zy - w1 * zx
        if kind[i] == 0:
            rx = p0 - o[i, 0]
            ry = p1 - o[i, 1]
            rz = p2 - o[i, 2]
            vx = fd0 - od0
            vy = fd1 - od1
            vz = fd2 - od2
            d0 = (zdy * rz - zdz * ry) + (zy * vz - zz * vy)
            d1 = (zdz * rx - zdx * rz) + (zz * vx - zx * vz)
            d2 = (zdx * ry - zdy * rx) + (zx * vy - zy * vx)
            b0 = zdx
            b1 = zdy
            b2 = zdz
            w0 += dq[i] * zx
            w1 += dq[i] * zy
            w2 += dq[i] * zz
        else:
            d0 = zdx
            d1 = zdy
            d2 = zdz
            b0 = b1 = b2 = 0.0
        if m0 >= 0:
            Jd_out[m0, i] = d0
        if m1 >= 0:
            Jd_out[m1, i] = d1
        if m2 >= 0:
            Jd_out[m2, i] = d2
        if m3 >= 0:
            Jd_out[m3, i] = b0
        if m4 >= 0:
            Jd_out[m4, i] = b1
        if m5 >= 0:
            Jd_out[m5, i] = b2
    if m0 >= 0:
        f_out[m0] = p0
    if m1 >= 0:
        f_out[m1] = p1
    if m2 >= 0:
        f_out[m2] = p2
    if m3 >= 0 or m4 >= 0 or m5 >= 0:
        # R = T_n[:3, :3] · tip[:3, :3], T_n the last joint's moved frame (left in T)
        e0, e1, e2 = orientation_error_of(
            qd,
            T[0, 0] * tip[0, 0] + T[0, 1] * tip[1, 0] + T[0, 2] * tip[2, 0],
            T[0, 0] * tip[0, 1] + T[0, 1] * tip[1, 1] + T[0, 2] * tip[2, 1],
            T[0, 0] * tip[0, 2] + T[0, 1] * tip[1, 2] + T[0, 2] * tip[2, 2],
            T[1, 0] * tip[0, 0] + T[1, 1] * tip[1, 0] + T[1, 2] * tip[2, 0],
            T[1, 0] * tip[0, 1] + T[1, 1] * tip[1, 1] + T[1, 2] * tip[2, 1],
            T[1, 0] * tip[0, 2] + T[1, 1] * tip[1, 2] + T[1, 2] * tip[2, 2],
            T[2, 0] * tip[0, 0] + T[2, 1] * tip[1, 0] + T[2, 2] * tip[2, 0],
            T[2, 0] * tip[0, 1] + T[2, 1] * tip[1, 1] + T[2, 2] * tip[2, 1],
            T[2, 0] * tip[0, 2] + T[2, 1] * tip[1, 2] + T[2, 2] * tip[2, 2],
        )
        if m3 >= 0:
            f_out[m3] = -e0
        if m4 >= 0:
            f_out[m4] = -e1
        if m5 >= 0:
            f_out[m5] = -e2


@njit(cache=True)
def _relative_orientation_error(rows, k, scratch):
    """e_rel = log(R_A R_c R_Bᵀ) [rad] of arm k (B) against its partner A into ``scratch.e``: once per arm."""
    # the orientation error of B against R_A R_c
    quat_from_matrix_into(scratch.R[rows.partner[k]], scratch.qt)
    rel = rows.rel[k]
    qt, qd = scratch.qt, scratch.qd
    qd[0], qd[1], qd[2], qd[3] = quat_mul(qt[0], qt[1], qt[2], qt[3], rel[3], rel[4], rel[5], rel[6])
    orientation_error_into(qd, scratch.R[k], scratch.e, 0)


@njit(cache=True)
def _relative_rows(c, rows, k, r, a, dq, f_out, J_out, Jd_out, scratch):
    """Row r (relative axis a, 6…11) of arm k, whose partner is arm k − 1 (docs/equations.md).

    A relative orientation row (a ≥ 9) reads e_rel from ``scratch.e``: call
    :func:`_relative_orientation_error` first.
    """
    A = rows.partner[k]
    sA = c.starts[A]
    eA = c.starts[A + 1]
    s = c.starts[k]
    e = c.starts[k + 1]
    J6 = scratch.J6
    Jd6 = scratch.Jd6
    P = scratch.P
    RA = scratch.R[A]
    rel = rows.rel[k]
    if a < 9:
        x = a - 6
        # d = R_A c, ω_A = J_ω,A q̇_A
        d0 = RA[0, 0] * rel[0] + RA[0, 1] * rel[1] + RA[0, 2] * rel[2]
        d1 = RA[1, 0] * rel[0] + RA[1, 1] * rel[1] + RA[1, 2] * rel[2]
        d2 = RA[2, 0] * rel[0] + RA[2, 1] * rel[1] + RA[2, 2] * rel[2]
        w0 = w1 = w2 = 0.0
        for i in range(sA, eA):
            w0 += J6[3, i] * dq[i]
            w1 += J6[4, i] * dq[i]
            w2 += J6[5, i] * dq[i]
        # u = ω_A × d
        u0 = w1 * d2 - w2 * d1
        u1 = w2 * d0 - w0 * d2
        u2 = w0 * d1 - w1 * d0
        dd = (d0, d1, d2)
        f_out[r] = P[k, x] - P[A, x] - dd[x]
        for i in range(sA, eA):
            jx, jy, jz = J6[3, i], J6[4, i], J6[5, i]
            kx, ky, kz = Jd6[3, i], Jd6[4, i], Jd6[5, i]
            # g = p_B − p_A − R_A c: ∂g/∂θ_A = −J_v,A + [d]× J_ω,A; its derivative adds [ω_A × d]× J_ω,A + [d]× J̇_ω,A
            if x == 0:
                cr = d1 * jz - d2 * jy
                crd = (u1 * jz - u2 * jy) + (d1 * kz - d2 * ky)
            elif x == 1:
                cr = d2 * jx - d0 * jz
                crd = (u2 * jx - u0 * jz) + (d2 * kx - d0 * kz)
            else:
                cr = d0 * jy - d1 * jx
                crd = (u0 * jy - u1 * jx) + (d0 * ky - d1 * kx)
            J_out[r, i] = -J6[x, i] + cr
            Jd_out[r, i] = -Jd6[x, i] + crd
        for i in range(s, e):
            J_out[r, i] = J6[x, i]
            Jd_out[r, i] = Jd6[x, i]
    else:
        x = a - 9  # scratch.e holds e_rel (:func:`_relative_orientation_error`)
        f_out[r] = -scratch.e[x]
        for i in range(sA, eA):
            J_out[r, i] = -J6[3 + x, i]
            Jd_out[r, i] = -Jd6[3 + x, i]
        for i in range(s, e):
            J_out[r, i] = J6[3 + x, i]
            Jd_out[r, i] = Jd6[3 + x, i]


@njit(cache=True)
def task_kinematics_into(chains, rows, q, dq, quat_d, f_out, J_out, Jd_out, scratch):
    """f, J, J̇ of every task row: position rows as :func:`multi_kinematics`, the others below.

    ``rows``: :class:`TaskRows`, or any bundle with its fields (such as
    :class:`ndso.scheme.terms.Sparsity`); ``quat_d`` (K, 4): the desired end-effector orientation
    of every arm (read only for arms with orientation rows); ``scratch``: :class:`PoseScratch`.
    For an orientation row of component c::

        J[r, i] = z_i[c] (revolute), 0 (prismatic);   J̇[r, i] = (ω_i × z_i)[c] (revolute), 0
        f[r] = −e_R[c],  e_R = log(R_d Rᵀ)                                             [rad]

    so that the scheme's r_d − f, with r_d = 0 on orientation rows, is the orientation error
    e_R (docs/equations.md, "Pose tasks"); relative rows are in "Relative tasks" there. An arm
    whose rows are exactly x, y, z (and no arm's partner) is computed in place, bit for bit as
    :func:`multi_kinematics_into`. Writes only the columns each row may touch.
    """
    c = chains
    tst = rows.tstarts
    axis = rows.axis
    partner = rows.partner
    K = c.bases.shape[0]
    for k in range(K):
        s = c.starts[k]
        e = c.starts[k + 1]
        r0 = tst[k]
        r1 = tst[k + 1]
        partnered = k + 1 < K and partner[k + 1] == k
        if r1 - r0 == 3 and axis[r0] == 0 and axis[r0 + 1] == 1 and axis[r0 + 2] == 2 and not partnered:
            _chain_block(c.pre, c.kind, c.tip[k], c.offset, c.bases[k], q, dq, s, e, r0, (f_out, J_out, Jd_out),
                         scratch.kin)  # fmt: skip
            continue
        own = not partnered  # rows of this arm's own pose only, each axis once (no partner reading its J6)
        seen = 0
        for r in range(r0, r1):
            if axis[r] < 0 or axis[r] >= 6 or seen & (1 << axis[r]):
                own = False
            else:
                seen |= 1 << axis[r]
        if own:
            _pose_block(c.pre, c.kind, c.tip[k], c.offset, c.bases[k], q, dq, s, e, (r0, r1, axis), quat_d[k],
                        (f_out, J_out, Jd_out), scratch.kin, scratch.f3)  # fmt: skip
            continue
        _full_block(c, k, q, dq, scratch)
        rot_done = False  # scratch.e holds e_R of arm k
        rel_done = False  # scratch.e holds e_rel of arm k
        for r in range(r0, r1):
            a = axis[r]
            if a < 6:
                for i in range(s, e):
                    J_out[r, i] = scratch.J6[a, i]
                    Jd_out[r, i] = scratch.Jd6[a, i]
                if a < 3:
                    f_out[r] = scratch.P[k, a]
                else:
                    if not rot_done:
                        orientation_error_into(quat_d[k], scratch.R[k], scratch.e, 0)
                        rot_done, rel_done = True, False
                    f_out[r] = -scratch.e[a - 3]
            else:
                if a >= 9 and not rel_done:
                    _relative_orientation_error(rows, k, scratch)
                    rot_done, rel_done = False, True
                _relative_rows(c, rows, k, r, a, dq, f_out, J_out, Jd_out, scratch)
