"""The experiment file's vocabulary: every section's keys and the kind of value each takes.

Kinds (checked by :mod:`ndso.config.schema`): ``num``, ``pos`` (> 0), ``nonneg``, ``posint``,
``nonnegint``, ``bool``, ``str``, ``vec3``, ``numvec``, ``posvec``, ``points``, ``axis``.
"""

from __future__ import annotations

__all__ = [
    "TOP_KEYS",
    "REQUIRED",
    "ROBOT_KEYS",
    "ARM_KEYS",
    "URDF_ARM_KEYS",
    "DISTURBANCE_KEYS",
    "PLANT_KEYS",
    "FILTER_KEYS",
    "COLLISION_KEYS",
    "COLLISION_LINKS",
    "CAPSULE_KEYS",
    "OBSTACLE_TYPES",
    "SCHEME_KEYS",
    "SIMULATION_KEYS",
    "SOLVER_KEYS",
    "SOLVER_OPTIONS_NOT_IN_FILES",
    "PATH_SHAPES",
    "PATH_REPEAT_KEYS",
    "PATH_TASK_KEYS",
    "TASK_AXES",
    "ORIENTATION_KEYS",
    "PATH_FORMS",
]

TOP_KEYS = (
    "id",
    "title",
    "paper",
    "description",
    "robot",
    "layout",
    "initial_state",
    "limits",
    "paths",
    "scheme",
    "solver",
    "simulation",
    "seed",
    "compare_with",
    "disturbances",
    "plant",
    "filter",
    "collision",
)
REQUIRED = ("id", "robot", "initial_state", "paths")  # and limits, except for a URDF robot
ROBOT_KEYS = ("preset", "dh", "urdf", "arms", "hold", "acceleration_limit")
ARM_KEYS = {"xyz": "vec3", "rpy": "vec3"}
URDF_ARM_KEYS = {"base": "str", "tip": "str", "tip_offset": "vec3", **ARM_KEYS}
#: disturbances of the sampled-data loop (ndso.disturbance.Disturbances); biases one per stacked joint
DISTURBANCE_KEYS = {
    "noise_q": "nonneg",
    "noise_dq": "nonneg",
    "bias_q": "numvec",
    "bias_dq": "numvec",
    "delay": "nonnegint",
    "dropout": "nonneg",
    "seed": "nonnegint",
}
#: the real robot (ndso.disturbance.plant_with_errors): link_scale one factor per joint of an arm
PLANT_KEYS = {"link_scale": "posvec", "joint_offset": "numvec", "base_shift": "vec3"}
#: the measurement filter (ndso.estimation.FilterSettings); no noise_dq: θ̇ is not measured
FILTER_KEYS = {"noise_q": "pos", "noise_dq": "pos", "accel_noise": "pos", "warmup": "nonneg"}
#: collision checking and avoidance (ndso.collision; docs/collision.md, "Experiment files")
COLLISION_KEYS = ("avoid", "radius", "radii", "capsules", "obstacles", "pairs", "exclude", "margin", "influence",
                  "k1", "k2", "links")  # fmt: skip
#: ``collision.links``: where the link capsules come from (chain: segments with ``radius``; from_urdf:
#: bounding capsules of the URDF's collision shapes, ndso.collision.urdf_capsules)
COLLISION_LINKS = ("chain", "from_urdf")
#: ``collision.capsules[i]``: an explicit link capsule between two chain points of an arm
CAPSULE_KEYS = {"name": "str", "arm": "str", "from": "nonnegint", "to": "nonnegint", "radius": "num"}
#: ``collision.obstacles[i]``: ``type`` and ``name``, then the shape's own keys
OBSTACLE_TYPES = {
    "sphere": {"center": "vec3", "radius": "num"},
    "capsule": {"a": "vec3", "b": "vec3", "radius": "num"},
    "box": {"center": "vec3", "half_extents": "vec3", "rpy": "vec3"},
    "plane": {"normal": "vec3", "offset": "num"},
}
SCHEME_KEYS = {
    "repetitive": "bool",
    "limits": "bool",
    "feedback": "bool",
    "alpha": "pos",
    "beta": "pos",
    "rho_p": "nonneg",
    "rho_v": "nonneg",
    "lambda_v": "pos",
    "lambda_p": "pos",
    "vartheta": "nonneg",
    "braking_deceleration": "nonneg",
    "varpi": "pos",
}
SIMULATION_KEYS = {
    "duration": "pos",
    "record_dt": "pos",
    "control_dt": "pos",
    "network_dt": "pos",
    "kin_every": "posint",
    "network_integrator": "str",
    "path_node_dt": "pos",
}
SOLVER_KEYS = {
    "name": "str",
    "gamma": "pos",
    "backend": "str",
    "rcond": "pos",
    "seed": "nonnegint",
    "network_dt": "pos",
    "kin_every": "posint",
    "network_integrator": "str",
    "path_node_dt": "pos",
    "tol": "pos",
    "max_steps": "posint",
    "infeasible_tol": "pos",
    "max_iter": "posint",
    "fallback": "str",
}
#: solver options a file cannot give (``dual-newton``'s ``starts``: the Python API's warm starts)
SOLVER_OPTIONS_NOT_IN_FILES = ("starts",)
PATH_SHAPES = {
    "pentagram": {"radius": "pos", "duration": "pos", "u_axis": "vec3", "v_axis": "vec3"},
    "number47": {"height": "pos", "duration": "pos", "u_axis": "vec3", "v_axis": "vec3"},
    "circle": {"radius": "pos", "duration": "pos", "u_axis": "vec3", "v_axis": "vec3"},
}
#: keys of a shape or waypoint path that repeat it: ``repeat`` cycles in a row, then ``settle`` [s] at rest
PATH_REPEAT_KEYS = {"repeat": "posint", "settle": "nonneg"}
#: keys of every path: which task axes the arm tracks, and (pose tasks) its orientation path
PATH_TASK_KEYS = ("task", "orientation")
#: task axes names accepted in ``paths.<arm>.task`` (a list of them, or position / pose)
TASK_AXES = ("x", "y", "z", "rx", "ry", "rz")
#: ``paths.<arm>.orientation``: ``hold`` (keep the initial orientation) or turns through waypoints
ORIENTATION_KEYS = {"waypoints": "points", "times": "numvec"}
PATH_FORMS = {
    "shape": None,  # plus the shape's own keys
    "waypoints": {"waypoints": "points", "duration": "pos", "durations": "posvec", "close": "bool"},
    "mirror_of": {"mirror_of": "str", "axis": "axis"},
    "scaled_from": {"scaled_from": "str", "scale": "vec3"},
    # a relative (cooperative) task: hold this hand's pose relative to another arm's hand
    "relative_to": {"relative_to": "str"},
}
