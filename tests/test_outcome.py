"""Outcome classes on crafted runs, typed metrics, and the exit codes of ``ndso run``."""

import json

import numpy as np
import pytest

from ndso.cli import main
from ndso.exceptions import IntegrationError
from ndso.limits import JointLimits
from ndso.metrics import Metrics
from ndso.outcome import (
    DIVERGED,
    ERROR,
    EXCESS_TOL,
    INFEASIBLE,
    LIMIT_BROKEN,
    NOT_TRACKED,
    POSITION_TOL_M,
    SUCCESS,
    TRACKED,
    TRACKED_LIMITS_ACTIVE,
    classify,
    from_exception,
    wilson_interval,
)  # fmt: skip
from ndso.result import SimulationResult

K = 101  # recorded instants of a crafted run
OLD_KEYS = {
    "drift_rad", "drift_deg", "max_position_error_m", "final_position_error_m", "max_position_error_axis_m",
    "final_position_error_axis_m", "limit_excess", "max_limit_excess", "max_abs_drift_rad", "infeasible_steps",
    "duration_s",
}  # fmt: skip


def crafted(err=0.0, excess=0.0, infeasible=0, active=False, nan=False, solver="lvi-pdnn") -> SimulationResult:
    """One arm, two joints, at rest inside ±1 rad, ±1 rad/s, ±6 rad/s², with what is asked planted in."""
    n = 2
    s = {
        "t": np.linspace(0.0, 1.0, K), "q": np.zeros((K, n)), "dq": np.zeros((K, n)), "ddq": np.zeros((K, n)),
        "rd": np.zeros((K, 3)), "r": np.zeros((K, 3)), "lower": np.full((K, n), -6.0), "upper": np.full((K, n), 6.0),
        "residual": np.zeros(K), "solver_error": np.zeros(K), "iterations": np.zeros(K), "crossed": np.zeros(K),
        "infeasible": np.zeros(K, dtype=bool),
    }  # fmt: skip
    s["r"][40, 1] = err
    s["ddq"][10, 0] = 6.0 + excess if excess else 0.0
    s["infeasible"][5 : 5 + infeasible] = True
    if active:
        s["ddq"][20, 1] = -6.0  # on the lower bound of the box, not beyond it
    if nan:
        s["q"][-1, 0] = np.nan
    lim = JointLimits.uniform([-1, -1], [1, 1], 1.0, 6.0, name="A")
    return SimulationResult(s, ["A"], [0, 2], [lim], {"solver": {"name": solver}})


def test_tracked_run_is_tracked():
    oc = classify(crafted())
    assert (oc.name, oc.flags, oc.ok, oc.exit_code) == (TRACKED, (TRACKED,), True, 0)
    assert oc.infeasible_steps == 0 and oc.limits_active_steps == 0


def test_a_run_on_its_bounds_is_tracked_with_limits_active():
    oc = classify(crafted(active=True))
    assert oc.name == TRACKED_LIMITS_ACTIVE and oc.ok and oc.exit_code == 0 and oc.limits_active_steps == 1


def test_infeasible_instants_make_an_infeasible_run():
    oc = classify(crafted(infeasible=3))
    assert oc.name == INFEASIBLE and not oc.ok and oc.exit_code == 3 and oc.infeasible_steps == 3


def test_error_above_the_tolerance_is_not_tracked():
    assert classify(crafted(err=2 * POSITION_TOL_M)).name == NOT_TRACKED
    assert classify(crafted(err=0.5 * POSITION_TOL_M)).name == TRACKED
    assert classify(crafted(err=2 * POSITION_TOL_M)).max_position_error_m == pytest.approx(2 * POSITION_TOL_M)


def test_excess_beyond_round_off_breaks_a_limit():
    oc = classify(crafted(excess=1e-6))
    assert oc.name == LIMIT_BROKEN and oc.exit_code == 3
    assert oc.worst_limit_excess[:2] == ("acceleration", "A")
    assert oc.worst_limit_excess[2] == pytest.approx(1e-6)
    assert classify(crafted(excess=EXCESS_TOL / 10)).name == TRACKED_LIMITS_ACTIVE  # round-off: inside, on the bound


