"""Jerk bounds of the sampled-data loop: |θ⃛| ≤ j folded into the box of θ̈ through the previous command."""

import dataclasses
import os

import numpy as np
import pytest

import ndso
from ndso.disturbance import Disturbances
from ndso.limits import JointLimits
from ndso.outcome import LIMIT_BROKEN, classify
from ndso.simulation.sampled import fold_jerk

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = ndso.tasks.paper_pentagram()
EXAMPLE = os.path.join(ROOT, "examples", "jerk_pentagram.yaml")


def _with_jerk(j):
    limits = [dataclasses.replace(lim, jerk=np.full(lim.n_joints, j)) for lim in TASK.limits]
    return ndso.Task(TASK.system, TASK.paths, limits, TASK.q0)


def _jerk(res):
    """|θ̈(t_k) − θ̈(t_{k−1})| / (t_k − t_{k−1}) (k−1, N) [rad/s³] from the recorded series."""
    return np.abs(np.diff(res.ddq, axis=0)) / np.diff(res.t)[:, None]


def test_a_binding_jerk_bound_is_never_exceeded_beyond_round_off():
    free = ndso.simulate(TASK, None, "dual-newton")
    j = 80.0
    assert _jerk(free).max() > 1.2 * j  # the bound binds: the free run goes beyond it
    res = ndso.simulate(_with_jerk(j), None, "dual-newton")
    jerk = _jerk(res)
    assert jerk.max() <= j * (1 + 1e-9)
    assert np.count_nonzero(jerk >= j * (1 - 1e-9)) > 10  # and it is reached, not avoided
    m = res.metrics
    assert m.infeasible_steps == 0 and m.max_error_m < 1e-4
    assert res.config["jerk_conflicts"] == 0
    peak = m.to_dict()["max_jerk"]["L"]
    assert peak["bound_rad_s3"] == j and peak["max_rad_s3"] == pytest.approx(jerk[:, :7].max())
    assert peak["excess_rad_s3"] <= 1e-9


def test_the_jerk_bound_holds_for_the_applied_commands_under_delay():
    res = ndso.simulate(_with_jerk(80.0), None, "dual-newton", ndso.SimulationOptions(duration=2.0),
                        disturbances=Disturbances(delay=2))  # fmt: skip
    assert _jerk(res).max() <= 80.0 * (1 + 1e-9)


def test_jerk_off_or_unbounded_is_bit_identical():
    opt = ndso.SimulationOptions(duration=1.5)
    plain = ndso.simulate(TASK, None, "dual-newton", opt)
    unbounded = ndso.simulate(_with_jerk(np.inf), None, "dual-newton", opt)
    for key in plain.series:
        assert np.array_equal(plain.series[key], unbounded.series[key]), key
    assert "max_jerk" not in plain.metrics.to_dict()
    off = ndso.SchemeSettings(limits=False)
    a = ndso.simulate(TASK, off, "dual-newton", opt)
    b = ndso.simulate(_with_jerk(1.0), off, "dual-newton", opt)  # limits off: the jerk bound too
    assert np.array_equal(a.ddq, b.ddq)


def test_fold_jerk_meets_the_box_and_lets_the_box_win_where_they_conflict():
    lower = np.array([-6.0, -6.0, 2.0, -6.0])
    upper = np.array([6.0, 6.0, 6.0, -3.0])  # joint 3: the box is above the jerk window, joint 4 below
    last = np.array([0.0, 5.5, 0.0, 0.0])
    step = np.full(4, 0.25)  # j Δt [rad/s²] (binary fractions: exact arithmetic)
    conflicts = fold_jerk(lower, upper, last, step)
    np.testing.assert_array_equal(lower, [-0.25, 5.25, 2.0, -3.0])
    np.testing.assert_array_equal(upper, [0.25, 5.75, 2.0, -3.0])  # joints 3, 4: the box's nearest end
    assert conflicts == 2


def test_a_jerk_bound_too_tight_for_the_limits_is_reported_not_hidden():
    """Where the box demands a faster change than j allows the box wins: the run says so."""
    res = ndso.simulate(_with_jerk(50.0), None, "dual-newton")
    assert res.config["jerk_conflicts"] > 0
    level, _, value = res.metrics.worst_limit_excess()
    assert level == "jerk" and value > 1.0
    assert classify(res).name == LIMIT_BROKEN


def test_jerk_limits_in_the_experiment_file(tmp_path):
    from ndso.cli import main
    from ndso.config import load_experiment

    exp = load_experiment(EXAMPLE)
    np.testing.assert_array_equal(exp.task.stacked_limits.jerk, np.full(14, 80.0))
    text = open(EXAMPLE, encoding="utf-8").read()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("jerk: [80, 80, 80, 80, 80, 80, 80]", "jerk: [80, 80]", 1), encoding="utf-8")
    with pytest.raises(ndso.ConfigError, match="jerk must give 7 values"):
        load_experiment(str(bad))
    bad.write_text(text.replace("jerk: [80, 80, 80, 80, 80, 80, 80]", "jerk: [80, -1, 80, 80, 80, 80, 80]", 1),
                   encoding="utf-8")  # fmt: skip
    with pytest.raises(ndso.ConfigError, match="positive"):
        load_experiment(str(bad))
    net = tmp_path / "net.yaml"
    net.write_text(text.replace("name: dual-newton", "name: lvi-pdnn"), encoding="utf-8")
    assert main(["run", str(net), "--out", str(tmp_path / "n"), "--quiet"]) == 2
    saved = ndso.simulate(exp.task, exp.settings, exp.solver, ndso.SimulationOptions(duration=0.05))
    saved.save(tmp_path / "r.npz")
    back = ndso.SimulationResult.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.limits[0].jerk, np.full(7, 80.0))


def test_bad_jerk_bounds_are_refused():
    base = TASK.limits[0].to_dict()
    with pytest.raises(ndso.LimitError, match="positive"):
        JointLimits.from_dict({**base, "jerk": [0.0] * 7})
    with pytest.raises(ndso.LimitError, match="7 values"):
        JointLimits.from_dict({**base, "jerk": [1.0] * 3})


def test_the_jerk_example_draws_its_figure(tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "jerk_pentagram.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "max jerk 80.0 rad/s³ (bound 80)" in out.stdout
    assert (tmp_path / "jerk-pentagram.png").stat().st_size > 10_000
