"""Figures in the layout of the paper's: 3-D views, joint series with their limits, errors, paths, comparisons.

Each figure says which of the paper's figures it corresponds to (:data:`PAPER_FIGURES`, panel
letters in :func:`paper_panel`). Joints keep one colour everywhere (:data:`JOINT_COLOURS`) and
their limit lines are drawn in it; where a run breaks a limit by a small amount, an inset zooms
on the largest excess with the limit drawn (:func:`excess_inset`).
"""

from __future__ import annotations

import io
import os
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..outcome import EXCESS_TOL
from ..result import SimulationResult, atomic_write
from .parallel import beside
from .scene import drawn_paths, pedestal, scene_points

if TYPE_CHECKING:  # the arms' kinematics (Numba kernels): a process that only draws never loads them
    from ..robot import MultiArm


class _Pyplot:
    """``matplotlib.pyplot`` (Agg backend), imported on first use: a run without figures never loads it."""

    def __getattr__(self, name: str) -> Any:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot

        return getattr(matplotlib.pyplot, name)


plt: Any = _Pyplot()


def MaxNLocator(n: int) -> Any:  # noqa: N802 (Matplotlib's name, imported on first use)
    """:class:`matplotlib.ticker.MaxNLocator` with at most ``n`` ticks."""
    from matplotlib.ticker import MaxNLocator as locator

    return locator(n)


__all__ = ["figure_3d", "figure_joints", "figure_error", "figure_path", "figure_compare", "save", "draw_arms",
           "excess_inset", "drawing_plane", "paper_panel", "tight_layout", "ArmsScene", "arms_scene", "run_figures",
           "run_figures_3d_path", "run_figures_joints_error", "PAPER_FIGURES", "JOINT_COLOURS", "ARM_COLOURS",
           "DPI"]  # fmt: skip

ARM_COLOURS = {"L": "tab:blue", "R": "tab:red"}
#: one colour per joint (joint j of every arm), the same in every figure
JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                 "tab:gray", "tab:olive", "tab:cyan")  # fmt: skip

#: experiment id → figure kind → the paper's figure showing the same quantities
PAPER_FIGURES: dict[str, dict[str, str]] = {
    "4.1-set1": {"3d": "Fig. 3A"},
    "4.1-set2": {"joints": "Fig. 4 (E, F: accelerations)"},
    "4.1-set3": {"error": "Fig. 6A, B"},
    "4.1-set4": {"3d": "Fig. 3B", "joints": "Fig. 5 (E, F: accelerations)", "error": "Fig. 7A, B"},
    "4.2": {"3d": "Fig. 8A", "path": "Fig. 8A", "joints": "Fig. 8B–G", "error": "Fig. 8H, I"},
    "4.3": {"3d": "Fig. 9A", "path": "Fig. 9A", "joints": "Fig. 9B–G", "error": "Fig. 9H, I"},
    "4.4": {"joints": "Fig. 10A (arm L's accelerations)", "error": "Fig. 10C (arm L)"},
    "4.5": {"joints": "Fig. 12A, B (accelerations)", "error": "Fig. 12C, D"},
}
#: the paper's panel letters: experiment id → {(kind, quantity, arm): panel}
_PANELS: dict[str, dict[tuple[str, str, str], str]] = {
    "4.1-set2": {("joints", "ddq", "L"): "4E", ("joints", "ddq", "R"): "4F", ("compare", "ddq", "L"): "4E"},
    "4.1-set3": {("error", "error", "L"): "6A", ("error", "error", "R"): "6B", ("compare", "error", "L"): "6A"},
    "4.1-set4": {("joints", "ddq", "L"): "5E", ("joints", "ddq", "R"): "5F",
                 ("error", "error", "L"): "7A", ("error", "error", "R"): "7B",
                 ("compare", "ddq", "L"): "5E", ("compare", "error", "L"): "7A"},
    "4.4": {("joints", "ddq", "L"): "10A", ("error", "error", "L"): "10C",
            ("compare", "ddq", "L"): "10A", ("compare", "error", "L"): "10C"},
    "4.3": {("compare", "ddq", "L"): "10B", ("compare", "error", "L"): "10D"},
    "4.5": {("joints", "ddq", "L"): "12A", ("joints", "ddq", "R"): "12B",
            ("error", "error", "L"): "12C", ("error", "error", "R"): "12D"},
}  # fmt: skip
for _exp, _fig in (("4.2", "8"), ("4.3", "9")):
    _rows = [(q, a) for q in ("q", "dq", "ddq") for a in ("L", "R")] + [("error", "L"), ("error", "R")]
    for (_q, _a), _c in zip(_rows, "BCDEFGHI", strict=True):
        _PANELS.setdefault(_exp, {})[("error" if _q == "error" else "joints", _q, _a)] = f"{_fig}{_c}"


