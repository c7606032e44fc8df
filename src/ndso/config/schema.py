"""The experiment-file schema: every key, its type and range; errors name file, line and key."""

from __future__ import annotations

import math

from .._expr import number
from .._validate import file_name
from ..exceptions import ConfigError
from ..limits import JERK_FIELD, LIMIT_FIELDS
from .keys import (
    ARM_KEYS,
    CAPSULE_KEYS,
    COLLISION_KEYS,
    COLLISION_LINKS,
    DISTURBANCE_KEYS,
    FILTER_KEYS,
    OBSTACLE_TYPES,
    ORIENTATION_KEYS,
    PATH_FORMS,
    PATH_REPEAT_KEYS,
    PATH_SHAPES,
    PATH_TASK_KEYS,
    PLANT_KEYS,
    REQUIRED,
    ROBOT_KEYS,
    SCHEME_KEYS,
    SIMULATION_KEYS,
    SOLVER_KEYS,
    TASK_AXES,
    TOP_KEYS,
    URDF_ARM_KEYS,
)
from .loader import Located, located_error

__all__ = ["validate_experiment", "validate_sections", "SECTIONS", "TOP_KEYS", "PATH_SHAPES"]


def _keys(node: Located, allowed, what: str) -> dict[str, Located]:
    if not isinstance(node.value, dict):
        raise located_error(node, f"{what} must be a mapping of keys to values")
    for k, v in node.value.items():
        if k not in allowed:
            close = _closest(k, allowed)
            hint = f" (did you mean {close!r}?)" if close else ""
            raise located_error(v, f"unknown key {k!r} in {what}{hint}; valid: {', '.join(allowed)}")
    return node.value


def _closest(word: str, options) -> str | None:
    import difflib

    m = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return m[0] if m else None


def _scalar(node: Located, kind: str, what: str):
    v = node.value
    if kind == "bool":
        if not isinstance(v, bool):
            raise located_error(node, f"{what} must be true or false, got {v!r}")
        return v
    if kind == "str":
        if not isinstance(v, str) or not v:
            raise located_error(node, f"{what} must be a non-empty text, got {v!r}")
        return v
    if kind in ("posint", "nonnegint"):
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if kind == "posint" else 0):
            sign = "positive" if kind == "posint" else "non-negative"
            raise located_error(node, f"{what} must be a {sign} integer, got {v!r}")
        return v
    if kind == "axis":
        if v not in (0, 1, 2) or isinstance(v, bool):
            raise located_error(node, f"{what} must be 0 (x), 1 (y) or 2 (z), got {v!r}")
        return v
    if kind in ("pos", "nonneg", "num"):
        try:
            x = number(v, what)
        except ConfigError as exc:
            raise located_error(node, str(exc)) from None
        if not math.isfinite(x):
            raise located_error(node, f"{what} must be finite, got {v!r}")
        if kind == "pos" and x <= 0:
            raise located_error(node, f"{what} must be positive, got {x}")
        if kind == "nonneg" and x < 0:
            raise located_error(node, f"{what} must be zero or positive, got {x}")
        return x
    if kind in ("vec3", "posvec", "numvec"):
        if not isinstance(v, list) or (kind == "vec3" and len(v) != 3) or not v:
            want = "a list of 3 numbers" if kind == "vec3" else "a non-empty list of numbers"
            raise located_error(node, f"{what} must be {want}, got {node!r}")
        sub = "pos" if kind == "posvec" else "num"
        return [_scalar(e, sub, f"{what}[{i}]") for i, e in enumerate(v)]
    if kind == "points":
        if not isinstance(v, list) or len(v) < 2:
            raise located_error(node, f"{what} must be a list of at least 2 points [dx, dy, dz] in m")
        return [_scalar(e, "vec3", f"{what}[{i}]") for i, e in enumerate(v)]
    raise AssertionError(kind)  # pragma: no cover


def _typed_mapping(node: Located, spec: dict[str, str], what: str) -> dict:
    return {k: _scalar(v, spec[k], f"{what}.{k}") for k, v in _keys(node, spec, what).items()}


def _task(node: Located, what: str) -> str | list[str]:
    v = node.value
    if v in ("position", "pose"):
        return v
    if isinstance(v, list) and v and all(isinstance(e.value, str) and e.value in TASK_AXES for e in v):
        names = [e.value for e in v]
        if len(set(names)) == len(names):
            return names
    raise located_error(
        node,
        f"{what} must be position, pose or a list of distinct axes from {', '.join(TASK_AXES)}, got {node!r}",
    )


