"""Turn a validated experiment document into a Task, scheme settings, solver and options."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from importlib import resources

import numpy as np

from .._validate import file_name
from ..collision import (
    DEFAULT_LINK_RADIUS,
    AvoidanceSettings,
    Box,
    CapsuleObstacle,
    Collision,
    CollisionModel,
    LinkCapsule,
    Plane,
    Sphere,
    chain_links,
    check_bases_clear,
    check_initial_clearance,
    check_margin,
    check_radius,
)
from ..collision.points import point_index
from ..collision.urdf_capsules import urdf_link_capsules
from ..disturbance import Disturbances, plant_with_errors
from ..estimation import FilterSettings
from ..exceptions import ConfigError, LimitError, NDSOError
from ..limits import JERK_FIELD, LIMIT_FIELDS, JointLimits
from ..network.integrate import NetworkIntegration, check_euler_step
from ..paths import (
    MirroredPath,
    OrientationPath,
    Path,
    RepeatedPath,
    ScaledPath,
    SlerpOrientation,
    WaypointPath,
    circle,
    number_47,
    pentagram,
)
from ..result import SimulationResult
from ..robot import (
    PRISMATIC,
    ROBOTS,
    DHTable,
    MultiArm,
    SerialChain,
    dual_arm,
    load_dh,
    paper_initial_state,
    paper_limits,
    transform_from_xyz_rpy,
)
from ..robot.urdf import DEFAULT_ACCELERATION_LIMIT, UrdfArm, urdf_arms
from ..scheme import SchemeSettings
from ..simulation import Progress, SimulationOptions, simulate
from ..simulation.options import check_record_dt
from ..solvers import get_solver
from ..solvers.lvi_pdnn import LVIPDNNSolver
from ..solvers.registry import check_solver_options, is_continuous, refuse_disturbed_continuous, solver_option_names
from ..task import Task
from ..timegrid import check_budget
from .loader import load_yaml
from .schema import validate_experiment

__all__ = [
    "Experiment", "build_experiment", "load_experiment", "shipped_ids", "shipped_path", "reach_bound",
    "check_before_running", "REACH_SAMPLES",
]  # fmt: skip

#: Instants per path at which the pre-run reach check samples r_d(t) (uniform over [0, T]).
REACH_SAMPLES = 2001

#: keys of `simulation:` that are options of the network solvers (LVIPDNNSolver)
NETWORK_KEYS = tuple(f.name for f in fields(NetworkIntegration))


@dataclass
class Experiment:
    """A runnable experiment: the validated document and the objects built from it."""

    spec: dict
    task: Task
    settings: SchemeSettings
    solver: str
    solver_options: dict = field(default_factory=dict)
    options: SimulationOptions = field(default_factory=SimulationOptions)
    disturbances: Disturbances | None = None
    plant: MultiArm | None = None
    estimator: FilterSettings | None = None
    collision: Collision | None = None

    @property
    def id(self) -> str:
        """The experiment's id (its folder name in the results)."""
        return self.spec["id"]

    def run(self, progress: Progress | None = None) -> SimulationResult:
        """Simulate the experiment; the result's config records the experiment file."""
        res = simulate(self.task, self.settings, self.solver, self.options, progress, self.disturbances, self.plant,
                       self.estimator, self.collision, **self.solver_options)  # fmt: skip
        res.config["experiment"] = {k: v for k, v in self.spec.items() if not k.startswith("_")}
        return res


def _where(spec: dict, key: str) -> str:
    """``file:line`` of a dotted key (``limits.A.angle_lower``), else of its nearest recorded parent (else line 1)."""
    lines = spec.get("_lines", {})
    parts = key.split(".")
    line = next((lines[k] for k in (".".join(parts[:i]) for i in range(len(parts), 0, -1)) if k in lines), 1)
    return f"{spec.get('_file', '<experiment>')}:{line}"


