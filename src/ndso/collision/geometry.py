"""The shapes: link capsules and static obstacles (sphere, capsule, box, plane), positions in [m].

Each obstacle validates itself at construction (one clear line naming the bad value) and
compiles to one row of :class:`ndso.collision.distance.Geometry` (``kind``, ``data()``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import finite_array
from ..exceptions import ConfigError
from .distance import BOX, CAPSULE, PLANE, SPHERE

__all__ = ["LinkCapsule", "Sphere", "CapsuleObstacle", "Box", "Plane", "Obstacle", "OBS_DATA_WIDTH"]

#: Width of an obstacle's row of compiled data.
OBS_DATA_WIDTH = 15


def _radius(what: str, value: object) -> float:
    try:
        r = float(value)  # type: ignore[arg-type]  # any input: what float() refuses is caught below
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{what}: radius must be a number >= 0 [m], got {value!r}") from exc
    if not np.isfinite(r) or r < 0.0:
        raise ConfigError(f"{what}: radius must be a finite number >= 0 [m], got {r}")
    return r


@dataclass(frozen=True)
class LinkCapsule:
    """A link as a capsule: the segment between chain points ``a`` and ``b`` of arm ``arm`` and a radius [m].

    Points are numbered per arm: j = 0..n−1 the origin of joint j+1's frame, n the
    end-effector (:mod:`ndso.collision.points`). ``name`` is how pairs refer to the link
    (``"<arm>.link<j+1>"`` for the segment from point j to point j+1, the body joint j+1 moves).
    """

    arm: str
    name: str
    a: int
    b: int
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _radius(f"link capsule {self.name!r}", self.radius))
        if int(self.a) < 0 or int(self.b) < 0 or int(self.a) == int(self.b):
            raise ConfigError(f"link capsule {self.name!r}: points must be two different indices >= 0, "
                              f"got {self.a}, {self.b}")  # fmt: skip


@dataclass(frozen=True)
class Sphere:
    """A static sphere: ``center`` (3,) [m], ``radius`` [m] >= 0."""

    center: np.ndarray
    radius: float
    name: str = "sphere"
    kind: int = field(default=SPHERE, init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", finite_array(f"obstacle {self.name!r} center", self.center, (3,)))
        object.__setattr__(self, "radius", _radius(f"obstacle {self.name!r}", self.radius))

    def data(self) -> np.ndarray:
        """The compiled row [center, radius, 0…]."""
        out = np.zeros(OBS_DATA_WIDTH)
        out[:3], out[3] = self.center, self.radius
        return out

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(center, radius) of a sphere holding the obstacle."""
        return self.center, self.radius


@dataclass(frozen=True)
class CapsuleObstacle:
    """A static capsule: the segment ``a``–``b`` (3,) [m] and ``radius`` [m] >= 0 (a post, a bar)."""

    a: np.ndarray
    b: np.ndarray
    radius: float
    name: str = "capsule"
    kind: int = field(default=CAPSULE, init=False, repr=False)

    def __post_init__(self) -> None:
        for end in ("a", "b"):
            object.__setattr__(self, end, finite_array(f"obstacle {self.name!r} end {end}", getattr(self, end), (3,)))
        object.__setattr__(self, "radius", _radius(f"obstacle {self.name!r}", self.radius))

    def data(self) -> np.ndarray:
        """The compiled row [a, b, radius, 0…]."""
        out = np.zeros(OBS_DATA_WIDTH)
        out[:3], out[3:6], out[6] = self.a, self.b, self.radius
        return out

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(center, radius) of a sphere holding the obstacle."""
        return 0.5 * (self.a + self.b), 0.5 * float(np.linalg.norm(self.b - self.a)) + self.radius


@dataclass(frozen=True)
class Box:
    """A static box: ``center`` (3,) [m], ``half_extents`` (3,) [m] > 0, ``rotation`` (3, 3) box-to-world."""

    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    name: str = "box"
    kind: int = field(default=BOX, init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", finite_array(f"obstacle {self.name!r} center", self.center, (3,)))
        half = finite_array(f"obstacle {self.name!r} half_extents", self.half_extents, (3,))
        if np.any(half <= 0.0):
            raise ConfigError(f"obstacle {self.name!r}: half_extents must be > 0 [m], got {half.tolist()}")
        object.__setattr__(self, "half_extents", half)
        R = finite_array(f"obstacle {self.name!r} rotation", self.rotation, (3, 3))
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ConfigError(f"obstacle {self.name!r}: rotation must be a proper rotation matrix (RᵀR = I, det +1)")
        object.__setattr__(self, "rotation", R)

    def data(self) -> np.ndarray:
        """The compiled row [R row-major, center, half extents]."""
        return np.concatenate([self.rotation.ravel(), self.center, self.half_extents])

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(center, radius) of a sphere holding the obstacle."""
        return self.center, float(np.linalg.norm(self.half_extents))


@dataclass(frozen=True)
class Plane:
    """A static plane, the boundary of the free half-space normalᵀx ≥ offset (a table top: normal (0, 0, 1)).

    ``normal`` (3,) is normalised here (offset scaled with it); distances to a plane are signed,
    negative below it.
    """

    normal: np.ndarray
    offset: float
    name: str = "plane"
    kind: int = field(default=PLANE, init=False, repr=False)

    def __post_init__(self) -> None:
        nrm = finite_array(f"obstacle {self.name!r} normal", self.normal, (3,))
        length = float(np.linalg.norm(nrm))
        if length < 1e-12:
            raise ConfigError(f"obstacle {self.name!r}: normal must be a non-zero vector, got {nrm.tolist()}")
        off = finite_array(f"obstacle {self.name!r} offset", self.offset, ())
        object.__setattr__(self, "normal", nrm / length)
        object.__setattr__(self, "offset", float(off) / length)

    def data(self) -> np.ndarray:
        """The compiled row [normal, offset, 0…]."""
        out = np.zeros(OBS_DATA_WIDTH)
        out[:3], out[3] = self.normal, self.offset
        return out

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """A plane has none: (zeros, inf), so the broad phase always measures it."""
        return np.zeros(3), float("inf")


Obstacle = Sphere | CapsuleObstacle | Box | Plane
