"""Serial chains read from URDF files, compiled to :class:`~ndso.robot.chain.JointModel`.

The file is parsed by ``urdf_parser_py`` (the ROS URDF parser, BSD); this module only picks
the joints between a base link and a tip link and folds their constant parts together:

* revolute, continuous and prismatic joints move, about or along any axis; fixed joints are
  multiplied into the neighbouring constant transforms; floating and planar joints, mimic joints
  on a chain and closed loops (a link that is the child of two joints) are not supported and
  raise a :class:`ConfigError`;
* an arm's end-effector is the tip link's origin, or ``tip_offset`` [m] in the tip link's frame;
* the world frame is the URDF's root link, placed by the arm's ``xyz``/``rpy``. Joints between
  the root and an arm's base link are held fixed (at 0 rad or m unless ``hold`` gives a value);
* several arms of one robot (the same placement) may share joints, such as a torso: every joint
  on more than one of their chains is held fixed (at 0 or its ``hold`` value) and belongs to no
  arm, so each arm stays a separate chain with a block-diagonal Jacobian. Arms with different
  placements are separate copies of the robot and share nothing.

Limits read from the file: ``lower``/``upper`` of revolute and prismatic joints (continuous
joints have none) and ``velocity`` (symmetric). A URDF has no acceleration limits: those come
from the experiment file, else ``DEFAULT_ACCELERATION_LIMIT``.

Why urdf_parser_py: the ROS project's own Python parser, BSD-licensed, pure Python (a 13 kB
source package; needs only PyYAML and lxml), and it reads the kinematic tree without loading
meshes. yourdfpy (MIT) and urchin (MIT) pull in trimesh and, for urchin, rendering packages;
Pinocchio is used by the tests only, as the oracle.
"""

from __future__ import annotations

import io
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from contextlib import redirect_stderr
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ConfigError
from ..limits import LIMIT_FIELDS
from .chain import PRISMATIC, REVOLUTE, JointModel, SerialChain, transform_from_xyz_rpy
from .multi_arm import MultiArm

__all__ = ["UrdfArm", "load_urdf", "urdf_arms", "urdf_chain", "DEFAULT_ACCELERATION_LIMIT"]

#: symmetric acceleration limit [rad/s² or m/s²] of URDF joints when the experiment file gives none
DEFAULT_ACCELERATION_LIMIT = 10.0

_MOVING = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}


@dataclass(frozen=True)
class UrdfArm:
    """Which chain of a URDF is an arm: base and tip link, end-effector offset, placement."""

    name: str
    base: str
    tip: str
    tip_offset: Sequence[float] = (0.0, 0.0, 0.0)
    xyz: Sequence[float] = (0.0, 0.0, 0.0)
    rpy: Sequence[float] = (0.0, 0.0, 0.0)
    hold: Mapping[str, float] = field(default_factory=dict)


def load_urdf(path: str | os.PathLike):
    """Parse a URDF file into ``urdf_parser_py.urdf.Robot``.

    Errors name the file and, where the XML parser gives it, the line.
    """
    from urdf_parser_py import urdf as up
    from urdf_parser_py.xml_reflection import core

    p = os.fspath(path)
    try:
        with open(p, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise ConfigError(f"cannot read URDF {p!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: the URDF is not a UTF-8 text file") from None
    try:
        ET.fromstring(text.encode("utf-8"))
    except ET.ParseError as exc:
        line, col = exc.position
        reason = str(exc).split(":", 1)[0]  # "mismatched tag", "no element found", … (its position follows)
        raise ConfigError(f"{p}:{line}: malformed URDF: {reason} (XML error at column {col + 1})") from None
    saved = core.on_error
    core.on_error = lambda message: None  # unknown tags (gazebo, transmission details) are not errors
    try:
        with redirect_stderr(io.StringIO()):
            robot = up.URDF.from_xml_string(text.encode("utf-8"))
    except Exception as exc:
        msg = " ".join(str(exc).split())
        raise ConfigError(f"{p}: invalid URDF ({msg[:300]})") from None
    finally:
        core.on_error = saved
    children: dict[str, str] = {}
    for j in robot.joints:
        if j.child in children:
            raise ConfigError(
                f"{p}: link {j.child!r} is the child of joints {children[j.child]!r} and {j.name!r}: "
                "closed kinematic loops are not supported"
            )
        children[j.child] = j.name
        for end in (j.parent, j.child):
            if end not in robot.link_map:
                raise ConfigError(f"{p}: joint {j.name!r} names link {end!r}, which the URDF does not define")
    return robot


def _origin(joint) -> np.ndarray:
    o = joint.origin
    if o is None:
        return np.eye(4)
    return transform_from_xyz_rpy(o.xyz or (0.0, 0.0, 0.0), o.rpy or (0.0, 0.0, 0.0))


def _axis(joint) -> np.ndarray:
    return np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)