def _build_robot(spec: dict) -> tuple[MultiArm, dict | None]:
    """The arms, and for a URDF robot the limits its file gives (per arm, NaN where none)."""
    robot = spec["robot"]
    if isinstance(robot, str):
        if robot not in ROBOTS:
            raise ConfigError(f"{_where(spec, 'robot')}: unknown robot {robot!r}; available: {', '.join(ROBOTS)}")
        return dual_arm(robot, **spec.get("layout", {})), None
    if "layout" in spec:
        raise ConfigError(f"{_where(spec, 'layout')}: layout applies to robot: pa10 only; place arms by robot.arms")
    arms = robot["arms"]
    if robot["form"] == "urdf":
        base_dir = os.path.dirname(os.path.abspath(spec.get("_file", ".")))
        path = os.path.join(base_dir, robot["urdf"])
        if not os.path.isfile(path):
            raise ConfigError(f"{_where(spec, 'robot.urdf')}: no URDF file {robot['urdf']!r} (looked in {base_dir})")
        return urdf_arms(path, _urdf_specs(robot), {a: _where(spec, f"robot.arms.{a}") for a in arms},
                         _where(spec, "robot.hold") if "hold" in robot else "robot.hold")  # fmt: skip
    if robot["form"] == "preset":
        try:
            dh = load_dh(robot["preset"])[0]
        except ConfigError as exc:
            raise ConfigError(f"{_where(spec, 'robot.preset')}: {exc}") from None
    else:
        dh = DHTable.from_rows(robot["dh"], source=f"{spec.get('_file', '<experiment>')} robot.dh")
    chains = [
        SerialChain(dh, transform_from_xyz_rpy(v.get("xyz", (0.0, 0.0, 0.0)), v.get("rpy", (0.0, 0.0, 0.0))), a)
        for a, v in arms.items()
    ]
    return MultiArm(chains), None


def _urdf_specs(robot: dict) -> list[UrdfArm]:
    """The arms of a ``robot: {urdf: ...}`` section."""
    hold = robot.get("hold", {})
    return [
        UrdfArm(a, v["base"], v["tip"], v.get("tip_offset", (0.0, 0.0, 0.0)), v.get("xyz", (0.0, 0.0, 0.0)),
                v.get("rpy", (0.0, 0.0, 0.0)), hold)
        for a, v in robot["arms"].items()
    ]  # fmt: skip


def _urdf_path(spec: dict) -> str:
    return os.path.join(os.path.dirname(os.path.abspath(spec.get("_file", "."))), spec["robot"]["urdf"])


def _arm_limits(spec: dict, chain: SerialChain, urdf: dict | None) -> JointLimits:
    """The file's limits of the arm, completed from its URDF (accelerations: robot.acceleration_limit)."""
    arm, n = chain.name, chain.n_joints
    given = spec["limits"].get(arm, {})
    own = f"limits.{arm}" if arm in spec["limits"] or urdf is None else "robot.urdf"  # the limits' source
    where = _where(spec, own)
    if urdf is None:
        if arm not in spec["limits"]:
            raise ConfigError(f"{_where(spec, 'limits')}: limits has no entry for arm {arm!r}")
        d = given
    else:
        acc = spec["robot"].get("acceleration_limit", DEFAULT_ACCELERATION_LIMIT)
        d = {**urdf, "acceleration_lower": np.full(n, -acc), "acceleration_upper": np.full(n, acc), **given}
    for k in LIMIT_FIELDS:
        v = np.asarray(d[k], dtype=float)
        if v.shape != (n,):
            raise ConfigError(f"{where}: limits.{arm}.{k} must give {n} values, one per joint of the arm")
        bad = np.flatnonzero(np.isnan(v))
        if bad.size:
            joint = chain.joints.joint_names[int(bad[0])]
            raise ConfigError(
                f"{where}: arm {arm!r} joint {int(bad[0]) + 1} ({joint}) has no {k} in the URDF; give limits.{arm}.{k}"
            )
    if JERK_FIELD in given and len(given[JERK_FIELD]) != n:
        raise ConfigError(f"{where}: limits.{arm}.{JERK_FIELD} must give {n} values, one per joint of the arm")
    try:
        return JointLimits.from_dict({k: d[k] for k in LIMIT_FIELDS + ((JERK_FIELD,) if JERK_FIELD in given else ())},
                                     name=arm)  # fmt: skip
    except LimitError as exc:  # crossed or mis-signed: the line of the level's bound the file gives
        level = exc.level or ""
        key = next((f"limits.{arm}.{level}_{s}" for s in ("lower", "upper") if f"{level}_{s}" in given), None)
        came = ""
        if key is None and urdf is not None and level in ("angle", "velocity"):  # both bounds from the URDF
            key = "robot.urdf"
            came = f" (read from the URDF: correct its <limit>, or give limits.{arm}.{level}_lower and _upper)"
        elif key is None and urdf is not None and "acceleration_limit" in spec["robot"]:
            key = "robot.acceleration_limit"
        raise _located_limit_error(exc, f"{_where(spec, key or own)}: {exc}{came}") from None


