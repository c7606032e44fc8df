"""Robot presets shipped as data: the PA10 DH table and the dual-arm layout used by the paper runs.

Dual-arm layout (our choice; the paper does not give one): the two PA10 shoulders stand on
0.315 m pedestals at world ``(∓separation/2, 0, 0.315)`` m, both base frames aligned with
the world. The left arm (``L``, at negative x) reaches towards +x, the right arm (``R``)
towards −x: they face each other. With θ_R = (−θ_L1 − π, θ_L2, −θ_L3, θ_L4, −θ_L5, θ_L6, −θ_L7)
the right arm is the exact mirror image of the left through the vertical plane x = 0, which is
what the paper's Table 3 shows (right drifts = left drifts with odd joints negated,
θ_R1(0) = θ_L1(0) − π). ``tests/test_presets.py`` checks this mirror relation frame by frame.
"""

from __future__ import annotations

from functools import cache
from importlib import resources

import numpy as np
import yaml

from .._expr import numbers
from ..exceptions import ConfigError
from ..limits import JointLimits
from .chain import DHTable, SerialChain, transform_from_xyz_rpy
from .multi_arm import MultiArm

__all__ = [
    "ROBOTS",
    "load_dh",
    "pa10_chain",
    "dual_arm",
    "paper_limits",
    "paper_initial_state",
    "mirror_configuration",
    "DEFAULT_SEPARATION_M",
]

ROBOTS = ("pa10",)
DEFAULT_SEPARATION_M = 1.0


@cache
def _data(name: str) -> dict:
    text = resources.files("ndso.data").joinpath(f"{name}.yaml").read_text(encoding="utf-8")
    # libyaml's parser where PyYAML has it (the same objects as safe_load, ≈8× faster: 0.02 s per run)
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def load_dh(robot: str = "pa10") -> tuple[DHTable, float]:
    """The DH table of a shipped robot and its drawn pedestal height [m]."""
    if robot not in ROBOTS:
        raise ConfigError(f"unknown robot {robot!r}; available: {', '.join(ROBOTS)}")
    data = _data(robot)
    return DHTable.from_rows(data["dh"], source=data["source"]), float(data["pedestal_height_m"])


def pa10_chain(name: str = "arm", transform_base_to_world: np.ndarray | None = None) -> SerialChain:
    """One PA10 arm (7 joints) placed by ``transform_base_to_world`` (identity by default)."""
    dh, _ = load_dh("pa10")
    T = np.eye(4) if transform_base_to_world is None else transform_base_to_world
    return SerialChain(dh, T, name)


def dual_arm(robot: str = "pa10", separation: float = DEFAULT_SEPARATION_M) -> MultiArm:
    """Two arms ``L`` and ``R`` facing each other across the plane x = 0 (see module docstring)."""
    dh, h = load_dh(robot)
    if not np.isfinite(separation) or separation <= 0:
        raise ConfigError(f"separation must be a positive distance in m, got {separation}")
    left = SerialChain(dh, transform_from_xyz_rpy([-separation / 2, 0.0, h]), "L")
    right = SerialChain(dh, transform_from_xyz_rpy([separation / 2, 0.0, h]), "R")
    return MultiArm([left, right])


def mirror_configuration(q: np.ndarray) -> np.ndarray:
    """The joint angles that mirror a PA10 configuration through the plane x = 0 of its base."""
    q = np.asarray(q, dtype=float).copy()
    q[0::2] = -q[0::2]
    q[0] -= np.pi
    return q


def paper_limits(table: str = "table1") -> dict[str, JointLimits]:
    """Per-arm limits of the paper: ``table1`` (Table 1) or ``table5`` (Table 5 velocities)."""
    tables = _data("paper")["limits"]
    if table not in tables:
        raise ConfigError(f"unknown limits table {table!r}; available: {', '.join(tables)}")
    return {
        arm: JointLimits.from_dict({k: numbers(v, k) for k, v in d.items()}, name=arm)
        for arm, d in tables[table].items()
    }


def paper_initial_state(which: str = "s4.1") -> dict[str, np.ndarray]:
    """Initial joint angles [rad] per arm: ``s4.1`` (§4.1, 4.2, 4.5) or ``s4.3`` (§4.3, 4.4)."""
    states = _data("paper")["initial_states"]
    if which not in states:
        raise ConfigError(f"unknown initial state {which!r}; available: {', '.join(states)}")
    return {arm: np.array(numbers(v, f"{which}.{arm}")) for arm, v in states[which].items()}