def _motion(joint, value: float) -> np.ndarray:
    """The joint's own transform at position ``value`` (rad or m)."""
    u = _axis(joint)
    u = u / np.linalg.norm(u)
    T = np.eye(4)
    if _MOVING[joint.type] == PRISMATIC:
        T[:3, 3] = value * u
    else:
        K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
        T[:3, :3] = np.eye(3) + np.sin(value) * K + (1 - np.cos(value)) * (K @ K)
    return T


def _path_joints(robot, base: str, tip: str, where: str) -> list:
    """The URDF joints from ``base`` down to ``tip``, in order."""
    for role, link in (("base", base), ("tip", tip)):
        if link not in robot.link_map:
            raise ConfigError(f"{where}: {role} link {link!r} is not in the URDF")
    out = []
    link = tip
    while link != base:
        if link not in robot.parent_map:
            raise ConfigError(f"{where}: tip link {tip!r} is not below base link {base!r} in the URDF tree")
        jname, link = robot.parent_map[link]
        out.append(robot.joint_map[jname])
    return out[::-1]


def _check_joint(j, where: str) -> None:
    if j.type not in _MOVING and j.type != "fixed":
        raise ConfigError(f"{where}: joint {j.name!r} is {j.type}: only revolute, continuous, prismatic, fixed")
    if j.type in _MOVING and np.linalg.norm(_axis(j)) < 1e-12:
        raise ConfigError(f"{where}: joint {j.name!r} has a zero axis")