def _orientation(node: Located, what: str) -> str | dict:
    if node.value == "hold":
        return "hold"
    if not isinstance(node.value, dict):
        raise located_error(node, f"{what} must be hold or a mapping with waypoints and times")
    out = _typed_mapping(node, ORIENTATION_KEYS, what)
    miss = [k for k in ORIENTATION_KEYS if k not in out]
    if miss:
        raise located_error(node, f"{what} needs {' and '.join(miss)}")
    if len(out["times"]) != len(out["waypoints"]):
        raise located_error(node, f"{what}: {len(out['waypoints'])} waypoints but {len(out['times'])} times")
    return out


def _path(node: Located, arm: str) -> dict:
    what = f"paths.{arm}"
    if not isinstance(node.value, dict):
        raise located_error(node, f"{what} must be a mapping")
    extra = {k: node.value[k] for k in PATH_TASK_KEYS if k in node.value}
    node = Located({k: v for k, v in node.value.items() if k not in PATH_TASK_KEYS}, node.file, node.line)
    out = _path_form(node, arm, what)
    if "task" in extra:
        if "relative_to" in out:
            raise located_error(extra["task"], f"{what}: relative_to sets the task (the relative pose); drop task")
        out["task"] = _task(extra["task"], f"{what}.task")
    if "orientation" in extra:
        out["orientation"] = _orientation(extra["orientation"], f"{what}.orientation")
        if out.get("task", "position") == "position" or (
            isinstance(out.get("task"), list) and not set(out["task"]) & {"rx", "ry", "rz"}
        ):
            raise located_error(extra["orientation"], f"{what}.orientation needs a task with orientation axes "
                                "(task: pose, or a list with rx, ry, rz)")  # fmt: skip
    return out


def _path_form(node: Located, arm: str, what: str) -> dict:
    if not isinstance(node.value, dict):
        raise located_error(node, f"{what} must be a mapping")
    forms = [f for f in PATH_FORMS if f in node.value]
    if len(forms) != 1:
        raise located_error(node, f"{what} needs exactly one of {', '.join(PATH_FORMS)}, got {sorted(node.value)}")
    form = forms[0]
    if form == "shape":
        shape = _scalar(node.value["shape"], "str", f"{what}.shape")
        if shape not in PATH_SHAPES:
            raise located_error(
                node.value["shape"], f"unknown shape {shape!r} in {what}; valid: {', '.join(PATH_SHAPES)}"
            )
        spec = {"shape": "str", **PATH_SHAPES[shape], **PATH_REPEAT_KEYS}
        return _typed_mapping(node, spec, what)
    form_keys = PATH_FORMS[form]
    assert form_keys is not None  # only "shape" has no fixed keys, handled above
    allowed = {**form_keys, **PATH_REPEAT_KEYS} if form == "waypoints" else form_keys
    out = _typed_mapping(node, allowed, what)
    if form == "waypoints" and "duration" not in out and "durations" not in out:
        raise located_error(node, f"{what}: waypoints need a duration or one duration per stroke")
    return out


def _name_pairs(node: Located, what: str) -> list[tuple[str, str]]:
    if not isinstance(node.value, list):
        raise located_error(node, f"{what} must be a list of pairs [name, name] (links or obstacles)")
    out = []
    for i, e in enumerate(node.value):
        if not (isinstance(e.value, list) and len(e.value) == 2 and all(isinstance(x.value, str) for x in e.value)):
            raise located_error(e, f"{what}[{i}] must be a pair [name, name] of links or obstacles, got {e!r}")
        out.append((e.value[0].value, e.value[1].value))
    return out


def _collision(node: Located) -> dict:
    """``collision:`` checked for keys and types; the values' ranges are the collision package's checks."""
    top = _keys(node, COLLISION_KEYS, "collision")
    out: dict = {}
    if "avoid" in top:
        out["avoid"] = _scalar(top["avoid"], "bool", "collision.avoid")
    if "links" in top:
        out["links"] = _scalar(top["links"], "str", "collision.links")
        if out["links"] not in COLLISION_LINKS:
            raise located_error(top["links"], f"collision.links must be one of {', '.join(COLLISION_LINKS)}, "
                                f"got {out['links']!r}")  # fmt: skip
    for k in ("radius", "margin", "influence", "k1", "k2"):
        if k in top:
            out[k] = _scalar(top[k], "num", f"collision.{k}")
    if "radii" in top:
        r = top["radii"]
        if not isinstance(r.value, dict) or not r.value:
            raise located_error(r, "collision.radii must map arm or link names (L, L.link5) to radii [m]")
        out["radii"] = {k: _scalar(v, "num", f"collision.radii.{k}") for k, v in r.value.items()}
    for key, spec_of in (("capsules", None), ("obstacles", OBSTACLE_TYPES)):
        if key not in top:
            continue
        items = top[key]
        if not isinstance(items.value, list):
            raise located_error(items, f"collision.{key} must be a list of mappings")
        out[key] = []
        for i, e in enumerate(items.value):
            what = f"collision.{key}[{i}]"
            if spec_of is None:
                spec = CAPSULE_KEYS
            else:
                kind = e.value.get("type") if isinstance(e.value, dict) else None
                if kind is None or kind.value not in spec_of:
                    given = "" if kind is None else f", not {kind.plain()!r}"
                    raise located_error(kind or e, f"{what} needs type: one of {', '.join(spec_of)}{given}")
                spec = {"type": "str", "name": "str", **spec_of[kind.value]}
            d = _typed_mapping(e, spec, what)
            need = [k for k in spec if k not in d and k not in ("rpy", "name")]
            if need:
                raise located_error(e, f"{what} misses {', '.join(need)}")
            out[key].append(d)
    for k in ("pairs", "exclude"):
        if k in top:
            out[k] = _name_pairs(top[k], f"collision.{k}")
    return out