def _located_limit_error(exc: LimitError, message: str) -> LimitError:
    """``exc`` with ``message`` (its place in the file prefixed), keeping the fields a caller acts on."""
    return LimitError(message, arm=exc.arm, joint=exc.joint, level=exc.level, value=exc.value, lower=exc.lower,
                      upper=exc.upper)  # fmt: skip


def _build_path(spec: dict, arm: str, start: np.ndarray, built: dict[str, Path | None]) -> Path:
    path = _build_base_path(spec, arm, start, built)
    p = spec["paths"][arm]
    if "repeat" in p or "settle" in p:  # a derived path (mirror_of, scaled_from) inherits its base's cycles
        return RepeatedPath(path, p.get("repeat", 1), p.get("settle", 0.0))
    return path


def _build_base_path(spec: dict, arm: str, start: np.ndarray, built: dict[str, Path | None]) -> Path:
    p = spec["paths"][arm]
    axes = {k: p[k] for k in ("u_axis", "v_axis") if k in p}
    try:  # a path's own refusal (stroke durations, axes, ...) at the line of paths.<arm>
        if "shape" in p:
            dur = p.get("duration", 2.0 if p["shape"] == "number47" else 4.0)
            if p["shape"] == "pentagram":
                return pentagram(start, **({"radius": p["radius"]} if "radius" in p else {}), duration=dur, **axes)
            if p["shape"] == "number47":
                return number_47(start, **({"height": p["height"]} if "height" in p else {}), duration=dur, **axes)
            return circle(start, p.get("radius", 0.1), dur, **axes)
        if "waypoints" in p:
            pts = start + np.asarray(p["waypoints"], dtype=float)
            return WaypointPath(pts, p.get("duration"), p.get("durations"), p.get("close", False))
    except ConfigError as exc:
        raise ConfigError(f"{_where(spec, f'paths.{arm}')}: {exc}") from None
    ref = p.get("mirror_of", p.get("scaled_from"))
    base = built.get(ref)
    if base is None:
        key = "mirror_of" if "mirror_of" in p else "scaled_from"
        raise ConfigError(
            f"{_where(spec, f'paths.{arm}.{key}')}: paths.{arm} refers to arm {ref!r}, which has no path of its own; "
            f"arms with paths: {', '.join(built) or 'none'}"
        )
    if "mirror_of" in p:
        return MirroredPath(base, start, p.get("axis", 0))
    return ScaledPath(base, p.get("scale", [1.0, 1.0, 1.0]), start)


def _build_orientation(spec: dict, arm: str, system: MultiArm, q: np.ndarray, path: Path | None
                       ) -> OrientationPath | None:  # fmt: skip
    """paths.<arm>.orientation: None (hold the initial orientation) or a slerp through waypoint turns.

    Waypoint i is roll-pitch-yaw [rad] of the turn from the initial orientation R0, in the
    world frame: R_i = R(rpy_i) R0 (so the first is [0, 0, 0]). Refused at the file's line, as
    :class:`ndso.task.Task` would: a start other than R0, a last orientation other than the
    first, a last time after the end of the arm's position ``path``.
    """
    o = spec["paths"][arm].get("orientation", "hold")
    if o == "hold":
        return None
    k = system.index(arm)
    R0 = system.arms[k].frame(q[system.arm_slice(k)])[:3, :3]
    rots = [transform_from_xyz_rpy([0.0, 0.0, 0.0], r)[:3, :3] @ R0 for r in o["waypoints"]]
    try:
        turns = SlerpOrientation(o["times"], rots)
        turns.check_starts_at(R0, arm=arm)
        turns.check_closed(arm=arm)
        if path is not None:
            turns.check_fits(path.duration, arm)
        return turns
    except ConfigError as exc:
        raise ConfigError(f"{_where(spec, f'paths.{arm}')}: paths.{arm}.orientation: {exc}") from None


