"""An interactive 3-D view of a run: the arms as links and joints moving along their paths.

One self-contained HTML file (Plotly, embedded once, works offline): play/pause, a time
slider, rotate and zoom with the mouse, desired paths dashed and tracked paths solid.
``ndso view RUN_DIR`` writes it for a stored run (``result.npz`` and ``setup.json``) without
simulating again.
"""

from __future__ import annotations

import base64
import json
import os
import pkgutil
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..result import SimulationResult, atomic_write
from ..robot import MultiArm, SerialChain
from .scene import drawn_paths, pedestal, scene_points

__all__ = ["arms_from_setup", "viewer_spec", "viewer_figure", "write_viewer", "view_run", "viewer_div", "plotly_script",
           "load_run", "viewer_camera"]  # fmt: skip

#: arm colours, in the order of the arms (the first two match the report's figures)
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
#: animation frames of a viewer (the time series is subsampled to at most this many instants)
MAX_FRAMES = 120
#: points of each drawn path (the recorded series is subsampled to at most this many, keeping both ends)
MAX_PATH_POINTS = 1000
#: Plotly's default camera eye (in its normalised scene units, the axes' box spanning [-1, 1])
DEFAULT_EYE = (1.25, 1.25, 1.25)
#: the viewer's eye is this far off the paths' plane normal [deg], so that depth stays readable
EYE_TILT_DEG = 25.0


def arms_from_setup(system: dict) -> MultiArm:
    """The arms of a run from the ``system`` block of its ``setup.json`` (DH or joint-model rows)."""
    arms = system.get("arms") if isinstance(system, dict) else None
    if not isinstance(arms, list):
        raise ConfigError("setup.json does not describe the arms (no system.arms list)")
    return MultiArm([SerialChain.from_dict(arm) for arm in arms])


def _links(system: MultiArm, q: np.ndarray) -> list[np.ndarray]:
    """Per arm, the world positions [m] of its base, joint origins and end-effector (for drawing)."""
    return [system.arms[k].frame_origins(q[system.arm_slice(k)]) for k in range(system.n_arms)]


def _array(a: np.ndarray) -> dict:
    """A float series as plotly.js's typed-array form (little-endian float64, base64), as Plotly's
    own figure classes write a NumPy array."""
    data = np.ascontiguousarray(a, dtype="<f8").tobytes()
    return {"dtype": "f8", "bdata": base64.b64encode(data).decode("ascii")}


def _trace(pts: np.ndarray, **props) -> dict:
    return {**props, "x": _array(pts[:, 0]), "y": _array(pts[:, 1]), "z": _array(pts[:, 2]), "type": "scatter3d"}


def _template() -> dict:
    """Plotly's default template ("plotly"), as its figure classes embed it in every figure's layout."""
    return json.loads(pkgutil.get_data("plotly", "package_data/templates/plotly.json") or b"{}")


