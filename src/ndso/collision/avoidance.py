r"""Acceleration-level avoidance: one row of Ax ≤ b per close pair, a second-order barrier on its distance.

For a pair at distance d [m] with d̈ = J_d θ̈ + J̇_d θ̇, the barrier

    d̈ + k₁ ḋ + k₂ (d − d_safe) ≥ 0

keeps e = d − d_safe above the solution of ë + k₁ė + k₂e = 0 from the same start (comparison
lemma); with k₁ = 2ω, k₂ = ω² (critically damped) that solution never crosses zero while
ė + ωe ≥ 0 when the pair enters the influence distance, i.e. while the pair approaches slower
than ω (d_influence − d_safe). With x = θ̈ the barrier is the row

    −J_d x ≤ J̇_d θ̇ + k₁ ḋ + k₂ (d − d_safe).

Defaults (:class:`AvoidanceSettings`): ω = 10 1/s (k₁ = 20 1/s, k₂ = 100 1/s²), d_safe = 0.05 m,
influence 0.3 m, so approach speeds up to 2.5 m/s are caught; docs/collision.md explains them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._validate import finite_array, non_negative, positive
from ..exceptions import ConfigError, ShapeError
from ..robot import MultiArm
from ..scheme import QP
from .model import CollisionModel
from .rows import BarrierParams, barrier_rows, collision_scratch

__all__ = ["AvoidanceSettings", "AvoidanceRows", "avoidance_rows", "with_rows", "MARGIN_NAME"]

#: How messages name the margin.
MARGIN_NAME = "collision margin d_safe [m]"


@dataclass(frozen=True)
class AvoidanceSettings:
    """Margin d_safe [m] ≥ 0, influence distance [m] > d_safe, barrier gains k₁ [1/s], k₂ [1/s²] > 0."""

    margin: float = 0.05
    influence: float = 0.3
    k1: float = 20.0
    k2: float = 100.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", non_negative(MARGIN_NAME, self.margin))
        object.__setattr__(self, "influence", positive("collision influence distance [m]", self.influence))
        for name in ("k1", "k2"):
            object.__setattr__(self, name, positive(f"barrier gain {name}", getattr(self, name)))
        if self.influence <= self.margin:
            raise ConfigError(f"collision influence distance ({self.influence} m) must exceed the margin "
                              f"d_safe ({self.margin} m): rows must appear before the margin is reached")  # fmt: skip


@dataclass(frozen=True)
class AvoidanceRows:
    """The barrier rows at one state: A (P, N), b (P,), labels, and per row its pair's index, d [m], ḋ [m/s]."""

    A: np.ndarray
    b: np.ndarray
    labels: tuple[str, ...]
    pairs: np.ndarray
    d: np.ndarray
    d_dot: np.ndarray

    @property
    def n_rows(self) -> int:
        """P, the number of rows (close pairs)."""
        return int(self.b.shape[0])


def avoidance_rows(
    system: MultiArm, model: CollisionModel, q: object, dq: object, settings: AvoidanceSettings | None = None
) -> AvoidanceRows:
    """The rows −J_d x ≤ J̇_dθ̇ + k₁ḋ + k₂(d − d_safe) of the pairs of ``model`` within the influence distance.

    ``system`` must be the model's; q [rad], dq [rad/s] stacked (N,).
    """
    s = AvoidanceSettings() if settings is None else settings
    if model.system is not system:
        raise ConfigError("the collision model was built for another system; build it with CollisionModel(system, ...)")
    n = system.n_joints
    qv = finite_array("q", q, (n,))
    dqv = finite_array("dq", dq, (n,))
    scratch = collision_scratch(model)
    q_pairs = len(model.pairs)
    A, b, idx = np.empty((q_pairs, n)), np.empty(q_pairs), np.empty(q_pairs, np.int64)
    params = BarrierParams(s.margin, s.influence, s.k1, s.k2)
    p = barrier_rows(system.chains, model.geometry, params, qv, dqv, scratch, A, b, idx)
    idx = idx[:p]
    names = model.pair_names
    return AvoidanceRows(A[:p], b[:p], tuple(names[k] for k in idx), idx, scratch.terms.d[idx], scratch.terms.dd[idx])


def with_rows(qp: QP, rows: AvoidanceRows) -> QP:
    """``qp`` with the avoidance rows appended to its inequalities."""
    if rows.A.shape[1] != qp.n_vars:
        raise ShapeError(f"avoidance rows have {rows.A.shape[1]} columns, the QP has {qp.n_vars} variables")
    return replace(qp, A=np.vstack([qp.A, rows.A]), b=np.concatenate([qp.b, rows.b]), labels=qp.labels + rows.labels)
