"""Joint limits at the three levels (angle, velocity, acceleration), validated on construction."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._validate import finite_array
from .exceptions import LimitError

__all__ = ["JointLimits", "LIMIT_FIELDS", "JERK_FIELD"]

#: the six bound vectors of a JointLimits, in constructor order (also the keys of its files)
LIMIT_FIELDS = (
    "angle_lower",
    "angle_upper",
    "velocity_lower",
    "velocity_upper",
    "acceleration_lower",
    "acceleration_upper",
)
#: the optional seventh key: |θ⃛| bounds [rad/s³] per joint (beyond the paper; sampled-data loop only)
JERK_FIELD = "jerk"


@dataclass(frozen=True)
class JointLimits:
    """Per-joint bounds θ± [rad], θ̇± [rad/s], θ̈± [rad/s²] of one arm (or a stacked system).

    Checks on construction: equal lengths, finite values, lower < upper at every level, and
    0 inside the velocity and acceleration ranges (a joint must be able to rest and stop).
    ``name`` labels the arm in error messages; joints are numbered from 1 in messages.
    ``jerk`` (optional, beyond the paper): a bound j [rad/s³] on |θ⃛| per joint, > 0 (``inf``: no
    bound on that joint); None: no jerk bound (the paper). The sampled-data loop folds it into
    the box of θ̈ through the previous command (docs/real-loops.md#jerk-bounds).
    """

    angle_lower: np.ndarray
    angle_upper: np.ndarray
    velocity_lower: np.ndarray
    velocity_upper: np.ndarray
    acceleration_lower: np.ndarray
    acceleration_upper: np.ndarray
    name: str = "arm"
    jerk: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = None
        for f in LIMIT_FIELDS:
            arr = finite_array(f"{f} of arm {self.name!r}", getattr(self, f))
            if arr.ndim != 1:
                raise LimitError(f"{f} of arm {self.name!r} must be a vector, got shape {arr.shape}")
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise LimitError(f"{f} of arm {self.name!r} has {arr.shape[0]} joints, expected {n}")
            object.__setattr__(self, f, arr)
        for level in ("angle", "velocity", "acceleration"):
            lo, hi = getattr(self, f"{level}_lower"), getattr(self, f"{level}_upper")
            bad = np.flatnonzero(lo >= hi)
            if bad.size:
                i = int(bad[0])
                raise LimitError(
                    f"arm {self.name!r} joint {i + 1}: {level} lower limit {lo[i]} must be below "
                    f"the upper limit {hi[i]}",
                    arm=self.name, joint=i + 1, level=level, lower=float(lo[i]), upper=float(hi[i]),
                )
            if level != "angle":
                bad = np.flatnonzero((lo >= 0) | (hi <= 0))
                if bad.size:
                    i = int(bad[0])
                    raise LimitError(
                        f"arm {self.name!r} joint {i + 1}: {level} limits [{lo[i]}, {hi[i]}] must "
                        f"contain 0 (lower < 0 < upper)",
                        arm=self.name, joint=i + 1, level=level, lower=float(lo[i]), upper=float(hi[i]),
                    )
        if self.jerk is not None:
            object.__setattr__(self, "jerk", self._jerk_vector(n))

    def _jerk_vector(self, n: int | None) -> np.ndarray:
        """The jerk bounds as a float vector of n entries, each > 0 (inf allowed), or LimitError."""
        try:
            j = np.array(self.jerk, dtype=float)
        except (TypeError, ValueError):
            raise LimitError(f"jerk of arm {self.name!r} must be numbers [rad/s³], got {self.jerk!r}") from None
        if j.shape != (n,):
            raise LimitError(f"jerk of arm {self.name!r} must give {n} values, one per joint, got shape {j.shape}")
        bad = np.flatnonzero(np.isnan(j) | (j <= 0))
        if bad.size:
            i = int(bad[0])
            raise LimitError(
                f"arm {self.name!r} joint {i + 1}: jerk bound {j[i]} must be positive [rad/s³] (inf: no bound)",
                arm=self.name, joint=i + 1, level="jerk",
            )
        return j

    @classmethod
    def uniform(
        cls,
        angle_lower: Sequence[float],
        angle_upper: Sequence[float],
        velocity: float,
        acceleration: float,
        name: str = "arm",
    ) -> JointLimits:
        """Angle limits per joint and symmetric ±velocity, ±acceleration for every joint."""
        lo = np.asarray(angle_lower, dtype=float)
        n = lo.shape[0]
        return cls(
            lo,
            np.asarray(angle_upper, float),
            -velocity * np.ones(n),
            velocity * np.ones(n),
            -acceleration * np.ones(n),
            acceleration * np.ones(n),
            name,
        )

    @classmethod
    def from_dict(cls, data: dict, name: str = "arm") -> JointLimits:
        """From a mapping with the six field names as keys (lists of numbers), and optionally ``jerk``."""
        missing = [f for f in LIMIT_FIELDS if f not in data]
        if missing:
            raise LimitError(f"limits of arm {name!r} miss {', '.join(missing)}")
        unknown = sorted(set(data) - set(LIMIT_FIELDS) - {JERK_FIELD})
        if unknown:
            raise LimitError(
                f"limits of arm {name!r}: unknown keys {unknown}; valid: {', '.join(LIMIT_FIELDS + (JERK_FIELD,))}"
            )
        return cls(**{f: data[f] for f in LIMIT_FIELDS}, name=name, jerk=data.get(JERK_FIELD))

    def to_dict(self) -> dict[str, list[float]]:
        """The six limit vectors as lists, keyed by their names (and ``jerk`` when there is one)."""
        out = {f: getattr(self, f).tolist() for f in LIMIT_FIELDS}
        if self.jerk is not None:
            out[JERK_FIELD] = self.jerk.tolist()
        return out

    @property
    def n_joints(self) -> int:
        """The number of joints these limits cover."""
        return int(self.angle_lower.shape[0])

    @staticmethod
    def concatenate(parts: Sequence[JointLimits], name: str = "stacked") -> JointLimits:
        """Stack the limits of several arms in order (the NDSO combined limits (50)–(52)).

        The jerk bounds stack too when any arm has them (inf for the joints of arms without).
        """
        jerk = None
        if any(p.jerk is not None for p in parts):
            jerk = np.concatenate([np.full(p.n_joints, np.inf) if p.jerk is None else p.jerk for p in parts])
        return JointLimits(
            **{f: np.concatenate([getattr(p, f) for p in parts]) for f in LIMIT_FIELDS}, name=name, jerk=jerk
        )

    def check_state(self, q: object, dq: object | None = None, margin: float = 0.0,
                    prismatic: object | None = None) -> None:  # fmt: skip
        """Raise :class:`LimitError` naming the arm and joint if ``q`` (or ``dq``) is outside.

        ``margin`` [rad] shrinks the angle range on both sides (the scheme's critical area ϑ).
        ``prismatic`` (n,) bool, optional: the joints that slide, whose message is a position in m
        (m/s) rather than an angle in rad (rad/s); the fields are the same.
        """
        qv = finite_array(f"joint angles of arm {self.name!r}", q, (self.n_joints,))
        slides = np.zeros(self.n_joints, bool) if prismatic is None else np.asarray(prismatic, bool)
        lo, hi = self.angle_lower + margin, self.angle_upper - margin
        bad = np.flatnonzero((qv < lo) | (qv > hi))
        if bad.size:
            i = int(bad[0])
            what, unit = ("position", "m") if slides[i] else ("angle", "rad")
            raise LimitError(
                f"arm {self.name!r} joint {i + 1}: {what} {qv[i]:.6g} {unit} is outside its limits "
                f"[{lo[i]:.6g}, {hi[i]:.6g}] {unit}",
                arm=self.name, joint=i + 1, level="angle", value=float(qv[i]), lower=float(lo[i]),
                upper=float(hi[i]),
            )
        if dq is not None:
            dv = finite_array(f"joint velocities of arm {self.name!r}", dq, (self.n_joints,))
            bad = np.flatnonzero((dv < self.velocity_lower) | (dv > self.velocity_upper))
            if bad.size:
                i = int(bad[0])
                unit = "m/s" if slides[i] else "rad/s"
                raise LimitError(
                    f"arm {self.name!r} joint {i + 1}: velocity {dv[i]:.6g} {unit} is outside its "
                    f"limits [{self.velocity_lower[i]:.6g}, {self.velocity_upper[i]:.6g}] {unit}",
                    arm=self.name, joint=i + 1, level="velocity", value=float(dv[i]),
                    lower=float(self.velocity_lower[i]), upper=float(self.velocity_upper[i]),
                )

    def excess(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> dict[str, float]:
        """Largest excess beyond any bound over sampled series (k, n) [rad, rad/s, rad/s²]; 0 if inside."""
        out = {}
        for level, arr in (("angle", q), ("velocity", dq), ("acceleration", ddq)):
            lo, hi = getattr(self, f"{level}_lower"), getattr(self, f"{level}_upper")
            ex = np.maximum(np.max(arr - hi, initial=0.0), np.max(lo - arr, initial=0.0))
            out[level] = float(max(ex, 0.0))
        return out
