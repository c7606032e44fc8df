"""The metrics of docs/equations.md#metrics, computed from recorded samples only (so a CSV reproduces them).

:func:`compute_metrics` returns a frozen :class:`Metrics`; :meth:`Metrics.to_dict` gives the
JSON layout of ``summary.json`` (keys ``drift_rad``, ``max_limit_excess``, ... as before).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .limits import JointLimits

__all__ = ["compute_metrics", "Metrics", "AxisError", "LimitExcess", "JerkPeak", "Clearance", "AXES", "LEVELS",
           "ACTIVE_TOL", "BOXLESS_SOLVERS", "jerk_rate"]  # fmt: skip

AXES = ("x", "y", "z")
LEVELS = ("angle", "velocity", "acceleration")
#: A joint's θ̈ within this distance [rad/s²] of a finite bound of the box ζ± counts as "on the
#: bound" (the box is active). The solvers return bound values to round-off when a bound is
#: active; 1e-6 rad/s² is six orders below the ±6 rad/s² limits, so nothing else is counted.
ACTIVE_TOL = 1e-6
#: Bounds of the box at or beyond this magnitude [rad/s²] are the "no limits" placeholder ±ϖ.
_NO_BOUND = 1e9
#: Solvers that ignore the box (the pseudo-inverse (63)): "infeasible instants" and "limits
#: active" do not apply to them (reported as None / n/a, never 0).
BOXLESS_SOLVERS = ("pinv",)


@dataclass(frozen=True)
class AxisError:
    """A position error per world axis [m]."""

    x: float
    y: float
    z: float

    def to_dict(self) -> dict[str, float]:
        """The error as {"x", "y", "z"} [m]."""
        return {"x": self.x, "y": self.y, "z": self.z}


@dataclass(frozen=True)
class LimitExcess:
    """The largest amount by which θ [rad], θ̇ [rad/s], θ̈ [rad/s²] went beyond a bound (0 inside)."""

    angle: float
    velocity: float
    acceleration: float

    def to_dict(self) -> dict[str, float]:
        """The excess per level, {"angle", "velocity", "acceleration"}."""
        return {lv: getattr(self, lv) for lv in LEVELS}

    def max(self) -> float:
        """The largest excess over the three levels (units of its level)."""
        return max(self.angle, self.velocity, self.acceleration)

    def worst(self) -> tuple[str, float]:
        """(level, value) of the largest excess (the first level on ties, "angle" when all are 0)."""
        level = max(LEVELS, key=lambda lv: getattr(self, lv))
        return level, getattr(self, level)


@dataclass(frozen=True)
class JerkPeak:
    """The largest |θ⃛| [rad/s³] of one arm, between consecutive recorded samples, and its bound.

    value at joint (1-based) and time t [s] (the later sample); bound: that joint's jerk bound;
    excess: the largest amount by which any joint's |θ⃛| went beyond its own bound (0 inside).
    """

    value: float
    joint: int
    t: float
    bound: float
    excess: float

    def to_dict(self) -> dict[str, float | int]:
        """The peak as {"max_rad_s3", "joint", "t", "bound_rad_s3", "excess_rad_s3"}."""
        return {"max_rad_s3": self.value, "joint": self.joint, "t": self.t, "bound_rad_s3": self.bound,
                "excess_rad_s3": self.excess}  # fmt: skip


@dataclass(frozen=True)
class Clearance:
    """The smallest distance between the bodies of a run with collision checking (docs/collision.md).

    min_distance_m [m] over all pairs and recorded instants (None: no pairs), at ``t`` [s]
    between ``pair``; margin_m: d_safe; floor_m: what the run had to stay above (d_safe when
    avoiding, 0 when only measuring); rows_given_up: recorded instants at which the solver could
    not meet some avoidance row; below_floor: recorded instants below floor_m − 1e-6 m.
    """

    min_distance_m: float | None
    margin_m: float
    floor_m: float
    pair: str | None
    t: float | None
    rows_given_up: int = 0
    below_floor: int = 0

    @classmethod
    def from_dict(cls, d: Mapping) -> Clearance:
        """From the summary a run stores in ``config["collision"]``."""
        return cls(d.get("min_distance_m"), float(d["margin_m"]), float(d.get("floor_m", d["margin_m"])),
                   d.get("pair"), d.get("t"), int(d.get("rows_given_up_instants", 0)),
                   int(d.get("below_floor_instants", 0)))  # fmt: skip

    def to_dict(self) -> dict:
        """{min_distance_m, margin_m, floor_m, pair, t, rows_given_up_instants, below_floor_instants}."""
        return {"min_distance_m": self.min_distance_m, "margin_m": self.margin_m, "floor_m": self.floor_m,
                "pair": self.pair, "t": self.t, "rows_given_up_instants": self.rows_given_up,
                "below_floor_instants": self.below_floor}  # fmt: skip


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run. Per-arm fields are mappings arm name → value.

    ``infeasible_steps`` and ``limits_active_steps`` are ``None`` when they do not apply (a
    solver without a box, see :data:`BOXLESS_SOLVERS`); ``finite`` is False when any recorded
    sample is NaN or infinite (a diverged run).
    """

    arm_names: tuple[str, ...]
    drift_rad: Mapping[str, tuple[float, ...]]
    drift_deg: Mapping[str, tuple[float, ...]]
    max_position_error_m: Mapping[str, float]
    final_position_error_m: Mapping[str, float]
    max_position_error_axis_m: Mapping[str, AxisError]
    final_position_error_axis_m: Mapping[str, AxisError]
    limit_excess: Mapping[str, LimitExcess]
    max_limit_excess: LimitExcess
    max_abs_drift_rad: float
    infeasible_steps: int | None
    duration_s: float
    limits_active_steps: int | None = None
    finite: bool = True
    max_orientation_error_rad: Mapping[str, float] | None = None
    final_orientation_error_rad: Mapping[str, float] | None = None
    max_relative_position_error_m: Mapping[str, float] | None = None
    max_relative_orientation_error_rad: Mapping[str, float] | None = None
    max_jerk: Mapping[str, JerkPeak] | None = None
    collision: Clearance | None = None

    @property
    def max_error_m(self) -> float:
        """The largest position-error norm over all arms and instants [m]."""
        return max(self.max_position_error_m.values())

    @property
    def final_error_m(self) -> float:
        """The largest position-error norm over all arms at the last sample [m]."""
        return max(self.final_position_error_m.values())

    def worst_limit_excess(self) -> tuple[str, str, float] | None:
        """(level, arm, value) of the largest limit excess of the run (level "jerk" too when bounded).

        None when nothing is exceeded (every excess 0): there is no worst level or arm to name.
        (NaN excesses, of a diverged run, compare false and are not named either; ``finite`` says it.)
        """
        best = (LEVELS[0], self.arm_names[0], -1.0)
        for a in self.arm_names:
            for lv in LEVELS:
                v = getattr(self.limit_excess[a], lv)
                if v > best[2]:
                    best = (lv, a, v)
        for a, peak in (self.max_jerk or {}).items():
            if peak.excess > best[2]:
                best = ("jerk", a, peak.excess)
        return best if best[2] > 0.0 else None

    def to_dict(self) -> dict:
        """The JSON layout of ``summary.json`` (the untyped dict of ndso ≤ 0.2, same keys)."""
        return {
            "drift_rad": {a: list(v) for a, v in self.drift_rad.items()},
            "drift_deg": {a: list(v) for a, v in self.drift_deg.items()},
            "max_position_error_m": dict(self.max_position_error_m),
            "final_position_error_m": dict(self.final_position_error_m),
            "max_position_error_axis_m": {a: v.to_dict() for a, v in self.max_position_error_axis_m.items()},
            "final_position_error_axis_m": {a: v.to_dict() for a, v in self.final_position_error_axis_m.items()},
            "limit_excess": {a: v.to_dict() for a, v in self.limit_excess.items()},
            "max_limit_excess": self.max_limit_excess.to_dict(),
            **(
                {}
                if self.max_orientation_error_rad is None
                else {
                    "max_orientation_error_rad": dict(self.max_orientation_error_rad),
                    "final_orientation_error_rad": dict(self.final_orientation_error_rad or {}),
                }
            ),
            **(
                {}
                if self.max_relative_position_error_m is None
                else {
                    "max_relative_position_error_m": dict(self.max_relative_position_error_m),
                    "max_relative_orientation_error_rad": dict(self.max_relative_orientation_error_rad or {}),
                }
            ),
            "max_abs_drift_rad": self.max_abs_drift_rad,
            "infeasible_steps": self.infeasible_steps,
            "duration_s": self.duration_s,
            **({} if self.max_jerk is None else {"max_jerk": {a: v.to_dict() for a, v in self.max_jerk.items()}}),
            **({} if self.collision is None else {"collision": self.collision.to_dict()}),
        }


