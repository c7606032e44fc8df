"""Relative (cooperative) tasks: two arms hold one object, their hands keep their relative pose.

The relative rows' Jacobian and J̇ against finite differences of g(θ) = p_B − p_A − R_A c and of
the relative orientation error, and a carry in which the relative pose is held to 1e-5.
"""

import os

import numpy as np
import pytest

from ndso.limits import JointLimits
from ndso.paths import CirclePath, SlerpOrientation
from ndso.robot import MultiArm, pa10_chain, transform_from_xyz_rpy
from ndso.robot.orientation import orientation_error, rotation_exp
from ndso.scheme import SchemeSettings, build_qp
from ndso.simulation import SimulationOptions, simulate
from ndso.task import Task

from .conftest import random_chain


def _pair(rng):
    a, b = random_chain(rng, 6, "A"), random_chain(rng, 7, "B")
    return MultiArm([a, b])


def _g(sys, q, c, Rc):
    """Position part g = p_B − p_A − R_A c and orientation error log(R_A R_c R_Bᵀ)."""
    TA = sys.arms[0].frame(q[sys.arm_slice(0)])
    TB = sys.arms[1].frame(q[sys.arm_slice(1)])
    return np.r_[TB[:3, 3] - TA[:3, 3] - TA[:3, :3] @ c, orientation_error(TA[:3, :3] @ Rc, TB[:3, :3])]


def test_relative_rows_by_finite_differences(rng):
    base = _pair(rng)
    for _ in range(8):
        q0 = rng.uniform(-2, 2, base.n_joints)
        c, Rc = base.relative_pose(q0, "B", "A")
        sys = MultiArm(base.arms, ["pose", "relative"], {"B": ("A", c, Rc)})
        assert sys.blocks == ((0, 13), (0, 12))  # one block: the pair
        q = q0 + rng.normal(size=base.n_joints) * 0.3  # away from the held pose
        dq = rng.uniform(-1, 1, base.n_joints)
        f, J, Jd = sys.kinematics(q, dq)
        rel = slice(6, 12)
        g = _g(sys, q, c, Rc)
        np.testing.assert_allclose(f[6:9], g[:3], atol=1e-12)
        np.testing.assert_allclose(f[9:], -g[3:], atol=1e-12)
        h = 1e-6
        # position rows: the exact Jacobian of g
        fd = np.column_stack([(_g(sys, q + h * e, c, Rc) - _g(sys, q - h * e, c, Rc))[:3] / (2 * h)
                              for e in np.eye(sys.n_joints)])  # fmt: skip
        np.testing.assert_allclose(J[6:9], fd, atol=1e-7)
        # J̇ = dJ/dt along q(t) = q + t q̇: exact for every relative row
        Jp = sys.kinematics(q + h * dq)[1]
        Jm = sys.kinematics(q - h * dq)[1]
        np.testing.assert_allclose(Jd[rel], (Jp[rel] - Jm[rel]) / (2 * h), atol=1e-7)
        # the orientation rows are [−J_ω,A, J_ω,B]: the first-order rate of −e_rel (exact at e_rel = 0)
        J6 = sys.pose_kinematics(q, dq)[1]
        np.testing.assert_array_equal(J[9:, :6], -J6[3:6, :6])
        np.testing.assert_array_equal(J[9:, 6:], J6[9:12, 6:])
        fd0 = np.column_stack([-(_g(sys, q0 + h * e, c, Rc) - _g(sys, q0 - h * e, c, Rc))[3:] / (2 * h)
                               for e in np.eye(sys.n_joints)])  # fmt: skip
        np.testing.assert_allclose(sys.kinematics(q0)[1][9:], fd0, atol=1e-7)
        np.testing.assert_allclose(sys.kinematics(q0)[0][6:], 0.0, atol=1e-12)


def test_relative_partner_must_be_the_arm_before(rng):
    base = _pair(rng)
    q0 = rng.uniform(-2, 2, base.n_joints)
    c, Rc = base.relative_pose(q0, "A", "B")
    with pytest.raises(Exception, match="arm just before it"):
        MultiArm(base.arms, ["relative", "pose"], {"A": ("B", c, Rc)})
    with pytest.raises(Exception, match="relative axes need a partner"):
        MultiArm(base.arms, ["pose", "relative"])


def test_with_tasks_says_a_relative_task_needs_the_joint_angles(rng):
    from ndso.exceptions import ConfigError

    base = _pair(rng)
    with pytest.raises(ConfigError, match="needs q, the stacked joint angles"):
        base.with_tasks(["pose", "relative"], {"B": "A"})