def _named_or_given(spec: dict, key: str, shipped, per_arm) -> dict:
    """A shipped table by name (``shipped(name)``) or the file's own per-arm values (``per_arm``)."""
    if isinstance(spec[key], str):
        try:
            return shipped(spec[key])
        except ConfigError as exc:
            raise ConfigError(f"{_where(spec, key)}: {exc}") from None
    return {a: per_arm(a, v) for a, v in spec[key].items()}


def build_experiment(spec: dict) -> Experiment:
    """Build an :class:`Experiment` from a document checked by ``validate_experiment``."""
    try:
        return _build(spec)
    except NDSOError as exc:
        msg = str(exc)
        if not msg.startswith(spec.get("_file", "\0")):
            msg = f"{spec.get('_file', '<experiment>')}: {msg}"
        if isinstance(exc, LimitError):  # its fields stay for a caller that acts on them
            raise _located_limit_error(exc, msg) from exc
        raise ConfigError(msg) from exc


#: the solver of an experiment file that names none: the paper's network
DEFAULT_SOLVER = "lvi-pdnn"


def _solver(spec: dict) -> tuple[str, dict]:
    """The solver's name and options; an option it does not take (a seed included) is refused."""
    solver_spec = dict(spec.get("solver", {}))
    solver = solver_spec.pop("name", DEFAULT_SOLVER)
    try:
        check_solver_options(solver, solver_spec)
        if "seed" in spec:
            if "seed" not in solver_option_names(solver):
                check_solver_options(solver, {"seed": spec["seed"]})
            solver_spec.setdefault("seed", spec["seed"])
    except ConfigError as exc:
        key = "seed" if "seed" in spec and "seed" not in solver_spec else "solver"
        raise ConfigError(f"{_where(spec, key)}: {exc}") from None
    return solver, solver_spec