def paper_panel(exp_id: str, kind: str, quantity: str, arm: str) -> str:
    """The paper's panel (e.g. "Fig. 8F") showing ``quantity`` of ``arm`` in a figure of ``kind``; "" if none."""
    p = _PANELS.get(exp_id, {}).get((kind, quantity, arm))
    return f"Fig. {p}" if p else ""


def _with_paper(text: str, panel: str) -> str:
    return f"{text}  [paper {panel}]" if panel else text


#: resolution of every saved figure [dots per inch]; the figures here are made at it (Matplotlib's text
#: layouts are then reused by the one draw that :func:`save` makes)
DPI = 110
#: blank margin kept around a figure's content when it is cropped [inch] (Matplotlib's for "tight")
PAD_INCHES = 0.1


def save(fig, path: str) -> str:
    """Save atomically and close; returns the path. A PNG is stored with a 256-colour palette
    (line plots look the same, the file is about a third: the report inlines every figure).

    A PNG is drawn once on Agg at :data:`DPI` and cropped to what is drawn plus :data:`PAD_INCHES`
    (the margin ``savefig(bbox_inches="tight")`` leaves, which draws twice, measures every artist
    and encodes a PNG that is decoded again for the palette); a figure drawn up to its canvas's
    edge, or not on Agg, is saved by ``savefig`` instead.
    """
    fmt = os.path.splitext(path)[1][1:]

    def write(tmp: str) -> None:
        if fmt != "png":
            fig.savefig(tmp, dpi=DPI, bbox_inches="tight", format=fmt)
            return
        from PIL import Image

        rgb = _drawn_rgb(fig)
        if rgb is None:
            buf = io.BytesIO()
            fig.savefig(buf, dpi=DPI, bbox_inches="tight", format="png", pil_kwargs={"compress_level": 1})
            buf.seek(0)
            with Image.open(buf) as im:
                rgb = im.convert("RGB")
        palette = rgb.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
        palette.save(tmp, format="png")

    atomic_write(path, write)
    plt.close(fig)
    return path


def _drawn_rgb(fig) -> Any:
    """The figure drawn once at :data:`DPI` on its Agg canvas and cropped to what is drawn on it plus
    :data:`PAD_INCHES` on every side (a PIL RGB image); None where the canvas is not Agg's, its
    background is not opaque, or the drawing reaches the canvas's edge (it may go on beyond)."""
    from matplotlib.colors import to_rgba
    from PIL import Image

    canvas = fig.canvas
    if not hasattr(canvas, "buffer_rgba"):
        return None
    if fig.dpi != DPI:
        fig.set_dpi(DPI)  # as savefig(dpi=DPI) does, for the whole draw
    background = np.round(np.asarray(to_rgba(fig.get_facecolor())) * 255).astype(np.uint8)
    if background[3] != 255:
        return None
    canvas.draw()
    rgba = np.ascontiguousarray(canvas.buffer_rgba())
    ink = rgba.view(np.uint32)[..., 0] != background.view(np.uint32)[0]  # a pixel is 4 bytes: one compare each
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    h, w = ink.shape
    if not len(rows) or rows[0] == 0 or cols[0] == 0 or rows[-1] == h - 1 or cols[-1] == w - 1:
        return None
    pad = round(PAD_INCHES * DPI)
    out = np.empty((rows[-1] - rows[0] + 1 + 2 * pad, cols[-1] - cols[0] + 1 + 2 * pad, 3), dtype=np.uint8)
    out[...] = background[:3]
    out[pad:-pad, pad:-pad] = rgba[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1, :3]
    return Image.fromarray(out)


