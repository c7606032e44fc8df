r"""Distances of the pairs, their gradient w.r.t. θ and their J̇θ̇ term (compiled).

For a pair with witness points p₁ (on a link) and p₂ (on a link or an obstacle),
r = p₁ − p₂, n̂ = r/‖r‖ and the distance of the surfaces d = ‖r‖ − ρ₁ − ρ₂ (ρ the radii;
for a plane, d = n_πᵀp₁ − c − ρ₁, signed). With J_p the Jacobian of a witness held at its
parameter on its segment and c_p = J̇_p θ̇ (both interpolated from the segment's endpoints)::

    ∂d/∂θ = J_d = n̂ᵀ (J_p₁ − J_p₂)                   (1×N; envelope theorem)
    ḋ = J_d θ̇,   d̈ = J_d θ̈ + J̇_d θ̇
    J̇_d θ̇ = ṅᵀ w + n̂ᵀ (α + Ė_F ż_F)

with w = (J_p₁ − J_p₂) θ̇, α = c_p₁ − c_p₂, E_F the columns ∂r/∂z of the free witness
parameters z_F (s, t strictly inside [0, 1]; a box coordinate strictly inside its slab),
ż_F = −(E_FᵀE_F)⁺ (Ė_Fᵀ r + E_Fᵀ w) (least norm) from differentiating E_Fᵀ r = 0, ṙ = w + E_F ż_F and
ṅ = (I − n̂n̂ᵀ) ṙ / ‖r‖. A clamped parameter does not move (ż = 0). docs/collision.md
derives it. When ‖r‖ = 0 (the cores touch) n̂ is undefined: d = −ρ₁ − ρ₂ and the row is zero.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .closest import dot, segment_box, segment_plane, segment_point, segment_segment, tmatvec

__all__ = ["LinkPoints", "Geometry", "PairTerms", "PairScratch", "pair_scratch", "pair_terms", "all_pair_terms",
           "pair_terms_buffers",
           "SPHERE", "CAPSULE", "BOX", "PLANE", "LINK_LINK", "LINK_OBSTACLE"]  # fmt: skip

#: Obstacle kinds (``Geometry.obs_kind``) and the layout of their row of ``Geometry.obs_data``:
#: sphere [center (3), radius]; capsule [a (3), b (3), radius]; box [R row-major (9), center (3),
#: half extents (3)]; plane [unit normal (3), offset c, 0] (the half-space normalᵀx ≥ c is free).
SPHERE, CAPSULE, BOX, PLANE = 0, 1, 2, 3
#: Pair kinds (``Geometry.pair_kind``).
LINK_LINK, LINK_OBSTACLE = 0, 1


class LinkPoints(NamedTuple):
    """The chain points (joint origins, then the end-effector, of every arm) at (θ, θ̇).

    P (K_p, 3) [m]; J (K_p, 3, N) their Jacobians w.r.t. the stacked θ; c (K_p, 3) = J̇θ̇ [m/s²].
    """

    P: np.ndarray
    J: np.ndarray
    c: np.ndarray


class Geometry(NamedTuple):
    """A compiled collision model.

    link_a, link_b (L,) int64: the chain points a link capsule's segment runs between;
    link_radius (L,) [m]; obs_kind (O,) int64 and obs_data (O, 15): the obstacles (layout at
    :data:`SPHERE`); pair_kind (Q,) int64 (:data:`LINK_LINK` or :data:`LINK_OBSTACLE`),
    pair_i (Q,) the link, pair_j (Q,) the other link or the obstacle.
    """

    link_a: np.ndarray
    link_b: np.ndarray
    link_radius: np.ndarray
    obs_kind: np.ndarray
    obs_data: np.ndarray
    pair_kind: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray


class PairTerms(NamedTuple):
    """Per pair: d (Q,) [m], J_d (Q, N) [m/rad], ḋ (Q,) [m/s], J̇_dθ̇ (Q,) [m/s²]."""

    d: np.ndarray
    Jd: np.ndarray
    dd: np.ndarray
    jdot: np.ndarray


class PairScratch(NamedTuple):
    """Work arrays of :func:`pair_terms`: J_p₁ − J_p₂ (3, N); α, ė₁, ė₂, w, ṙ and the acceleration (3,);
    the box's sliding axes (3, 3); the free columns E_F and Ė_F (3, 4)."""

    Jrel: np.ndarray
    alpha: np.ndarray
    e1dot: np.ndarray
    e2dot: np.ndarray
    w: np.ndarray
    rdot: np.ndarray
    acc: np.ndarray
    slide: np.ndarray
    cols: np.ndarray
    dcols: np.ndarray


@njit(cache=True)
def pair_scratch(n):
    """A :class:`PairScratch` for n joints."""
    return PairScratch(np.empty((3, n)), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
                       np.empty((3, 3)), np.empty((3, 4)), np.empty((3, 4)))  # fmt: skip


