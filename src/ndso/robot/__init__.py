"""Robot models: DH chains, multi-arm systems, compiled kinematics and shipped presets."""

from .chain import PRISMATIC, REVOLUTE, DHTable, JointModel, SerialChain, transform_from_xyz_rpy
from .multi_arm import TASK_AXIS_NAMES, MultiArm, parse_task_axes
from .presets import (
    DEFAULT_SEPARATION_M,
    ROBOTS,
    dual_arm,
    load_dh,
    mirror_configuration,
    pa10_chain,
    paper_initial_state,
    paper_limits,
)

__all__ = [
    "DHTable",
    "JointModel",
    "PRISMATIC",
    "REVOLUTE",
    "TASK_AXIS_NAMES",
    "parse_task_axes",
    "MultiArm",
    "SerialChain",
    "transform_from_xyz_rpy",
    "DEFAULT_SEPARATION_M",
    "ROBOTS",
    "dual_arm",
    "load_dh",
    "mirror_configuration",
    "pa10_chain",
    "paper_initial_state",
    "paper_limits",
]


def __getattr__(name: str) -> object:
    """``ndso.robot.urdf`` after ``import ndso`` alone, imported on first use (it is not needed by DH robots)."""
    if name == "urdf":
        import importlib

        return importlib.import_module(f"{__name__}.urdf")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