def jerk_rate(t: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """|θ⃛| between recorded samples [rad/s³] (k−1, N): |θ̈(t_k) − θ̈(t_{k−1})| / (t_k − t_{k−1})."""
    return np.abs(np.diff(ddq, axis=0)) / np.diff(t)[:, None]


def compute_metrics(
    arm_names: Sequence[str],
    starts: Sequence[int],
    limits: Sequence[JointLimits],
    t: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    rd: np.ndarray,
    r: np.ndarray,
    infeasible: np.ndarray,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    box: bool = True,
    orientation_error: Mapping[str, np.ndarray] | None = None,
    relative_error: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    collision: Mapping | None = None,
) -> Metrics:
    """Per-arm drift, position error and limit excess of a run.

    drift_rad[arm][i] = θ_i(T) − θ_i(0) from the first and last samples; position error
    ε = r_d − f(θ) per axis: max |ε| over the run and |ε(T)|, also as the Euclidean norm;
    limit excess: the largest amount by which θ, θ̇ or θ̈ goes beyond its bound (0 inside);
    infeasible_steps: recorded instants at which the QP had no feasible point; limits_active_steps:
    recorded instants at which some θ̈ lies on a finite bound of the recorded box ``lower``/``upper``
    (within :data:`ACTIVE_TOL`). Both are None when ``box`` is False (the solver has no box).
    A position axis an arm does not track is NaN in both ``rd`` and ``r`` and counts as zero error.
    ``orientation_error``: arm → e_R (k, 3) [rad] for the arms with orientation rows (untracked
    axes NaN): gives max/final_orientation_error_rad (the norm of e_R: the angle to R_d).
    ``relative_error``: arm → (position (k, 3) [m], orientation (k, 3) [rad]) errors of its
    relative rows: gives max_relative_position_error_m, max_relative_orientation_error_rad.
    max_jerk (when some arm's limits have a jerk bound): per such arm the largest
    |θ̈(t_k) − θ̈(t_{k−1})| / (t_k − t_{k−1}) over the recorded samples (:class:`JerkPeak`).
    ``collision``: the summary a run with collision checking stores in ``config["collision"]``
    (:class:`Clearance`).
    """
    untracked = np.isnan(rd) & np.isnan(r)
    rd = np.where(untracked, 0.0, rd)
    r = np.where(untracked, 0.0, r)
    names = tuple(arm_names)
    drift_rad, drift_deg, emax, efin, emax_ax, efin_ax, excess = {}, {}, {}, {}, {}, {}, {}
    for k, name in enumerate(names):
        s = slice(starts[k], starts[k + 1])
        drift = q[-1, s] - q[0, s]
        drift_rad[name] = tuple(drift.tolist())
        drift_deg[name] = tuple(np.degrees(drift).tolist())
        eps = rd[:, 3 * k : 3 * k + 3] - r[:, 3 * k : 3 * k + 3]
        norm = np.linalg.norm(eps, axis=1)
        emax[name] = float(norm.max())
        efin[name] = float(norm[-1])
        emax_ax[name] = AxisError(*np.abs(eps).max(axis=0).tolist())
        efin_ax[name] = AxisError(*np.abs(eps[-1]).tolist())
        excess[name] = LimitExcess(**limits[k].excess(q[:, s], dq[:, s], ddq[:, s]))
    worst = LimitExcess(**{lv: max(getattr(excess[a], lv) for a in names) for lv in LEVELS})
    active = None
    if box and lower is not None and upper is not None:
        lo, hi = np.asarray(lower), np.asarray(upper)
        on_hi = (np.abs(hi) < _NO_BOUND) & (ddq >= hi - ACTIVE_TOL)
        on = on_hi | ((np.abs(lo) < _NO_BOUND) & (ddq <= lo + ACTIVE_TOL))
        active = int(np.count_nonzero(on.any(axis=1)))
    finite = bool(all(np.isfinite(x).all() for x in (t, q, dq, ddq, rd, r)))
    omax = ofin = None
    if orientation_error:
        onorm = {a: np.linalg.norm(np.nan_to_num(e, nan=0.0, posinf=np.inf), axis=1)
                 for a, e in orientation_error.items()}  # fmt: skip
        omax = {a: float(v.max()) for a, v in onorm.items()}
        ofin = {a: float(v[-1]) for a, v in onorm.items()}
        finite = finite and all(np.isfinite(v).all() for v in onorm.values())
    rpmax = rrmax = None
    if relative_error:
        rn = {a: [np.linalg.norm(np.nan_to_num(x, nan=0.0, posinf=np.inf), axis=1) for x in pr]
              for a, pr in relative_error.items()}  # fmt: skip
        rpmax = {a: float(v[0].max()) for a, v in rn.items()}
        rrmax = {a: float(v[1].max()) for a, v in rn.items()}
        finite = finite and all(np.isfinite(x).all() for v in rn.values() for x in v)
    jerk = None
    if any(lim.jerk is not None for lim in limits) and len(t) > 1:
        rate = jerk_rate(t, ddq)
        jerk = {}
        for k, name in enumerate(names):
            bound = limits[k].jerk
            if bound is None:
                continue
            part = rate[:, starts[k] : starts[k + 1]]
            step, joint = np.unravel_index(int(np.argmax(part)), part.shape)
            over = float(np.max(part - bound, initial=0.0))
            jerk[name] = JerkPeak(float(part[step, joint]), int(joint) + 1, float(t[step + 1]), float(bound[joint]),
                                  max(over, 0.0))  # fmt: skip
    return Metrics(
        arm_names=names,
        drift_rad=drift_rad,
        drift_deg=drift_deg,
        max_position_error_m=emax,
        final_position_error_m=efin,
        max_position_error_axis_m=emax_ax,
        final_position_error_axis_m=efin_ax,
        limit_excess=excess,
        max_limit_excess=worst,
        max_abs_drift_rad=float(np.max(np.abs(q[-1] - q[0]))),
        infeasible_steps=int(np.count_nonzero(infeasible)) if box else None,
        duration_s=float(t[-1] - t[0]),
        limits_active_steps=active,
        finite=finite,
        max_orientation_error_rad=omax,
        final_orientation_error_rad=ofin,
        max_relative_position_error_m=rpmax,
        max_relative_orientation_error_rad=rrmax,
        max_jerk=jerk,
        collision=None if collision is None else Clearance.from_dict(collision),
    )