def _build(spec: dict) -> Experiment:
    try:
        file_name("id", spec.get("id"))
    except ConfigError as exc:
        raise ConfigError(f"{_where(spec, 'id')}: {exc}") from None
    solver, solver_spec = _solver(spec)
    system, urdf_limits = _build_robot(spec)
    names = system.names
    keys = ("paths",) + tuple(k for k in ("initial_state", "limits") if isinstance(spec[k], dict))
    for key in keys:
        unknown = [a for a in spec[key] if a not in names]
        if unknown:
            raise ConfigError(
                f"{_where(spec, f'{key}.{unknown[0]}')}: {key} names arm {unknown[0]!r}, which the robot does not "
                f"define; arms: {', '.join(names)}"
            )
        missing = [a for a in names if a not in spec[key]]
        if missing and (key != "limits" or urdf_limits is None):
            raise ConfigError(f"{_where(spec, key)}: {key} must name each arm ({', '.join(names)}); missing {missing}")
    q0 = _named_or_given(spec, "initial_state", paper_initial_state, lambda a, v: np.asarray(v, dtype=float))
    if isinstance(spec["limits"], str):
        limits = _named_or_given(spec, "limits", paper_limits, None)
    else:
        limits = {
            a: _arm_limits(spec, arm, None if urdf_limits is None else urdf_limits[a])
            for a, arm in zip(names, system.arms, strict=True)
        }
    for key, table in (("initial_state", q0), ("limits", limits)):
        if isinstance(spec[key], str) and sorted(table) != sorted(names):
            raise ConfigError(
                f"{_where(spec, key)}: {key} {spec[key]!r} is for arms {', '.join(table)}; this robot has "
                f"{', '.join(names)}: give one entry per arm"
            )
    for a in names:
        n = system.arms[system.index(a)].n_joints
        if len(q0[a]) != n:
            hold = spec["robot"].get("hold") or {}
            why = f" (robot.hold holds {', '.join(hold)}: a held joint is not one of the arm's)" if hold else ""
            raise ConfigError(
                f"{_where(spec, 'initial_state')}: arm {a!r} has {n} joints, initial_state gives {len(q0[a])}{why}"
            )
    q = np.concatenate([q0[a] for a in names])
    for k, a in enumerate(names):
        try:
            limits[a].check_state(q[system.arm_slice(k)], prismatic=system.arms[k].joints.kind == PRISMATIC)
        except LimitError as exc:
            raise _located_limit_error(exc, f"{_where(spec, f'initial_state.{a}')}: {exc}") from None
    f0 = system.positions(q)
    built: dict[str, Path | None] = {}
    order = sorted(names, key=lambda a: "mirror_of" in spec["paths"][a] or "scaled_from" in spec["paths"][a])
    for a in order:
        k = system.index(a)
        ref = spec["paths"][a].get("relative_to")
        if ref is not None:
            if ref not in names or ref == a:
                what = "itself: it must name the other arm" if ref == a else f"arm {ref!r}"
                raise ConfigError(
                    f"{_where(spec, f'paths.{a}')}: paths.{a}.relative_to names {what}; arms: {', '.join(names)}"
                )
            built[a] = None
            continue
        built[a] = _build_path(spec, a, f0[3 * k : 3 * k + 3], built)
    axes = [spec["paths"][a].get("task", "relative" if "relative_to" in spec["paths"][a] else "position")
            for a in names]  # fmt: skip
    orientations = None
    if any(x != "position" for x in axes):
        relative = {a: spec["paths"][a]["relative_to"] for a in names if "relative_to" in spec["paths"][a]}
        try:
            system = system.with_tasks(axes, relative, q)
        except ConfigError as exc:
            raise ConfigError(f"{_where(spec, f'paths.{next(iter(relative), names[0])}')}: {exc}") from None
        orientations = {a: _build_orientation(spec, a, system, q, built[a]) for a in names}
    task = Task(system, built, limits, q0, orientations=orientations)
    settings = SchemeSettings(**spec.get("scheme", {}))
    simulation = dict(spec.get("simulation", {}))
    # how the network is integrated belongs to the network solvers; the file may say it under
    # `simulation:` (as the shipped experiments do); other solvers have no use for it
    network = {k: simulation.pop(k) for k in NETWORK_KEYS if k in simulation}
    if is_continuous(solver):
        for key, value in network.items():
            solver_spec.setdefault(key, value)
    _check_record_dt(spec, simulation, task, solver)  # before SimulationOptions: one message with every bound
    options = SimulationOptions(**simulation)
    check_before_running(task, options, spec, solver, solver_spec, settings)
    disturbances, plant = _real_loop(spec, task)
    estimator = None
    if "filter" in spec:
        f = spec["filter"]
        estimator = FilterSettings(f["noise_q"], f.get("noise_dq"), f["accel_noise"], f.get("warmup", 0.0))
    if (disturbances is not None and disturbances.active) or plant is not None or estimator is not None:
        key = next(k for k in ("disturbances", "plant", "filter") if k in spec)
        refuse_disturbed_continuous(solver, _where(spec, key))
    if task.stacked_limits.jerk is not None and settings.limits and is_continuous(solver):
        raise ConfigError(f"{_where(spec, 'limits')}: jerk bounds act on the sampled-data loop; solver "
                          f"{solver!r} is a continuous-time network: use dual-newton or exact, or remove the jerk "
                          "limits")  # fmt: skip
    collision = _collision(spec, task, solver) if "collision" in spec else None
    return Experiment(spec, task, settings, solver, solver_spec, options, disturbances, plant, estimator, collision)


def _check_record_dt(spec: dict, simulation: dict, task: Task, solver: str) -> None:
    """simulation.record_dt at most MAX_RECORD_DT, the run's duration and, with a sampled-data solver, control_dt.

    Outcomes are judged on the recorded samples only; a sampled-data run then records (and judges)
    every QP it solved. A network has no control period (its steps are network_dt apart).
    """
    T = simulation.get("duration", task.duration)
    control_dt = None if is_continuous(solver) else simulation.get("control_dt", SimulationOptions.control_dt)
    try:
        check_record_dt(simulation.get("record_dt", SimulationOptions.record_dt), T, control_dt,
                        "simulation.record_dt")  # fmt: skip
    except ConfigError as exc:
        raise ConfigError(f"{_where(spec, 'simulation')}: {exc}") from None


