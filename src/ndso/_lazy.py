"""Modules imported on first use: ``name = lazy_module("name")`` in place of ``import name``, and
``f = lazy_function("module", "f")`` in place of ``from module import f``.

For a heavy dependency that only some code paths call (qpsolvers, SciPy's optimisers): a stand-in
module is bound at once and the module is imported when one of its attributes is first read, so
importing ndso (and ``ndso run`` of a run that never calls it) does not pay for it. A module
that is already loaded is returned as it is; a missing one raises ``ModuleNotFoundError`` at
once, as ``import`` would. The import itself is Python's own (``importlib.import_module``, with
its per-module locks), so several threads may reach a stand-in at once (Python 3.11's
``importlib.util.LazyLoader`` may run a module twice then).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

__all__ = ["lazy_module", "lazy_function"]

#: the stand-ins made so far, by module name (one per module)
_STAND_INS: dict[str, ModuleType] = {}


class _StandIn(ModuleType):
    """Stands for the module of its name: reading an attribute imports the module and reads it there."""

    def __getattr__(self, attr: str) -> Any:
        return getattr(importlib.import_module(self.__name__), attr)

    def __repr__(self) -> str:
        return f"<module {self.__name__!r}, imported on first use>"


def lazy_module(name: str) -> ModuleType:
    """The module ``name``, imported when one of its attributes is first read."""
    if name in _STAND_INS:
        return _STAND_INS[name]
    if name in sys.modules:
        return sys.modules[name]
    if "." in name:  # the parent package is imported now (cheap for the packages this serves)
        importlib.import_module(name.rpartition(".")[0])
    if importlib.util.find_spec(name) is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    module = _STAND_INS[name] = _StandIn(name, f"{name}, imported on first use")
    return module


def lazy_function(module: str, name: str) -> Callable[..., Any]:
    """A stand-in for ``from module import name``: calling it imports ``module`` (once) and calls
    ``module.name`` with the same arguments. Nothing is imported or looked up before the first call."""
    target: list[Callable[..., Any]] = []

    def call(*args: Any, **kwargs: Any) -> Any:
        if not target:
            target.append(getattr(importlib.import_module(module), name))
        return target[0](*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"``{module}.{name}``, imported on the first call."
    return call
