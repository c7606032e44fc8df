"""Modules imported on first use: ``name = lazy_module("name")`` in place of ``import name``, and
``f = lazy_function("module", "f")`` in place of ``from module import f``.

For a heavy dependency that only some code paths call (qpsolvers, SciPy's optimisers): a stand-in
module is bound at once and the module is imported when one of its attributes is first read, so
importing ndso (and ``ndso run`` of a run that never calls it) does not pay for it. A module
that is already loaded is returned as it is; a missing one raises ``ModuleNotFoundError`` at
once, as ``import`` would. The import itself is Python's own (``importlib.import_module``, with
its per-module locks), so several threads may reach a stand-in at once (Python 3.11's
``importlib.util.LazyLoader`` may run a module twice then).

``load_alone("pkg.sub.ext")`` is the other way round: one extension module of a package that
something asks for by name, loaded without its package's ``__init__`` (see :func:`numba_blas_alone`).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

__all__ = ["lazy_module", "lazy_function", "load_alone", "numba_blas_alone"]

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


def load_alone(name: str) -> ModuleType | None:
    """The module ``name`` (e.g. ``"scipy.linalg.cython_blas"``), loaded without running its parent
    package's ``__init__`` when that package is not loaded yet (its top-level package is imported
    to find it); None where it cannot be found or loaded so (then nothing is changed and a later
    ``import name`` does the usual). The module is the one ``import name`` would give, registered
    under its name: a later import of its package runs the package as usual and finds it there.
    """
    if name in sys.modules:
        return sys.modules[name]
    parent, _, _ = name.rpartition(".")
    if not parent or parent in sys.modules:
        return None  # a top-level module, or its package is loaded: nothing to save
    try:
        grand = importlib.util.find_spec(parent)  # imports the packages above ``parent`` only
        places = None if grand is None else grand.submodule_search_locations
        spec = None if places is None else importlib.machinery.PathFinder.find_spec(name, list(places))
        if spec is None or spec.loader is None:
            return None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    except Exception:  # noqa: BLE001 (any failure: leave the usual import to do what it does)
        return None
    _BindWhenImported.watch(parent, name)
    return module


class _BindWhenImported(importlib.abc.MetaPathFinder):
    """Binds the modules :func:`load_alone` loaded as attributes of their package once that package is
    imported (as an import of the submodule would have: ``import a.b.c`` then ``a.b.c.f``).

    On ``sys.meta_path`` while some package is watched: it finds the package's spec through the other
    finders and wraps its loader; it finds nothing itself.
    """

    _children: dict[str, list[str]] = {}

    @classmethod
    def watch(cls, package: str, child: str) -> None:
        cls._children.setdefault(package, []).append(child)
        if not any(isinstance(f, cls) for f in sys.meta_path):
            sys.meta_path.insert(0, cls())

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname not in self._children:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None:
                if spec.loader is not None and hasattr(spec.loader, "exec_module"):
                    spec.loader = _Binding(spec.loader, fullname)
                return spec
        return None

    @classmethod
    def bind(cls, package: ModuleType) -> None:
        """Bind the watched children of ``package`` (just run) on it; stop watching it."""
        for child in cls._children.pop(package.__name__, ()):
            leaf = child.rpartition(".")[2]
            if child in sys.modules and not hasattr(package, leaf):
                setattr(package, leaf, sys.modules[child])
        if not cls._children:
            sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, cls)]


class _Binding(importlib.abc.Loader):
    """A package's loader that, after running the package, binds its submodules loaded alone on it."""

    def __init__(self, loader: Any, package: str):
        self.loader, self.package = loader, package

    def create_module(self, spec: Any) -> Any:
        return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self.loader.exec_module(module)
        _BindWhenImported.bind(module)

    def __getattr__(self, name: str) -> Any:  # get_filename, is_package, get_code, ... of the wrapped loader
        return getattr(self.loader, name)


#: the extension modules Numba imports by name for BLAS and LAPACK (``numba.np.linalg.ensure_blas``
#: and its compiled helpers: ``__pyx_capi__`` function pointers)
NUMBA_BLAS_MODULES = ("scipy.linalg.cython_blas", "scipy.linalg.cython_lapack")


def numba_blas_alone() -> None:
    """Load SciPy's BLAS and LAPACK extension modules alone, before Numba's first cached kernel.

    Numba's target set-up (once per process, at the first kernel load) imports
    ``scipy.linalg.cython_blas`` to check for BLAS; that import runs all of ``scipy.linalg``'s
    ``__init__`` (its solvers, SciPy's array-API layer, which touches ``numpy.f2py``): about 0.2 s
    of a 1 s ``ndso run``. The two extension modules alone take about 0.02 s and are all Numba
    uses (``__pyx_capi__``). Code that imports ``scipy.linalg`` later gets the whole package as usual.
    """
    for name in NUMBA_BLAS_MODULES:
        load_alone(name)
