"""Collision avoidance: link capsules, static obstacles, distances with their derivatives, barrier rows.

robot state (θ, θ̇) → chain points (:mod:`.points`) → pairs kept by the broad phase
(:mod:`.broadphase`) → distance d, J_d, J̇_dθ̇ (:mod:`.distance`, :mod:`.closest`) → rows
of Ax ≤ b for the QP (:mod:`.avoidance`; in one compiled call :mod:`.rows`); the compiled
controller step with the rows (:mod:`.controller`); set-up checks in
:mod:`.validate`; a run's set-up and distance record in :mod:`.monitor`.
docs/collision.md has the maths.
"""

from .avoidance import AvoidanceRows, AvoidanceSettings, avoidance_rows, with_rows
from .broadphase import close_pairs, measure
from .distance import LinkPoints, PairTerms
from .geometry import Box, CapsuleObstacle, LinkCapsule, Obstacle, Plane, Sphere
from .model import DEFAULT_LINK_RADIUS, CollisionModel, chain_links
from .monitor import Collision, CollisionRecord
from .validate import check_bases_clear, check_initial_clearance, check_margin, check_pair_names, check_radius

__all__ = [
    "AvoidanceRows",
    "AvoidanceSettings",
    "AvoidingController",
    "Box",
    "CapsuleObstacle",
    "Collision",
    "CollisionModel",
    "CollisionRecord",
    "DEFAULT_LINK_RADIUS",
    "LinkCapsule",
    "LinkPoints",
    "Obstacle",
    "PairTerms",
    "Plane",
    "Sphere",
    "avoidance_rows",
    "chain_links",
    "check_bases_clear",
    "check_initial_clearance",
    "check_margin",
    "check_pair_names",
    "check_radius",
    "close_pairs",
    "measure",
    "with_rows",
]


def __getattr__(name: str):
    """``AvoidingController`` on first use: it builds on :mod:`ndso.controller`, which needs the solvers,
    which take collision rows from this package — importing it eagerly would close that loop."""
    if name == "AvoidingController":
        from .controller import AvoidingController

        return AvoidingController
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
