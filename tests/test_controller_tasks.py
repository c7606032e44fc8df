"""The controller on pose, relative (carry) and jerk-bounded tasks: the sampled-data simulation's answers."""

import os
from dataclasses import replace

import numpy as np
import pytest

import ndso
from ndso.config import load_experiment
from ndso.controller import Controller
from ndso.exceptions import ConfigError, ShapeError
from ndso.scheme import build_qp
from ndso.solvers import SolveStatus, get_solver

ROOT = os.path.join(os.path.dirname(__file__), "..", "examples")


def _sampled(path: str, duration: float):
    """The experiment and its sampled-data run with dual Newton, every control period recorded."""
    exp = load_experiment(os.path.join(ROOT, path))
    opt = replace(exp.options, duration=duration, record_dt=exp.options.control_dt)
    return exp, ndso.simulate(exp.task, exp.settings, "dual-newton", opt)


def _follow(ctl: Controller, ref, every: int = 1) -> float:
    """Largest |θ̈_controller − θ̈_simulation| over the recorded instants, stepping in order."""
    worst = 0.0
    buf = np.empty(ctl.n)
    for i in range(0, len(ref.t), every):
        ctl.step(ref.t[i], ref.q[i].copy(), ref.dq[i].copy(), out=buf)
        worst = max(worst, float(np.abs(buf - ref.ddq[i]).max()))
    return worst


@pytest.mark.parametrize("path", ["urdf/panda_pose.yaml", "urdf/carry.yaml"])
def test_controller_matches_the_sampled_simulation_on_pose_and_relative_tasks(path):
    exp, ref = _sampled(path, 0.6)
    task = exp.task
    assert task.system.n_task in (6, 12) and ref.metrics.infeasible_steps == 0
    ctl = Controller(task, exp.settings)
    assert _follow(ctl, ref) <= 1e-9
    assert ctl.fallbacks == 0 and ctl.last_status == SolveStatus.SOLVED
    # out of order and between the nodes against the exact solver on the QP built at that instant
    exact = get_solver("exact")
    for i, dt in ((400, 0.0), (100, 3.3e-5), (550, 7.1e-5), (100, 0.0)):
        t = ref.t[i] + dt
        x = ctl.step(t, ref.q[i].copy(), ref.dq[i].copy())
        qp = build_qp(task, exp.settings, t, ref.q[i], ref.dq[i])
        # the path is interpolated between nodes 0.1 ms apart: O(node_dt²) from the exact path
        np.testing.assert_allclose(x, exact.solve(qp).x, atol=1e-9 if dt == 0.0 else 1e-5)
    # a reference from the caller, orientations included
    t = ref.t[300]
    rd, drd, ddrd = (a[0] for a in task.sample_paths(np.array([t])))
    quat = task.sample_orientations(np.array([t]))[0]
    x = ctl.step_reference(ref.q[300].copy(), ref.dq[300].copy(), rd, drd, ddrd, quat_d=quat)
    np.testing.assert_allclose(x, ref.ddq[300], atol=1e-9)
    with pytest.raises(ShapeError, match="quat_d"):
        ctl.step_reference(ref.q[300].copy(), ref.dq[300].copy(), rd, drd, ddrd)


def test_controller_folds_the_jerk_bound_as_the_sampled_simulation():
    exp, ref = _sampled("jerk_pentagram.yaml", 1.0)
    assert exp.task.stacked_limits.jerk is not None
    with pytest.raises(ConfigError, match="control_dt"):
        Controller(exp.task, exp.settings)
    ctl = Controller(exp.task, exp.settings, control_dt=exp.options.control_dt)
    assert _follow(ctl, ref) <= 1e-9
    # the bound binds (the run without it exceeds 80 rad/s³), so the fold decides the answers
    dt = exp.options.control_dt
    assert np.abs(np.diff(ref.ddq, axis=0)).max() / dt <= 80.0 * (1 + 1e-9)
    t = exp.task
    free = ndso.Task(t.system, list(t.paths), [replace(lim, jerk=None) for lim in t.limits], t.q0)
    run = ndso.simulate(free, exp.settings, "dual-newton", replace(exp.options, duration=1.0, record_dt=dt))
    assert np.abs(np.diff(run.ddq, axis=0)).max() / dt > 80.0
    # reset(): the next step is a first step again (robot at rest, window j·control_dt)
    ctl.reset()
    assert _follow(ctl, ref, every=1) <= 1e-9


def test_an_infeasible_pose_step_gets_the_exact_solvers_answer_in_compiled_code():
    """6-row blocks: the compiled least-violation solve gives the exact solver's answer, without the fallback."""
    exp, ref = _sampled("urdf/panda_pose.yaml", 0.05)
    task = exp.task
    ctl = Controller(task, exp.settings)
    t = ref.t[20]
    rd, drd, ddrd = (a[0] for a in task.sample_paths(np.array([t])))
    quat = task.sample_orientations(np.array([t]))[0]
    ddrd = ddrd + 1e3  # far beyond what θ̈ inside the box reaches
    x = ctl.step_reference(ref.q[20].copy(), ref.dq[20].copy(), rd, drd, ddrd, quat_d=quat)
    assert ctl.last_status == SolveStatus.INFEASIBLE and ctl.fallbacks == 0
    qp = build_qp(task, exp.settings, t, ref.q[20], ref.dq[20])
    qp = replace(qp, h=qp.h + 1e3)  # h = r̈_d − J̇θ̇ + …: r̈_d enters with coefficient 1
    want = get_solver("exact").solve(qp)
    assert want.status == SolveStatus.INFEASIBLE
    np.testing.assert_allclose(x, want.x, atol=1e-9)
    # the next step is back in compiled code
    ctl.step(ref.t[21], ref.q[21].copy(), ref.dq[21].copy())
    assert ctl.last_status == SolveStatus.SOLVED and ctl.fallbacks == 0