def _name(node: Located, what: str, value: object) -> str:
    """A name that becomes a file name (id, arm): one path component (see ``ndso._validate.file_name``)."""
    try:
        return file_name(what, value)
    except ConfigError as exc:
        raise located_error(node, str(exc)) from None


def _per_arm(node: Located, what: str, fn) -> dict:
    if not isinstance(node.value, dict) or not node.value:
        raise located_error(node, f"{what} must map arm names to values")
    return {_name(v, f"arm name in {what}", arm): fn(v, arm) for arm, v in node.value.items()}


def _robot(node: Located, lines: dict) -> str | dict:
    """``pa10`` (the paper's two arms L and R), or a mapping: one of ``preset`` (a shipped DH
    table), ``dh`` (rows [a, alpha, d, offset]) or ``urdf`` (a file, relative to the experiment
    file), and ``arms``, each arm's name mapped to its placement (and, for a URDF, links).
    """
    if isinstance(node.value, str):
        return _scalar(node, "str", "robot")
    top = _keys(node, ROBOT_KEYS, "robot")
    forms = [k for k in ("preset", "dh", "urdf") if k in top]
    if len(forms) != 1:
        raise located_error(node, f"robot needs exactly one of preset, dh, urdf, got {sorted(top)}")
    form = forms[0]
    if "arms" not in top:
        raise located_error(node, "robot needs arms: each arm's name and placement")
    for k, v in top.items():
        lines[f"robot.{k}"] = v.line
    out: dict = {"form": form}
    if form == "dh":
        rows = top["dh"]
        if not isinstance(rows.value, list) or not rows.value:
            raise located_error(rows, "robot.dh must be a list of rows [a, alpha, d, offset] (m, rad, m, rad)")
        out["dh"] = []
        for i, r in enumerate(rows.value):
            row = _scalar(r, "numvec", f"robot.dh[{i}]")
            if len(row) != 4:
                raise located_error(r, f"robot.dh[{i}] must be [a, alpha, d, offset], got {len(row)} numbers")
            out["dh"].append(row)
    else:
        out[form] = _scalar(top[form], "str", f"robot.{form}")
    if form != "urdf":
        for k in ("hold", "acceleration_limit"):
            if k in top:
                raise located_error(top[k], f"robot.{k} applies to a URDF robot only")
    if "acceleration_limit" in top:
        out["acceleration_limit"] = _scalar(top["acceleration_limit"], "pos", "robot.acceleration_limit")
    if "hold" in top:
        hold = top["hold"]
        if not isinstance(hold.value, dict):
            raise located_error(hold, "robot.hold must map joint names to fixed positions (rad or m)")
        out["hold"] = {j: _scalar(v, "num", f"robot.hold.{j}") for j, v in hold.value.items()}
    arms = top["arms"]
    if not isinstance(arms.value, dict) or not arms.value:
        raise located_error(arms, "robot.arms must map arm names to their placement")
    spec = URDF_ARM_KEYS if form == "urdf" else ARM_KEYS
    out["arms"] = {}
    for name, v in arms.value.items():
        _name(v, "arm name in robot.arms", name)
        lines[f"robot.arms.{name}"] = v.line
        what = f"robot.arms.{name}"
        if v.value is None:
            v = Located({}, v.file, v.line)
        arm = _typed_mapping(v, spec, what)
        if form == "urdf":
            miss = [k for k in ("base", "tip") if k not in arm]
            if miss:
                raise located_error(v, f"{what} needs the URDF link names {' and '.join(miss)}")
        out["arms"][name] = arm
    return out


#: validators of the sections a sweep parameter may change (:data:`ndso.sweep.spec.PARAMS`): each
#: takes the section's node and returns its plain, typed value; shared by :func:`validate_experiment`
#: and :func:`validate_sections`. Each checks its keys one by one (no key's check reads another's).
SECTIONS = {
    "paths": lambda node: _per_arm(node, "paths", _path),
    "scheme": lambda node: _typed_mapping(node, SCHEME_KEYS, "scheme"),
    "simulation": lambda node: _typed_mapping(node, SIMULATION_KEYS, "simulation"),
    "solver": lambda node: _typed_mapping(node, SOLVER_KEYS, "solver"),
}


