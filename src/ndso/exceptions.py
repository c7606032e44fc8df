"""The one exception family of ndso.

Every error that ndso raises on purpose derives from :class:`NDSOError`, so a caller can
catch them all with one ``except``. Each message names the bad value and, where there is a
finite set of valid choices, lists them.
"""

from __future__ import annotations

__all__ = [
    "NDSOError",
    "ConfigError",
    "ShapeError",
    "LimitError",
    "PathError",
    "SolverError",
    "IntegrationError",
]


class NDSOError(Exception):
    """Base class of every error ndso raises on purpose."""


class ConfigError(NDSOError, ValueError):
    """A setting, name, parameter or file is invalid (unknown name, non-positive gain, ...)."""


class ShapeError(ConfigError):
    """An array has the wrong shape or holds non-finite numbers."""


class LimitError(ConfigError):
    """Joint limits contradict each other, or a state lies outside them.

    The fields say where, for a caller that acts on them rather than parsing the message (None
    when they do not apply): ``arm`` name, ``joint`` (1-based), ``level`` ("angle", "velocity"
    or "acceleration"), the offending ``value`` and the bounds ``lower``, ``upper`` (rad, rad/s,
    rad/s²).
    """

    def __init__(
        self,
        message: str,
        *,
        arm: str | None = None,
        joint: int | None = None,
        level: str | None = None,
        value: float | None = None,
        lower: float | None = None,
        upper: float | None = None,
    ):
        super().__init__(message)
        self.arm, self.joint, self.level = arm, joint, level
        self.value, self.lower, self.upper = value, lower, upper


class PathError(ConfigError):
    """A task path is malformed, not closed, or does not start where the arm is."""


class SolverError(NDSOError, RuntimeError):
    """A solver backend failed in a way ndso could not recover from."""


class IntegrationError(SolverError):
    """A simulation diverged or its integration became unstable (non-finite state, stiff step)."""
