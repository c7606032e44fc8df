"""Link capsules from a URDF's ``<collision>`` elements: one bounding capsule along each link.

The capsule of link j+1 of an arm (the body joint j+1 moves: the joint's child link and every
link fixed to it, by fixed or held joints) keeps the segment of :func:`ndso.collision.chain_links`
— from the origin of joint j+1 to the origin of joint j+2 (or the end-effector) — and takes the
smallest radius that holds every collision shape of the body: r = max over the shape's points
of their distance to that segment [m]. Both ends are fixed in the body, so r does not depend on
θ; it is computed once, at θ = 0 (held joints at their held values). The distance to a segment
is convex, so its maximum over a convex shape is at an extreme point:

* ``<sphere radius="ρ">``: dist(centre) + ρ;
* ``<box size="x y z">``: the largest of its 8 corners;
* ``<cylinder radius="ρ" length="l">`` (along z): the largest vertex of two regular 64-gons
  circumscribing its end circles (radius ρ/cos(π/64)), which hold the cylinder: r is at most
  ρ·(1/cos(π/64) − 1) ≈ 1.2e-3·ρ larger than the exact bound;
* a capsule (radius ρ, length l along z; :func:`segment_bound` only: the URDF format has no
  capsule, and its parser refuses the tag): max over its two end centres + ρ.

A ``<mesh>`` is refused (one line: give the link's capsule in the file instead); links with no
collision element get no capsule; the base link (before the first moving joint) does not move
and gets none. A shape far from the segment makes a fat capsule: the bound is safe, not tight.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Collection, Sequence

import numpy as np

from ..exceptions import ConfigError
from ..robot import MultiArm
from ..robot.chain import transform_from_xyz_rpy
from ..robot.urdf import UrdfArm, _motion, _origin, _path_joints, load_urdf
from .geometry import LinkCapsule
from .points import point_index

__all__ = ["urdf_link_capsules", "collision_shapes", "segment_bound", "CYLINDER_SIDES"]

#: sides of the polygons that bound a cylinder's end circles
CYLINDER_SIDES = 64


def _floats(text: str | None, n: int, what: str) -> np.ndarray:
    try:
        v = np.array([float(x) for x in (text or "").split()], dtype=float)
    except ValueError:
        v = np.zeros(0)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{what}: expected {n} finite numbers, got {text!r}")
    return v


def collision_shapes(path: str | os.PathLike, links: Collection[str] | None = None
                     ) -> dict[str, list[tuple[str, np.ndarray, dict[str, float]]]]:  # fmt: skip
    """Per link name, its collision shapes: (kind, 4×4 pose in the link frame, sizes [m]).

    Kinds: sphere {radius}, cylinder {radius, length}, box {x, y, z} (full sizes); a mesh or any
    other geometry raises ConfigError naming the link. ``links``: read only these (the others,
    a base or a table with a mesh for instance, are not looked at); None: every link.
    """
    p = os.fspath(path)
    root = ET.parse(p).getroot()
    out: dict[str, list] = {}
    for link in root.iter("link"):
        name = link.get("name", "")
        if links is not None and name not in links:
            continue
        for col in link.findall("collision"):
            where = f"{os.path.basename(p)}: link {name!r} collision"
            o = col.find("origin")
            xyz = _floats(o.get("xyz", "0 0 0"), 3, f"{where} origin xyz") if o is not None else np.zeros(3)
            rpy = _floats(o.get("rpy", "0 0 0"), 3, f"{where} origin rpy") if o is not None else np.zeros(3)
            geom = col.find("geometry")
            shape = None if geom is None or len(geom) == 0 else geom[0]
            if shape is None:
                raise ConfigError(f"{where}: no geometry")
            kind = shape.tag
            sizes: dict[str, float]
            if kind == "sphere":
                sizes = {"radius": float(_floats(shape.get("radius"), 1, f"{where} sphere radius")[0])}
            elif kind == "cylinder":
                sizes = {k: float(_floats(shape.get(k), 1, f"{where} {kind} {k}")[0]) for k in ("radius", "length")}
            elif kind == "box":
                sizes = dict(zip("xyz", (float(v) for v in _floats(shape.get("size"), 3, f"{where} box size")),
                                 strict=True))  # fmt: skip
            elif kind == "mesh":
                raise ConfigError(f"{where}: mesh geometry ({shape.get('filename')!r}) is not supported: give this "
                                  "link's capsule in collision.capsules, or use primitive shapes")  # fmt: skip
            else:
                raise ConfigError(f"{where}: unknown geometry <{kind}>; supported: sphere, cylinder, box")
            if any(v < 0.0 for v in sizes.values()):
                raise ConfigError(f"{where}: {kind} sizes must be >= 0 [m], got {sizes}")
            out.setdefault(name, []).append((kind, transform_from_xyz_rpy(list(xyz), list(rpy)), sizes))
    return out


def _dist(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances [m] of points (k, 3) to the segment a–b."""
    ab = b - a
    L2 = float(ab @ ab)
    t = np.zeros(len(points)) if L2 == 0.0 else np.clip((points - a) @ ab / L2, 0.0, 1.0)
    return np.linalg.norm(points - a - t[:, None] * ab, axis=1)


