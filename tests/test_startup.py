"""A fast start: what ``ndso run`` builds, imports and writes, and the one-draw PNG of ``report.figures.save``."""

import json
import subprocess
import sys

import numpy as np
import pytest

import ndso.config
from ndso.cli import main

QUICK = ["--set", "rho_v=200"]  # the file's own value, through the --set path


def _files(root):
    return {p.relative_to(root).as_posix() for p in root.rglob("*")}


def test_run_with_set_builds_the_experiment_once(tmp_path, monkeypatch, capsys):
    built = []
    real = ndso.config.build_experiment

    def counting(spec):
        built.append(spec["scheme"]["rho_v"])
        return real(spec)

    monkeypatch.setattr(ndso.config, "build_experiment", counting)
    monkeypatch.setattr(ndso.config.build, "build_experiment", counting)
    out = tmp_path / "o"
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert built == [200.0]  # once, with the override applied
    assert "wrote" in capsys.readouterr().out
    assert json.loads((out / "4.1-set4" / "setup.json").read_text())["experiment"]["scheme"]["rho_v"] == 200.0


def test_run_names_its_folder_after_the_set_values_and_refuses_a_bad_one(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "4.1-set4", *QUICK, "--quiet", "--no-figures"]) == 0
    assert (tmp_path / "runs" / "4.1-set4-rho_v200" / "summary.json").is_file()
    capsys.readouterr()
    assert main(["run", "4.1-set4", "--set", "solver=a/b", "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ndso: error: ") and len(err.strip().splitlines()) == 1


def test_unknown_experiment_and_missing_file_are_one_line(tmp_path, capsys):
    assert main(["run", "no-such-id", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown experiment 'no-such-id'" in err and "4.1-set4" in err
    assert main(["run", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "no experiment file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_one_run_leaves_no_empty_comparisons_folder(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert not (out / "comparisons").exists()
    assert not [f for f in _files(out) if f.startswith(".staging")]
    assert {"summary.json", "4.1-set4/result.npz", "tables"} <= _files(out)


def test_a_run_into_a_used_folder_leaves_no_stale_report(tmp_path):
    out = tmp_path / "o"
    (out / "comparisons").mkdir(parents=True)
    (out / "comparisons" / "old.png").write_bytes(b"an earlier run's figure")
    (out / "report.html").write_text("an earlier run's report")
    (out / "report.md").write_text("an earlier run's report")
    (out / "notes.txt").write_text("the user's own file")
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert not [n for n in ("comparisons", "report.html", "report.md") if (out / n).exists()]
    assert (out / "notes.txt").read_text() == "the user's own file"


def test_a_run_into_the_folder_of_other_runs_is_refused_before_it_runs(tmp_path, capsys):
    """`ndso run` into `ndso reproduce`'s folder would replace the summary and report of every
    other run: one line, exit 2, nothing written, the earlier summary as it was."""
    out = tmp_path / "o"
    out.mkdir()
    before = json.dumps({"4.2": {"outcome": {"class": "tracked"}}, "4.3": {"outcome": {"class": "tracked"}}})
    (out / "summary.json").write_text(before)
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "2 other run(s) (4.2, 4.3)" in err and "--out" in err
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert (out / "summary.json").read_text() == before


def test_a_run_keeps_what_it_did_not_write_under_its_id_or_as_summary(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "4.1-set4").write_text("the user's own file")
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 2
    assert "is not a run folder" in capsys.readouterr().err
    assert (out / "4.1-set4").read_text() == "the user's own file"
    (out / "4.1-set4").unlink()
    (out / "result.npz").write_bytes(b"")  # `ndso run 4.1-set4` into `ndso reproduce`'s results/4.1-set4
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 2
    assert "is a run folder (it holds result.npz)" in capsys.readouterr().err
    (out / "result.npz").unlink()
    (out / "summary.json").mkdir()
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 2
    assert "is not a summary written by ndso" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    (out / "summary.json").rmdir()
    (out / "summary.json").write_text('{"4.1-set4": {"x": 1}}')  # the run's id, but not ndso's entry
    assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 2
    assert "is not a summary written by ndso" in capsys.readouterr().err
    (out / "summary.json").unlink()
    for mine in ("tables/mine.txt", "report.md/notes.txt"):  # ndso's names, holding what ndso never writes
        (out / mine).parent.mkdir()
        (out / mine).write_text("the user's own file")
        assert main(["run", "4.1-set4", *QUICK, "--out", str(out), "--quiet", "--no-figures"]) == 2
        assert "is not one ndso wrote" in capsys.readouterr().err
        assert (out / mine).read_text() == "the user's own file"
        (out / mine).unlink()
        (out / mine).parent.rmdir()


def test_run_without_figures_loads_no_plotting_nor_cluster_library():
    """Neither the plotting and cluster libraries nor qpsolvers (with SciPy's sparse matrices) and
    scipy.optimize, which only the exact solver's calls need (their stand-ins live in ndso._lazy, not in
    sys.modules), nor scipy.linalg (Numba gets its BLAS from the extension modules loaded alone)."""
    code = (
        "import sys, tempfile; from ndso.cli import main; "
        "rc = main(['run', '4.1-set4', '--set', 'rho_v=200', '--out', tempfile.mkdtemp(), '--quiet', "
        "'--no-figures']); "
        "heavy = ('matplotlib', 'PIL', 'plotly', 'dask', 'distributed', 'ndso.sweep.runner', 'ndso.report.viewer', "
        "'scipy.optimize', 'scipy.sparse', 'scipy.linalg', 'qpsolvers', 'qpsolvers.problem', "
        "'qpsolvers.solve_problem'); "
        "loaded = [m for m in heavy if m in sys.modules] + [m for m in sys.modules if m.startswith('qpsolvers.')]; "
        "print(rc, sorted(set(loaded)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "0 []"


def test_the_exact_solver_loads_qpsolvers_when_it_solves():
    """The lazy imports of the exact solver still reach qpsolvers (DAQP) and scipy.optimize's
    bounded least squares: a QP whose box cuts the task gets the least-violation answer."""
    code = (
        "import sys, numpy as np; from ndso.solvers import get_solver; from ndso.scheme import QP; "
        "before = [m for m in ('scipy.optimize', 'qpsolvers.problem') if m in sys.modules]; "
        "n = 3; qp = QP(W=np.eye(n), d=np.zeros(n), C=np.ones((1, n)), h=np.array([6.0]), "
        "lower=-np.ones(n), upper=np.ones(n)); "
        "sol = get_solver('exact').solve(qp); "
        "print(before, [m for m in ('scipy.optimize', 'qpsolvers.problem') if m in sys.modules], "
        "sol.status.name, np.round(sol.x, 9).tolist())"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip().splitlines()[-1]
    assert line.startswith("[] ['scipy.optimize', 'qpsolvers.problem'] "), line
    assert line.endswith(" [1.0, 1.0, 1.0]"), line  # each joint on its upper bound: Cx = 3, nearest 6 in the box


def test_estimation_loads_scipy_only_when_a_filter_is_made():
    code = (
        "import sys, ndso.estimation as e; before = 'scipy.linalg' in sys.modules; "
        "e.steady_state(1e-3, 1e-4, None, 1.0); print(before, 'scipy.linalg' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.split() == ["False", "True"], proc.stderr


def test_experiments_lists_every_shipped_id_with_its_title(capsys):
    assert main(["experiments"]) == 0
    lines = capsys.readouterr().out.splitlines()
    ids = ndso.config.shipped_ids()
    assert [ln.split()[0] for ln in lines] == ids
    assert all(len(ln.split()) > 1 for ln in lines)


# --- report.figures.save: one draw, cropped like savefig(bbox_inches="tight") ---


def _tight_png(fig):
    import io

    from PIL import Image

    from ndso.report.figures import DPI

    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, bbox_inches="tight", format="png")
    buf.seek(0)
    return np.asarray(Image.open(buf).convert("RGB"))


def _figure(outside: bool = False):
    from ndso.report.figures import DPI, plt

    fig, ax = plt.subplots(figsize=(4, 3), dpi=DPI)
    t = np.linspace(0, 1, 400)
    ax.plot(t, np.sin(7 * t), color="tab:red")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("y [m]")
    ax.set_title("a title")
    if outside:
        ax.text(1.3, 0.5, "beyond the right edge", transform=ax.transAxes)
    else:
        fig.tight_layout()
    return fig


@pytest.mark.parametrize("outside", [False, True])
def test_saved_png_is_the_tight_figure_in_a_palette(tmp_path, outside):
    from PIL import Image

    from ndso.report.figures import DPI, PAD_INCHES, save

    ref = _tight_png(_figure(outside))
    path = save(_figure(outside), str(tmp_path / "f.png"))
    with Image.open(path) as im:
        assert im.mode == "P"
        got = np.asarray(im.convert("RGB"))
    assert abs(got.shape[0] - ref.shape[0]) <= 2 and abs(got.shape[1] - ref.shape[1]) <= 2
    h, w = min(got.shape[0], ref.shape[0]) - 2, min(got.shape[1], ref.shape[1]) - 2
    # the same picture: every pixel has its match within one pixel (a crop at whole pixels, where savefig
    # shifts the drawing by the fraction) up to the palette's rounding
    core = ref[1 : 1 + h, 1 : 1 + w].astype(int)
    diff = np.min([np.abs(got[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] - core).max(axis=2)
                   for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)  # fmt: skip
    assert (diff <= 24).mean() > 0.98
    ink = np.flatnonzero(np.any(got < 200, axis=2).any(axis=1)), np.flatnonzero(np.any(got < 200, axis=2).any(axis=0))
    pad = PAD_INCHES * DPI  # nothing cut: the content ends one pad before every edge, as with savefig's tight box
    for idx, n in zip(ink, got.shape[:2], strict=True):
        assert abs(idx[0] - pad) <= 2 and abs(n - 1 - idx[-1] - pad) <= 2, (idx[0], n - 1 - idx[-1], pad)
    red = (ref[..., 0] > 200) & (ref[..., 1] < 80)  # the curve is there, in its colour
    assert red.sum() > 200 and ((got[..., 0] > 200) & (got[..., 1] < 80)).sum() > 0.9 * red.sum()


def test_tight_layout_with_best_legends_is_matplotlibs_and_leaves_them_best():
    from ndso.report.figures import DPI, plt, tight_layout

    def figure():
        fig, axes = plt.subplots(1, 2, figsize=(6, 3), dpi=DPI)
        t = np.linspace(0, 1, 4001)
        for k, ax in enumerate(axes):
            for j in range(4):
                ax.plot(t, np.sin((3 + j) * t + k), label=f"curve {j}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("a label that is long enough [m]")
            ax.legend(loc="best" if k == 0 else None, fontsize=6)  # explicit "best", and the default
        return fig

    ref, fig = figure(), figure()
    ref.tight_layout()
    tight_layout(fig)
    keys = ("left", "right", "bottom", "top", "wspace", "hspace")
    assert [getattr(fig.subplotpars, k) for k in keys] == [getattr(ref.subplotpars, k) for k in keys]
    assert [ax.get_legend()._loc for ax in fig.axes] == [0, 0]  # placed by the draw, as before
    fig.canvas.draw(), ref.canvas.draw()
    assert np.array_equal(np.asarray(fig.canvas.buffer_rgba()), np.asarray(ref.canvas.buffer_rgba()))
    plt.close(fig), plt.close(ref)


def test_lazy_module_loads_on_first_attribute_and_refuses_a_missing_one():
    code = (
        "import sys; from ndso._lazy import lazy_module; m = lazy_module('qpsolvers'); "
        "before = any(k.startswith('qpsolvers.') for k in sys.modules); p = m.Problem; "
        "after = any(k.startswith('qpsolvers.') for k in sys.modules); "
        "print(before, after, p.__name__, lazy_module('qpsolvers') is m, lazy_module('json') is sys.modules['json'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "True", "Problem", "True", "True"]
    from ndso._lazy import lazy_module

    with pytest.raises(ModuleNotFoundError):
        lazy_module("ndso_no_such_module")


def test_lazy_module_reached_by_several_threads_at_once_imports_once():
    code = "\n".join([
        "import sys, threading",
        "from ndso._lazy import lazy_module",
        "m = lazy_module('qpsolvers')",
        "go, got = threading.Barrier(8), []",
        "def read():",
        "    go.wait()",
        "    got.append(m.Problem is sys.modules['qpsolvers'].Problem)",
        "ts = [threading.Thread(target=read) for _ in range(8)]",
        "[t.start() for t in ts]",
        "[t.join() for t in ts]",
        "print(len(got), all(got))",
    ])  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["8", "True"]


def test_lazy_function_imports_its_module_on_the_first_call_only():
    code = (
        "import sys; from ndso._lazy import lazy_function; f = lazy_function('fractions', 'gcd_free_name'); "
        "g = lazy_function('fractions', 'Fraction'); before = 'fractions' in sys.modules; x = g(3, 6); "
        "print(before, 'fractions' in sys.modules, x, g.__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "True", "1/2", "Fraction"]
    from ndso._lazy import lazy_function

    with pytest.raises(AttributeError):
        lazy_function("json", "no_such_function")()


def test_animate_of_an_experiment_says_how_to_make_a_run_folder(tmp_path, capsys):
    assert main(["animate", "4.1-set4"]) == 2
    err = capsys.readouterr().err.strip()
    assert "4.1-set4 is an experiment, not a stored run" in err and "ndso animate DIR/4.1-set4" in err
    assert main(["animate", str(tmp_path)]) == 2
    assert "is not a run folder" in capsys.readouterr().err
    assert main(["view", "4.1-set4"]) == 2
    assert "ndso view DIR/4.1-set4" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "missing")]) == 2
    assert f"{tmp_path / 'missing'} does not exist" in capsys.readouterr().err


def test_an_output_folder_of_several_runs_is_refused_with_their_names(tmp_path, capsys):
    for i in ("4.1-set1", "4.2"):
        (tmp_path / i).mkdir()
        (tmp_path / i / "result.npz").write_bytes(b"")
    (tmp_path / "summary.json").write_text('{"4.1-set1": {}, "4.2": {}}')
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds 2 runs" in err and str(tmp_path / "4.2") in err and len(err.splitlines()) == 1


def test_progress_line_left_open_on_a_terminal_is_ended_before_the_summary():
    import io

    from ndso.report.reproduce import ProgressLine

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    line = ProgressLine(stream)
    line("writing 4.2", None)
    line.close()
    line.close()  # once only
    assert stream.getvalue().endswith("writing 4.2\n") and stream.getvalue().count("\n") == 1
    line("done", 1.0, done=True)
    line.close()  # the line was ended already
    assert stream.getvalue().count("\n") == 2


def test_numba_gets_scipy_s_blas_without_all_of_scipy_linalg():
    """numba_blas_alone loads the two extension modules Numba asks for; Numba's BLAS and LAPACK calls
    work through them; a later ``import scipy.linalg`` is the whole package, with them bound on it."""
    code = (
        "import sys, numpy as np; from ndso._lazy import numba_blas_alone, load_alone; numba_blas_alone(); "
        "import numba; "
        "f = numba.njit(lambda a, b: (np.dot(a, b), np.linalg.solve(a, b))); "
        "d, s = f(2 * np.eye(3), np.ones(3)); "
        "alone = ('scipy.linalg' in sys.modules, 'numpy.f2py' in sys.modules, "
        "'scipy.linalg.cython_blas' in sys.modules, 'scipy.linalg.cython_lapack' in sys.modules); "
        "import scipy.linalg, scipy.linalg.cython_blas; "
        "bound = (scipy.linalg.cython_blas is sys.modules['scipy.linalg.cython_blas'], "
        "scipy.linalg.cython_lapack is sys.modules['scipy.linalg.cython_lapack'], "
        "'dgemm' in scipy.linalg.cython_blas.__pyx_capi__); "
        "print(alone, bound, d.tolist(), s.tolist(), scipy.linalg.solve(2 * np.eye(2), np.ones(2)).tolist(), "
        "load_alone('scipy.no_such_module'))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == (
        "(False, False, True, True) (True, True, True) [2.0, 2.0, 2.0] [0.5, 0.5, 0.5] [0.5, 0.5] None"
    )