def _located(value, file: str, line: int) -> Located:
    """A plain value (dicts, lists, tuples, scalars) as :class:`Located` nodes, all at ``file:line``."""
    if isinstance(value, dict):
        value = {k: _located(v, file, line) for k, v in value.items()}
    elif isinstance(value, list | tuple):
        value = [_located(v, file, line) for v in value]
    return Located(value, file, line)


def validate_sections(spec: dict, keys, file: str, line: int) -> None:
    """Check again the sections ``keys`` (of :data:`SECTIONS`) of a document that
    :func:`validate_experiment` returned and that was changed since (a sweep's parameters applied,
    :func:`ndso.sweep.apply_params`): the same checks, without building anything. A section the
    document lacks is skipped. Raises :class:`ConfigError` at ``file:line`` (where the change was
    written) naming the key, e.g. ``scheme.alpha must be positive, got -2.0``.
    """
    for key in keys:
        if key in spec:
            SECTIONS[key](_located(spec[key], file, line))


def validate_experiment(root: Located) -> dict:
    """Check an experiment document and return it as plain, typed Python values."""
    if isinstance(root.value, dict) and "sweep" in root.value and "base" in root.value:
        raise located_error(root, "this is a sweep file (it has 'sweep' and 'base'), not an experiment: run it "
                                  f"with `ndso sweep {root.file}`")  # fmt: skip
    top = _keys(root, TOP_KEYS, "the experiment")
    missing = [k for k in REQUIRED if k not in top]
    if missing:
        raise located_error(root, f"missing required keys: {', '.join(missing)}")
    out: dict = {}
    lines: dict = {}
    for k in ("id", "title", "paper", "description", "compare_with"):
        if k in top:
            out[k] = _scalar(top[k], "str", k)
    out["id"] = _name(top["id"], "id", out["id"])
    out["robot"] = _robot(top["robot"], lines)
    is_urdf = isinstance(out["robot"], dict) and out["robot"]["form"] == "urdf"
    if "limits" not in top and not is_urdf:
        raise located_error(root, "missing required keys: limits")
    if "layout" in top:
        out["layout"] = _typed_mapping(top["layout"], {"separation": "pos"}, "layout")
    ist = top["initial_state"]
    if isinstance(ist.value, str):
        out["initial_state"] = ist.value
    else:
        out["initial_state"] = _per_arm(ist, "initial_state", lambda v, a: _scalar(v, "numvec", f"initial_state.{a}"))
    lim = top.get("limits")
    if lim is None:
        out["limits"] = {}
    elif isinstance(lim.value, str):
        out["limits"] = lim.value
    else:

        def one(v: Located, arm: str) -> dict:
            spec = {**dict.fromkeys(LIMIT_FIELDS, "numvec"), JERK_FIELD: "posvec"}
            d = _typed_mapping(v, spec, f"limits.{arm}")
            miss = [k for k in LIMIT_FIELDS if k not in d]
            if miss and not is_urdf:  # a URDF gives some; the builder checks what is left
                raise located_error(v, f"limits.{arm} misses {', '.join(miss)}")
            return d

        out["limits"] = _per_arm(lim, "limits", one)
    for key in ("initial_state", "limits", "paths"):
        node = top.get(key)
        if node is not None and isinstance(node.value, dict):
            for arm, v in node.value.items():
                lines[f"{key}.{arm}"] = v.line
                if isinstance(v.value, dict):  # limits.A.angle_lower, paths.R.mirror_of, ...
                    for sub, x in v.value.items():
                        lines[f"{key}.{arm}.{sub}"] = x.line
    out["paths"] = SECTIONS["paths"](top["paths"])
    for key in ("scheme", "simulation", "solver"):
        out[key] = SECTIONS[key](top[key]) if key in top else {}
    for key, keys in (("disturbances", DISTURBANCE_KEYS), ("plant", PLANT_KEYS), ("filter", FILTER_KEYS)):
        if key in top:
            out[key] = _typed_mapping(top[key], keys, key)
    if "filter" in out and not {"noise_q", "accel_noise"} <= set(out["filter"]):
        raise located_error(top["filter"], "filter needs noise_q [rad] and accel_noise [rad/s²] (and noise_dq [rad/s] "
                                           "when the velocity is measured)")  # fmt: skip
    if "collision" in top:
        out["collision"] = _collision(top["collision"])
    if "seed" in top:
        out["seed"] = _scalar(top["seed"], "nonnegint", "seed")
    out["_file"] = root.file
    out["_lines"] = {**{k: v.line for k, v in top.items()}, **lines}
    return out