def _collision(spec: dict, task: Task, solver: str) -> Collision:
    """The file's ``collision:`` (docs/collision.md, "Experiment files"); bad values refused with one line."""
    c = spec["collision"]
    where = _where(spec, "collision")
    system = task.system
    try:
        avoid = bool(c.get("avoid", True))
        margin = check_margin(c.get("margin", AvoidanceSettings.margin))
        settings = AvoidanceSettings(margin, c.get("influence", AvoidanceSettings.influence),
                                     c.get("k1", AvoidanceSettings.k1), c.get("k2", AvoidanceSettings.k2))  # fmt: skip
        radius = check_radius("collision.radius", c.get("radius", DEFAULT_LINK_RADIUS))
        if c.get("links") == "from_urdf":
            links = _urdf_links(spec, system)
        elif "capsules" in c:
            links = [_capsule(system, i, d) for i, d in enumerate(c["capsules"])]
        else:
            links = chain_links(system, radius, keep_zero_length=False)
        links = _with_radii(links, c.get("radii", {}), system.names)
        obstacles = [_obstacle(i, d) for i, d in enumerate(c.get("obstacles", ()))]
        check_bases_clear(system, obstacles)
        model = CollisionModel(system, obstacles, links, c.get("pairs"), c.get("exclude", ()))
        if avoid:
            check_initial_clearance(model, task.q0, margin)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if avoid and not get_solver(solver).supports_inequalities:
        raise ConfigError(f"{where}: collision avoidance needs a solver that honours inequality rows; solver "
                          f"{solver!r} does not: set solver: {{name: exact}} or lvi-pdnn (or collision.avoid: false "
                          "to only measure)")  # fmt: skip
    return Collision(model, settings, avoid)


def _urdf_links(spec: dict, system: MultiArm) -> list[LinkCapsule]:
    """``collision.links: from_urdf``: the bounding capsules of the robot's URDF collision shapes."""
    robot, c = spec["robot"], spec["collision"]
    if isinstance(robot, str) or robot.get("form") != "urdf":
        raise ConfigError("collision.links: from_urdf needs a robot read from a URDF (robot: {urdf: ...}); this "
                          "robot has none: remove it, or give collision.capsules")  # fmt: skip
    for key in ("radius", "capsules"):
        if key in c:
            raise ConfigError(f"collision.links: from_urdf takes the radii from the URDF: remove collision.{key} (use "
                              "collision.radii to change some)")  # fmt: skip
    return urdf_link_capsules(_urdf_path(spec), system, _urdf_specs(robot))


def _capsule(system: MultiArm, i: int, d: dict) -> LinkCapsule:
    what = f"collision.capsules[{i}]"
    if d["arm"] not in system.names:
        raise ConfigError(f"{what}: unknown arm {d['arm']!r}; arms: {', '.join(system.names)}")
    k = system.index(d["arm"])
    n = system.arms[k].n_joints
    for end in ("from", "to"):
        if not 0 <= d[end] <= n:
            raise ConfigError(f"{what}.{end}: point {d[end]} of arm {d['arm']!r}; its points are 0..{n} "
                              f"(joint origins 0..{n - 1}, {n} the end-effector)")  # fmt: skip
    r = check_radius(f"{what} ({d['name']!r})", d["radius"])
    return LinkCapsule(d["arm"], d["name"], point_index(system.starts, k, d["from"]),
                       point_index(system.starts, k, d["to"]), r)  # fmt: skip


def _with_radii(links: list[LinkCapsule], radii: dict, arms: tuple[str, ...]) -> list[LinkCapsule]:
    """The capsules with ``collision.radii`` applied: an arm's name sets all its links, a link's name that link."""
    names = {c.name for c in links}
    for key in radii:
        if key not in names and key not in arms:
            raise ConfigError(f"collision.radii names {key!r}, neither an arm nor a link; arms: {', '.join(arms)}; "
                              f"links: {', '.join(sorted(names))}")  # fmt: skip
    out = []
    for c in links:
        key = c.name if c.name in radii else c.arm if c.arm in radii else None
        if key is None:
            out.append(c)
        else:
            out.append(LinkCapsule(c.arm, c.name, c.a, c.b, check_radius(f"collision.radii.{key}", radii[key])))
    return out