@njit(cache=True)
def pair_terms_buffers(q_pairs, n):
    """Uninitialised :class:`PairTerms` for q_pairs pairs and n joints."""
    return PairTerms(np.empty(q_pairs), np.empty((q_pairs, n)), np.empty(q_pairs), np.empty(q_pairs))


@njit(cache=True)
def _blend(pts, i0, i1, s, sign, Jrel, alpha, vel, dq):
    """Add sign·[(1 − s)·point i0 + s·point i1] to Jrel (3, N) and α; return the edge velocity ė (3,)."""
    n = dq.shape[0]
    for k in range(3):
        for j in range(n):
            Jrel[k, j] += sign * ((1.0 - s) * pts.J[i0, k, j] + s * pts.J[i1, k, j])
        alpha[k] += sign * ((1.0 - s) * pts.c[i0, k] + s * pts.c[i1, k])
    for k in range(3):
        v = 0.0
        for j in range(n):
            v += (pts.J[i1, k, j] - pts.J[i0, k, j]) * dq[j]
        vel[k] = v


@njit(cache=True)
def _matvec(A, x):
    """Ax for A (k, m) by loops (no BLAS call for tiny sizes)."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[i] += A[i, j] * x[j]
    return out


@njit(cache=True)
def _gram(E, k):
    """E[:, :k]ᵀ E[:, :k]."""
    G = np.empty((k, k))
    for a in range(k):
        for b in range(k):
            G[a, b] = E[0, a] * E[0, b] + E[1, a] * E[1, b] + E[2, a] * E[2, b]
    return G


@njit(cache=True)
def _tcols(E, k, x):
    """E[:, :k]ᵀ x for x (3,)."""
    out = np.empty(k)
    for a in range(k):
        out[a] = E[0, a] * x[0] + E[1, a] * x[1] + E[2, a] * x[2]
    return out


@njit(cache=True, inline="always")
def min_norm2(a, b, c, r0, r1):
    """G⁺ r for the 2×2 positive semi-definite G = [[a, b], [b, c]]: its inverse, or on rank one
    (parallel columns, G ≈ λ v vᵀ with λ = a + c) the projection onto v; zero for G ≈ 0."""
    det = a * c - b * b
    scale = max(a + c, 1e-300)
    if det > 1e-10 * scale * scale:
        return (c * r0 - b * r1) / det, (a * r1 - b * r0) / det
    if scale <= 1e-12:
        return 0.0, 0.0
    if a >= c:
        v0, v1 = a, b
    else:
        v0, v1 = b, c
    nv = np.sqrt(v0 * v0 + v1 * v1)
    v0 /= nv
    v1 /= nv
    proj = (v0 * r0 + v1 * r1) / (a + c)
    return v0 * proj, v1 * proj


@njit(cache=True)
def _min_norm_solve(G, rhs):
    """G⁺ rhs for a symmetric positive semi-definite G (k×k, k ≤ 3); closed form up to k = 2."""
    k = rhs.shape[0]
    out = np.zeros(k)
    if k == 1:
        if G[0, 0] > 1e-12:
            out[0] = rhs[0] / G[0, 0]
        return out
    if k == 2:
        out[0], out[1] = min_norm2(G[0, 0], G[0, 1], G[1, 1], rhs[0], rhs[1])
        return out
    return np.linalg.pinv(G, 1e-10) @ rhs


@njit(cache=True)
def _finish(r, sc, nfree, dq, row, out, signed):
    """d, J_d, ḋ, J̇_dθ̇ of one pair from r = p₁ − p₂ and ``sc`` (:class:`PairScratch`, nfree columns); return ‖r‖."""
    n = dq.shape[0]
    Jrel, alpha, E, Ed = sc.Jrel, sc.alpha, sc.cols, sc.dcols
    dc = np.sqrt(dot(r, r))
    if dc <= 1e-12 and not signed:
        out.Jd[row, :] = 0.0
        out.dd[row] = 0.0
        out.jdot[row] = 0.0
        return 0.0
    nh = r / dc if not signed else r
    w = sc.w
    for c in range(3):
        v = 0.0
        for j in range(n):
            v += Jrel[c, j] * dq[j]
        w[c] = v
    for j in range(n):
        out.Jd[row, j] = nh[0] * Jrel[0, j] + nh[1] * Jrel[1, j] + nh[2] * Jrel[2, j]
    out.dd[row] = dot(nh, w)
    if signed:  # a plane: n̂ constant, the witness an endpoint
        out.jdot[row] = dot(nh, alpha)
        return 0.0
    rdot, acc = sc.rdot, sc.acc
    rdot[:] = w
    acc[:] = alpha
    if nfree > 0:
        zdot = -_min_norm_solve(_gram(E, nfree), _tcols(Ed, nfree, r) + _tcols(E, nfree, w))
        for a in range(nfree):
            for c in range(3):
                rdot[c] += E[c, a] * zdot[a]
                acc[c] += Ed[c, a] * zdot[a]
    ndot = (rdot - nh * dot(nh, rdot)) / dc
    out.jdot[row] = dot(ndot, w) + dot(nh, acc)
    return dc


# _nrt=True stated: the avoiding controller's step (compiled without reference counting) calls this for its
# obstacle and self pairs, and Numba would pass that flag on to a callee that does not state it; this allocates
@njit(cache=True, _nrt=True)
def pair_terms(geom, pts, dq, k, out, scratch=None):
    """Fill row k of ``out`` (:class:`PairTerms`) for pair k of ``geom`` at the points ``pts``.

    ``scratch``: a :class:`PairScratch` (omitted: allocated here).
    """
    n = dq.shape[0]
    if scratch is None:
        sc = pair_scratch(n)
    else:
        sc = scratch
    i = geom.pair_i[k]
    ia, ib = geom.link_a[i], geom.link_b[i]
    pa, pb = pts.P[ia], pts.P[ib]
    Jrel, alpha, e1dot, e2dot, slide = sc.Jrel, sc.alpha, sc.e1dot, sc.e2dot, sc.slide
    Jrel[:, :] = 0.0
    alpha[:] = 0.0
    e2dot[:] = 0.0
    n_slide = 0  # box axes along which the witness on the box slides
    rho = geom.link_radius[i]
    signed = False
    j = geom.pair_j[k]
    if geom.pair_kind[k] == LINK_LINK:
        jc, jd = geom.link_a[j], geom.link_b[j]
        pc, pd = pts.P[jc], pts.P[jd]
        s, t = segment_segment(pa, pb, pc, pd)
        p2 = pc + t * (pd - pc)
        _blend(pts, jc, jd, t, -1.0, Jrel, alpha, e2dot, dq)
        rho += geom.link_radius[j]
        e2 = pd - pc
        t_free = 0.0 < t < 1.0
    else:
        kind = geom.obs_kind[j]
        o = geom.obs_data[j]
        t_free = False
        if kind == SPHERE:
            s = segment_point(pa, pb, o[0:3])
            p2 = o[0:3].copy()
            rho += o[3]
            e2 = np.zeros(3)
        elif kind == CAPSULE:
            s, t = segment_segment(pa, pb, o[0:3], o[3:6])
            e2 = o[3:6] - o[0:3]
            p2 = o[0:3] + t * e2
            rho += o[6]
            t_free = 0.0 < t < 1.0
        elif kind == BOX:
            R = o[0:9].copy().reshape((3, 3))
            c, half = o[9:12], o[12:15]
            s = segment_box(pa, pb, R, c, half)
            y = tmatvec(R, pa + s * (pb - pa) - c)
            e2 = np.zeros(3)
            for a in range(3):
                if y[a] > half[a]:
                    y[a] = half[a]
                elif y[a] < -half[a]:
                    y[a] = -half[a]
                else:  # inside this slab: the witness slides along the face
                    slide[:, n_slide] = -R[:, a]
                    n_slide += 1
            p2 = _matvec(R, y) + c
        else:  # PLANE
            s = segment_plane(pa, pb, o[0:3], o[3])
            p2 = np.zeros(3)
            signed = True
            e2 = np.zeros(3)
    _blend(pts, ia, ib, s, 1.0, Jrel, alpha, e1dot, dq)
    e1 = pb - pa
    p1 = pa + s * e1
    nfree = 0
    cols, dcols = sc.cols, sc.dcols
    dcols[:, :] = 0.0
    if 0.0 < s < 1.0 and dot(e1, e1) > 1e-18:
        cols[:, 0] = e1
        dcols[:, 0] = e1dot
        nfree = 1
    if t_free and dot(e2, e2) > 1e-18:
        cols[:, nfree] = -e2
        dcols[:, nfree] = -e2dot
        nfree += 1
    for a in range(n_slide):  # static: their Ė columns are zero
        cols[:, nfree] = slide[:, a]
        nfree += 1
    if signed:
        o = geom.obs_data[j]
        out.d[k] = dot(o[0:3], p1) - o[3] - rho
        _finish(o[0:3].copy(), sc, 0, dq, k, out, True)
    else:
        dc = _finish(p1 - p2, sc, nfree, dq, k, out, False)
        out.d[k] = dc - rho


@njit(cache=True)
def all_pair_terms(geom, pts, dq, out):
    """Fill ``out`` (:class:`PairTerms`) for every pair of ``geom``."""
    sc = pair_scratch(dq.shape[0])
    for k in range(geom.pair_i.shape[0]):
        pair_terms(geom, pts, dq, k, out, sc)
