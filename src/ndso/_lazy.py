"""Modules imported on first use: ``name = lazy_module("name")`` in place of ``import name``, and
``f = lazy_function("module", "f")`` in place of ``from module import f``.

For a heavy dependency that only some code paths call (qpsolvers, SciPy's optimisers): the
module object is bound at once and loaded when one of its attributes is first read, so
importing ndso (and ``ndso run`` of a run that never calls it) does not pay for it. A module
that is already loaded is returned as it is; a missing one raises ``ModuleNotFoundError`` at
once, as ``import`` would.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

__all__ = ["lazy_module", "lazy_function"]


def lazy_module(name: str) -> ModuleType:
    """The module ``name``, executed on first attribute access (:class:`importlib.util.LazyLoader`)."""
    if name in sys.modules:
        return sys.modules[name]
    if "." in name:  # the parent package is imported now (cheap for the packages this serves)
        importlib.import_module(name.rpartition(".")[0])
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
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
