"""Input checks shared by every public constructor (shapes, finiteness, positivity)."""

from __future__ import annotations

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
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a positive number, got {value!r}") from exc
    if not np.isfinite(v) or v <= 0.0:
        raise ConfigError(f"{name} must be a positive finite number, got {v}")
    return v


def non_negative(name: str, value: object) -> float:
    """Return ``value`` as a float, checking it is finite and >= 0."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a non-negative number, got {value!r}") from exc
    if not np.isfinite(v) or v < 0.0:
        raise ConfigError(f"{name} must be a non-negative finite number, got {v}")
    return v
