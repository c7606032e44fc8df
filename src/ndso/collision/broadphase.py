"""Which pairs are close: a bounding-sphere test, then the exact distance, against an influence distance.

A link capsule lies inside the sphere at its segment's midpoint with radius half its length
plus its own radius; an obstacle inside its :meth:`bounding_sphere` (a plane has none, it is
always measured). A pair whose spheres are farther apart than the influence distance cannot
be within it; the pairs left are measured exactly and kept when d ≤ influence.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .distance import LINK_LINK, PairTerms, pair_scratch, pair_terms, pair_terms_buffers
from .model import CollisionModel
from .points import link_points, link_points_buffers

__all__ = ["candidate_pairs", "measure", "close_pairs"]


@njit(cache=True)
def _link_sphere(geom, P, i):
    """Centre (3 scalars) [m] and radius [m] of link i's bounding sphere (scalars: no BLAS call, no allocation)."""
    a, b = geom.link_a[i], geom.link_b[i]
    dx, dy, dz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    r = 0.5 * np.sqrt(dx * dx + dy * dy + dz * dz) + geom.link_radius[i]
    return 0.5 * (P[a, 0] + P[b, 0]), 0.5 * (P[a, 1] + P[b, 1]), 0.5 * (P[a, 2] + P[b, 2]), r


@njit(cache=True)
def candidate_pairs(geom, P, obs_center, obs_radius, influence, keep):
    """Indices of the pairs whose bounding spheres are within ``influence`` [m], into ``keep``; return their count.

    P (K_p, 3): the chain points; obs_center (O, 3), obs_radius (O,) the obstacles' bounding
    spheres (radius inf: always kept).
    """
    count = 0
    for k in range(geom.pair_i.shape[0]):
        x1, y1, z1, r1 = _link_sphere(geom, P, geom.pair_i[k])
        j = geom.pair_j[k]
        if geom.pair_kind[k] == LINK_LINK:
            x2, y2, z2, r2 = _link_sphere(geom, P, j)
        else:
            x2, y2, z2, r2 = obs_center[j, 0], obs_center[j, 1], obs_center[j, 2], obs_radius[j]
        gx, gy, gz = x1 - x2, y1 - y2, z1 - z2
        if not np.isfinite(r2) or np.sqrt(gx * gx + gy * gy + gz * gz) - r1 - r2 <= influence:
            keep[count] = k
            count += 1
    return count


@njit(cache=True)
def _measure_rows(geom, pts, dq, rows, out):
    sc = pair_scratch(dq.shape[0])
    for r in range(rows.shape[0]):
        pair_terms(geom, pts, dq, rows[r], out, sc)  # pair rows[r] into row rows[r]


def measure(model: CollisionModel, q: np.ndarray, dq: np.ndarray) -> PairTerms:
    """d [m], J_d, ḋ [m/s] and J̇_dθ̇ [m/s²] of every pair of ``model`` at stacked (q [rad], dq [rad/s])."""
    sys = model.system
    pts = link_points_buffers(sys.n_joints, sys.n_arms)
    qv, dqv = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    link_points(sys.chains, qv, dqv, pts)
    out = pair_terms_buffers(len(model.pairs), sys.n_joints)
    _measure_rows(model.geometry, pts, dqv, np.arange(len(model.pairs)), out)
    return out


def close_pairs(model: CollisionModel, q: np.ndarray, dq: np.ndarray, influence: float) -> tuple[np.ndarray, PairTerms]:
    """(indices, terms) of the pairs with d ≤ ``influence`` [m]: broad phase, then exact distances.

    ``terms`` rows follow ``indices``.
    """
    sys = model.system
    qv, dqv = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    pts = link_points_buffers(sys.n_joints, sys.n_arms)
    link_points(sys.chains, qv, dqv, pts)
    spheres = [o.bounding_sphere() for o in model.obstacles]
    centers = np.array([c for c, _ in spheres], float).reshape(-1, 3)
    radii = np.array([r for _, r in spheres], float)
    keep = np.empty(len(model.pairs), np.int64)
    count = candidate_pairs(model.geometry, pts.P, centers, radii, float(influence), keep)
    rows = keep[:count]
    full = pair_terms_buffers(len(model.pairs), sys.n_joints)
    _measure_rows(model.geometry, pts, dqv, rows, full)
    near = rows[full.d[rows] <= influence]
    return near, PairTerms(full.d[near], full.Jd[near], full.dd[near], full.jdot[near])