def viewer_camera(rd: np.ndarray) -> dict:
    """Plotly's ``layout.scene.camera`` that looks at the desired paths face-on, tilted a little.

    ``rd``: (n, 3·arms) the desired end-effector positions [m], one row per recorded instant (the
    run's ``rd``). The normal of the best-fit plane of every arm's points (each arm's path centred on
    its own mean, one SVD) gives the view direction, its sign chosen so that the eye is above the
    paths (z > 0; for a vertical plane, on the side of Plotly's default eye); the direction is then
    tilted by :data:`EYE_TILT_DEG` off the normal, half sideways and half in elevation (up when the
    normal is within 50° of horizontal, else down; for flat paths down at Plotly's default azimuth,
    never along ``up`` = z), so the paths are seen face-on and depth still reads. The eye is as far
    from the scene's centre as Plotly's default (|eye| ≈ 2.17, normalised units of the axes' box;
    ``center`` the box's centre, ``up`` = z). Paths on one line or one point (no plane), or with no
    finite point, give Plotly's default eye :data:`DEFAULT_EYE`.
    """
    default = np.asarray(DEFAULT_EYE, dtype=float)
    rd = np.asarray(rd, dtype=float)
    arms = [rd[:, 3 * k : 3 * k + 3] for k in range(rd.shape[1] // 3)] if rd.ndim == 2 else []
    arms = [p[np.all(np.isfinite(p), axis=1)] for p in arms]
    centred = [p - p.mean(axis=0) for p in arms if len(p)]
    eye = default
    if centred:
        _, sv, vt = np.linalg.svd(np.vstack(centred), full_matrices=False)
        if len(sv) == 3 and sv[0] > 1e-9 and sv[1] > 1e-3 * sv[0]:  # a plane (not one line or a point)
            n = vt[2]
            flip = n[2] < 0 if abs(n[2]) > 1e-6 else float(n @ default) < 0
            n = -n if flip else n
            z = np.array([0.0, 0.0, 1.0])
            side = np.cross(z, n)  # horizontal, across the view
            if np.linalg.norm(side) < 1e-6:  # the paths lie flat: look down at Plotly's default azimuth
                tilt = np.array([default[0], default[1], 0.0])
            else:
                up = z - n[2] * n  # in the plane of view, towards z
                # up for a normal within 50° of horizontal (the pentagrams' 45° plane, away from the
                # switch, so rounding cannot flip it), else down
                up_or_down = up if n[2] < np.sin(np.radians(50.0)) else -up
                tilt = up_or_down / np.linalg.norm(up_or_down) + side / np.linalg.norm(side)
            a = np.radians(EYE_TILT_DEG)
            direction = np.cos(a) * n + np.sin(a) * tilt / np.linalg.norm(tilt)
            eye = np.linalg.norm(default) * direction
    return {"eye": dict(zip("xyz", map(float, eye), strict=True)), "up": {"x": 0.0, "y": 0.0, "z": 1.0},
            "center": {"x": 0.0, "y": 0.0, "z": 0.0}}  # fmt: skip


def _decimals(t: np.ndarray) -> int:
    """Decimals that tell the instants ``t`` [s] apart (from their smallest spacing; 0 to 6)."""
    gaps = np.diff(np.asarray(t, dtype=float))
    gaps = gaps[gaps > 0]
    if not len(gaps):
        return 2
    return int(np.clip(np.ceil(-np.log10(gaps.min())), 0, 6))


def viewer_spec(res: SimulationResult, system: MultiArm, title: str = "") -> dict:
    """The viewer of the run as a plotly.js figure (``data``, ``layout``, ``frames``; plain JSON types):
    paths, the arms at every frame, a slider and play/pause. The same figure as :func:`viewer_figure`,
    written directly (Plotly's figure classes validate every property and take ≈1 s for this one).

    Positions are in metres, times in seconds. At most :data:`MAX_FRAMES` frames, spread over the
    recorded instants and always holding the first and the last (the run's final state); each frame
    is named by its instant ``t`` [s] exactly (``repr`` of the float). The slider's current value
    reads "t = … s of T s" (T the last recorded instant); its tick labels are left transparent,
    since Plotly draws only every few steps' labels, crowded and usually not the last one. The
    camera looks at the desired paths face-on, tilted a little (:func:`viewer_camera`)."""
    idx = np.unique(np.linspace(0, len(res.t) - 1, min(MAX_FRAMES, len(res.t))).astype(int))
    keep = np.unique(np.linspace(0, len(res.t) - 1, min(MAX_PATH_POINTS, len(res.t))).astype(int))
    static = []
    rd_all, r_all = drawn_paths(res, system)  # an untracked axis from forward kinematics
    for k, name in enumerate(res.arm_names):
        col = COLOURS[k % len(COLOURS)]
        rd, r = rd_all[keep, 3 * k : 3 * k + 3], r_all[keep, 3 * k : 3 * k + 3]
        static.append(_trace(rd, line={"color": "black", "dash": "dash", "width": 2}, mode="lines",
                             name=f"{name}: desired r_d"))  # fmt: skip
        static.append(_trace(r, line={"color": col, "width": 4}, mode="lines", name=f"{name}: tracked f(θ)"))
    for k, arm in enumerate(system.arms):
        foot, top = pedestal(arm)
        ends = {a: [float(foot[j]), float(top[j])] for j, a in enumerate("xyz")}
        static.append({"line": {"color": "#666666", "width": 10}, "mode": "lines",
                       "name": f"{res.arm_names[k]}: pedestal", "showlegend": k == 0, **ends,
                       "type": "scatter3d"})  # fmt: skip

    def arm_traces(i: int) -> list[dict]:
        out = []
        for k, pts in enumerate(_links(system, res.q[i])):
            col = COLOURS[k % len(COLOURS)]
            out.append(_trace(pts, line={"color": col, "width": 8}, marker={"color": col, "size": 4},
                              mode="lines+markers", name=f"{res.arm_names[k]}: arm"))  # fmt: skip
        return out

    n_static = len(static)
    arm_ids = list(range(n_static, n_static + system.n_arms))
    frames = [{"data": arm_traces(int(i)), "name": repr(float(res.t[i])), "traces": arm_ids} for i in idx]
    digits = _decimals(res.t[idx])
    labels = [f"{res.t[i]:.{digits}f}" for i in idx]
    everything = scene_points(res, system, paths=(rd_all, r_all))
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3) * 1.05
    axis = {f"{a}axis": {"title": {"text": f"{a} [m]"}, "range": [float(centre[j] - half), float(centre[j] + half)]}
            for j, a in enumerate("xyz")}  # fmt: skip
    step_ms = 1000.0 * float(res.t[idx[-1]] - res.t[idx[0]]) / max(len(idx) - 1, 1)
    play = {"frame": {"duration": step_ms, "redraw": True}, "fromcurrent": True, "transition": {"duration": 0}}
    template = _template()
    text_colour = template.get("layout", {}).get("font", {}).get("color", "#2a3f5f")
    layout = {
        "template": template,
        "scene": {**axis, "aspectmode": "cube", "camera": viewer_camera(rd_all)},
        "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
        "legend": {"x": 0.0, "y": 1.0},
        "title": {"text": title or "ndso run"},
        "updatemenus": [{
            "buttons": [
                {"args": [None, play], "label": "play", "method": "animate"},
                {"args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate"}], "label": "pause",
                 "method": "animate"},
            ],
            "direction": "left", "type": "buttons", "x": 0.05, "xanchor": "left", "y": 0.02, "yanchor": "bottom",
        }],
        "sliders": [{
            # Plotly shows a step's label both as the current value and as its tick label; the tick
            # labels are transparent (Plotly draws every few of them only, crowded, often not the last)
            "active": 0, "currentvalue": {"prefix": "t = ", "suffix": f" s of {labels[-1]} s",
                                          "font": {"color": text_colour}},
            "font": {"color": "rgba(0,0,0,0)"}, "len": 0.75,
            "steps": [{"args": [[f["name"]], {"frame": {"duration": 0, "redraw": True}, "mode": "immediate"}],
                       "label": label, "method": "animate"} for f, label in zip(frames, labels, strict=True)],
            "x": 0.2, "y": 0.02,
        }],
    }  # fmt: skip
    return {"data": static + arm_traces(int(idx[0])), "layout": layout, "frames": frames}


