"""Collision avoidance: link capsules, static obstacles, distances with their derivatives, barrier rows.

robot state (θ, θ̇) → chain points (:mod:`.points`) → pairs kept by the broad phase
(:mod:`.broadphase`) → distance d, J_d, J̇_dθ̇ (:mod:`.distance`, :mod:`.closest`) → rows
of Ax ≤ b for the QP (:mod:`.avoidance`). docs/collision.md has the maths.
"""

from .distance import LinkPoints, PairTerms
from .geometry import Box, CapsuleObstacle, LinkCapsule, Obstacle, Plane, Sphere
from .model import DEFAULT_LINK_RADIUS, CollisionModel, chain_links

__all__ = [
    "Box",
    "CapsuleObstacle",
    "CollisionModel",
    "DEFAULT_LINK_RADIUS",
    "LinkCapsule",
    "LinkPoints",
    "Obstacle",
    "PairTerms",
    "Plane",
    "Sphere",
    "chain_links",
]
