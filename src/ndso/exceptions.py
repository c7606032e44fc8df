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
    """Joint limits contradict each other, or a state lies outside them."""


class PathError(ConfigError):
    """A task path is malformed, not closed, or does not start where the arm is."""


class SolverError(NDSOError, RuntimeError):
    """A solver backend failed in a way ndso could not recover from."""


class IntegrationError(SolverError):
    """A simulation diverged or its integration became unstable (non-finite state, stiff step)."""
