"""Input checks shared by every public constructor (shapes, finiteness, positivity)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from .exceptions import ConfigError, ShapeError


def finite_array(name: str, value: object, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array, checking its shape and that it is finite.

    ``shape`` entries of ``None`` accept any length along that axis.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or got == want for got, want in zip(arr.shape, shape, strict=False)
        )
        if not ok:
            want_txt = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(f"{name} must have shape {want_txt}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ShapeError(f"{name} must be finite, got {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    return arr


def positive(name: str, value: object) -> float:
    """Return ``value`` as a float, checking it is finite and > 0."""
    try:
        v = float(value)  # type: ignore[arg-type]  # any input: what float() refuses is caught below
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a positive number, got {value!r}") from exc
    if not np.isfinite(v) or v <= 0.0:
        raise ConfigError(f"{name} must be a positive finite number, got {v}")
    return v


def non_negative(name: str, value: object) -> float:
    """Return ``value`` as a float, checking it is finite and >= 0."""
    try:
        v = float(value)  # type: ignore[arg-type]  # any input: what float() refuses is caught below
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a non-negative number, got {value!r}") from exc
    if not np.isfinite(v) or v < 0.0:
        raise ConfigError(f"{name} must be a non-negative finite number, got {v}")
    return v


#: longest name that becomes a file or folder name (experiment ids, arm names, sweep names)
MAX_NAME_CHARS = 100


def file_name(what: str, value: object) -> str:
    r"""Return ``value`` if it can be used as one file-name component, else raise :class:`ConfigError`.

    One path component: a non-empty text of at most :data:`MAX_NAME_CHARS` characters, without
    ``/`` or ``\``, not ``.`` or ``..``, with no control characters and no leading or trailing
    blank, so a file named after it always lands inside the output folder.
    """
    import unicodedata

    if not isinstance(value, str) or not value:
        raise ConfigError(f"{what} must be a non-empty name, got {value!r}")
    shown = repr(value) if len(value) <= 60 else repr(value[:60]) + "…"
    if len(value) > MAX_NAME_CHARS:
        raise ConfigError(f"{what} {shown} is longer than {MAX_NAME_CHARS} characters")
    if any(unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp") for c in value):
        raise ConfigError(f"{what} {shown} holds a control character; it names files, so it must be plain text")
    if "/" in value or "\\" in value:
        raise ConfigError(f"{what} {shown} holds a path separator; it names files, so it must be one name")
    if value in (".", "..") or value != value.strip():
        raise ConfigError(f"{what} {shown} is not a usable file name (no '.', '..', leading or trailing blanks)")
    return value


def inside(folder: str | os.PathLike, *parts: str) -> str:
    """The path ``folder/parts...``, refused (:class:`ConfigError`) unless it resolves inside ``folder``."""
    base = os.path.realpath(folder)
    target = os.path.realpath(os.path.join(base, *parts))
    if os.path.commonpath([base, target]) != base or target == base and parts:
        raise ConfigError(f"{os.path.join(*parts)!r} would be written outside the output folder {os.fspath(folder)!r}")
    return target
