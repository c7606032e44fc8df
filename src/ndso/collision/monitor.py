"""Collision avoidance in a simulation run: the rows at every control step and the distances on record.

:class:`Collision` is what :func:`ndso.simulation.simulate` takes (``collision=``): a
:class:`ndso.collision.model.CollisionModel`, its :class:`ndso.collision.avoidance.AvoidanceSettings`
and whether to avoid (add the barrier rows to every QP) or only to measure (``avoid=False``:
the distances are recorded, the QP is the paper's). :class:`CollisionLoop` is the per-run state
of the sampled-data loop: buffers sized for every pair, filled by the compiled
:func:`ndso.collision.rows.barrier_rows` each period, and the record — at each recorded
instant the smallest distance d [m] over all pairs at the true state, its pair, and the number
of rows the solver gave up (could not meet) since the previous record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ConfigError
from .avoidance import AvoidanceSettings
from .broadphase import measure
from .model import CollisionModel
from .rows import BarrierParams, barrier_rows, collision_scratch

__all__ = ["Collision", "CollisionLoop", "CollisionRecord", "measure_record", "DISTANCE_TOL"]

#: How far [m] a recorded distance may fall below the margin and still count as holding it: the
#: barrier holds at the sampling instants' linearisation (θ̈ held over a period), and the tests
#: at 1 ms periods stay within it (docs/collision.md).
DISTANCE_TOL = 1e-6


@dataclass(frozen=True)
class Collision:
    """The collision set-up of a run: ``model``, barrier ``settings``, and ``avoid`` (False: measure only)."""

    model: CollisionModel
    settings: AvoidanceSettings = field(default_factory=AvoidanceSettings)
    avoid: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.model, CollisionModel):
            raise ConfigError(f"collision model must be a CollisionModel, got {type(self.model).__name__}")
        if not isinstance(self.settings, AvoidanceSettings):
            raise ConfigError(f"collision settings must be AvoidanceSettings, got {type(self.settings).__name__}")

    @property
    def floor_m(self) -> float:
        """The distance [m] a run must stay above: the margin d_safe when avoiding, 0 (contact) when measuring."""
        return self.settings.margin if self.avoid else 0.0

    def to_dict(self) -> dict:
        """The set-up as JSON: settings, avoid, the link radii, the obstacles' names and kinds, the pairs."""
        s = self.settings
        return {
            "avoid": self.avoid, "margin_m": s.margin, "influence_m": s.influence, "k1": s.k1, "k2": s.k2,
            "links": {c.name: c.radius for c in self.model.links},
            "obstacles": [{"name": o.name, "type": type(o).__name__} for o in self.model.obstacles],
            "pairs": list(self.model.pair_names),
        }  # fmt: skip


@dataclass(frozen=True)
class CollisionRecord:
    """Per recorded instant: t [s], the smallest distance d [m], its pair's index, rows given up since the last."""

    t: np.ndarray
    distance: np.ndarray
    pair: np.ndarray
    given_up: np.ndarray
    pair_names: tuple[str, ...]
    margin: float
    floor: float

    def summary(self) -> dict:
        """{min_distance_m, margin_m, floor_m, pair, t, rows_given_up_instants, below_floor_instants}."""
        if len(self.t) == 0 or not self.pair_names:
            return {"min_distance_m": None, "margin_m": self.margin, "floor_m": self.floor, "pair": None, "t": None,
                    "rows_given_up_instants": 0, "below_floor_instants": 0}  # fmt: skip
        i = int(np.argmin(self.distance))
        return {
            "min_distance_m": float(self.distance[i]),
            "margin_m": self.margin,
            "floor_m": self.floor,
            "pair": self.pair_names[int(self.pair[i])],
            "t": float(self.t[i]),
            "rows_given_up_instants": int(np.count_nonzero(self.given_up)),
            "below_floor_instants": int(np.count_nonzero(self.distance < self.floor - DISTANCE_TOL)),
        }


class CollisionLoop:
    """The rows of each control period and the distance record of a sampled-data run (one per run)."""

    def __init__(self, setup: Collision, n_records: int):
        self.setup = setup
        model = setup.model
        s = setup.settings
        self.params = BarrierParams(s.margin, s.influence, s.k1, s.k2)
        q_pairs, n = len(model.pairs), model.system.n_joints
        self.scratch = collision_scratch(model)
        self.A, self.b, self.idx = np.zeros((q_pairs, n)), np.zeros(q_pairs), np.zeros(q_pairs, np.int64)
        self.names = model.pair_names
        self.t = np.zeros(n_records)
        self.distance = np.full(n_records, np.inf)
        self.pair = np.zeros(n_records, np.int64)
        self.given_up = np.zeros(n_records, np.int64)
        self._pending = 0  # rows given up since the last record

    def rows(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """(A, b, labels) of the barrier rows at (q [rad], dq [rad/s]); no rows when only measuring."""
        if not self.setup.avoid or not self.names:
            return self.A[:0], self.b[:0], ()
        p = barrier_rows(self.setup.model.system.chains, self.setup.model.geometry, self.params, q, dq,
                         self.scratch, self.A, self.b, self.idx)  # fmt: skip
        return self.A[:p], self.b[:p], tuple(self.names[k] for k in self.idx[:p])

    def given_up_rows(self, labels: tuple[str, ...], violations) -> int:
        """Count the rows among ``labels`` that a solution's ``violations`` name (the rows it could not meet)."""
        if not labels:
            return 0
        mine = set(labels)
        n = sum(1 for v in violations if v.constraint in mine)
        self._pending += n
        return n

    def record(self, i: int, t: float, q: np.ndarray) -> None:
        """Record instant i at time t [s]: the smallest distance over all pairs at the true state q [rad]."""
        self.t[i] = t
        self.given_up[i], self._pending = self._pending, 0
        if not self.names:
            return
        d = measure(self.setup.model, q, np.zeros_like(q)).d
        k = int(np.argmin(d))
        self.distance[i], self.pair[i] = d[k], k

    def result(self) -> CollisionRecord:
        """The record of the run."""
        s = self.setup
        return CollisionRecord(self.t, self.distance, self.pair, self.given_up, self.names, s.settings.margin,
                               s.floor_m)  # fmt: skip


def measure_record(setup: Collision, t: np.ndarray, q: np.ndarray) -> CollisionRecord:
    """The record of recorded states t [s] (k,), q [rad] (k, N) measured after the run (no rows were given)."""
    loop = CollisionLoop(setup, len(t))
    for i in range(len(t)):
        loop.record(i, float(t[i]), np.ascontiguousarray(q[i], dtype=float))
    return loop.result()
