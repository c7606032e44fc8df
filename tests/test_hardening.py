"""Hostile or careless input: each class refused with one line, exit 2 (or 130), no traceback,
nothing outside --out and no partial result folder."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import ndso.report.reproduce  # noqa: F401
import ndso.sweep  # noqa: F401
from ndso.cli import main
from ndso.config import build_experiment, load_experiment, load_yaml, validate_experiment
from ndso.exceptions import ConfigError
from ndso.solvers.registry import get_solver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SQUARE = open(os.path.join(ROOT, "examples", "my_square.yaml"), encoding="utf-8").read()
load_experiment(os.path.join(ROOT, "examples", "my_square.yaml"))  # the one-off loading of compiled kernels


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip("\n")
    assert err.count("\n") == 0 and "Traceback" not in err, err
    return err


def refused(tmp_path, capsys, text: str, *extra: str) -> str:
    f = tmp_path / "bad.yaml"
    f.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet", *extra]) == 2
    assert not out.exists()  # nothing partial
    return one_line(capsys)


LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)


@pytest.mark.parametrize(
    "text, message",
    [
        (LAUGHS, "values once aliases are expanded"),
        ("id: &a [*a]\n", "an alias refers to a value that contains it"),
        ("id: " + "[" * 3000 + "]" * 3000 + "\n", "nested deeper than 32 levels"),
        ("id: " + "9" * 400 + "\n", "has more than 64 characters"),
        ("id: " + "9" * 30 + "\n", "out of range"),
        ("id: !!python/object/apply:os.system [echo]\n", "cannot read value"),
    ],
    ids=["alias-bomb", "self-alias", "deep-nesting", "huge-int-text", "huge-int", "python-tag"],
)
def test_bad_yaml_is_bounded_with_file_and_line(tmp_path, capsys, text, message):
    err = refused(tmp_path, capsys, text)  # the messages name the bound that stopped the expansion
    assert message in err and "bad.yaml:" in err


@pytest.mark.parametrize(
    "old, new, quoted",
    [("rho_v: 200", "rho_v: [1, 2]", "got [1, 2]"), ("separation: 1.0", "separation: {a: 1}", "got {'a': 1}")],
)
def test_a_list_or_mapping_where_a_number_belongs_is_quoted_as_the_file_writes_it(tmp_path, capsys, old, new, quoted):
    assert old in SQUARE
    err = refused(tmp_path, capsys, SQUARE.replace(old, new, 1))
    assert err.endswith(quoted) and "bad.yaml:" in err and "Located" not in err


@pytest.mark.parametrize(
    "expr, message",
    [("(" * 150 + "1" + ")" * 150, "longer than 200"), ("-" * 100 + "pi", "nests deeper"),
     ("1" + "*1" * 40, "nests deeper"), ("9" * 40, "out of range"), ("1/0", "divides by zero")],
)  # fmt: skip
def test_bad_expressions_are_config_errors(tmp_path, capsys, expr, message):
    state = f"initial_state: {{L: ['{expr}', 0, 0, 0, 0, 0, 0], R: [0, 0, 0, 0, 0, 0, 0]}}"
    text = SQUARE.replace("initial_state: s4.1", state)
    err = refused(tmp_path, capsys, text)
    assert message in err and "bad.yaml:" in err


def test_budget_refuses_a_huge_run_before_allocating(tmp_path, capsys, monkeypatch):
    """Refused by arithmetic on the grid when the experiment is built: the run never starts."""
    import ndso.config.build

    def no_run(*a, **k):
        raise AssertionError("the run was started")

    monkeypatch.setattr(ndso.config.build, "simulate", no_run)
    text = SQUARE.replace("duration: 2.0, record_dt", "duration: 1.0e12, record_dt")
    err = refused(tmp_path, capsys, text)
    assert "above the ceiling of 1,000,000" in err and "NDSO_MAX_SAMPLES" in err
    from ndso.timegrid import time_grid

    with pytest.raises(ConfigError, match="NDSO_MAX_SAMPLES"):
        time_grid(1e7, 1e-3, 1e-3)  # the Python API guard: 1e10 samples


CROSSING = open(os.path.join(ROOT, "examples", "crossing_arms.yaml"), encoding="utf-8").read()


@pytest.mark.parametrize(
    "text, message",
    [
        # the crossing hands collide mid-run: recorded every 4 s, only t = 0 and T were judged ("tracked")
        (CROSSING.replace("record_dt: 0.001", "record_dt: 4.0"),
         "bad.yaml:18: simulation.record_dt = 4 s is coarser than the control period control_dt = 0.001 s"),
        (CROSSING.replace("record_dt: 0.001", "record_dt: 0.002"), "set simulation.record_dt to at most 0.001 s"),
        (SQUARE.replace("record_dt: 0.001", "record_dt: 5"),
         "simulation.record_dt = 5 s is coarser than ndso.simulation.MAX_RECORD_DT = 0.01 s"),
        (SQUARE.replace("record_dt: 0.001", "record_dt: 0.02"), "outcomes are judged on the recorded samples only"),
    ],
    ids=["sampled-4s", "sampled-2-periods", "network-5s", "network-20ms"],
)  # fmt: skip
def test_a_record_dt_that_would_hide_failures_is_refused(tmp_path, capsys, monkeypatch, text, message):
    """Outcomes are judged on the recorded samples: a sampled run records every QP, a network run at 10 ms at most."""
    import ndso.config.build

    def no_run(*a, **k):
        raise AssertionError("the run was started")

    monkeypatch.setattr(ndso.config.build, "simulate", no_run)
    err = refused(tmp_path, capsys, text)
    assert message in err, err


EULER_1E4 = "network_integrator: euler, network_dt: 1.0e-4"  # 16x the step explicit Euler is stable at


def test_a_too_long_explicit_euler_step_is_bad_input_not_a_divergence(tmp_path, capsys, monkeypatch):
    """Refused when the experiment is built (exit 2, one line, no summary.json), not reported as diverged (exit 4)."""
    import ndso.config.build

    def no_run(*a, **k):
        raise AssertionError("the run was started")

    monkeypatch.setattr(ndso.config.build, "simulate", no_run)
    text = SQUARE.replace("network_integrator: bdf2, network_dt: 2.0e-4", EULER_1E4)
    err = refused(tmp_path, capsys, text)
    assert "bad.yaml:14: network_dt = 0.0001 s is too long for explicit Euler" in err and "use network_dt <" in err
    assert "diverged" not in err


def test_an_explicit_euler_step_refused_during_the_run_writes_nothing(tmp_path, capsys, monkeypatch):
    """The in-run refusal (here: the checks before the run skipped) is bad input too: exit 2, no summary.json."""
    import ndso.config.build
    import ndso.network.integrate

    for module in (ndso.config.build, ndso.network.integrate):
        monkeypatch.setattr(module, "check_euler_step", lambda *a: None)
    text = SQUARE.replace("network_integrator: bdf2, network_dt: 2.0e-4", EULER_1E4)
    err = refused(tmp_path, capsys, text, "--no-figures")
    assert "network_dt = 0.0001 s is too long for explicit Euler at t = " in err and "diverged" not in err
    assert "at t = 0.0000 s" not in err  # the in-run check, after the first steps


@pytest.mark.parametrize("ident", ["/tmp/evil", "../../evil", "..", "a\x00b", "a\\b", ""])
def test_ids_that_are_not_one_file_name_are_refused(tmp_path, capsys, ident):
    text = SQUARE.replace("id: my-square", f"id: {ident!r}".replace("'", '"').replace("\\x00", "\\0"))
    err = refused(tmp_path, capsys, text)
    assert "id" in err
    assert sorted(os.listdir(tmp_path)) == ["bad.yaml"]


def test_arm_names_and_sweep_names_are_file_names(tmp_path, capsys):
    text = SQUARE.replace("  L: {waypoints", '  "../L": {waypoints')
    assert "arm name" in refused(tmp_path, capsys, text)
    f = tmp_path / "s.yaml"
    f.write_text('sweep: "../../x"\nbase: "4.2"\ngrid: {alpha: [4]}\n')
    assert main(["sweep", str(f), "--quiet"]) == 2
    assert "path separator" in one_line(capsys)
    assert main(["run", "4.2", "--set", "solver=../../x", "--quiet"]) == 2
    one_line(capsys)


@pytest.mark.parametrize(
    "solver, message",
    [("{name: exact, gamma: 1.0e5}", "solver 'exact' takes no option 'gamma'; its options: backend, infeasible_tol"),
     ("{name: 'exact:osqp'}", "unknown qpsolvers backend 'osqp'"),
     ("{name: 'exact:daqp', gamma: 1.0}", "solver 'exact:daqp' takes no option 'gamma'; its options: infeasible_tol"),
     ("{name: pinv, seed: 3}", "has no randomness")],
)  # fmt: skip
def test_solver_options_are_checked_per_solver(tmp_path, capsys, solver, message):
    text = SQUARE.replace("solver: {name: lvi-pdnn, gamma: 1.0e5}", f"solver: {solver}")
    err = refused(tmp_path, capsys, text)
    assert message in err and "bad.yaml:13" in err


def test_every_solver_option_a_refusal_lists_can_be_given_in_a_file(tmp_path):
    """What "its options: …" lists, the file takes (the Python API's warm starts aside)."""
    from ndso.config.keys import SOLVER_KEYS, SOLVER_OPTIONS_NOT_IN_FILES
    from ndso.solvers.registry import solver_option_names

    names = ("lvi-pdnn", "lvi-pdnn-perturbed", "pinv", "exact", "dual-newton")
    listed = {o for n in names for o in solver_option_names(n)} - set(SOLVER_OPTIONS_NOT_IN_FILES)
    assert listed <= set(SOLVER_KEYS), sorted(listed - set(SOLVER_KEYS))
    for solver, given in (("{name: exact, infeasible_tol: 1.0e-6}", {"infeasible_tol": 1e-6}),
                          ("{name: lvi-pdnn, tol: 1.0e-10, max_steps: 1000}", {"tol": 1e-10, "max_steps": 1000}),
                          ("{name: dual-newton, tol: 1.0e-11, max_iter: 30, fallback: daqp}",
                           {"tol": 1e-11, "max_iter": 30, "fallback": "daqp"})):  # fmt: skip
        path = tmp_path / "s.yaml"
        path.write_text(SQUARE.replace("solver: {name: lvi-pdnn, gamma: 1.0e5}", f"solver: {solver}"))
        exp = load_experiment(str(path))
        assert {k: exp.solver_options[k] for k in given} == given
        built = get_solver(exp.solver, **exp.solver_options)
        assert all(getattr(built, k) == v for k, v in given.items() if k != "fallback")


def test_a_seed_needs_a_solver_with_randomness(tmp_path, capsys):
    assert "has no randomness" in refused(tmp_path, capsys, SQUARE + "seed: 3\n")
    assert main(["run", "4.2", "--seed", "3", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = one_line(capsys)
    assert err.startswith("ndso: error: --seed 3: ") and "solver 'lvi-pdnn' has no randomness" in err
    assert ".yaml" not in err  # the option, not the file
    assert not (tmp_path / "o").exists()
    f = tmp_path / "s.yaml"
    f.write_text('sweep: s\nbase: "4.2"\nseeds: {count: 2}\n')
    assert main(["sweep", str(f), "--quiet", "--out", str(tmp_path / "sw")]) == 2
    assert "no randomness" in one_line(capsys) and not (tmp_path / "sw").exists()
    with pytest.raises(ConfigError, match="takes no option 'gamma'"):
        get_solver("exact", gamma=1e5)


def test_a_bad_set_value_names_the_option_not_the_shipped_file(tmp_path, capsys):
    assert main(["run", "4.1-set4", "--set", "alpha=-4", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert one_line(capsys) == "ndso: error: --set alpha=-4: scheme.alpha must be positive, got -4.0"
    assert main(["run", "4.5", "--seed", "2", "--set", "gamma=0", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert one_line(capsys).startswith("ndso: error: --set gamma=0: solver.gamma must be positive")
    assert not (tmp_path / "o").exists()


def test_a_run_setting_given_as_a_solver_option_says_where_it_belongs():
    with pytest.raises(ConfigError, match=r"record_dt is a field of SimulationOptions: pass options="):
        get_solver("lvi-pdnn", record_dt=0.1)
    with pytest.raises(ConfigError, match=r"alpha is a field of SchemeSettings: pass settings="):
        get_solver("lvi-pdnn", alpha=4.0)
    with pytest.raises(ConfigError) as err:
        get_solver("lvi-pdnn", nothing_of_ours=1)
    assert "field of" not in str(err.value)


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_path_scale_that_is_not_positive_is_refused_for_waypoint_paths(tmp_path, capsys, value):
    # a waypoint path was multiplied unchecked: path_scale=0 ran a path of zero size, "tracked"
    square = os.path.join(ROOT, "examples", "my_square.yaml")
    out = tmp_path / "o"
    argv = ["run", square, "--set", f"path_scale={value}", "--out", str(out), "--quiet", "--no-figures"]
    assert main(argv) == 2
    assert one_line(capsys) == (f"ndso: error: --set path_scale={float(value):g}: path_scale must be a finite "
                                f"number > 0 (a factor on the base paths' sizes), got {float(value)!r}")  # fmt: skip
    assert not out.exists()


def test_the_readme_solver_line_works_by_changing_the_name_only():
    from ndso.sweep import apply_params

    readme = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    line = next(t for t in readme.splitlines() if t.startswith("solver: {name: lvi-pdnn"))
    for name in ("exact", "pinv", "dual-newton", "lvi-pdnn-perturbed"):
        text = SQUARE.replace("solver: {name: lvi-pdnn, gamma: 1.0e5}", line.replace("lvi-pdnn", name, 1))
        assert build_experiment(validate_experiment(load_yaml(text=text))).solver == name
    base = load_experiment("4.5").spec  # gamma and seed belong to the perturbed network

    for name in ("exact", "pinv", "lvi-pdnn"):
        assert build_experiment(apply_params(base, {"solver": name}, None)).solver == name


def test_io_errors_are_one_line_with_exit_2(tmp_path, capsys):
    assert main(["animate", "4.2", "--out", str(tmp_path / "missing" / "a.gif"), "--quiet"]) == 2
    assert "no folder" in one_line(capsys)
    assert main(["animate", "4.2", "--out", str(tmp_path), "--quiet"]) == 2
    one_line(capsys)
    assert main(["sweep", "--report", str(tmp_path / "none")]) == 2
    one_line(capsys)
    assert main(["run", str(tmp_path / "nofile.yaml")]) == 2
    one_line(capsys)
    (tmp_path / "d.yaml").mkdir()
    assert main(["run", str(tmp_path / "d.yaml")]) == 2
    one_line(capsys)
    if os.geteuid() != 0:  # root writes into read-only folders
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        assert main(["animate", "4.2", "--out", str(ro / "a.gif"), "--quiet"]) == 2
        assert "not writable" in one_line(capsys)


@pytest.mark.parametrize("command", ["run", "reproduce", "animate", "sweep", "report", "experiments"])
def test_ctrl_c_in_every_command_is_one_line_and_130(tmp_path, capsys, monkeypatch, command):
    import ndso.config
    import ndso.report.reproduce
    import ndso.sweep

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ndso.report.reproduce, "reproduce", interrupt)
    monkeypatch.setattr(ndso.sweep, "run_sweep", interrupt)
    monkeypatch.setattr(ndso.sweep, "write_sweep_report", interrupt)
    monkeypatch.setattr(ndso.config, "load_experiment", interrupt)
    out = tmp_path / "out"
    f = tmp_path / "s.yaml"
    f.write_text('sweep: s\nbase: "4.5"\nseeds: {count: 2}\n')
    argv = {"run": ["run", "4.2", "--out", str(out)], "reproduce": ["reproduce", "--out", str(out)],
            "animate": ["animate", "4.2", "--out", str(tmp_path / "a.gif")],
            "sweep": ["sweep", str(f), "--out", str(out)],
            "report": ["sweep", "--report", str(out)], "experiments": ["experiments"]}[command]  # fmt: skip
    if command == "run":
        monkeypatch.setattr(ndso.config, "load_experiment", load_experiment)
    assert main(argv) == 130
    assert "interrupted" in one_line(capsys)
    assert not out.exists() and not (tmp_path / "a.gif").exists()


def test_short_fuzz_of_the_shipped_files():
    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    try:
        import fuzz_configs
    finally:
        sys.path.pop(0)
    stats = fuzz_configs.fuzz(200, seed=1, timeout=10.0)
    assert stats["cases"] == 200 and stats["failures"] == 0, stats["examples"]
    assert stats["refused"] > 100


def test_a_sweep_file_given_to_run_says_to_run_it_with_sweep(tmp_path, capsys):
    f = tmp_path / "tiny.yaml"
    f.write_text('sweep: tiny\nbase: "4.2"\ngrid: {alpha: [2, 4]}\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert one_line(capsys).endswith(f"this is a sweep file (it has 'sweep' and 'base'), not an experiment: "
                                     f"run it with `ndso sweep {f}`")  # fmt: skip
    assert not (tmp_path / "o").exists()
    e = tmp_path / "square.yaml"
    e.write_text(SQUARE)
    assert main(["sweep", str(e), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert one_line(capsys).endswith(f"this is an experiment file (it has 'id' and 'paths'), not a sweep: run it "
                                     f"with `ndso run {e}`")  # fmt: skip
    assert not (tmp_path / "o").exists()
    assert main(["sweep", "4.2", "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert one_line(capsys).endswith("'4.2' is an experiment id, not a sweep file: run it with `ndso run 4.2`, or "
                                     'sweep it from a file with `base: "4.2"`')  # fmt: skip
    assert not (tmp_path / "o").exists()


def test_a_closed_stdout_stops_the_command_quietly_with_the_sigpipe_status():
    """`ndso experiments | head -1`: the reader leaves early; no "Broken pipe" error line, status 141."""
    env = {**os.environ, "PYTHONPATH": os.path.join(ROOT, "src")}
    p = subprocess.Popen([sys.executable, "-m", "ndso", "experiments"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env)  # fmt: skip
    p.stdout.close()  # before the command writes its first line
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == ""


def _line_of(text: str, key: str, after: str = "") -> int:
    """1-based line of the first line starting (past indentation) with ``key``, at or below the line ``after``."""
    lines = text.splitlines()
    start = next(i for i, s in enumerate(lines) if s.startswith(after)) if after else 0
    return next(i for i, s in enumerate(lines) if i >= start and s.lstrip().startswith(key)) + 1


SEVEN = "[{}, {}, {}, {}, {}, {}, {}]"
OWN_LIMITS = "limits:\n" + "".join(
    f"  {arm}:\n"
    f"    angle_lower: {SEVEN.format(*[lo] + [-3] * 6)}\n"
    f"    angle_upper: {SEVEN.format(*[1] + [3] * 6)}\n"
    f"    velocity_lower: {SEVEN.format(*[-1.5] * 7)}\n"
    f"    velocity_upper: {SEVEN.format(*[1.5] * 7)}\n"
    f"    acceleration_lower: {SEVEN.format(*[-6] * 7)}\n"
    f"    acceleration_upper: {SEVEN.format(*[6] * 7)}\n"
    for arm, lo in (("L", -3), ("R", 2))
)


@pytest.mark.parametrize(
    "old, new, key, after, message",
    [
        ("limits: table1\n", OWN_LIMITS, "angle_lower:", "  R:",
         "arm 'R' joint 1: angle lower limit 2.0 must be below the upper limit 1.0"),
        ("initial_state: s4.1\n", "initial_state:\n  L: [0, -pi/4, 0, pi/2, 0, -pi/6, 0]\n  R: [9, 0, 0, 0, 0, 0, 0]\n",
         "R:", "initial_state:", "arm 'R' joint 1: angle 9 rad is outside its limits"),
        ("R: {mirror_of: L}", "R:\n    mirror_of: Q", "mirror_of:", "", "paths.R refers to arm 'Q', which has no path"),
        ("duration: 2.0, close: true}", "durations: [1, 1], close: true}", "L:", "paths:",
         "stroke durations must have shape (4)"),
    ],
    ids=["crossed-limits", "initial-state-outside", "mirror-of-pathless", "path-refused"],
)  # fmt: skip
def test_a_refusal_of_the_build_step_names_the_line_of_the_offending_key(tmp_path, capsys, old, new, key, after,
                                                                          message):  # fmt: skip
    assert old in SQUARE
    text = SQUARE.replace(old, new, 1)
    err = refused(tmp_path, capsys, text)
    assert message in err and f"bad.yaml:{_line_of(text, key, after)}: " in err, err


def test_an_unusable_urdf_limit_is_refused_at_the_line_of_robot_urdf(tmp_path, capsys):
    """No ``limits:`` in the file: the limits come from the URDF, so its key's line is the one to name."""
    urdf = open(os.path.join(ROOT, "examples", "urdf", "panda.urdf"), encoding="utf-8").read()
    assert urdf.index('lower="-2.8973" upper="2.8973" ') < urdf.index('name="panda_joint2"')  # joint 1's
    # URDF's defaults, 0 and 0: no range given
    urdf = urdf.replace('lower="-2.8973" upper="2.8973" ', 'lower="0" upper="0" ', 1)
    (tmp_path / "panda.urdf").write_text(urdf, encoding="utf-8")
    text = open(os.path.join(ROOT, "examples", "panda_circle.yaml"), encoding="utf-8").read().replace(
        "urdf: urdf/panda.urdf", "urdf: panda.urdf")  # fmt: skip
    assert "limits:" not in text
    err = refused(tmp_path, capsys, text)
    assert "arm 'P' joint 1 (panda_joint1) has no angle_lower in the URDF" in err
    assert f"bad.yaml:{_line_of(text, 'urdf:')}: " in err, err


def test_the_checks_of_ndso_run_are_there_for_a_python_caller():
    """README: ``ndso.config.check_before_running(task, options)`` refuses what ``ndso run`` refuses."""
    import ndso
    from ndso.config import check_before_running

    task = ndso.tasks.paper_pentagram()
    check_before_running(task, ndso.SimulationOptions())  # the whole run: fine
    with pytest.raises(ConfigError, match="shorter than the paths' duration 4 s"):
        check_before_running(task, ndso.SimulationOptions(duration=1.0))


@pytest.mark.parametrize(
    "name, given",
    [("exact", {"infeasible_tol": 1e-6}), ("dual-newton", {"tol": 1e-11, "max_iter": 30, "fallback": "daqp"}),
     ("pinv", {"rcond": 1e-10}), ("lvi-pdnn", {"gamma": 2e5})],
)  # fmt: skip
def test_a_solvers_recorded_options_rebuild_it(name, given):
    """setup.json records ``{"name": ..., **solver.options()}``: what was given is among them, and
    they build the same solver again."""
    solver = get_solver(name, **given)
    recorded = solver.options()
    assert {k: recorded[k] for k in given} == given
    assert get_solver(name, **recorded).options() == recorded
