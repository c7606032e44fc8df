"""Modules imported on first use: ``name = lazy_module("name")`` in place of ``import name``.

For a heavy dependency that only some code paths call (qpsolvers, SciPy's optimisers): the
module object is bound at once and loaded when one of its attributes is first read, so
importing ndso (and ``ndso run`` of a run that never calls it) does not pay for it. A module
that is already loaded is returned as it is; a missing one raises ``ModuleNotFoundError`` at
once, as ``import`` would.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

__all__ = ["lazy_module"]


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