def viewer_figure(res: SimulationResult, system: MultiArm, title: str = ""):
    """:func:`viewer_spec` as a Plotly ``graph_objects.Figure`` (to change it with Plotly's API)."""
    import plotly.graph_objects as go

    return go.Figure(viewer_spec(res, system, title))


def _to_html(spec: dict, **options) -> str:
    """Plotly's HTML of the figure ``spec`` (``plotly.io.to_html``, the spec taken as it is)."""
    import plotly.io

    return plotly.io.to_html(spec, validate=False, auto_play=False, **options)


def write_viewer(res: SimulationResult, system: MultiArm, path: str | os.PathLike, title: str = "") -> str:
    """Write the viewer of ``res`` to ``path`` (self-contained HTML, atomically); return the path."""
    page = _to_html(viewer_spec(res, system, title), include_plotlyjs=True, full_html=True)

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(page)

    atomic_write(path, write)
    return os.fspath(path)


def plotly_script() -> str:
    """The Plotly library as one inline ``<script>`` (for a page embedding several viewers once)."""
    from plotly.offline import get_plotlyjs

    return f'<script type="text/javascript">{get_plotlyjs()}</script>'


def viewer_div(res: SimulationResult, system: MultiArm, title: str, div_id: str) -> str:
    """The viewer of ``res`` as an HTML fragment without the library (the page loads it once,
    :func:`plotly_script`)."""
    spec = viewer_spec(res, system, title)
    spec["layout"]["height"] = 620
    return _to_html(spec, include_plotlyjs=False, full_html=False, div_id=div_id)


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
    if target.suffix.lower() not in (".html", ".htm"):  # one HTML page: a browser opens it by its name
        raise ConfigError(f"the 3-D view is an HTML file: its name must end in .html, got {os.fspath(target)!r}")
    if not target.parent.is_dir():
        raise ConfigError(f"cannot write {target}: folder {target.parent} does not exist")
    try:
        return write_viewer(res, system, target, title)
    except OSError as exc:
        raise ConfigError(f"cannot write {target}: {exc.strerror or exc}") from None