def draw_arms(ax, system: MultiArm, q: np.ndarray, alpha: float = 1.0) -> None:
    """Draw every arm at the stacked configuration q [rad]: links, joints, and the pedestal from the
    floor (z = 0) up to its base (the base's height in the run's setup)."""
    for k, arm in enumerate(system.arms):
        _draw_arm(ax, arm.name, pedestal(arm), arm.frame_origins(q[system.arm_slice(k)]), alpha)


def _draw_arm(ax, name: str, ped: np.ndarray, pts: np.ndarray, alpha: float) -> None:
    """One arm: its pedestal ``ped`` (2, 3) and its frame origins ``pts`` joined by its links [m]."""
    ax.plot(ped[:, 0], ped[:, 1], ped[:, 2], color="0.4", lw=4, alpha=alpha)
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=ARM_COLOURS.get(name, "k"), ms=2.5, lw=2, alpha=alpha)


def _few_ticks(ax, n: int = 5) -> None:
    """At most ``n`` ticks per axis (3-D axes crowd their tick labels otherwise)."""
    for axis in (ax.xaxis, ax.yaxis, getattr(ax, "zaxis", None)):
        if axis is not None:
            axis.set_major_locator(MaxNLocator(n))


class ArmsScene(NamedTuple):
    """What :func:`figure_3d` draws of the arms, worked out beforehand from the run and its system (whose
    kinematics are Numba kernels), so that a process that only draws needs neither.

    ``poses``: per drawn instant, per arm (name, pedestal (2, 3), frame origins (m, 3)) [m];
    ``points``: the (k, 3) points the view must hold (:func:`ndso.report.scene.scene_points`) [m];
    ``rd``, ``r`` (k, 3K): the desired and tracked paths as drawn (:func:`ndso.report.scene.drawn_paths`:
    an untracked axis taken from forward kinematics) [m], or None where the run recorded every
    axis (the run's own are drawn).
    """

    poses: list[list[tuple[str, np.ndarray, np.ndarray]]]
    points: np.ndarray
    rd: np.ndarray | None = None
    r: np.ndarray | None = None


def arms_scene(res: SimulationResult, system: MultiArm, n_poses: int = 5) -> ArmsScene:
    """The arms of :func:`figure_3d` at ``n_poses`` instants spread over the run (the first and last among them)."""
    idx = np.linspace(0, len(res.t) - 1, n_poses).astype(int)
    poses = [[(arm.name, pedestal(arm), arm.frame_origins(res.q[i][system.arm_slice(k)]))
              for k, arm in enumerate(system.arms)] for i in idx]  # fmt: skip
    paths = drawn_paths(res, system)
    filled = paths[0] is not res.rd or paths[1] is not res.r  # else the run's own: not sent twice
    return ArmsScene(poses, scene_points(res, system, n_poses, paths), *(paths if filled else (None, None)))


