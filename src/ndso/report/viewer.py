"""An interactive 3-D view of a run: the arms as links and joints moving along their paths.

One self-contained HTML file (Plotly, embedded once, works offline): play/pause, a time
slider, rotate and zoom with the mouse, desired paths dashed and tracked paths solid.
``ndso view RUN_DIR`` writes it for a stored run (``result.npz`` and ``setup.json``) without
simulating again.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..result import SimulationResult, atomic_write
from ..robot import MultiArm, SerialChain
from .scene import pedestal, scene_points

__all__ = ["arms_from_setup", "viewer_figure", "write_viewer", "view_run", "viewer_div", "plotly_script",
           "load_run"]  # fmt: skip

#: arm colours, in the order of the arms (the first two match the report's figures)
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
#: animation frames of a viewer (the time series is subsampled to at most this many instants)
MAX_FRAMES = 120
#: points of each drawn path (the recorded series is subsampled to at most this many, keeping both ends)
MAX_PATH_POINTS = 1000


def arms_from_setup(system: dict) -> MultiArm:
    """The arms of a run from the ``system`` block of its ``setup.json`` (DH or joint-model rows)."""
    arms = system.get("arms") if isinstance(system, dict) else None
    if not isinstance(arms, list):
        raise ConfigError("setup.json does not describe the arms (no system.arms list)")
    return MultiArm([SerialChain.from_dict(arm) for arm in arms])


def _links(system: MultiArm, q: np.ndarray) -> list[np.ndarray]:
    """Per arm, the world positions [m] of its base, joint origins and end-effector (for drawing)."""
    return [system.arms[k].frame_origins(q[system.arm_slice(k)]) for k in range(system.n_arms)]


def viewer_figure(res: SimulationResult, system: MultiArm, title: str = ""):
    """A Plotly figure of the run: paths, the arms at every frame, a slider and play/pause."""
    import plotly.graph_objects as go

    idx = np.unique(np.linspace(0, len(res.t) - 1, min(MAX_FRAMES, len(res.t))).astype(int))
    keep = np.unique(np.linspace(0, len(res.t) - 1, min(MAX_PATH_POINTS, len(res.t))).astype(int))
    static = []
    for k, name in enumerate(res.arm_names):
        col = COLOURS[k % len(COLOURS)]
        rd, r = res.rd[keep, 3 * k : 3 * k + 3], res.r[keep, 3 * k : 3 * k + 3]
        static.append(go.Scatter3d(x=rd[:, 0], y=rd[:, 1], z=rd[:, 2], mode="lines", name=f"{name}: desired r_d",
                                   line={"color": "black", "dash": "dash", "width": 2}))  # fmt: skip
        static.append(go.Scatter3d(x=r[:, 0], y=r[:, 1], z=r[:, 2], mode="lines", name=f"{name}: tracked f(θ)",
                                   line={"color": col, "width": 4}))  # fmt: skip
    for k, arm in enumerate(system.arms):
        foot, top = pedestal(arm)
        static.append(go.Scatter3d(x=[foot[0], top[0]], y=[foot[1], top[1]], z=[foot[2], top[2]], mode="lines",
                                   name=f"{res.arm_names[k]}: pedestal", showlegend=k == 0,
                                   line={"color": "#666666", "width": 10}))  # fmt: skip

    def arm_traces(i: int) -> list:
        out = []
        for k, pts in enumerate(_links(system, res.q[i])):
            col = COLOURS[k % len(COLOURS)]
            out.append(go.Scatter3d(x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="lines+markers",
                                    name=f"{res.arm_names[k]}: arm", line={"color": col, "width": 8},
                                    marker={"size": 4, "color": col}))  # fmt: skip
        return out

    n_static = len(static)
    fig = go.Figure(data=static + arm_traces(int(idx[0])))
    arm_ids = list(range(n_static, n_static + system.n_arms))
    fig.frames = [go.Frame(data=arm_traces(int(i)), traces=arm_ids, name=f"{res.t[i]:.3f}") for i in idx]
    everything = scene_points(res, system)
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3) * 1.05
    axis = {f"{a}axis": {"title": f"{a} [m]", "range": [centre[j] - half, centre[j] + half]}
            for j, a in enumerate("xyz")}  # fmt: skip
    step_ms = 1000.0 * float(res.t[idx[-1]] - res.t[idx[0]]) / max(len(idx) - 1, 1)
    play = {"frame": {"duration": step_ms, "redraw": True}, "fromcurrent": True, "transition": {"duration": 0}}
    fig.update_layout(
        title=title or "ndso run",
        scene={**axis, "aspectmode": "cube"},
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        legend={"x": 0.0, "y": 1.0},
        updatemenus=[{
            "type": "buttons", "direction": "left", "x": 0.05, "y": 0.02, "xanchor": "left", "yanchor": "bottom",
            "buttons": [
                {"label": "play", "method": "animate", "args": [None, play]},
                {"label": "pause", "method": "animate",
                 "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate"}]},
            ],
        }],
        sliders=[{
            "active": 0, "x": 0.2, "len": 0.75, "y": 0.02, "currentvalue": {"prefix": "t = ", "suffix": " s"},
            "steps": [{"label": f.name, "method": "animate",
                       "args": [[f.name], {"frame": {"duration": 0, "redraw": True}, "mode": "immediate"}]}
                      for f in fig.frames],
        }],
    )  # fmt: skip
    return fig


def write_viewer(res: SimulationResult, system: MultiArm, path: str | os.PathLike, title: str = "") -> str:
    """Write the viewer of ``res`` to ``path`` (self-contained HTML, atomically); return the path."""
    fig = viewer_figure(res, system, title)

    def write(tmp: str) -> None:
        fig.write_html(tmp, include_plotlyjs=True, full_html=True, auto_play=False)

    atomic_write(path, write)
    return os.fspath(path)


def plotly_script() -> str:
    """The Plotly library as one inline ``<script>`` (for a page embedding several viewers once)."""
    from plotly.offline import get_plotlyjs

    return f'<script type="text/javascript">{get_plotlyjs()}</script>'


def viewer_div(res: SimulationResult, system: MultiArm, title: str, div_id: str) -> str:
    """The viewer of ``res`` as an HTML fragment without the library (the page loads it once,
    :func:`plotly_script`)."""
    fig = viewer_figure(res, system, title)
    fig.update_layout(height=620)
    return fig.to_html(include_plotlyjs=False, full_html=False, auto_play=False, div_id=div_id)


def load_run(run_dir: str | os.PathLike) -> tuple[SimulationResult, MultiArm, dict]:
    """(result, arms, setup) of the run stored in ``run_dir`` (``result.npz`` and ``setup.json``,
    written by ``ndso run``); :class:`ConfigError` when it is not such a folder."""
    run = Path(run_dir)
    npz, setup = run / "result.npz", run / "setup.json"
    if not npz.is_file() or not setup.is_file():
        raise ConfigError(f"{run} is not a run folder: it needs result.npz and setup.json (written by `ndso run`)")
    try:
        config = json.loads(setup.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{setup}: unreadable ({exc})") from None
    return SimulationResult.load(npz), arms_from_setup(config.get("system", {})), config


def view_run(run_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> str:
    """Write ``view.html`` (or ``out``) for the run stored in ``run_dir``; return its path."""
    run = Path(run_dir)
    res, system, config = load_run(run)
    title = config.get("experiment", {}).get("title") or config.get("experiment", {}).get("id", run.name)
    target = Path(out) if out is not None else run / "view.html"
    if not target.parent.is_dir():
        raise ConfigError(f"cannot write {target}: folder {target.parent} does not exist")
    try:
        return write_viewer(res, system, target, title)
    except OSError as exc:
        raise ConfigError(f"cannot write {target}: {exc.strerror or exc}") from None
