"""The report's pages as a reader of the paper sees them: every figure the report draws has labelled
axes and x tick labels that do not overlap; excess insets, paper figure numbers, the stored-run
animation and the compile notice."""

import itertools
import json

import numpy as np
import pytest

import ndso.report.reproduce as rp
from ndso.cli import main
from ndso.report import figures as F
from ndso.report import parallel


def _all_axes(fig):
    """Every Axes of a figure, insets (child axes) included."""
    todo, seen = list(fig.axes), []
    while todo:
        ax = todo.pop()
        if ax not in seen:
            seen.append(ax)
            todo += list(getattr(ax, "child_axes", []))
    return seen


def unlabelled(fig) -> list[str]:
    """Axes of ``fig`` without a label: an axis is labelled when it or an Axes sharing it has one."""
    bad = []
    for ax in _all_axes(fig):
        if not ax.get_visible() or not ax.axison:
            continue
        if ax.get_label() == "<colorbar>":  # a colour bar labels its long axis
            if not (ax.get_xlabel() or ax.get_ylabel()):
                bad.append(f"colour bar {ax!r}")
            continue
        for n in "xyz" if hasattr(ax, "zaxis") else "xy":
            if getattr(ax, f"get_{n}label")():
                continue
            shared = getattr(ax, f"get_shared_{n}_axes")().get_siblings(ax) if n != "z" else [ax]
            if not any(getattr(s, f"get_{n}label")() for s in shared):
                bad.append(f"{n} axis of {ax.get_title()!r} ({fig.texts[0].get_text() if fig.texts else ''})")
    return bad


def overlapping_ticks(fig) -> list[str]:
    """X tick labels (and every axis of a 3-D Axes) whose drawn boxes overlap a neighbour's.

    The boxes are taken while the figure draws (a 3-D axis places its labels only then)."""
    from matplotlib.text import Text

    watched = {}
    for ax in _all_axes(fig):
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis) if hasattr(ax, "zaxis") else (ax.xaxis,):
            for tick in axis.get_major_ticks():
                watched[id(tick.label1)] = (ax, axis)
    boxes: dict = {}
    original = Text.draw

    def draw(self, renderer):
        original(self, renderer)
        if id(self) in watched and self.get_visible() and self.get_text():
            boxes.setdefault(watched[id(self)], []).append((self.get_text(), self.get_window_extent(renderer)))

    Text.draw = draw
    try:
        fig.canvas.draw()
    finally:
        Text.draw = original
    bad = []
    for (ax, _), drawn in boxes.items():
        for (ta, a), (tb, b) in itertools.combinations(drawn, 2):
            if a.overlaps(b):
                bad.append(f"{ax.get_title()!r}: tick labels {ta!r} and {tb!r} overlap")
                break
    return bad


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """Every figure ``reproduce`` draws for 4.1-set2 and 4.4 (with 4.3 and their comparison),
    checked as it is saved; returns (output folder, summary, {file name: problems})."""
    out = tmp_path_factory.mktemp("pages")
    problems: dict[str, list[str]] = {}
    original = rp.save

    def checking_save(fig, path):
        problems[path] = unlabelled(fig) + overlapping_ticks(fig)
        return original(fig, path)

    mp = pytest.MonkeyPatch()
    mp.setattr(rp, "save", checking_save)  # the comparisons
    mp.setattr(F, "save", checking_save)  # each run's four figures (report.figures.run_figures_*)
    mp.setattr(parallel, "can_fork", lambda: False)  # every figure saved in this process, where it is checked
    try:
        summary = rp.reproduce(out, only=["4.1-set2", "4.4"], jobs=1)
    finally:
        mp.undo()
    return out, summary, problems


def test_every_figure_of_the_report_has_labelled_axes_and_readable_ticks(drawn):
    _, _, problems = drawn
    kinds = {p.rsplit("/", 1)[-1] for p in problems}
    assert {"joints.png", "3d.png", "path.png", "error.png", "pinv_vs_ndso_acceleration.png"} <= kinds, kinds
    assert len(problems) >= 10  # 4 per experiment, 2 comparisons
    bad = {p: v for p, v in problems.items() if v}
    assert not bad, bad


def test_the_other_report_figures_have_labelled_axes():
    """The Monte Carlo and per-cycle figures (drawn from stored or made-up data: their axes, not their values)."""
    from ndso.report.cycles import figure_cycles, figure_drift_vs_duration
    from ndso.report.robustness import figure_margin, load_study

    figs = [figure_margin(load_study())]
    drift = {"cycles": 3, "period": 4.0, "cumulative": [1e-3, 1.1e-3, 1.2e-3], "per_cycle": [1e-3, 1e-4, 1e-4],
             "settle": 2.0, "after_settle": 1e-3}  # fmt: skip
    figs.append(figure_cycles({"4.1-cycles": drift}))
    figs.append(figure_drift_vs_duration([{"T": 3.0, "max_abs_drift_rad": 1e-3, "max_error_m": 1e-4},
                                          {"T": 4.0, "max_abs_drift_rad": 5e-4, "max_error_m": 1e-5}]))  # fmt: skip
    for fig in figs:
        assert not unlabelled(fig) + overlapping_ticks(fig)


