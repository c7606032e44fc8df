"""Task paths: desired end-effector r_d(t), ṙ_d(t), r̈_d(t) of one arm over [0, T]."""

from .base import CLOSURE_TOL_M, Path
from .derived import FunctionPath, MirroredPath, RepeatedPath, ScaledPath
from .orientation import CLOSURE_TOL_RAD, START_TOL_RAD, ConstantOrientation, OrientationPath, SlerpOrientation
from .shapes import (
    NUMBER_47_HEIGHT_M,
    PENTAGRAM_RADIUS_M,
    CirclePath,
    circle,
    number_47,
    pentagram,
    plane_axes,
)
from .strokes import WaypointPath, cycloidal

__all__ = [
    "CLOSURE_TOL_M",
    "CLOSURE_TOL_RAD",
    "Path",
    "FunctionPath",
    "MirroredPath",
    "ScaledPath",
    "RepeatedPath",
    "CirclePath",
    "circle",
    "number_47",
    "pentagram",
    "plane_axes",
    "WaypointPath",
    "cycloidal",
    "OrientationPath",
    "ConstantOrientation",
    "SlerpOrientation",
    "START_TOL_RAD",
    "NUMBER_47_HEIGHT_M",
    "PENTAGRAM_RADIUS_M",
]