def segment_bound(kind: str, T: np.ndarray, sizes: dict[str, float], a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance [m] from the segment a–b of a point of the shape at pose T (module docstring)."""
    R, c = T[:3, :3], T[:3, 3]
    if kind == "sphere":
        return float(_dist(c[None], a, b)[0]) + sizes["radius"]
    if kind == "capsule":
        half = 0.5 * sizes["length"] * R[:, 2]
        return float(np.max(_dist(np.array([c - half, c + half]), a, b))) + sizes["radius"]
    if kind == "box":
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        local = 0.5 * corners * np.array([sizes["x"], sizes["y"], sizes["z"]])
        return float(np.max(_dist(c + local @ R.T, a, b)))
    # cylinder: circumscribed polygons of its end circles
    phi = 2.0 * np.pi * np.arange(CYLINDER_SIDES) / CYLINDER_SIDES
    rho = sizes["radius"] / np.cos(np.pi / CYLINDER_SIDES)
    ring = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.zeros_like(phi)], axis=1)
    h = 0.5 * sizes["length"]
    local = np.vstack([ring + [0.0, 0.0, -h], ring + [0.0, 0.0, h]])
    return float(np.max(_dist(c + local @ R.T, a, b)))


def _bodies(robot, arm: UrdfArm, joint_names: Sequence[str], where: str) -> dict[int, list[tuple[str, np.ndarray]]]:
    """Per body j (0-based: the one moving joint j moves), its links and their world poses at θ = 0."""
    hold = dict(arm.hold)
    T = transform_from_xyz_rpy(arm.xyz, arm.rpy)
    for j in _path_joints(robot, robot.get_root(), arm.base, where):
        T = T @ _origin(j) @ (np.eye(4) if j.type == "fixed" else _motion(j, hold.get(j.name, 0.0)))
    body, moving = -1, list(joint_names)
    out: dict[int, list] = {}
    poses = {arm.base: (T, -1)}
    for j in _path_joints(robot, arm.base, arm.tip, where):
        T = T @ _origin(j)
        if j.type != "fixed":
            if moving and j.name == moving[0]:
                moving.pop(0)
                body += 1
                T = T @ _motion(j, 0.0)
            else:  # held
                T = T @ _motion(j, hold.get(j.name, 0.0))
        poses[j.child] = (T, body)
    # links hanging off the chain by fixed joints belong to the body they hang from
    grow = True
    while grow:
        grow = False
        for j in robot.joints:
            if j.type == "fixed" and j.parent in poses and j.child not in poses:
                Tp, bp = poses[j.parent]
                poses[j.child] = (Tp @ _origin(j), bp)
                grow = True
    for link, (Tl, b) in poses.items():
        if b >= 0:
            out.setdefault(b, []).append((link, Tl))
    return out


def urdf_link_capsules(path: str | os.PathLike, system: MultiArm, arms: Sequence[UrdfArm]) -> list[LinkCapsule]:
    """The bounding capsule of every link of ``system`` (built from ``arms`` of the URDF at ``path``) with shapes.

    Names as :func:`ndso.collision.chain_links` (``"<arm>.link<j+1>"``). A body is the links its
    joint moves, with the links fixed to them; links below a movable joint off the chain (a
    gripper's fingers) are not in it: give their capsule in ``collision.capsules``. Raises
    ConfigError when the URDF has no collision element on any moving link of the arms, or a mesh
    on one of them (meshes elsewhere, on a base or a table, are not read).
    """
    robot = load_urdf(path)
    bodies = {spec.name: _bodies(robot, spec, system.arms[system.index(spec.name)].joints.joint_names,
                                 f"arm {spec.name!r}") for spec in arms}  # fmt: skip
    shapes = collision_shapes(path, {link for b in bodies.values() for ls in b.values() for link, _ in ls})
    out: list[LinkCapsule] = []
    for spec in arms:
        k = system.index(spec.name)
        chain = system.arms[k]
        n = chain.n_joints
        pts = chain.frame_origins(np.zeros(n))  # (n + 1, 3): joint origins, then the end-effector
        for j, links in sorted(bodies[spec.name].items()):
            bound = [segment_bound(kind, Tl @ Ts, sizes, pts[j], pts[j + 1])
                     for link, Tl in links for kind, Ts, sizes in shapes.get(link, ())]  # fmt: skip
            if bound:
                out.append(LinkCapsule(spec.name, f"{spec.name}.link{j + 1}", point_index(system.starts, k, j),
                                       point_index(system.starts, k, j + 1), max(bound)))  # fmt: skip
    if not out:
        names = ", ".join(a.name for a in arms)
        raise ConfigError(f"{os.path.basename(os.fspath(path))} has no <collision> element on a moving link of arms "
                          f"{names}: give collision.radius or collision.capsules instead")  # fmt: skip
    return out