def test_a_small_excess_gets_an_inset_with_its_limit_in_the_joints_colour(drawn):
    out, summary, _ = drawn
    from ndso.result import SimulationResult

    res = SimulationResult.load(out / "4.1-set2" / "result.npz")
    fig = F.figure_joints(res, "4.1-set2", "4.1-set2")
    insets = [c for ax in fig.axes for c in ax.child_axes]
    assert insets, "no inset on the acceleration excess"
    excess = summary["4.1-set2"]["max_limit_excess"]["acceleration"]
    texts = " ".join(t.get_text() for ins in insets for t in ins.texts)
    assert f"by {excess:.3f} rad/s²" in texts
    # the inset's y-range holds the limit and the peak, and is narrow enough that the excess fills it visibly
    for ins in insets:
        lo, hi = ins.get_ylim()
        limit = [ln for ln in ins.get_lines() if len(set(ln.get_ydata())) == 1]
        assert limit and lo < limit[0].get_ydata()[0] < hi
        assert (hi - lo) < 10 * excess
        curve_colours = {ln.get_color() for ln in ins.get_lines() if ln.get_linewidth() > 1.0 and ln not in limit}
        assert limit[0].get_color() in curve_colours  # the limit drawn in the colour of the joint that crosses it
    # data inside its limits gets none
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    inside = np.clip(res.ddq[:, :7], -6.0, 6.0)
    assert F.excess_inset(ax, res.t, inside, -6.0 * np.ones(7), 6.0 * np.ones(7), "θ̈", "rad/s²") is None
    assert not ax.child_axes
    plt.close(fig)


def test_limit_lines_take_their_joints_colour():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    lo = np.array([-0.5, -1.5, -1.5])
    hi = np.array([1.5, 1.5, 1.5])
    F._limit_lines(ax, lo, hi, "rad/s")
    by_value: dict[float, set] = {}
    for ln in ax.get_lines():
        by_value.setdefault(float(ln.get_ydata()[0]), set()).add(ln.get_color())
    assert by_value[-0.5] == {F.JOINT_COLOURS[0]}  # joint 1 alone
    assert by_value[-1.5] == {F.JOINT_COLOURS[1], F.JOINT_COLOURS[2]}  # joints 2, 3 share it, dashes in turn
    assert by_value[1.5] == {"k"}  # every joint: one black line
    plt.close(fig)


def test_report_pages_name_the_papers_figures(drawn):
    out, _, _ = drawn
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "The paper's: Fig. 4 (E, F: accelerations)." in md
    assert "The paper's: Fig. 10A (arm L's accelerations)." in md
    assert "pinv_vs_ndso_acceleration: the paper's Fig. 10A vs 10B" in md
    assert md.index("![4.1-set2 joints]") < md.index("![4.1-set2 3d]")  # a run over its limits shows it first
    html = (out / "report.html").read_text(encoding="utf-8")
    assert '<section id="4.1-set2">' in html and '<section id="4.4">' in html


def test_drawing_plane_of_a_tilted_star():
    u0, v0 = np.array([1.0, 0, 0]), np.array([0, 1, 1]) / np.sqrt(2)
    s = np.linspace(0, 2 * np.pi, 200)
    pts = np.array([0.1, 0.2, 0.9]) + np.outer(0.2 * np.cos(s), u0) + np.outer(0.1 * np.sin(3 * s), v0)
    c, u, v = F.drawing_plane(pts)
    assert np.allclose(u, u0, atol=1e-9) and np.allclose(v, v0, atol=1e-9)
    assert np.allclose((pts - c) @ np.cross(u, v), 0, atol=1e-12)