def test_a_run_without_excess_names_no_level_or_arm():
    """summary.json had {"level": "angle", "arm": "A", "value": 0.0} for a run that exceeded nothing."""
    oc = classify(crafted())
    assert oc.worst_limit_excess is None and crafted().metrics.worst_limit_excess() is None
    assert oc.to_dict()["worst_limit_excess"] is None
    assert "no limit exceeded" in oc.describe()
    from ndso.cli import _run_line

    assert "no limit exceeded" in _run_line("x", json.loads(json.dumps(oc.to_dict())), 0.0, "out")
    broken = classify(crafted(excess=1e-6)).to_dict()
    named = broken["worst_limit_excess"]
    assert named["level"] == "acceleration" and named["arm"] == "A" and named["value"] == pytest.approx(1e-6)
    assert "worst limit excess 1.000e-06 (acceleration, arm A)" in _run_line("x", broken, 0.0, "out")


def test_several_problems_keep_every_flag_and_the_worst_wins():
    oc = classify(crafted(err=0.1, excess=0.5, infeasible=4))
    assert oc.name == LIMIT_BROKEN and oc.flags == (LIMIT_BROKEN, NOT_TRACKED, INFEASIBLE)
    assert classify(crafted(err=0.1, infeasible=4)).flags == (NOT_TRACKED, INFEASIBLE)


def test_non_finite_samples_and_exceptions():
    oc = classify(crafted(nan=True))
    assert oc.name == DIVERGED and oc.exit_code == 4 and "non-finite" in oc.message
    oc = from_exception(IntegrationError("state became non-finite at t = 1.2 s"))
    assert oc.name == DIVERGED and oc.exit_code == 4 and "t = 1.2 s" in oc.message
    oc = from_exception(RuntimeError("boom"))
    assert oc.name == ERROR and oc.exit_code == 1 and oc.flags == (ERROR,)


def test_without_a_box_infeasibility_does_not_apply():
    res = crafted(infeasible=3, solver="pinv")
    assert res.metrics.infeasible_steps is None and res.metrics.limits_active_steps is None
    assert res.metrics.to_dict()["infeasible_steps"] is None
    oc = classify(res)
    assert oc.name == TRACKED and "infeasible instants n/a" in oc.describe()


def test_metrics_are_typed_and_keep_the_json_layout():
    res = crafted(err=3e-4, excess=0.25)
    m = res.metrics
    assert isinstance(m, Metrics)
    d = m.to_dict()
    assert set(d) == OLD_KEYS
    assert d["max_limit_excess"] == {"angle": 0.0, "velocity": 0.0, "acceleration": 0.25}
    assert m.max_limit_excess.acceleration == 0.25 and m.limit_excess["A"].worst() == ("acceleration", 0.25)
    assert m.max_position_error_axis_m["A"].y == pytest.approx(3e-4) and m.max_error_m == pytest.approx(3e-4)
    assert m.worst_limit_excess() == ("acceleration", "A", 0.25)
    assert m.to_dict()["drift_rad"] == {"A": [0.0, 0.0]}  # the JSON layout of summary.json
    json.dumps(d)
    with pytest.raises(dataclass_error()):
        m.max_abs_drift_rad = 1.0


def dataclass_error():
    from dataclasses import FrozenInstanceError

    return FrozenInstanceError


def test_wilson_interval():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(23, 1000)
    assert lo == pytest.approx(0.01537, abs=2e-4) and hi == pytest.approx(0.03430, abs=2e-4)
    assert all(np.isnan(wilson_interval(0, 0)))


# --- ndso run: pre-run refusals and exit codes ----------------------------------------------------------------

HEAD = "id: {id}\nrobot: pa10\ninitial_state: s4.1\nlimits: table1\npaths:\n"


def experiment(tmp_path, name, paths, extra=""):
    f = tmp_path / f"{name}.yaml"
    f.write_text(HEAD.format(id=name) + paths + extra)
    return f


