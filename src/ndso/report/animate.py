"""An animation of a stored run: the arms drawing their paths (GIF through Pillow, MP4 where ffmpeg exists)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402

from ..exceptions import ConfigError  # noqa: E402
from ..result import SimulationResult, atomic_write  # noqa: E402
from ..robot import MultiArm  # noqa: E402
from .figures import ARM_COLOURS, _equal_box, _few_ticks  # noqa: E402
from .scene import drawn_paths, pedestal, scene_points  # noqa: E402

__all__ = ["animate", "animation_figure", "writable_file"]


def writable_file(out: str | os.PathLike) -> None:
    """Refuse (:class:`ConfigError`) a file that cannot be written: missing or read-only folder, a folder itself."""
    out = os.fspath(out)
    folder = os.path.dirname(os.path.abspath(out))
    if os.path.isdir(out):
        raise ConfigError(f"{out!r} is a folder; give a file name ending in .gif or .mp4")
    if not os.path.isdir(folder):
        raise ConfigError(f"cannot write {out!r}: no folder {folder!r}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot write {out!r}: the folder {folder!r} is not writable")


def animate(res: SimulationResult, system: MultiArm, out: str, title: str = "", frames: int = 80, fps: int = 20,
            progress: Callable[[int, int], None] | None = None) -> str:  # fmt: skip
    """Write an animation of the stored run ``res`` of ``system`` to ``out`` (.gif, or .mp4 when
    ffmpeg is installed): the arms with their pedestals, the desired paths dashed and the tracked
    paths drawn as they go, labelled axes [m]. Nothing is simulated. ``progress(i, n)`` (optional)
    is called as frame i of n is written."""
    ext = os.path.splitext(out)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise ConfigError(f"animation file must end in .gif or .mp4, got {out!r}")
    if ext == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError("writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
    fig, update, n = animation_figure(res, system, title, frames)
    anim = animation.FuncAnimation(fig, update, frames=n, blit=False)
    writer = animation.PillowWriter(fps=fps) if ext == ".gif" else animation.FFMpegWriter(fps=fps)

    def write(tmp: str) -> None:
        anim.save(tmp, writer=writer, progress_callback=progress)

    writable_file(out)
    try:
        atomic_write(out, write)
    except OSError as exc:
        raise ConfigError(f"cannot write {out!r}: {exc.strerror or exc}") from exc
    finally:
        plt.close(fig)
    return out


def animation_figure(res: SimulationResult, system: MultiArm, title: str = "", frames: int = 80):
    """(figure, update(frame), number of frames) of :func:`animate`: the scene and the function that
    moves the arms to a frame."""
    fig = plt.figure(figsize=(6, 5.5))
    ax = fig.add_subplot(projection="3d")
    idx = np.unique(np.linspace(0, len(res.t) - 1, frames).astype(int))
    lines, traces = [], []
    rd_all, r_all = drawn_paths(res, system)  # an untracked axis from forward kinematics
    for k, arm in enumerate(system.arms):
        col = ARM_COLOURS.get(arm.name, "k")
        rd = rd_all[:, 3 * k : 3 * k + 3]
        ped = pedestal(arm)
        ax.plot(ped[:, 0], ped[:, 1], ped[:, 2], color="0.4", lw=4)
        ax.plot(rd[:, 0], rd[:, 1], rd[:, 2], "k--", lw=0.6, label="desired r_d" if k == 0 else None)
        lines.append(ax.plot([], [], [], "-o", color=col, lw=2, ms=3)[0])
        traces.append(ax.plot([], [], [], color=col, lw=1.2, label=f"{arm.name}: tracked f(θ)")[0])
    _equal_box(ax, scene_points(res, system, paths=(rd_all, r_all)))
    _few_ticks(ax)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=7)
    head = ax.set_title("", fontsize=9)

    def update(f: int):
        i = idx[f]
        for k, arm in enumerate(system.arms):
            p = arm.frame_origins(res.q[i, system.arm_slice(k)])
            lines[k].set_data_3d(p[:, 0], p[:, 1], p[:, 2])
            r = r_all[: i + 1, 3 * k : 3 * k + 3]
            traces[k].set_data_3d(r[:, 0], r[:, 1], r[:, 2])
        head.set_text(f"{title}\nt = {res.t[i]:.2f} s".strip())
        return lines + traces

    return fig, update, len(idx)