def _unheld(robot, name: str, reachable: set[str]) -> str:
    """Why ``name`` cannot be held: no such joint (the closest name), or not on an arm's chain."""
    import difflib

    if name not in robot.joint_map:
        close = difflib.get_close_matches(name, list(robot.joint_map), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"hold names joint {name!r}, which the URDF does not have{hint}"
    return (f"hold names joint {name!r}, which is on no arm's chain from the URDF's root to its tip "
            f"(fixed, or on another branch); joints it can hold: {', '.join(sorted(reachable)) or 'none'}")  # fmt: skip


def urdf_chain(
    robot,
    arm: UrdfArm,
    held: Sequence[str] = (),
    source: str = "",
    where: str = "",
) -> tuple[SerialChain, dict[str, np.ndarray]]:
    """One arm of a parsed URDF: its :class:`SerialChain` and the limits the URDF gives.

    ``held``: joint names held fixed (at ``arm.hold`` values, else 0). The limits are a dict
    with the keys of ``LIMIT_FIELDS`` except the accelerations, each (n,) with NaN where the URDF
    has no value.
    """
    where = where or f"arm {arm.name!r}"
    hold = dict(arm.hold)
    root = robot.get_root()
    T_base = transform_from_xyz_rpy(arm.xyz, arm.rpy)
    for j in _path_joints(robot, root, arm.base, where):
        _check_joint(j, where)
        T_base = T_base @ _origin(j)
        if j.type != "fixed":
            T_base = T_base @ _motion(j, hold.get(j.name, 0.0))
    origins, axes, kinds, names = [], [], [], []
    lim: dict[str, list[float]] = {k: [] for k in LIMIT_FIELDS[:4]}
    acc = np.eye(4)  # constant transform since the last moving joint
    for j in _path_joints(robot, arm.base, arm.tip, where):
        _check_joint(j, where)
        acc = acc @ _origin(j)
        if j.type == "fixed":
            continue
        if j.name in held or j.name in hold:
            acc = acc @ _motion(j, hold.get(j.name, 0.0))
            continue
        if j.mimic is not None:
            raise ConfigError(f"{where}: joint {j.name!r} mimics {j.mimic.joint!r}: mimic joints are not supported")
        origins.append(acc)
        axes.append(_axis(j))
        kinds.append(_MOVING[j.type])
        names.append(j.name)
        acc = np.eye(4)
        L = j.limit
        has_range = j.type != "continuous" and L is not None and L.lower is not None and L.upper is not None
        has_range = has_range and L.lower != L.upper  # 0 and 0: URDF's defaults, no range given; crossed: refused
        lim["angle_lower"].append(L.lower if has_range else np.nan)
        lim["angle_upper"].append(L.upper if has_range else np.nan)
        v = L.velocity if L is not None and L.velocity is not None and L.velocity > 0 else np.nan
        lim["velocity_lower"].append(-v)
        lim["velocity_upper"].append(v)
    if not origins:
        raise ConfigError(f"{where}: no moving joint between {arm.base!r} and {arm.tip!r}")
    tip = acc.copy()
    tip[:3, 3] = acc[:3, :3] @ np.asarray(arm.tip_offset, dtype=float) + acc[:3, 3]
    src = source or f"URDF {robot.name!r}"
    model = JointModel.from_joints(origins, axes, kinds, tip, names, f"{src}, {arm.base} -> {arm.tip}")
    return SerialChain(model, T_base, arm.name), {k: np.array(v, dtype=float) for k, v in lim.items()}


def urdf_arms(
    path: str | os.PathLike, arms: Sequence[UrdfArm], where: Mapping[str, str] | None = None,
    hold_where: str = "hold",
) -> tuple[MultiArm, dict[str, dict[str, np.ndarray]]]:  # fmt: skip
    """Arms of one URDF as a :class:`MultiArm`, and the limits the URDF gives for each arm.

    ``where`` maps an arm name to the place to name in its errors (file:line of the experiment),
    ``hold_where`` the place of the arms' ``hold`` (a joint it names must be a moving joint on
    some arm's chain from the URDF's root to its tip). Joints on the chains of two or more arms
    with the same placement are held fixed (see the module docstring).
    """
    robot = load_urdf(path)
    where = dict(where or {})
    joints_of = {}
    reachable: set[str] = set()  # the moving joints from the root to some arm's tip: what hold can name
    for a in arms:
        w = where.get(a.name, f"arm {a.name!r}")
        joints_of[a.name] = {j.name for j in _path_joints(robot, a.base, a.tip, w) if j.type != "fixed"}
        reachable |= {j.name for j in _path_joints(robot, robot.get_root(), a.tip, w) if j.type != "fixed"}
    for name in sorted({n for a in arms for n in a.hold}):
        if name not in reachable:
            raise ConfigError(f"{hold_where}: {_unheld(robot, name, reachable)}")
    held: dict[str, set[str]] = {a.name: set() for a in arms}
    for i, a in enumerate(arms):
        for b in arms[i + 1 :]:
            if tuple(a.xyz) == tuple(b.xyz) and tuple(a.rpy) == tuple(b.rpy):
                shared = joints_of[a.name] & joints_of[b.name]
                held[a.name] |= shared
                held[b.name] |= shared
    out, limits = [], {}
    for a in arms:
        src = os.path.basename(os.fspath(path))
        chain, lim = urdf_chain(robot, a, sorted(held[a.name]), src, where.get(a.name, ""))
        out.append(chain)
        limits[a.name] = lim
    return MultiArm(out), limits