def _obstacle(i: int, d: dict):
    name = d.get("name", f"obstacle{i + 1}")
    what = f"collision.obstacles[{i}] ({name!r})"
    kind = d["type"]
    if kind in ("sphere", "capsule"):
        check_radius(what, d["radius"])
    if kind == "sphere":
        return Sphere(d["center"], d["radius"], name)
    if kind == "capsule":
        return CapsuleObstacle(d["a"], d["b"], d["radius"], name)
    if kind == "box":
        R = transform_from_xyz_rpy([0.0, 0.0, 0.0], d.get("rpy", [0.0, 0.0, 0.0]))[:3, :3]
        return Box(d["center"], d["half_extents"], R, name)
    return Plane(d["normal"], d["offset"], name)


def _real_loop(spec: dict, task: Task) -> tuple[Disturbances | None, MultiArm | None]:
    """The file's ``disturbances:`` and ``plant:`` (see docs/real-loops.md), or None."""
    disturbances = None
    if "disturbances" in spec:
        d = dict(spec["disturbances"])
        for key in ("bias_q", "bias_dq"):
            if key in d and len(d[key]) != task.system.n_joints:
                raise ConfigError(
                    f"{_where(spec, 'disturbances')}: disturbances.{key} needs one value per joint of all arms "
                    f"({task.system.n_joints}), got {len(d[key])}"
                )
            if key in d:
                d[key] = tuple(d[key])
        disturbances = Disturbances(**d)
    plant = None
    if "plant" in spec:
        p = spec["plant"]
        scale = p.get("link_scale")
        n_arm = {arm.n_joints for arm in task.system.arms}
        if scale is not None and (len(n_arm) != 1 or len(scale) != n_arm.pop()):
            raise ConfigError(f"{_where(spec, 'plant')}: plant.link_scale needs one factor per joint of an arm")
        plant = plant_with_errors(
            task.system,
            None if scale is None else {i: f for i, f in enumerate(scale) if f != 1.0},
            p.get("joint_offset"),
            p.get("base_shift"),
        )
    return disturbances, plant


def reach_bound(chain, limits: JointLimits | None = None) -> tuple[np.ndarray, float]:
    """(shoulder position in the world [m], reach bound [m]) of one arm.

    The chain is base · pre_1 · M(q_1) · pre_2 ⋯ M(q_n) · tip (:class:`ndso.robot.JointModel`):
    a revolute motion M turns about the local z axis and moves no origin; each constant
    transform moves the next origin by exactly the length of its translation, whatever the
    angles; a prismatic motion moves it by |q_i + offset_i|, at most the larger end of its angle
    limits (unbounded without ``limits``). So the end-effector never lies farther than the sum
    of those lengths from the chain's first origin, the shoulder: for a standard-DH chain
    Σ √(a_i² + d_i²) (the PA10: 0.45 + 0.50 + 0.08 = 1.03 m). The bound ignores joint limits of
    revolute joints, so it is necessary, not sufficient: a path inside it may still be out of reach.
    """
    jm = chain.joints
    bound = float(sum(np.linalg.norm(jm.pre[i][:3, 3]) for i in range(1, jm.n_joints)))
    bound += float(np.linalg.norm(jm.tip[:3, 3]))
    for i in np.flatnonzero(jm.kind == PRISMATIC):
        if limits is None:
            return np.zeros(3), float("inf")
        lo, hi = limits.angle_lower[i] + jm.offset[i], limits.angle_upper[i] + jm.offset[i]
        bound += float(max(abs(lo), abs(hi)))
    T0 = np.asarray(chain.transform_base_to_world, dtype=float) @ jm.pre[0]
    return T0[:3, 3].copy(), bound


