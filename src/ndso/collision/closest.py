"""Closest points between a segment and each geometry kind (compiled; positions in [m]).

Every function takes the segment p(s) = p + s (q − p), s ∈ [0, 1], and returns the witness
parameter(s) of a closest pair. Where the closest pair is not unique (parallel segments that
overlap, a segment parallel to a box face or a plane), the witness is the middle of the set
of minimisers, so the gradient built on it is the mean of the one-sided ones.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "segment_segment",
    "segment_params",
    "segment_point",
    "segment_box",
    "segment_plane",
    "dot",
    "tmatvec",
    "EPS",
]

#: Squared lengths below EPS [m²] make a segment a point; relative tolerance of parallelism.
EPS = 1e-18


@njit(cache=True)
def dot(a, b):
    """aᵀb by a loop (Numba's ``@`` calls BLAS, slow for 3-vectors)."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def tmatvec(R, x):
    """Rᵀx for R (k, m) by loops."""
    out = np.zeros(R.shape[1])
    for i in range(R.shape[0]):
        for j in range(R.shape[1]):
            out[j] += R[i, j] * x[i]
    return out


@njit(cache=True)
def _clamp01(v):
    return min(max(v, 0.0), 1.0)


@njit(cache=True)
def segment_segment(p1, q1, p2, q2):
    """(s, t) of a closest pair of p1 + s(q1 − p1) and p2 + t(q2 − p2) (Ericson's clamping scheme)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    return segment_params(dot(d1, d1), dot(d1, d2), dot(d1, r), dot(d2, d2), dot(d2, r))


@njit(cache=True, inline="always")
def segment_params(a, b, c, e, f):
    """(s, t) of :func:`segment_segment` from the segments' dot products.

    a = d₁ᵀd₁, b = d₁ᵀd₂, c = d₁ᵀr, e = d₂ᵀd₂, f = d₂ᵀr with d₁ = q₁ − p₁, d₂ = q₂ − p₂,
    r = p₁ − p₂ [m²]; a segment with a, e ≤ EPS is a point.
    """
    if a <= EPS and e <= EPS:
        return 0.0, 0.0
    if a <= EPS:
        return 0.0, _clamp01(f / e)
    if e <= EPS:
        return _clamp01(-c / a), 0.0
    denom = a * e - b * b
    if denom > 1e-12 * a * e:
        s = _clamp01((b * f - c * e) / denom)
    else:  # parallel: the middle of the overlap of segment 2's projection with [0, 1]
        s0 = -c / a
        s1 = (b - c) / a
        lo = max(0.0, min(s0, s1))
        hi = min(1.0, max(s0, s1))
        s = 0.5 * (lo + hi) if lo <= hi else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = _clamp01(-c / a)
    elif t > 1.0:
        t = 1.0
        s = _clamp01((b - c) / a)
    return s, t


@njit(cache=True)
def segment_point(p, q, c):
    """s of the point of p + s(q − p) closest to c (a segment shorter than √EPS: its nearer end)."""
    d = q - p
    a = dot(d, d)
    if a <= EPS:
        return 0.0 if dot(c - p, c - p) <= dot(c - q, c - q) else 1.0
    return _clamp01(dot(c - p, d) / a)


@njit(cache=True)
def _box_excess(u, v, half, s):
    """½‖p − clamp(p)‖² at p = u + s v (box frame)."""
    f = 0.0
    for i in range(3):
        x = u[i] + s * v[i]
        o = max(x - half[i], 0.0) + min(x + half[i], 0.0)
        f += o * o
    return 0.5 * f


@njit(cache=True)
def segment_box(p, q, R, center, half):
    """s of the point of p + s(q − p) closest to the box (rotation R (3, 3), center, half extents).

    The squared distance to the box is convex and piecewise quadratic in s, with breakpoints
    where the segment crosses a slab face; it is minimised exactly on each piece.
    """
    u = tmatvec(R, p - center)
    v = tmatvec(R, q - p)
    cuts = np.empty(8)
    cuts[0] = 0.0
    cuts[1] = 1.0
    k = 2
    for i in range(3):
        if v[i] != 0.0:
            for sign in (-1.0, 1.0):
                s = (sign * half[i] - u[i]) / v[i]
                if 0.0 < s < 1.0:
                    cuts[k] = s
                    k += 1
    cuts = np.sort(cuts[:k])
    best_s = 0.0
    best_f = np.inf
    for j in range(k - 1):
        a, b = cuts[j], cuts[j + 1]
        mid = 0.5 * (a + b)
        num = 0.0
        den = 0.0
        for i in range(3):  # the excess is linear on the piece: o_i = (u_i ∓ h_i) + s v_i
            x = u[i] + mid * v[i]
            if x > half[i]:
                num += (u[i] - half[i]) * v[i]
                den += v[i] * v[i]
            elif x < -half[i]:
                num += (u[i] + half[i]) * v[i]
                den += v[i] * v[i]
        # den = 0: the excess is constant on the piece; a tiny den (a segment of 1e-9 m) still has its
        # exact minimiser, clamped to the piece (a huge or infinite -num/den lands on an end)
        s = mid if den == 0.0 else min(max(-num / den, a), b)
        f = _box_excess(u, v, half, s)
        if j == 0 or f < best_f - 1e-15 * max(1.0, best_f):
            best_f = f
            best_s = s
    return best_s


@njit(cache=True)
def segment_plane(p, q, normal, offset):
    """s of the lowest point of p + s(q − p) above the plane normalᵀx = offset (0.5 when parallel)."""
    ha = dot(normal, p) - offset
    hb = dot(normal, q) - offset
    if abs(ha - hb) <= 1e-12 * max(1.0, abs(ha)):
        return 0.5
    return 0.0 if ha < hb else 1.0