def test_animate_draws_a_stored_run_with_labels_and_pedestals(drawn, tmp_path, monkeypatch):
    from ndso.report.animate import animation_figure
    from ndso.report.viewer import load_run

    out, _, _ = drawn
    res, system, _ = load_run(out / "4.4")
    fig, update, n = animation_figure(res, system, "4.4", frames=5)
    update(n - 1)
    assert not unlabelled(fig)
    ax = fig.axes[0]
    base_z = [float(a.transform_base_to_world[2, 3]) for a in system.arms]
    pedestals = [ln for ln in ax.get_lines() if ln.get_linewidth() >= 4]
    assert sorted(float(np.ptp(ln.get_data_3d()[2])) for ln in pedestals) == pytest.approx(sorted(base_z))

    def no_simulation(*a, **k):
        raise AssertionError("ndso animate simulated again")

    import ndso.config

    monkeypatch.setattr(ndso.config.Experiment, "run", no_simulation, raising=False)
    gif = tmp_path / "a.gif"
    assert main(["animate", str(out / "4.4"), "--out", str(gif), "--quiet"]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames > 1


def test_animate_of_an_experiment_id_says_to_run_it_first(capsys):
    assert main(["animate", "4.2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ndso run 4.2" in err[0]


def test_first_run_notice_while_kernels_compile(tmp_path, monkeypatch):
    lines = []

    class Recorder(rp.ProgressLine):
        def __call__(self, text, fraction=None, done=False):
            lines.append(text)

    def stop(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(rp, "run_experiments", stop)
    monkeypatch.setattr(rp, "kernels_cached", lambda: False)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce(tmp_path, only=["4.2"], progress=Recorder())
    assert any("compiling" in t for t in lines)
    lines.clear()
    monkeypatch.setattr(rp, "kernels_cached", lambda: True)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce(tmp_path, only=["4.2"], progress=Recorder())
    assert not any("compiling" in t for t in lines)


def test_kernels_cached_looks_where_numba_keeps_the_qp_terms_index(tmp_path, monkeypatch):
    from ndso.scheme.terms import qp_terms

    index = tmp_path / "terms.qp_terms-96.py311.nbi"
    monkeypatch.setattr(qp_terms._cache._cache_file, "_index_path", str(index))
    assert not rp.kernels_cached()
    index.write_bytes(b"")
    assert rp.kernels_cached()


def test_run_says_it_compiles_before_the_experiment_is_built(tmp_path, monkeypatch, capsys):
    import ndso.config
    from ndso import cli

    def stop(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(rp, "kernels_cached", lambda: False)
    monkeypatch.setattr(ndso.config, "build_experiment", stop)
    assert cli.main(["run", "4.2", "--out", str(tmp_path / "out"), "--no-figures"]) == 130
    assert rp.COMPILE_NOTICE in capsys.readouterr().err


def test_reproduce_says_it_compiles_and_checks_its_folder_before_it_builds(tmp_path, monkeypatch, capsys):
    from ndso import cli

    def stop(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(rp, "kernels_cached", lambda: False)
    monkeypatch.setattr(rp, "load_experiment", stop)
    assert cli.main(["reproduce", "--only", "4.2", "--out", str(tmp_path / "a")]) == 130
    assert rp.COMPILE_NOTICE in capsys.readouterr().err
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "summary.json").write_text('{"4.3": {"outcome": {"class": "tracked"}}}')
    assert cli.main(["reproduce", "--only", "4.2", "--out", str(tmp_path / "b"), "--quiet"]) == 2  # not 130
    assert "other run(s) (4.3)" in capsys.readouterr().err


def test_viewer_axes_are_labelled(drawn):
    from ndso.report.viewer import load_run, viewer_figure

    out, _, _ = drawn
    res, system, setup = load_run(out / "4.1-set2")
    fig = viewer_figure(res, system, json.dumps(setup["experiment"]["id"]))
    scene = fig.layout.scene
    assert all(getattr(scene, f"{a}axis").title.text.endswith("[m]") for a in "xyz")


def test_reproduce_only_into_a_whole_run_says_which_folders_it_does_not_cover(tmp_path, monkeypatch, capsys):
    from ndso import cli

    for i in ("4.1-set4", "4.2"):
        (tmp_path / i).mkdir()
        (tmp_path / i / "result.npz").write_bytes(b"")
    fake = {"4.2": {"claims": [{"holds": True}], "outcome": {"class": "tracked"}}}
    monkeypatch.setattr(rp, "reproduce", lambda *a, **k: fake)
    assert cli.main(["reproduce", "--only", "4.2", "--out", str(tmp_path), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("1/1 claims hold")
    assert "cover 4.2 only" in err and "from an earlier run: 4.1-set4" in err and len(err.strip().splitlines()) == 1


def test_runs_spread_over_processes_say_at_once_what_is_under_way():
    from ndso.config import load_experiment

    lines = []
    out = rp.run_experiments([load_experiment("4.4"), load_experiment("4.1-set2")], lambda t, f=None, done=False:
                             lines.append(t), jobs=2)  # fmt: skip
    assert set(out) == {"4.4", "4.1-set2"}
    assert lines[0] == "running 2 runs on 2 processes, longest first"
    assert len(lines) == 3 and all("done at" in t for t in lines[1:])
