"""A collision model: the link capsules of a MultiArm, the static obstacles and the pairs to check.

Default pairs (``pairs=None``): every link of one arm with every link of another (arm–arm),
every link with every obstacle (arm–obstacle), and the links of one arm that are not
neighbours along the chain (self; neighbours share a joint and always touch).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..exceptions import ConfigError
from ..robot import MultiArm
from .distance import LINK_LINK, LINK_OBSTACLE, Geometry
from .geometry import OBS_DATA_WIDTH, LinkCapsule, Obstacle
from .points import point_index

__all__ = ["CollisionModel", "chain_links", "check_pair_names", "DEFAULT_LINK_RADIUS"]

#: Default capsule radius of a link [m]: the PA10's upper arm and forearm are about 0.1 m across.
DEFAULT_LINK_RADIUS = 0.05


def chain_links(system: MultiArm, radius: float = DEFAULT_LINK_RADIUS, radii: dict[str, float] | None = None,
                keep_zero_length: bool = False) -> list[LinkCapsule]:  # fmt: skip
    """One capsule per link of every arm: the segment from joint origin j to joint origin j+1 (or f).

    ``radius`` [m] for every link, ``radii`` by link name (``"<arm>.link<j>"``) for some.
    Links of zero length behind a revolute joint (coincident joint origins, common in DH
    tables such as the PA10's shoulder and wrist) are left out unless ``keep_zero_length``.
    """
    radii = dict(radii or {})
    out = []
    for k, arm in enumerate(system.arms):
        jm = arm.joints
        n = jm.n_joints
        for j in range(n):
            nxt = jm.pre[j + 1] if j + 1 < n else jm.tip
            if not keep_zero_length and jm.kind[j] == 0 and np.linalg.norm(nxt[:3, 3]) < 1e-12:
                continue
            name = f"{arm.name}.link{j + 1}"
            out.append(LinkCapsule(arm.name, name, point_index(system.starts, k, j),
                                   point_index(system.starts, k, j + 1), radii.pop(name, radius)))  # fmt: skip
    if radii:
        known = ", ".join(c.name for c in out)
        raise ConfigError(f"radii given for unknown links {sorted(radii)}; links: {known}")
    return out


def check_pair_names(names: Sequence[str], pairs: Sequence[tuple[str, str]]) -> None:
    """ConfigError for the first pair naming something not in ``names`` (the message lists them)."""
    known = set(names)
    for a, b in pairs:
        for name in (a, b):
            if name not in known:
                raise ConfigError(f"unknown link or obstacle {name!r} in pair ({a!r}, {b!r}); "
                                  f"known: {', '.join(names)}")  # fmt: skip


class CollisionModel:
    """Link capsules of ``system``, static ``obstacles`` and the pairs between them, compiled once.

    ``links``: the capsules (None: :func:`chain_links` with ``link_radius``); ``pairs``: names
    (link, link) or (link, obstacle) (None: the default pairs of the module docstring);
    ``exclude``: pairs of names to leave out of the default pairs. :attr:`geometry` is what the
    compiled kernels take; :attr:`pair_names` labels each pair ``"<a> / <b>"``.
    """

    def __init__(
        self,
        system: MultiArm,
        obstacles: Sequence[Obstacle] = (),
        links: Sequence[LinkCapsule] | None = None,
        pairs: Sequence[tuple[str, str]] | None = None,
        exclude: Sequence[tuple[str, str]] = (),
        link_radius: float = DEFAULT_LINK_RADIUS,
    ):
        self.system = system
        self.links: tuple[LinkCapsule, ...] = tuple(chain_links(system, link_radius) if links is None else links)
        self.obstacles: tuple[Obstacle, ...] = tuple(obstacles)
        self._check_names()
        n_points = system.n_joints + system.n_arms
        for c in self.links:
            if c.arm not in system.names:
                raise ConfigError(f"link capsule {c.name!r}: unknown arm {c.arm!r}; arms: {', '.join(system.names)}")
            k = system.index(c.arm)
            lo, hi = point_index(system.starts, k, 0), point_index(system.starts, k, system.arms[k].n_joints)
            if not (lo <= c.a <= hi and lo <= c.b <= hi):
                raise ConfigError(f"link capsule {c.name!r}: points {c.a}, {c.b} are not points of arm {c.arm!r} "
                                  f"({lo}..{hi} of {n_points})")  # fmt: skip
        self.pairs: tuple[tuple[str, str], ...] = self._pairs(pairs, exclude)
        self.geometry = self._compile()

    def _check_names(self) -> None:
        names = [c.name for c in self.links] + [o.name for o in self.obstacles]
        dup = sorted({v for v in names if names.count(v) > 1})
        if dup:
            raise ConfigError(f"link and obstacle names must be unique, repeated: {dup}")

    @property
    def link_names(self) -> tuple[str, ...]:
        """The names of the link capsules, in order."""
        return tuple(c.name for c in self.links)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """The names of the obstacles, in order."""
        return tuple(o.name for o in self.obstacles)

    @property
    def pair_names(self) -> tuple[str, ...]:
        """One label per pair, ``"<a> / <b>"``."""
        return tuple(f"{a} / {b}" for a, b in self.pairs)

    def _default_pairs(self) -> list[tuple[str, str]]:
        out = []
        links = self.links
        for i, a in enumerate(links):
            for j in range(i + 1, len(links)):
                b = links[j]
                if a.arm != b.arm:
                    out.append((a.name, b.name))
                elif len({a.a, a.b} & {b.a, b.b}) == 0 and not self._neighbours(a, b):
                    out.append((a.name, b.name))
            out += [(a.name, o.name) for o in self.obstacles]
        return out

    def _neighbours(self, a: LinkCapsule, b: LinkCapsule) -> bool:
        """Links of one arm with no other capsule between them along the chain."""
        same = sorted((c for c in self.links if c.arm == a.arm), key=lambda c: min(c.a, c.b))
        ia, ib = same.index(a), same.index(b)
        return abs(ia - ib) == 1

    def _pairs(self, pairs: Sequence[tuple[str, str]] | None, exclude: Sequence[tuple[str, str]]) -> tuple:
        links = set(self.link_names)
        check_pair_names(self.link_names + self.obstacle_names, list(pairs or ()) + list(exclude))
        for a, b in list(pairs or ()) + list(exclude):
            if a not in links and b not in links:
                raise ConfigError(f"pair ({a!r}, {b!r}) has no link: obstacles do not move, name at least one link")
            if a == b:
                raise ConfigError(f"pair ({a!r}, {b!r}) names the same link twice")
        chosen = self._default_pairs() if pairs is None else [(a, b) if a in links else (b, a) for a, b in pairs]
        drop = {frozenset(p) for p in exclude}
        return tuple(p for p in chosen if frozenset(p) not in drop)

    def _compile(self) -> Geometry:
        index = {c.name: i for i, c in enumerate(self.links)}
        obs_index = {o.name: i for i, o in enumerate(self.obstacles)}
        kinds = [LINK_LINK if b in index else LINK_OBSTACLE for _, b in self.pairs]
        js = [index[b] if b in index else obs_index[b] for _, b in self.pairs]
        obs_data = np.array([o.data() for o in self.obstacles]).reshape(-1, OBS_DATA_WIDTH)
        return Geometry(
            np.array([c.a for c in self.links], np.int64),
            np.array([c.b for c in self.links], np.int64),
            np.array([c.radius for c in self.links], float),
            np.array([o.kind for o in self.obstacles], np.int64),
            np.ascontiguousarray(obs_data, dtype=float),
            np.array(kinds, np.int64),
            np.array([index[a] for a, _ in self.pairs], np.int64),
            np.array(js, np.int64),
        )
