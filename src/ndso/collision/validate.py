"""Checks of a collision set-up that need the robot: one clear line each, as :class:`ndso.exceptions.ConfigError`.

The shapes check themselves (a negative radius, a zero half extent, a zero normal), and so do
:class:`ndso.collision.model.CollisionModel` (unknown or repeated names in pairs) and
:class:`ndso.collision.avoidance.AvoidanceSettings` (a negative margin); the functions here
re-export those rules for callers that validate input before building anything.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._validate import non_negative
from ..exceptions import ConfigError
from ..robot import MultiArm
from .avoidance import MARGIN_NAME
from .broadphase import measure
from .geometry import Box, CapsuleObstacle, Obstacle, Plane, Sphere, _radius
from .model import CollisionModel, check_pair_names

__all__ = ["check_radius", "check_margin", "check_pair_names", "point_clearance", "check_bases_clear",
           "check_initial_clearance"]  # fmt: skip


def check_radius(what: str, radius: object) -> float:
    """``radius`` [m] as a float; ConfigError naming ``what`` unless it is finite and ≥ 0."""
    return _radius(what, radius)


def check_margin(margin: object) -> float:
    """The collision margin d_safe [m] as a float; ConfigError unless it is finite and ≥ 0."""
    return non_negative(MARGIN_NAME, margin)


def point_clearance(obstacle: Obstacle, point: np.ndarray) -> float:
    """Signed distance [m] from ``point`` (3,) to ``obstacle``'s surface (negative inside; 0 on the surface)."""
    p = np.asarray(point, dtype=float)
    if isinstance(obstacle, Sphere):
        return float(np.linalg.norm(p - obstacle.center) - obstacle.radius)
    if isinstance(obstacle, CapsuleObstacle):
        e = obstacle.b - obstacle.a
        s = 0.0 if e @ e == 0 else float(np.clip((p - obstacle.a) @ e / (e @ e), 0.0, 1.0))
        return float(np.linalg.norm(p - obstacle.a - s * e) - obstacle.radius)
    if isinstance(obstacle, Box):
        u = obstacle.rotation.T @ (p - obstacle.center)
        excess = np.abs(u) - obstacle.half_extents
        outside = float(np.linalg.norm(np.maximum(excess, 0.0)))
        return outside if outside > 0.0 else float(np.max(excess))
    if isinstance(obstacle, Plane):
        return float(obstacle.normal @ p - obstacle.offset)
    raise ConfigError(f"unknown obstacle type {type(obstacle).__name__}; known: Sphere, CapsuleObstacle, Box, Plane")


def check_bases_clear(system: MultiArm, obstacles: Sequence[Obstacle]) -> None:
    """ConfigError if an obstacle encloses an arm's base (its first joint's origin): no motion could avoid it."""
    for arm in system.arms:
        base = arm.frame_origins(np.zeros(arm.n_joints))[0]
        for obs in obstacles:
            gap = point_clearance(obs, base)
            if gap < 0.0:
                where = np.round(base, 4).tolist()
                raise ConfigError(f"obstacle {obs.name!r} encloses the base of arm {arm.name!r} at {where} m "
                                  f"({-gap:.4g} m inside); move the obstacle or the arm")  # fmt: skip


def check_initial_clearance(model: CollisionModel, q0: object, margin: float) -> None:
    """ConfigError naming every pair nearer than ``margin`` [m] at θ(0) = ``q0``, closest first (all at
    once, so that one edit can exclude them or change the shapes)."""
    if not model.pairs:
        return
    q = np.asarray(q0, dtype=float)
    d = measure(model, q, np.zeros_like(q)).d
    inside = [int(k) for k in np.argsort(d, kind="stable") if d[k] < margin]
    if not inside:
        return
    k = inside[0]
    if len(inside) == 1:
        raise ConfigError(f"at θ(0) the pair {model.pair_names[k]!r} is {d[k]:.4g} m apart, inside the collision "
                          f"margin {margin} m; start the arms clear of it or exclude the pair")  # fmt: skip
    listed = ", ".join(f"{model.pair_names[j]!r} ({d[j]:.4g} m)" for j in inside)
    raise ConfigError(f"at θ(0) {len(inside)} pairs are inside the collision margin {margin} m: {listed}; start "
                      "the arms clear of them, exclude the pairs or make the shapes smaller")  # fmt: skip
