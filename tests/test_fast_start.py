"""A fast ``ndso run``: --no-figures writes the same numbers without any figure; the front door stays light."""

import json
import os
import subprocess
import sys

import numpy as np

from ndso.cli import main


def test_no_figures_writes_the_same_summary_and_series_without_figures(tmp_path, capsys):
    fast, full = tmp_path / "fast", tmp_path / "full"
    assert main(["run", "4.4", "--out", str(fast), "--quiet", "--no-figures"]) == 3  # the pseudo-inverse breaks a limit
    line_fast = capsys.readouterr().out
    assert main(["run", "4.4", "--out", str(full), "--quiet"]) == 3
    line_full = capsys.readouterr().out
    assert line_fast.replace(str(fast), "OUT") == line_full.replace(str(full), "OUT")
    assert line_fast.rstrip().endswith(f"wrote {fast / '4.4'}")  # the run folder, which `ndso view` takes
    files = {p.relative_to(fast).as_posix() for p in fast.rglob("*") if p.is_file()}
    assert {"4.4/result.npz", "4.4/setup.json", "4.4/trajectory.csv", "summary.json"} <= files
    assert not [f for f in files if f.endswith((".png", ".svg", ".pdf", ".html"))] and "report.md" not in files
    assert (full / "4.4" / "joints.png").is_file() and (full / "report.html").is_file()
    s_fast, s_full = (json.loads((d / "summary.json").read_text())["4.4"] for d in (fast, full))
    s_fast.pop("wall_time_s"), s_full.pop("wall_time_s")
    assert s_fast == s_full
    a, b = np.load(fast / "4.4" / "result.npz"), np.load(full / "4.4" / "result.npz")
    assert np.array_equal(a["q"], b["q"])
    # the CSV's rows written by two processes without figures, by one with them: the same bytes
    assert (fast / "4.4" / "trajectory.csv").read_bytes() == (full / "4.4" / "trajectory.csv").read_bytes()
    assert not [f for f in files if os.path.basename(f).startswith(".")]  # no part file left
    assert main(["view", str(fast)]) == 0  # the output folder of one run: its run is viewed
    assert capsys.readouterr().out.strip() == f"wrote {fast / '4.4' / 'view.html'}"


def test_help_does_not_import_numpy():
    code = "import sys; from ndso.cli import main; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_run_without_figures_and_the_sweep_package_do_not_import_matplotlib_or_dask():
    code = ("import sys, ndso.sweep, ndso.report.reproduce, ndso.report.figures; ndso.sweep.apply_params; "
            "heavy = ('matplotlib', 'dask', 'distributed', 'plotly'); "
            "print(sorted(m for m in heavy if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_every_public_submodule_is_an_attribute_after_import_ndso():
    """`ndso.outcome.classify`, `ndso.collision.Collision` (README) after a bare `import ndso`, which stays light."""
    import pathlib

    src = pathlib.Path(__file__).resolve().parents[1] / "src" / "ndso"
    public = sorted(p.stem for p in src.iterdir() if not p.name.startswith("_")
                    and (p.suffix == ".py" or (p / "__init__.py").is_file()))  # fmt: skip
    assert {"outcome", "collision", "metrics", "controller", "result", "disturbance", "estimation"} <= set(public)
    code = ("import sys, types, ndso; light = 'numpy' not in sys.modules; "
            f"missing = [m for m in {public!r} if not isinstance(getattr(ndso, m, None), types.ModuleType)]; "
            f"listed = set({public!r}) <= set(dir(ndso)) and set({public!r}) <= set(ndso.__all__); "
            "print(light, missing, listed)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "True [] True", out
    code = "import ndso; print(ndso.robot.urdf.urdf_arms.__name__)"  # the README's URDF line, after import ndso
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out == "urdf_arms\n"


def test_the_command_exits_with_main_s_status_and_complete_files(tmp_path):
    """``python -m ndso`` (console_main: main, then the garbage collector's heap frozen for a short exit)."""
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-m", "ndso", "run", "4.4", "--no-figures", "--out", str(out), "--quiet"],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 3, proc.stderr  # the pseudo-inverse breaks a limit: said in the exit status
    assert "limit-broken" in proc.stdout and proc.stderr == ""
    assert json.loads((out / "summary.json").read_text())["4.4"]["outcome"]["class"] == "limit-broken"
    rows = (out / "4.4" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == len(np.load(out / "4.4" / "result.npz")["t"]) + 1
    bad = subprocess.run([sys.executable, "-m", "ndso", "run", "no-such-id"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no-such-id" in bad.stderr


def test_dir_of_ndso_lists_its_public_names_not_its_helpers():
    import ndso

    public = {n for n in dir(ndso) if not n.startswith("__")}
    assert public == set(ndso.__all__) - {"__version__"}
    assert {"Controller", "simulate", "outcome"} <= public and not {"importlib", "annotations", "_LAZY"} & public
