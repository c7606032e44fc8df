"""Figures in the spirit of the paper: 3-D views, joint series with their limits, errors, comparisons."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..result import SimulationResult, atomic_write  # noqa: E402
from ..robot import MultiArm  # noqa: E402

__all__ = ["figure_3d", "figure_joints", "figure_error", "figure_compare", "save", "draw_arms"]

ARM_COLOURS = {"L": "tab:blue", "R": "tab:red"}


def save(fig, path: str) -> str:
    """Save atomically and close; returns the path."""

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format=os.path.splitext(path)[1][1:])

    atomic_write(path, write)
    plt.close(fig)
    return path


def draw_arms(ax, system: MultiArm, q: np.ndarray, alpha: float = 1.0, pedestal: float = 0.315) -> None:
    """Draw every arm at the stacked configuration q [rad]: links, joints and a pedestal [m]."""
    for k, arm in enumerate(system.arms):
        pts = arm.frame_origins(q[system.arm_slice(k)])
        base = arm.transform_base_to_world[:3, 3]
        col = ARM_COLOURS.get(arm.name, "k")
        ax.plot([base[0], base[0]], [base[1], base[1]], [base[2] - pedestal, base[2]], color="0.4", lw=4, alpha=alpha)
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=col, ms=2.5, lw=2, alpha=alpha)


def figure_3d(res: SimulationResult, system: MultiArm, title: str, n_poses: int = 5):
    """Both arms at a few instants and both paths, desired (dashed) and tracked (solid)."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    idx = np.linspace(0, len(res.t) - 1, n_poses).astype(int)
    for j, i in enumerate(idx):
        draw_arms(ax, system, res.q[i], alpha=0.25 + 0.75 * (j == 0 or j == len(idx) - 1))
    for k, name in enumerate(res.arm_names):
        col = ARM_COLOURS.get(name, "k")
        rd, r = res.rd[:, 3 * k : 3 * k + 3], res.r[:, 3 * k : 3 * k + 3]
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color=col, lw=1.2, label=f"{name}: end-effector")
        ax.plot(rd[:, 0], rd[:, 1], rd[:, 2], "k--", lw=0.7)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    _equal_box(
        ax,
        np.vstack(
            [res.r.reshape(-1, 3)]
            + [arm.frame_origins(res.q[i, system.arm_slice(k)]) for i in idx for k, arm in enumerate(system.arms)]
        ),
    )
    return fig


def _equal_box(ax, pts: np.ndarray) -> None:
    """Axis limits that hold every point, with equal scale on x, y, z and the floor at z = 0."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo[2] = 0.0
    c, span = (lo + hi) / 2, float(np.max(hi - lo)) * 1.05
    ax.set_xlim(c[0] - span / 2, c[0] + span / 2)
    ax.set_ylim(c[1] - span / 2, c[1] + span / 2)
    ax.set_zlim(0.0, span)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=18, azim=-78)


def figure_joints(res: SimulationResult, title: str):
    """θ, θ̇, θ̈ of every joint over time (rows), one column per arm, limits dashed."""
    arms = res.arm_names
    fig, axes = plt.subplots(3, len(arms), figsize=(5 * len(arms), 8), sharex=True, squeeze=False)
    labels = [("q", "θ [rad]", "angle"), ("dq", "θ̇ [rad/s]", "velocity"), ("ddq", "θ̈ [rad/s²]", "acceleration")]
    for c, name in enumerate(arms):
        s = res.arm_slice(name)
        lim = res.limits[c]
        for r_i, (key, lab, level) in enumerate(labels):
            ax = axes[r_i, c]
            data = getattr(res, key)[:, s]
            lo, hi = getattr(lim, f"{level}_lower"), getattr(lim, f"{level}_upper")
            for j in range(data.shape[1]):
                (line,) = ax.plot(res.t, data[:, j], lw=1, label=f"{name}{j + 1}")
                if level == "angle":  # per-joint limits, drawn where a joint comes within 0.3 rad
                    for v in (lo[j], hi[j]):
                        if np.min(np.abs(data[:, j] - v)) < 0.3:
                            ax.axhline(v, color=line.get_color(), ls="--", lw=0.7)
            if level != "angle":
                for v in np.unique(np.concatenate([lo, hi])):
                    ax.axhline(v, color="k", ls="--", lw=0.6)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            if r_i == 0:
                ax.set_title(f"{title} — arm {name}", fontsize=9)
        axes[0, c].legend(fontsize=6, ncol=4, loc="best")
        axes[-1, c].set_xlabel("t [s]")
    return fig


def figure_error(res: SimulationResult, title: str):
    """Position error ε = r_d − f(θ) per axis, one panel per arm [m]."""
    arms = res.arm_names
    fig, axes = plt.subplots(1, len(arms), figsize=(5 * len(arms), 3.2), squeeze=False)
    for c, name in enumerate(arms):
        eps = res.position_error(name)
        ax = axes[0, c]
        for a, axis in enumerate("xyz"):
            ax.plot(res.t, eps[:, a], lw=1, label=f"ε_{axis}")
        ax.set_title(f"{title} — arm {name}", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("ε [m]")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return fig


def figure_compare(a: SimulationResult, b: SimulationResult, label_a: str, label_b: str, what: str, arm: str = "L"):
    """Side-by-side comparison of one quantity: ``ddq`` (with ±limits), ``error`` or ``drift``.

    Both panels share one y-scale (so a small error next to a large one looks small); the title says so.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, res, lab in zip(axes, (a, b), (label_a, label_b), strict=True):
        s = res.arm_slice(arm)
        if what == "ddq":
            for j in range(s.stop - s.start):
                ax.plot(res.t, res.ddq[:, s][:, j], lw=1, label=f"{arm}{j + 1}")
            lim = res.limits[res.arm_names.index(arm)]
            ax.axhline(lim.acceleration_upper.max(), color="k", ls="--", lw=0.7)
            ax.axhline(lim.acceleration_lower.min(), color="k", ls="--", lw=0.7)
            ax.set_ylabel("θ̈ [rad/s²]")
        elif what == "error":
            eps = res.position_error(arm)
            for k, axis in enumerate("xyz"):
                ax.plot(res.t, eps[:, k], lw=1, label=f"ε_{axis}")
            ax.set_ylabel("ε [m]")
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        else:  # drift: θ(t) − θ(0)
            d = res.q[:, s] - res.q[0, s]
            for j in range(d.shape[1]):
                ax.plot(res.t, d[:, j], lw=1, label=f"{arm}{j + 1}")
            ax.set_ylabel("θ(t) − θ(0) [rad]")
        ax.set_title(f"{lab} — arm {arm}", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=4)
    names = {"ddq": "joint accelerations", "error": "position error", "drift": "joint drift"}
    fig.suptitle(f"{label_a} vs {label_b}: {names.get(what, what)}, arm {arm} (shared y-scale)", fontsize=10)
    return fig
