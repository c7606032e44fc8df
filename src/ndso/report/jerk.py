"""The figure of a run's jerk against its bound (the jerk bounds of docs/real-loops.md#jerk-bounds)."""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from ..metrics import jerk_rate
from ..result import SimulationResult
from .figures import plt, save

__all__ = ["jerk_series", "jerk_figure"]


def jerk_series(res: SimulationResult, arm: str) -> tuple[np.ndarray, np.ndarray]:
    """(t [s] (k−1,), max over the arm's joints of |θ⃛| [rad/s³] (k−1,)) between recorded samples.

    θ⃛ ≈ (θ̈(t_k) − θ̈(t_{k−1})) / (t_k − t_{k−1}), the same differences as ``Metrics.max_jerk``.
    """
    return res.t[1:], jerk_rate(res.t, res.ddq[:, res.arm_slice(arm)]).max(axis=1)


def jerk_figure(runs: Mapping[str, SimulationResult], path: str | os.PathLike, arm: str | None = None) -> None:
    """Plot max |θ⃛| over the joints of ``arm`` (default: the first) against time for each labelled run.

    The bound of every run whose limits have one is drawn as a dashed line (the smallest over
    the arm's joints). Written to ``path`` (PNG).
    """
    fig, ax = plt.subplots(figsize=(8, 3.2))
    bounds = set()
    for label, res in runs.items():
        name = arm or res.arm_names[0]
        t, jerk = jerk_series(res, name)
        ax.plot(t, jerk, lw=0.8, label=label)
        lim = res.limits[res.arm_names.index(name)]
        if lim.jerk is not None:
            bounds.add(float(np.min(lim.jerk)))
    for b in sorted(bounds):
        ax.axhline(b, color="k", ls="--", lw=1, label=f"bound {b:g} rad/s³")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max |θ⃛| over the joints [rad/s³]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, os.fspath(path))  # atomic, closed, the report's PNG palette