def _carry(duration=3.0):
    """Two PA10s facing each other hold an object between their hands and carry it round a circle."""
    L = pa10_chain("L", transform_from_xyz_rpy([-0.5, 0.0, 0.315]))
    R = pa10_chain("R", transform_from_xyz_rpy([0.5, 0.0, 0.315], [0.0, 0.0, np.pi]))
    qL = np.array([0.0, 0.8, 0.0, 1.2, 0.0, 1.1, 0.0])
    qR = qL.copy()
    q0 = np.r_[qL, qR]
    base = MultiArm([L, R])
    sys = base.with_tasks(["pose", "relative"], {"R": "L"}, q0)
    TL = L.frame(qL)
    path = CirclePath(TL[:3, 3], 0.04, duration, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    R0 = TL[:3, :3]
    orient = SlerpOrientation([0.0, duration / 2, duration], [R0, rotation_exp([0.0, 0.0, 0.15]) @ R0, R0])
    lim = JointLimits.uniform(np.full(7, -3.0), np.full(7, 3.0), 1.5, 6.0, "x")
    return Task(sys, [path, None], [lim, lim], q0, orientations=[orient, None])


@pytest.mark.parametrize("solver", ["dual-newton", "exact", "lvi-pdnn"])
def test_carry_holds_the_relative_pose(solver):
    task = _carry()
    res = simulate(task, SchemeSettings(), solver, SimulationOptions())
    m = res.metrics
    assert m.infeasible_steps == 0 and m.max_limit_excess.max() == 0.0
    assert m.max_position_error_m["L"] < 1e-5
    assert m.max_orientation_error_rad["L"] < 1e-5
    assert m.max_relative_position_error_m["R"] < 1e-5
    assert m.max_relative_orientation_error_rad["R"] < 1e-5
    # checked from θ itself: the right hand's pose in the left hand's frame did not move
    c0, R0 = task.system.relative_pose(res.q[0], "R", "L")
    for q in res.q[::100]:
        c, Rc = task.system.relative_pose(q, "R", "L")
        assert np.linalg.norm(c - c0) < 1e-5 and np.linalg.norm(orientation_error(R0, Rc)) < 1e-5
    # and the object really moved: the right hand went round the circle too
    pR = np.array([task.system.arms[1].frame(q[7:])[:3, 3] for q in res.q])
    assert np.ptp(pR, axis=0).max() > 0.07
    # the right hand's desired position is where the left hand holds it, p_L + R_L c, not its actual one
    TL = [task.system.arms[0].frame(q[:7]) for q in res.q]
    want = np.array([T[:3, 3] + T[:3, :3] @ c0 for T in TL])
    assert np.abs(res.r[:, 3:] - pR).max() < 1e-12
    assert np.abs(res.rd[:, 3:] - want).max() < 1e-12  # c is fixed at the start: c0
    gap = np.linalg.norm(res.rd[:, 3:] - res.r[:, 3:], axis=1)
    assert gap.max() == pytest.approx(m.max_relative_position_error_m["R"], rel=1e-9)


def test_relative_qp_is_one_block_per_pair():
    task = _carry()
    qp = build_qp(task, SchemeSettings(), 0.5, task.q0, task.dq0)
    assert qp.blocks == (0, 14) and qp.task_blocks == (0, 12)
    assert np.abs(qp.C[6:, :7]).max() > 0.1  # the relative rows couple both arms' columns


EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


def test_shipped_carry_holds_the_relative_pose(tmp_path):
    import json

    from ndso.cli import main

    assert main(["run", os.path.join(EXAMPLES, "urdf", "carry.yaml"), "--out", str(tmp_path), "--quiet"]) == 0
    (s,) = json.loads((tmp_path / "summary.json").read_text()).values()
    oc = s["outcome"]
    assert oc["class"] == "tracked" and s["infeasible_steps"] == 0
    assert s["max_limit_excess"] == {"angle": 0.0, "velocity": 0.0, "acceleration": 0.0}
    assert oc["max_relative_position_error_m"] < 1e-5
    assert oc["max_relative_orientation_error_rad"] < 1e-5
    header = (tmp_path / "carry" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "R.e_rel_x" in header and "R.e_rel_rz" in header


@pytest.mark.parametrize(
    "r_path,message",
    [
        ("{relative_to: Q}", "relative_to names arm 'Q'"),
        ("{relative_to: R}", "paths.R.relative_to names itself: it must name the other arm"),
        ("{relative_to: L, task: pose}", "relative_to sets the task"),
    ],
)
def test_bad_relative_input_is_one_line_exit_2(tmp_path, capsys, r_path, message):
    from ndso.cli import main

    text = open(os.path.join(EXAMPLES, "urdf", "carry.yaml")).read().replace("R: {relative_to: L}", f"R: {r_path}")
    (tmp_path / "pa10.urdf").write_text(open(os.path.join(EXAMPLES, "urdf", "pa10.urdf")).read())
    (tmp_path / "c.yaml").write_text(text)
    code = main(["run", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err


def test_relative_to_an_arm_that_is_not_the_one_before(tmp_path, capsys):
    from ndso.cli import main

    text = open(os.path.join(EXAMPLES, "urdf", "carry.yaml")).read()
    text = (
        text[: text.index("paths:")]
        + """paths:
  L: {relative_to: R}
  R: {shape: circle, radius: 0.05, duration: 4.0, task: pose}
simulation: {duration: 4.0}
"""
    )
    (tmp_path / "pa10.urdf").write_text(open(os.path.join(EXAMPLES, "urdf", "pa10.urdf")).read())
    (tmp_path / "c.yaml").write_text(text)
    code = main(["run", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "must be the arm just before it" in err, err


def test_explicit_network_agrees_with_bdf2_on_a_carry():
    """The explicit field (61) reads the relative rows' columns of both arms: the fine Euler reference agrees."""
    task = _carry()
    opts = SimulationOptions(duration=0.02)
    fine = simulate(task, SchemeSettings(), "lvi-pdnn", opts, network_integrator="euler", network_dt=5e-7)
    bdf2 = simulate(task, SchemeSettings(), "lvi-pdnn", opts)
    assert np.abs(fine.q - bdf2.q).max() < 1e-6
    assert fine.metrics.max_relative_position_error_m["R"] < 1e-6
    assert fine.metrics.max_relative_orientation_error_rad["R"] < 1e-6
