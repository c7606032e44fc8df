"""The barrier rows in one compiled call, for loops that stay in Numba (the network integration, a controller).

:func:`barrier_rows` runs the whole chain — chain points, broad phase, exact distances, rows
−J_d x ≤ J̇_dθ̇ + k₁ḋ + k₂(d − d_safe) — into caller-owned buffers sized for every pair, and
returns how many rows it wrote. :func:`ndso.collision.avoidance.avoidance_rows` is its Python
face.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .broadphase import candidate_pairs
from .distance import LinkPoints, PairScratch, PairTerms, pair_scratch, pair_terms
from .model import CollisionModel
from .points import link_points

__all__ = ["BarrierParams", "CollisionScratch", "collision_scratch", "barrier_rows", "put_row"]


class BarrierParams(NamedTuple):
    """d_safe [m], influence distance [m], k₁ [1/s], k₂ [1/s²] (:class:`ndso.collision.avoidance.AvoidanceSettings`)."""

    margin: float
    influence: float
    k1: float
    k2: float


class CollisionScratch(NamedTuple):
    """Caller-owned work of :func:`barrier_rows`: the chain points, every pair's terms, candidate indices,
    the obstacles' bounding spheres (O, 3) and (O,), the per-pair work."""

    pts: LinkPoints
    terms: PairTerms
    keep: np.ndarray
    obs_center: np.ndarray
    obs_radius: np.ndarray
    pair: PairScratch


def collision_scratch(model: CollisionModel) -> CollisionScratch:
    """A :class:`CollisionScratch` for ``model``."""
    sys = model.system
    n, k, q = sys.n_joints, sys.n_joints + sys.n_arms, len(model.pairs)
    spheres = [o.bounding_sphere() for o in model.obstacles]
    centers = np.array([c for c, _ in spheres], float).reshape(-1, 3)
    radii = np.array([r for _, r in spheres], float)
    pts = LinkPoints(np.empty((k, 3)), np.zeros((k, 3, n)), np.empty((k, 3)))
    terms = PairTerms(np.empty(q), np.empty((q, n)), np.empty(q), np.empty(q))
    return CollisionScratch(pts, terms, np.empty(q, np.int64), centers, radii, pair_scratch(n))


@njit(cache=True)
def barrier_rows(chains, geom, params, q, dq, scratch, A_out, b_out, pair_out):
    """Rows of the pairs within ``params.influence`` at (q [rad], dq [rad/s]) into A_out (Q, N), b_out, pair_out (Q,).

    Returns P, the number of rows written (rows P.. are left as they were); pair_out[r] is the
    pair of row r. ``scratch.terms`` holds d, J_d, ḋ, J̇_dθ̇ of the candidate pairs afterwards.
    """
    pts, terms = scratch.pts, scratch.terms
    link_points(chains, q, dq, pts)
    count = candidate_pairs(geom, pts.P, scratch.obs_center, scratch.obs_radius, params.influence, scratch.keep)
    rows = 0
    for c in range(count):
        k = scratch.keep[c]
        pair_terms(geom, pts, dq, k, terms, scratch.pair)
        rows = put_row(terms, k, params, rows, A_out, b_out, pair_out)
    return rows


@njit(cache=True, inline="always")
def put_row(terms, k, params, row, A_out, b_out, pair_out):
    """Pair k's barrier row −J_d x ≤ J̇_dθ̇ + k₁ḋ + k₂(d − d_safe) into row ``row`` of A_out, b_out when
    d ≤ the influence distance (``terms``: :class:`ndso.collision.distance.PairTerms`); the next free row."""
    if not terms.d[k] <= params.influence:  # far (or not a number): no row
        return row
    for j in range(A_out.shape[1]):
        A_out[row, j] = -terms.Jd[k, j]
    b_out[row] = terms.jdot[k] + params.k1 * terms.dd[k] + params.k2 * (terms.d[k] - params.margin)
    pair_out[row] = k
    return row + 1