def test_unreachable_path_is_refused_before_simulating(tmp_path, capsys):
    f = experiment(tmp_path, "big-circle", "  L: {shape: circle, radius: 2.0, duration: 4.0}\n  R: {mirror_of: L}\n")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 2
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and "out of reach" in cap.err and "reaches at most 1.03 m" in cap.err
    assert cap.out == "" and not out.exists()


def test_simulation_shorter_than_the_paths_is_refused(tmp_path, capsys):
    f = experiment(tmp_path, "short", "  L: {shape: circle, radius: 0.05, duration: 2.0}\n  R: {mirror_of: L}\n",
                   "simulation: {duration: 1.0}\n")  # fmt: skip
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "shorter than the paths' duration 2 s" in err


def test_infeasible_run_exits_3_with_one_line_naming_it(tmp_path, capsys):
    # the 4 cm square in 1 s (the example file before it was slowed down): the QP is infeasible at some instants
    f = experiment(tmp_path, "fast-square",
                   "  L: {waypoints: [[0, 0, 0], [0.04, 0, 0], [0.04, 0.04, 0], [0, 0.04, 0]], duration: 1.0, "
                   "close: true}\n  R: {mirror_of: L}\n", "simulation: {duration: 1.0}\n")  # fmt: skip
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--quiet"]) == 3
    cap = capsys.readouterr()
    assert cap.out.count("\n") == 1 and cap.out.startswith("fast-square: infeasible — ")
    n = int(cap.out.split("infeasible instants ")[1].split(",")[0])
    assert n > 0
    s = json.loads((out / "summary.json").read_text())["fast-square"]
    assert s["outcome"]["class"] == INFEASIBLE and s["outcome"]["infeasible_steps"] == n == s["infeasible_steps"]


def test_diverged_and_crashed_runs_have_their_own_exit_codes(tmp_path, capsys, monkeypatch):
    import ndso.config.build as build

    def diverge(self, progress=None):
        raise IntegrationError("network state became non-finite at t = 0.3 s")

    monkeypatch.setattr(build.Experiment, "run", diverge)
    out = tmp_path / "d"
    assert main(["run", "4.2", "--out", str(out), "--quiet"]) == 4
    cap = capsys.readouterr()
    assert cap.out.count("\n") == 1 and "4.2: diverged: IntegrationError: network state became non-finite" in cap.out
    assert json.loads((out / "summary.json").read_text())["4.2"]["outcome"]["class"] == DIVERGED

    def crash(self, progress=None):
        raise RuntimeError("something nobody expected")

    monkeypatch.setattr(build.Experiment, "run", crash)
    assert main(["run", "4.2", "--out", str(tmp_path / "e"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "RuntimeError: something nobody expected" in err and "Traceback" not in err


def test_bad_overrides_are_refused(tmp_path, capsys):
    assert main(["run", "4.2", "--set", "rho=3", "--out", str(tmp_path)]) == 2
    assert "--set takes NAME=VALUE with NAME one of alpha" in capsys.readouterr().err
    assert main(["run", "4.2", "--set", "alpha=fast", "--out", str(tmp_path)]) == 2
    assert "--set alpha needs a number" in capsys.readouterr().err


def test_success_classes_exit_0():
    assert all(classify(crafted(active=a)).exit_code == 0 and classify(crafted(active=a)).name in SUCCESS
               for a in (False, True))  # fmt: skip


def test_a_partial_run_says_its_drift_measures_nothing():
    """The Python API may stop a run before its paths end (ndso run refuses it): the outcome's line
    says so; a whole run's says nothing of the kind, nor does a result saved without the paths' duration."""
    from ndso.outcome import classify, partial_run_note
    from ndso.simulation import SimulationOptions, simulate
    from ndso.tasks import paper_pentagram

    part = simulate(paper_pentagram(), options=SimulationOptions(duration=1.0))
    assert classify(part).describe().endswith(
        "; partial run: 1 s of the paths' 4 s, so the paths did not close and the drift θ(T) − θ(0) measures nothing"
    )
    assert classify(part).to_dict()["message"].startswith("partial run")
    del part.config["paths_duration_s"]
    assert "partial" not in classify(part).describe()
    assert partial_run_note(4.0, 4.0) == "" and partial_run_note(5.0, 4.0) == ""
