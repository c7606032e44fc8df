"""The metrics of docs/equations.md#metrics, computed from recorded samples only (so a CSV reproduces them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .limits import JointLimits

__all__ = ["compute_metrics", "AXES"]

AXES = ("x", "y", "z")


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
) -> dict:
    """Per-arm drift, position error and limit excess of a run.

    drift_rad[arm][i] = θ_i(T) − θ_i(0) from the first and last samples; position error
    ε = r_d − f(θ) per axis: max |ε| over the run and |ε(T)|, also as the Euclidean norm;
    limit excess: the largest amount by which θ, θ̇ or θ̈ goes beyond its bound (0 inside);
    infeasible_steps: recorded instants at which the QP had no feasible point.
    """
    out: dict = {
        "drift_rad": {},
        "drift_deg": {},
        "max_position_error_m": {},
        "final_position_error_m": {},
        "max_position_error_axis_m": {},
        "final_position_error_axis_m": {},
        "limit_excess": {},
    }
    for k, name in enumerate(arm_names):
        s = slice(starts[k], starts[k + 1])
        drift = q[-1, s] - q[0, s]
        out["drift_rad"][name] = drift.tolist()
        out["drift_deg"][name] = np.degrees(drift).tolist()
        eps = rd[:, 3 * k : 3 * k + 3] - r[:, 3 * k : 3 * k + 3]
        norm = np.linalg.norm(eps, axis=1)
        out["max_position_error_m"][name] = float(norm.max())
        out["final_position_error_m"][name] = float(norm[-1])
        out["max_position_error_axis_m"][name] = dict(zip(AXES, np.abs(eps).max(axis=0).tolist(), strict=True))
        out["final_position_error_axis_m"][name] = dict(zip(AXES, np.abs(eps[-1]).tolist(), strict=True))
        out["limit_excess"][name] = limits[k].excess(q[:, s], dq[:, s], ddq[:, s])
    out["max_limit_excess"] = {
        level: max(out["limit_excess"][a][level] for a in arm_names) for level in ("angle", "velocity", "acceleration")
    }
    out["max_abs_drift_rad"] = float(np.max(np.abs(q[-1] - q[0])))
    out["infeasible_steps"] = int(np.count_nonzero(infeasible))
    out["duration_s"] = float(t[-1] - t[0])
    return out