def check_before_running(task: Task, options: SimulationOptions, spec: dict | None = None,
                         solver: str = "lvi-pdnn", solver_options: dict | None = None,
                         settings: SchemeSettings | None = None) -> None:  # fmt: skip
    """Refuse, before simulating, what cannot give a meaningful run (raises :class:`ConfigError`).

    * a run beyond the budget of :mod:`ndso.timegrid`: more than ``MAX_SAMPLES`` recorded
      samples (or path nodes, or control instants) or more than ``MAX_STEPS`` integration steps
      (environment variables ``NDSO_MAX_SAMPLES``, ``NDSO_MAX_STEPS`` raise them), checked on
      the numbers alone, before anything is allocated;
    * explicit Euler (``network_integrator: euler``) with a network_dt that is unstable at the
      initial state (:func:`ndso.network.integrate.check_euler_step`; ``settings``: the scheme's,
      for its weight W);
    * a path point farther from its arm's shoulder than :func:`reach_bound` (sampled at
      :data:`REACH_SAMPLES` instants);
    * a simulated ``duration`` shorter than the paths' duration: the paths would not close, and
      the drift θ(T) − θ(0) of an unfinished path measures nothing. (A longer one is fine: the
      paths hold their end point and the arms come to rest.)
    """
    spec = spec or {}
    T = task.duration if options.duration is None else options.duration
    where = _where(spec, "simulation")
    if is_continuous(solver):
        given = {k: v for k, v in (solver_options or {}).items() if k in NETWORK_KEYS}
        grid = NetworkIntegration(**given)  # the solver's own defaults and checks
        check_budget(T, options.record_dt, grid.network_dt, f"{where}: the run")
        check_budget(T, grid.path_node_dt, grid.network_dt, f"{where}: the path table")
        network = get_solver(solver, **(solver_options or {}))
        if isinstance(network, LVIPDNNSolver):  # an unstable Euler step is refused here, not reported as diverged
            try:
                check_euler_step(task, settings or SchemeSettings(), network.gamma, network.integration)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
    else:
        check_budget(T, min(options.record_dt, options.control_dt), options.control_dt, f"{where}: the run")
    if T < task.duration - 1e-12:
        raise ConfigError(
            f"{_where(spec, 'simulation')}: simulation.duration {T:g} s is shorter than the paths' "
            f"duration {task.duration:g} s: the paths would not close and their drift would mean nothing; "
            f"set simulation.duration to at least {task.duration:g}"
        )
    for k, (arm, path) in enumerate(zip(task.system.arms, task.paths, strict=True)):
        if path is None:
            continue
        shoulder, reach = reach_bound(arm, task.limits[k])
        t = np.linspace(0.0, path.duration, REACH_SAMPLES)
        dist = np.linalg.norm(path.evaluate(t)[0] - shoulder, axis=1)
        i = int(np.argmax(dist))
        if dist[i] > reach + 1e-9:
            raise ConfigError(
                f"{_where(spec, 'paths')}: the path of arm {arm.name!r} is out of reach: at t = {t[i]:.3g} s it "
                f"lies {dist[i]:.3g} m from the shoulder, the arm reaches at most {reach:.3g} m "
                "(the sum of its links' lengths)"
            )


def shipped_ids() -> list[str]:
    """Ids of the experiments shipped with ndso (files in ``ndso/experiments``; hidden dot-files are not)."""
    files = resources.files("ndso.experiments")
    return sorted(f.name[:-5] for f in files.iterdir() if f.name.endswith(".yaml") and not f.name.startswith("."))


def shipped_path(exp_id: str) -> str:
    """The path of the shipped experiment file ``exp_id``."""
    if exp_id not in shipped_ids():
        raise ConfigError(f"unknown experiment {exp_id!r}; valid ids: {', '.join(shipped_ids())}")
    return str(resources.files("ndso.experiments").joinpath(f"{exp_id}.yaml"))


def load_experiment(id_or_file: str | os.PathLike) -> Experiment:
    """Load a shipped experiment by id, or a user's experiment file by path."""
    s = os.fspath(id_or_file)
    path = s if (os.path.sep in s or s.endswith((".yaml", ".yml")) or os.path.exists(s)) else shipped_path(s)
    if not os.path.exists(path):
        raise ConfigError(f"no experiment file {path!r}; shipped ids: {', '.join(shipped_ids())}")
    return build_experiment(validate_experiment(load_yaml(path)))