def figure_3d(res: SimulationResult, system: MultiArm | ArmsScene, title: str, n_poses: int = 5, paper: str = ""):
    """Both arms at a few instants and both paths, desired (dashed) and tracked (solid). ``system``:
    the run's arms, or their :func:`arms_scene` worked out beforehand."""
    scene = system if isinstance(system, ArmsScene) else arms_scene(res, system, n_poses)
    fig = plt.figure(figsize=(7, 6), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    for j, arms in enumerate(scene.poses):
        for name, ped, pts in arms:
            _draw_arm(ax, name, ped, pts, alpha=0.25 + 0.75 * (j == 0 or j == len(scene.poses) - 1))
    for k, name in enumerate(res.arm_names):
        col = ARM_COLOURS.get(name, "k")
        rd_all, r_all = (res.rd, res.r) if scene.rd is None or scene.r is None else (scene.rd, scene.r)
        rd, r = rd_all[:, 3 * k : 3 * k + 3], r_all[:, 3 * k : 3 * k + 3]
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color=col, lw=1.2, label=f"{name}: end-effector")
        ax.plot(rd[:, 0], rd[:, 1], rd[:, 2], "k--", lw=0.7)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(_with_paper(title, paper), fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    _equal_box(ax, scene.points)
    _few_ticks(ax)
    return fig


def run_figures_3d_path(res: SimulationResult, scene: ArmsScene, title: str, exp_id: str,
                        files: dict[str, str]) -> None:  # fmt: skip
    """The 3-D and path figures of a run saved into ``files["3d"]``, ``files["path"]``."""
    save(figure_3d(res, scene, title, paper=PAPER_FIGURES.get(exp_id, {}).get("3d", "")), files["3d"])
    paths = None if scene.rd is None or scene.r is None else (scene.rd, scene.r)
    save(figure_path(res, title, exp_id, paths), files["path"])


def run_figures_joints_error(res: SimulationResult, title: str, exp_id: str, files: dict[str, str]) -> None:
    """The joint and error figures of a run saved into ``files["joints"]``, ``files["error"]``."""
    save(figure_joints(res, title, exp_id), files["joints"])
    save(figure_error(res, title, exp_id), files["error"])


def run_figures(res: SimulationResult, scene: ArmsScene, title: str, exp_id: str, files: dict[str, str]) -> None:
    """The four figures of a run (3-D, path, joints, error) saved into ``files`` (kind → path); the
    joint and error figures in a forked child meanwhile (:func:`ndso.report.parallel.beside`, whatever
    the load: this is the painter's job, whose parent only writes the series meanwhile)."""
    beside(lambda: run_figures_joints_error(res, title, exp_id, files),
           lambda: run_figures_3d_path(res, scene, title, exp_id, files), (files["joints"], files["error"]),
           busy=True)  # fmt: skip


def _equal_box(ax, pts: np.ndarray, floor: bool = True) -> None:
    """Axis limits that hold every point, with equal scale on x, y, z (and the floor at z = 0)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if floor:
        lo[2] = 0.0
    c, span = (lo + hi) / 2, max(float(np.max(hi - lo)), 1e-6) * 1.05
    ax.set_xlim(c[0] - span / 2, c[0] + span / 2)
    ax.set_ylim(c[1] - span / 2, c[1] + span / 2)
    ax.set_zlim(*((0.0, span) if floor else (c[2] - span / 2, c[2] + span / 2)))
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=18, azim=-78)


def _limit_lines(ax, lo: np.ndarray, hi: np.ndarray, unit: str) -> None:
    """Dashed limit lines in their joint's colour; a value every joint shares is one black line, so no
    joint seems to cross another joint's limit (joints sharing a value take turns along its dashes)."""
    n = len(lo)
    for vals in (lo, hi):
        for v in np.unique(vals):
            js = np.flatnonzero(vals == v)
            if len(js) == n:
                ax.axhline(v, color="k", ls="--", lw=0.7)
                # inside the band, just under the upper line and over the lower one: outside it the
                # text sat on the Axes' frame, which the shared limits put right by the line
                ax.annotate(f"{v:+g} {unit}, every joint", (1.0, v), xycoords=("axes fraction", "data"),
                            xytext=(-3, -3 if v > 0 else 3), textcoords="offset points", ha="right",
                            va="top" if v > 0 else "bottom", fontsize=6)  # fmt: skip
                continue
            for m, j in enumerate(js):
                ls = "--" if len(js) == 1 else (4 * m, (4, 4 * (len(js) - 1)))
                ax.axhline(v, color=JOINT_COLOURS[j % len(JOINT_COLOURS)], ls=ls, lw=0.9)


def excess_inset(ax, t: np.ndarray, data: np.ndarray, lo: np.ndarray, hi: np.ndarray, ylabel: str, unit: str,
                 prefix: str = "", focus: tuple | None = None) -> tuple | None:  # fmt: skip
    """Where a joint of ``data`` (k, n) leaves [lo, hi] by more than round-off, an inset zoomed on
    the largest excess, the limit drawn in that joint's colour. Returns the inset's focus
    (joint, limit, side ±1, excess, t0, t1), or None where nothing exceeds.

    With ``focus`` (another run's), the same window is drawn whatever this run does: a run that
    stays inside shows how close it comes. Room is made above (or below) the curves for the inset.
    """
    if focus is None:
        over, under = data - hi, lo - data
        ex = np.maximum(over, under)
        i, j = np.unravel_index(int(np.argmax(ex)), ex.shape)
        e = float(ex[i, j])
        if e <= EXCESS_TOL:
            return None
        v, s = (float(hi[j]), 1.0) if over[i, j] >= under[i, j] else (float(lo[j]), -1.0)
        # the stretch around the peak within 4 excesses of the limit, padded on both sides
        near = s * (data[:, j] - v) > -4 * e
        a = b = i
        while a > 0 and near[a - 1]:
            a -= 1
        while b < len(t) - 1 and near[b + 1]:
            b += 1
        pad = max(t[b] - t[a], 5 * (t[1] - t[0]) if len(t) > 1 else 1e-3)
        focus = (int(j), v, s, e, float(t[a] - pad), float(t[b] + pad))
    j, v, s, e, t0, t1 = focus
    upper = s > 0
    col = JOINT_COLOURS[j % len(JOINT_COLOURS)]
    side = "above" if upper else "below"
    if getattr(ax, "_ndso_room", None) != side:  # once per group of axes sharing y
        y_lo, y_hi = ax.get_ylim()
        span = y_hi - y_lo
        ax.set_ylim(*((y_lo, y_hi + 0.9 * span) if upper else (y_lo - 0.9 * span, y_hi)))
        for sib in ax.get_shared_y_axes().get_siblings(ax):
            sib._ndso_room = side
    box = (0.1, 0.6, 0.5, 0.36) if upper else (0.1, 0.1, 0.5, 0.36)
    ins = ax.inset_axes(box)
    w = (t >= t0) & (t <= t1)
    for k in range(data.shape[1]):
        ins.plot(t[w], data[w, k], lw=1.2 if k == j else 0.8, color=JOINT_COLOURS[k % len(JOINT_COLOURS)])
    ins.axhline(v, color=col, ls="--", lw=1.0)
    ins.fill_between(t[w], data[w, j], v, where=s * (data[w, j] - v) > 0, color=col, alpha=0.35, lw=0)
    ins.set_xlim(t0, t1)
    ins.set_ylim(*sorted((v - s * 4 * e, v + s * 1.8 * e)))
    ins.set_xlabel("t [s]", fontsize=6, labelpad=0)
    ins.set_ylabel(ylabel, fontsize=6, labelpad=0)
    ins.tick_params(labelsize=6, pad=1)
    ins.xaxis.set_major_locator(MaxNLocator(3))
    ins.yaxis.set_major_locator(MaxNLocator(3))
    mine = float(np.max(s * (data[w, j] - v))) if w.any() else float("-inf")
    by = f"{mine:.3f}" if mine >= 1e-3 else f"{mine:.2e}"
    text = (f"{prefix}{j + 1} exceeds its {v:+g} {unit}\nlimit by {by} {unit}" if mine > EXCESS_TOL
            else f"{prefix}{j + 1} reaches its {v:+g} {unit}\nlimit, never beyond")  # fmt: skip
    box_style = {"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1}
    ins.text(0.02, 0.97 if not upper else 0.03, text, transform=ins.transAxes, va="top" if not upper else "bottom",
             fontsize=7, color=col, bbox=box_style)  # fmt: skip
    ax.indicate_inset_zoom(ins, edgecolor="0.3")
    return focus


def figure_joints(res: SimulationResult, title: str, exp_id: str = ""):
    """θ, θ̇, θ̈ of every joint over time (rows), one column per arm, rows on shared scales; limits
    dashed in their joint's colour; an inset on the largest excess over an angle, velocity or
    acceleration limit."""
    arms = res.arm_names
    fig, axes = plt.subplots(3, len(arms), figsize=(5 * len(arms), 8.5), sharex=True, sharey="row", squeeze=False,
                             dpi=DPI)  # fmt: skip
    labels = [("q", "θ [rad]", "angle", "rad"), ("dq", "θ̇ [rad/s]", "velocity", "rad/s"),
              ("ddq", "θ̈ [rad/s²]", "acceleration", "rad/s²")]  # fmt: skip
    for c, name in enumerate(arms):
        s = res.arm_slice(name)
        lim = res.limits[c]
        for r_i, (key, lab, level, unit) in enumerate(labels):
            ax = axes[r_i, c]
            data = getattr(res, key)[:, s]
            lo, hi = getattr(lim, f"{level}_lower"), getattr(lim, f"{level}_upper")
            for j in range(data.shape[1]):
                col = JOINT_COLOURS[j % len(JOINT_COLOURS)]
                ax.plot(res.t, data[:, j], lw=1, color=col, label=f"{name}{j + 1}")
                if level == "angle":  # per-joint limits, drawn where a joint comes within 0.3 rad
                    for v in (lo[j], hi[j]):
                        if np.min(np.abs(data[:, j] - v)) < 0.3:
                            ax.axhline(v, color=col, ls="--", lw=0.7)
            if level != "angle":
                _limit_lines(ax, lo, hi, unit)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            panel = paper_panel(exp_id, "joints", key, name)
            if panel:
                ax.set_title(f"arm {name}: {lab.split(' ')[0]}  [paper {panel}]", fontsize=8)
            elif r_i == 0:
                ax.set_title(f"arm {name}", fontsize=9)
        axes[-1, c].set_xlabel("t [s]")
        # the joints' key under the column, outside the panels: inside, seven curves over the whole
        # run leave no corner free ("best" covered a curve of arm R in the pentagram)
        handles, names = axes[0, c].get_legend_handles_labels()
        axes[-1, c].legend(handles, names, fontsize=6, ncol=min(len(names), 7), loc="upper center",
                           bbox_to_anchor=(0.5, -0.22), frameon=False, handlelength=1.5)  # fmt: skip
    # insets last: the rows' shared y-limits are final only once every column is drawn
    for c, name in enumerate(arms):
        s, lim = res.arm_slice(name), res.limits[c]
        for r_i, (key, lab, level, unit) in enumerate(labels):
            excess_inset(axes[r_i, c], res.t, getattr(res, key)[:, s], getattr(lim, f"{level}_lower"),
                         getattr(lim, f"{level}_upper"), lab, unit, name)  # fmt: skip
    _suptitle(fig, title, PAPER_FIGURES.get(exp_id, {}).get("joints", ""))
    tight_layout(fig)
    return fig


def tight_layout(fig) -> None:
    """``fig.tight_layout()``, with every legend placed at "best" held in a corner of its Axes meanwhile.

    A legend inside its Axes does not change the tight box, wherever it sits inside; "best" counts
    every line's vertices under each of nine candidate boxes (≈0.1 s for a panel of seven 4,001-point
    curves), so it is worked out once, by the draw, on the final layout, as it would be anyway.
    """
    # Legend has no public getter of its location: _loc is read only (0 is "best"); it is set through set_loc
    held = [leg for ax in fig.axes if (leg := ax.get_legend()) is not None and leg._loc == 0]
    for leg in held:
        leg.set_loc("upper right")  # inside the Axes, as "best" always is
    try:
        fig.tight_layout()
    finally:
        for leg in held:
            leg.set_loc("best")


def _suptitle(fig, title: str, paper: str) -> None:
    fig.suptitle(f"{title}" + (f" — the paper's {paper}" if paper else " — not shown in the paper"), fontsize=10)


def figure_error(res: SimulationResult, title: str, exp_id: str = ""):
    """Position error ε = r_d − f(θ) per axis, one panel per arm on a shared scale [m]."""
    arms = res.arm_names
    fig, axes = plt.subplots(1, len(arms), figsize=(5 * len(arms), 3.4), squeeze=False, sharey=True, dpi=DPI)
    for c, name in enumerate(arms):
        eps = res.position_error(name)
        ax = axes[0, c]
        for a, axis in enumerate("xyz"):
            if np.isnan(eps[:, a]).all():  # an axis the task does not track: no error to draw
                continue
            ax.plot(res.t, eps[:, a], lw=1, label=f"ε_{axis}{name}")
        ax.set_title(_with_paper(f"arm {name}: ε_{name}", paper_panel(exp_id, "error", "error", name)), fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("ε [m]")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _suptitle(fig, title, PAPER_FIGURES.get(exp_id, {}).get("error", ""))
    tight_layout(fig)
    return fig


def drawing_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre, u, v) of the plane a path is drawn in [m]: the normal is the path's direction of least
    spread; u is world x projected on the plane (y where x is normal to it), v = n × u points up."""
    c = points.mean(axis=0)
    n = np.linalg.svd(points - c, full_matrices=False)[2][-1]
    for ref in np.eye(3)[[0, 1]]:
        u = ref - (ref @ n) * n
        if np.linalg.norm(u) > 0.1:
            break
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    if v[2] < 0 or (abs(v[2]) < 1e-12 and v[1] < 0):
        v = -v
    return c, u, v


def figure_path(res: SimulationResult, title: str, exp_id: str = "",
                paths: tuple[np.ndarray, np.ndarray] | None = None):  # fmt: skip
    """Per arm (columns): desired against tracked path in its drawing plane (top, with an inset at the
    largest error), and a 3-D close-up of both paths (bottom) [m]. ``paths``: (r_d, r) as drawn
    (:func:`ndso.report.scene.drawn_paths`; needed where a task leaves an axis untracked), else the
    run's recorded ones."""
    arms = res.arm_names
    rd_all, r_all = paths if paths is not None else (res.rd, res.r)
    fig = plt.figure(figsize=(5 * len(arms), 9), dpi=DPI)
    for k, name in enumerate(arms):
        col = ARM_COLOURS.get(name, "k")
        rd, r = rd_all[:, 3 * k : 3 * k + 3], r_all[:, 3 * k : 3 * k + 3]
        c, u, v = drawing_plane(rd)
        pd, pa = np.c_[(rd - c) @ u, (rd - c) @ v], np.c_[(r - c) @ u, (r - c) @ v]
        ax = fig.add_subplot(2, len(arms), k + 1)
        ax.plot(pd[:, 0], pd[:, 1], "k--", lw=1.0, label="desired r_d")
        ax.plot(pa[:, 0], pa[:, 1], color=col, lw=1.0, alpha=0.8, label="tracked f(θ)")
        ax.plot(*pd[0], "ko", ms=4, label="start")
        ax.set_aspect("equal", adjustable="datalim")
        _few_ticks(ax)
        err = float(np.max(np.linalg.norm(rd - r, axis=1)))
        size = float(np.max(np.ptp(pd, axis=0)))
        note = f"largest error {err:.2e} m" + (" (the curves coincide at this scale)" if err < 2e-3 * size else "")
        ax.set_xlabel(f"u [m], along {_vec(u)}")
        ax.set_ylabel(f"v [m], along {_vec(v)}")
        head = _with_paper(f"arm {name}: in the drawing plane", PAPER_FIGURES.get(exp_id, {}).get("path", ""))
        ax.set_title(f"{head}\n{note}", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left")
        ax3 = fig.add_subplot(2, len(arms), len(arms) + k + 1, projection="3d")
        ax3.plot(rd[:, 0], rd[:, 1], rd[:, 2], "k--", lw=0.9, label="desired r_d")
        ax3.plot(r[:, 0], r[:, 1], r[:, 2], color=col, lw=1.2, alpha=0.8, label="tracked f(θ)")
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]")
        ax3.set_title(f"arm {name}: close-up in 3-D", fontsize=9)
        _equal_box(ax3, np.vstack([rd, r]), floor=False)
        _few_ticks(ax3, 4)
        ax3.tick_params(labelsize=7)
        ax3.legend(fontsize=7, loc="upper left")
    _suptitle(fig, title, PAPER_FIGURES.get(exp_id, {}).get("path", ""))
    tight_layout(fig)
    return fig


def _vec(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{c:.2f}" for c in np.round(x, 2) + 0.0) + ")"


def figure_compare(a: SimulationResult, b: SimulationResult, label_a: str, label_b: str, what: str, arm: str = "L",
                   paper: str = ""):  # fmt: skip
    """Side-by-side comparison of one quantity: ``ddq`` (with ±limits), ``error`` or ``drift``.

    Both panels share one y-scale (so a small error next to a large one looks small); the title says so.
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True, dpi=DPI)
    for ax, res, lab in zip(axes, (a, b), (label_a, label_b), strict=True):
        s = res.arm_slice(arm)
        if what == "ddq":
            for j in range(s.stop - s.start):
                ax.plot(res.t, res.ddq[:, s][:, j], lw=1, color=JOINT_COLOURS[j % len(JOINT_COLOURS)],
                        label=f"{arm}{j + 1}")  # fmt: skip
            lim = res.limits[res.arm_names.index(arm)]
            _limit_lines(ax, lim.acceleration_lower, lim.acceleration_upper, "rad/s²")
            ax.set_ylabel("θ̈ [rad/s²]")
        elif what == "error":
            eps = res.position_error(arm)
            for k, axis in enumerate("xyz"):
                ax.plot(res.t, eps[:, k], lw=1, label=f"ε_{axis}{arm}")
            ax.set_ylabel("ε [m]")
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        else:  # drift: θ(t) − θ(0)
            d = res.q[:, s] - res.q[0, s]
            for j in range(d.shape[1]):
                ax.plot(res.t, d[:, j], lw=1, color=JOINT_COLOURS[j % len(JOINT_COLOURS)], label=f"{arm}{j + 1}")
            ax.set_ylabel("θ(t) − θ(0) [rad]")
        ax.set_title(_with_paper(f"{lab} — arm {arm}", paper_panel(lab, "compare", what, arm)), fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    if what == "ddq":  # after both panels (the shared y-limits are final): the excess, and the other run there
        focus = None
        for ax, res in (*zip(axes, (a, b), strict=True), (axes[0], a)):
            lim = res.limits[res.arm_names.index(arm)]
            if focus is None or not ax.child_axes:
                f = excess_inset(ax, res.t, res.ddq[:, res.arm_slice(arm)], lim.acceleration_lower,
                                 lim.acceleration_upper, "θ̈ [rad/s²]", "rad/s²", arm, focus)  # fmt: skip
                focus = focus or f
    axes[0].legend(fontsize=6, ncol=4, loc="lower right")
    names = {"ddq": "joint accelerations", "error": "position error", "drift": "joint drift"}
    head = f"{label_a} vs {label_b}: {names.get(what, what)}, arm {arm} (shared y-scale)"
    fig.suptitle(head + (f" — the paper's {paper}" if paper else ""), fontsize=10)
    tight_layout(fig)
    return fig
