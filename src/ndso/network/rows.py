"""Avoidance rows Ax ≤ b inside the coupled robot + network integration: one fixed slot per pair.

The network's state is u = [x; η; μ] with one multiplier μ_k per *pair* of the collision model
(P = number of pairs, fixed for the run), so a pair keeps its multiplier as it comes and goes.
Each step :func:`fill_rows` writes the barrier rows of the pairs within the influence distance
(:func:`ndso.collision.rows.barrier_rows`, at the state the QP is built at) into their slots,
scaled by ``scale`` (the same constraint: sA x ≤ sb); a slot whose pair is farther is
*inactive*: a zero row with b = :data:`INACTIVE_B`, whose projection clamps μ_k to 0 (the
explicit field lets μ_k decay as e^{−γt}; an implicit step sets it to 0). docs/equations.md,
"Avoidance rows in the network", explains the choice of ``scale``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..collision.distance import LINK_LINK, Geometry
from ..collision.monitor import Collision
from ..collision.rows import BarrierParams, CollisionScratch, barrier_rows, collision_scratch
from .field import InequalityTerms

__all__ = [
    "NetworkRows",
    "network_rows",
    "fill_rows",
    "rows_into_lvi",
    "row_blocks",
    "INACTIVE_B",
    "ROW_SCALE",
    "ETA_BOUND",
]

#: b of an inactive slot: far beyond any barrier bound, so μ − (b − Ax) < 0 and P_[0,ϖ] gives μ = 0.
INACTIVE_B = 1e10

#: Factor s of the rows in the network, sA x ≤ sb: the same constraint; 1 (measured: larger s
#: stiffens the step and did not keep the margin, docs/equations.md, "Avoidance rows in the network").
ROW_SCALE = 1.0

#: Bound ϖ_η on the task multipliers |η| of a coupled run with avoidance rows (μ keeps ϖ = 1e10):
#: the LVI then always has a solution — the task becomes an exact ℓ1 penalty of weight ϖ_η, the
#: rows stay hard — so where the rows and the task cannot both be met the rows win, as with the
#: exact solver. Above the |η| of the feasible QPs met (≤ 363 on the crossing arms), low enough
#: that η reaches it within the margin's tolerance (docs/equations.md, "Avoidance rows in the network").
ETA_BOUND = 1e3


class NetworkRows(NamedTuple):
    """The avoidance rows of a network run, as the compiled kernels read them.

    ``geom``, ``params``, ``scratch``: the collision model, barrier gains and
    :func:`ndso.collision.rows.barrier_rows`'s work; ``ineq``: the slots' rows A (P, N),
    b (P,) and (explicit integration) the multipliers μ with their field
    (:class:`ndso.network.field.InequalityTerms`); ``A_tmp`` (P, N), ``b_tmp``, ``pair_tmp``
    (P,): barrier_rows' compact output; ``scale``: s; ``eta_max``: the bound ϖ_η of |η|
    (:data:`ETA_BOUND`); ``active`` (1,): slots active at the
    last :func:`fill_rows`; ``max_active`` (1,): the most seen in the run.
    """

    geom: Geometry
    params: BarrierParams
    scratch: CollisionScratch
    ineq: InequalityTerms
    A_tmp: np.ndarray
    b_tmp: np.ndarray
    pair_tmp: np.ndarray
    scale: float
    eta_max: float
    active: np.ndarray
    max_active: np.ndarray


def network_rows(collision: Collision, scale: float = ROW_SCALE, eta_max: float = ETA_BOUND) -> NetworkRows:
    """A :class:`NetworkRows` for ``collision`` (avoiding), every slot inactive and μ = 0; |η| ≤ ``eta_max``."""
    model = collision.model
    s = collision.settings
    n, p = model.system.n_joints, len(model.pairs)
    b = np.full(p, INACTIVE_B)
    ineq = InequalityTerms(np.zeros((p, n)), b, np.zeros(p), np.zeros(p), np.zeros(p))
    return NetworkRows(model.geometry, BarrierParams(s.margin, s.influence, s.k1, s.k2), collision_scratch(model),
                       ineq, np.zeros((p, n)), np.zeros(p), np.zeros(p, np.int64), float(scale), float(eta_max),
                       np.zeros(1, np.int64), np.zeros(1, np.int64))  # fmt: skip


# _nrt=True stated: the link points it reads allocate, and the implicit steps that call it are compiled
# without reference counting (ndso.network.implicit._implicit_steps), which a callee would otherwise inherit
@njit(cache=True, _nrt=True)
def fill_rows(chains, rows, q, dq):
    """The slots' rows at (q [rad], dq [rad/s]) into ``rows.ineq`` (A, b); return how many are active.

    Slot k holds s·(the barrier row of pair k) when pair k is within the influence distance,
    else the inactive row (0, :data:`INACTIVE_B`).
    """
    A, b = rows.ineq.A, rows.ineq.b
    p_all = b.shape[0]
    n = q.shape[0]
    for k in range(p_all):
        for j in range(n):
            A[k, j] = 0.0
        b[k] = INACTIVE_B
    p = barrier_rows(chains, rows.geom, rows.params, q, dq, rows.scratch, rows.A_tmp, rows.b_tmp, rows.pair_tmp)
    s = rows.scale
    for r in range(p):
        k = rows.pair_tmp[r]
        for j in range(n):
            A[k, j] = s * rows.A_tmp[r, j]
        b[k] = s * rows.b_tmp[r]
    rows.active[0] = p
    rows.max_active[0] = max(rows.max_active[0], p)
    return p


@njit(cache=True)
def rows_into_lvi(rows, n, m, varpi, lvi):
    """The slots' rows into the LVI (59) of u = [x; η; μ]: M's blocks Aᵀ, −A, q's b, Ω's [0, ϖ]; |η| ≤ ϖ_η.

    ``n``, ``m``: N and M (the slots are entries n + m .. of u); ``lvi``:
    :class:`ndso.network.implicit.LVIData` sized N + M + P.
    """
    A, b = rows.ineq.A, rows.ineq.b
    M, qv, ulo, uhi = lvi
    eta_max = min(varpi, rows.eta_max)
    for r in range(n, n + m):
        ulo[r] = -eta_max
        uhi[r] = eta_max
    for k in range(b.shape[0]):
        r = n + m + k
        for j in range(n):
            M[j, r] = A[k, j]
            M[r, j] = -A[k, j]
        qv[r] = b[k]
        ulo[r] = 0.0
        uhi[r] = varpi


def _slot_joints(collision: Collision) -> list[set[int]]:
    """Per slot (pair), the joints of the arms its row can touch."""
    model = collision.model
    sys = model.system
    arm_of = {c.name: sys.index(c.arm) for c in model.links}
    geom = model.geometry
    out = []
    for k, (a, b) in enumerate(model.pairs):
        arms = {arm_of[a]}
        if int(geom.pair_kind[k]) == LINK_LINK:
            arms.add(arm_of[b])
        out.append({j for arm in arms for j in range(int(sys.starts[arm]), int(sys.starts[arm + 1]))})
    return out


def row_blocks(blocks: tuple[np.ndarray, ...], n: int, m: int, collision: Collision) -> tuple[np.ndarray, ...]:
    """The implicit step's blocks of u = [x; η; μ]: ``blocks`` (of [x; η]) with each slot joined to its arms.

    Blocks holding the arms of an arm–arm pair are merged (the pair's row couples them); a
    slot of a self or arm–obstacle pair joins its arm's block. Same layout as
    :func:`ndso.network.integrate.network_blocks`: (bidx, bstart, wlo, whi).
    """
    bidx, bstart, wlo, whi = blocks
    groups = [list(bidx[bstart[g] : bstart[g + 1]]) for g in range(len(bstart) - 1)]
    group_of = {int(i): g for g, members in enumerate(groups) for i in members}
    parent = list(range(len(groups)))

    def root(g: int) -> int:
        while parent[g] != g:
            g = parent[g]
        return g

    slots: list[list[int]] = [[] for _ in groups]
    for k, joints in enumerate(_slot_joints(collision)):
        gs = sorted({root(group_of[j]) for j in joints})
        for g in gs[1:]:
            parent[g] = gs[0]
        slots[gs[0]].append(n + m + k)
    merged: dict[int, list[int]] = {}
    for g in range(len(groups)):
        merged.setdefault(root(g), []).extend(groups[g])
    for g in range(len(groups)):
        merged[root(g)].extend(slots[g])
    idx = [np.array(sorted(v), np.int64) for _, v in sorted(merged.items())]
    new_bidx = np.concatenate(idx).astype(np.int64)
    new_bstart = np.cumsum([0] + [len(i) for i in idx]).astype(np.int64)
    return new_bidx, new_bstart, wlo, whi
