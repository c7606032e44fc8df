"""Pose tasks (m = 6): the 6×n Jacobian and J̇θ̇ against Pinocchio, the SO(3) orientation error and
its derivatives against finite differences, slerp paths, and every solver closing the loop on a pose."""

import os

import numpy as np
import pytest

from ndso.exceptions import ConfigError
from ndso.limits import JointLimits
from ndso.paths import CirclePath, ConstantOrientation, SlerpOrientation
from ndso.robot import MultiArm, SerialChain, pa10_chain, parse_task_axes, transform_from_xyz_rpy
from ndso.robot.orientation import (
    matrix_from_quat,
    orientation_error,
    orientation_error_jacobian,
    orientation_error_rate,
    quat_from_matrix,
    rotation_exp,
    rotation_log,
)
from ndso.robot.urdf import UrdfArm, urdf_arms
from ndso.scheme import SchemeSettings, build_qp
from ndso.simulation import SimulationOptions, simulate
from ndso.solvers import DualNewtonSolver
from ndso.task import Task

from .conftest import random_chain
from .test_urdf import REAL_ROBOTS, _robots_dir


def _random_rotation(rng):
    return rotation_exp(rng.uniform(-np.pi, np.pi, 3) * 0.9)


# --- the 6×n geometric Jacobian and J̇θ̇ against Pinocchio ----------------------------------


@pytest.mark.parametrize("robot", ["panda-7dof", "ur5-6dof", "talos-two-arms-torso"])
def test_pose_kinematics_match_pinocchio(robot):
    pin = pytest.importorskip("pinocchio")
    rel, arms, counts = REAL_ROBOTS[robot]
    path = os.path.join(_robots_dir(), rel)
    system, _ = urdf_arms(path, [UrdfArm(*a) for a in arms])
    pose = MultiArm(system.arms, ["pose"] * system.n_arms)
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    rng = np.random.default_rng(11)
    for _ in range(6):
        q = pin.neutral(model)
        v = np.zeros(model.nv)
        qs = rng.uniform(-2.5, 2.5, system.n_joints)
        dqs = rng.uniform(-1.5, 1.5, system.n_joints)
        names = [nm for arm in system.arms for nm in arm.joints.joint_names]
        for nm, x, dx in zip(names, qs, dqs, strict=True):
            jm = model.joints[model.getJointId(nm)]
            q[jm.idx_q : jm.idx_q + jm.nq] = [x] if jm.nq == 1 else [np.cos(x), np.sin(x)]
            v[jm.idx_v] = dx
        f6, J6, Jd6 = system.pose_kinematics(qs, dqs)
        quat = rng.normal(size=(system.n_arms, 4))
        f, J, Jd = pose.kinematics(qs, dqs, quat)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for k, arm in enumerate(arms):
            fid = model.getFrameId(arm[2])
            sl, rows = system.arm_slice(k), slice(6 * k, 6 * k + 6)
            cols = [model.joints[model.getJointId(nm)].idx_v for nm in system.arms[k].joints.joint_names]
            Jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, cols]
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(J6[rows, sl], Jp, rtol=0, atol=1e-9)
            np.testing.assert_allclose(Jd6[rows, sl] @ dqs[sl], np.r_[acc.linear, acc.angular], rtol=0, atol=1e-9)
            np.testing.assert_allclose(f6[rows][:3], data.oMf[fid].translation, rtol=0, atol=1e-9)
            R = system.arms[k].frame(qs[sl])[:3, :3]
            np.testing.assert_allclose(R, data.oMf[fid].rotation, rtol=0, atol=1e-9)
            assert np.abs(Jp[3:]).max() > 0.5  # the angular rows are not trivially zero
            # the task rows of a pose task are these rows; f on orientation rows is −log(R_d Rᵀ)
            np.testing.assert_array_equal(J[rows], J6[rows])
            np.testing.assert_array_equal(Jd[rows], Jd6[rows])
            np.testing.assert_allclose(f[rows][3:], -orientation_error(matrix_from_quat(quat[k]), R), atol=1e-12)


def test_axes_subset_selects_rows(rng):
    arm = random_chain(rng, 6)
    full = MultiArm([arm], ["pose"])
    sub = MultiArm([arm], [["z", "rx", "x"]])
    assert sub.task_axes == ((0, 2, 3),) and sub.n_task == 3
    q, dq = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
    quat = quat_from_matrix(_random_rotation(rng))[None]
    f6, J6, Jd6 = full.kinematics(q, dq, quat)
    f, J, Jd = sub.kinematics(q, dq, quat)
    np.testing.assert_array_equal(f, f6[[0, 2, 3]])
    np.testing.assert_array_equal(J, J6[[0, 2, 3]])
    np.testing.assert_array_equal(Jd, Jd6[[0, 2, 3]])
    for bad in (["x", "x"], ["w"], "poses", []):
        with pytest.raises(Exception, match="task of arm"):
            parse_task_axes(bad, "A")


def test_prismatic_joint_has_no_angular_column(rng):
    from ndso.robot import JointModel

    origins = np.tile(np.eye(4), (3, 1, 1))
    origins[1, :3, 3] = [0.2, 0.0, 0.1]
    jm = JointModel.from_joints(
        origins, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], [0, 1, 0], transform_from_xyz_rpy([0.1, 0, 0])
    )
    sys = MultiArm([SerialChain(jm, name="P")], ["pose"])
    q, dq = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
    f, J, Jd = sys.kinematics(q, dq)
    np.testing.assert_array_equal(J[3:, 1], 0.0)
    np.testing.assert_array_equal(Jd[3:, 1], 0.0)
    # J̇ by central differences along q(t) = q + t q̇
    h = 1e-6
    Jp = sys.kinematics(q + h * dq)[1]
    Jm = sys.kinematics(q - h * dq)[1]
    np.testing.assert_allclose(Jd, (Jp - Jm) / (2 * h), atol=1e-8)


@pytest.mark.parametrize("axes", [(0, 1, 2, 3, 4, 5), (5, 0, 3), (4,), (2, 1, 0, 5, 4, 3)])
def test_own_pose_rows_are_the_same_numbers_on_both_kernel_paths(rng, axes):
    """An arm's own pose rows are written straight into the task rows, unless the next arm's
    relative rows read its 6-row J: then they are copied from it. Both give the same bits."""
    from ndso.robot import JointModel
    from ndso.robot.kernels import task_kinematics, task_rows

    origins = np.tile(np.eye(4), (4, 1, 1))
    origins[1, :3, 3] = [0.2, 0.0, 0.1]
    origins[3, :3, 3] = [0.0, 0.3, 0.1]
    prismatic = JointModel.from_joints(origins, [[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [0, 1, 0, 0],
                                       transform_from_xyz_rpy([0.1, 0, 0.05], [0.2, 0.1, 0.3]))  # fmt: skip
    # an arm in front (the pose arm's joints start at 5, not 0), the pose arm, the arm that may hold it
    chains = MultiArm([random_chain(rng, 5, "F"), SerialChain(prismatic, name="A"), random_chain(rng, 6, "B")]).chains
    starts = np.array([0, 5, 9, 15])
    alone = task_rows(starts, [(0, 1, 2), axes, (0, 1, 2)])
    held = task_rows(starts, [(0, 1, 2), axes, (6, 7, 8, 9, 10, 11)], partner=[-1, -1, 1])
    m = len(axes)
    for _ in range(5):
        q, dq = rng.uniform(-2, 2, 15), rng.uniform(-1.5, 1.5, 15)
        quat = np.array([quat_from_matrix(_random_rotation(rng)) for _ in range(3)])
        out = []
        for rows in (alone, held):
            M = rows.tstarts[-1]
            f, J, Jd = np.empty(M), np.zeros((M, 15)), np.zeros((M, 15))
            task_kinematics(chains, rows, q, dq, quat, f, J, Jd)
            out.append((f[3 : 3 + m], J[3 : 3 + m], Jd[3 : 3 + m]))
        for a, b in zip(*out, strict=True):
            np.testing.assert_array_equal(a, b)
        assert np.abs(out[0][1][:, 5:9]).max() > 0.1 and np.abs(out[0][2][:, 5:9]).max() > 0.01  # not trivially 0


def test_a_repeated_axis_gets_every_row(rng):
    """task_rows takes any layout: an axis listed twice gets both rows (through the 6-row path)."""
    from ndso.robot.kernels import task_kinematics, task_rows

    chains = MultiArm([random_chain(rng, 6, "A")]).chains
    q, dq = rng.uniform(-2, 2, 6), rng.uniform(-1.5, 1.5, 6)
    quat = quat_from_matrix(_random_rotation(rng))[None]
    f, J, Jd = np.full(3, np.nan), np.full((3, 6), np.nan), np.full((3, 6), np.nan)
    task_kinematics(chains, task_rows(np.array([0, 6]), [(5, 0, 5)]), q, dq, quat, f, J, Jd)
    f6, J6, Jd6 = np.empty(6), np.zeros((6, 6)), np.zeros((6, 6))
    task_kinematics(chains, task_rows(np.array([0, 6]), [(0, 1, 2, 3, 4, 5)]), q, dq, quat, f6, J6, Jd6)
    for got, full in ((f, f6), (J, J6), (Jd, Jd6)):
        np.testing.assert_array_equal(got, full[[5, 0, 5]])


# --- the orientation error on SO(3) --------------------------------------------------------


def test_log_and_exp_are_inverse_up_to_half_turns(rng):
    for _ in range(50):
        v = rng.normal(size=3)
        v *= rng.uniform(0, np.pi - 1e-3) / np.linalg.norm(v)
        np.testing.assert_allclose(rotation_log(rotation_exp(v)), v, atol=1e-12)
    R = rotation_exp([np.pi, 0, 0])  # a gripper pointing down: a half turn, still exact
    np.testing.assert_allclose(np.abs(rotation_log(R)), [np.pi, 0, 0], atol=1e-12)


def test_orientation_error_jacobian_and_rate_by_finite_differences(rng):
    arm = random_chain(rng, 7)
    sys = MultiArm([arm], ["pose"])
    for _ in range(10):
        q, dq = rng.uniform(-2, 2, 7), rng.uniform(-1, 1, 7)
        R = arm.frame(q)[:3, :3]
        R_d = rotation_exp(rng.normal(size=3) * 0.8) @ R  # up to ≈ 2.5 rad away
        J = sys.kinematics(q)[1]
        Jw = J[3:]
        De = orientation_error_jacobian(R_d, R, Jw)
        h = 1e-6
        fd = np.column_stack([
            (orientation_error(R_d, arm.frame(q + h * e)[:3, :3])
             - orientation_error(R_d, arm.frame(q - h * e)[:3, :3]))
            / (2 * h)
            for e in np.eye(7)
        ])  # fmt: skip
        np.testing.assert_allclose(De, fd, atol=1e-7)
        # ė along q(t) = q + t q̇ with R_d(t) = Exp(t ω_d) R_d
        w_d = rng.normal(size=3)
        rate = orientation_error_rate(R_d, R, w_d, Jw @ dq)
        ep = orientation_error(rotation_exp(h * w_d) @ R_d, arm.frame(q + h * dq)[:3, :3])
        em = orientation_error(rotation_exp(-h * w_d) @ R_d, arm.frame(q - h * dq)[:3, :3])
        np.testing.assert_allclose(rate, (ep - em) / (2 * h), atol=1e-7)
        # the kernel's orientation rows: f = −e_R, and −J_ω is ∂e_R/∂θ to first order in e_R
        f = sys.kinematics(q, dq, quat_from_matrix(R_d)[None])[0]
        np.testing.assert_allclose(f[3:], -orientation_error(R_d, R), atol=1e-12)
    # near R_d = R the log map's Jacobian is I ± ½[e]× + O(‖e‖²): column j of ∂e_R/∂θ + J_ω is at
    # most ½‖e‖·‖J_ω[:, j]‖ (+ the O(‖e‖²) rest, ‖e‖ = 2.3e-4 here)
    e_small = np.array([1e-4, -2e-4, 5e-5])
    small = rotation_exp(e_small) @ R
    gap = np.abs(orientation_error_jacobian(small, R, Jw) + Jw)
    bound = (0.5 * np.linalg.norm(e_small) + np.linalg.norm(e_small) ** 2) * np.linalg.norm(Jw, axis=0)
    assert np.all(gap <= bound), (gap / bound).max()
    assert gap.max() > 0.1 * bound.max()  # the first-order term is there: the kernel does not return −J_ω itself


# --- orientation paths ---------------------------------------------------------------------


def test_slerp_velocity_and_acceleration_by_finite_differences(rng):
    rots = [_random_rotation(rng) for _ in range(4)]
    path = SlerpOrientation([0.0, 0.7, 1.5, 2.0], rots)
    for k, t in enumerate([0.0, 0.7, 1.5, 2.0]):
        np.testing.assert_allclose(matrix_from_quat(path.evaluate(t)[0]), rots[k], atol=1e-12)
    h = 1e-5
    for t in rng.uniform(0.01, 1.99, 40):
        qm, wm, _ = path.evaluate(t - h)
        q0, w0, dw0 = path.evaluate(t)
        qp, wp, _ = path.evaluate(t + h)
        Rm, Rp = matrix_from_quat(qm), matrix_from_quat(qp)
        np.testing.assert_allclose(w0, rotation_log(Rp @ Rm.T) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(dw0, (wp - wm) / (2 * h), atol=1e-5)
    # at rest at every waypoint and held after the end
    for t in (0.0, 0.7, 1.5, 2.0, 3.0):
        np.testing.assert_allclose(path.evaluate(t)[1], 0.0, atol=1e-12)


def test_constant_orientation_holds():
    R = rotation_exp([np.pi, 0, 0])
    qt, w, dw = ConstantOrientation(R, 2.0).evaluate(np.linspace(0, 3, 7))
    np.testing.assert_allclose(matrix_from_quat(qt[3]), R, atol=1e-15)
    assert not w.any() and not dw.any()


# --- closed loop ---------------------------------------------------------------------------


def _pose_task(duration=1.0, slerp=True, q0=None):
    arm = pa10_chain("A", transform_from_xyz_rpy([0.0, 0.0, 0.315]))
    sys = MultiArm([arm], ["pose"])
    q0 = np.array([0.0, 0.6, 0.0, 1.2, 0.0, 0.9, 0.0]) if q0 is None else q0
    T0 = arm.frame(q0)
    pos = CirclePath(T0[:3, 3], 0.05, duration)
    R0 = T0[:3, :3]
    orient = (
        SlerpOrientation([0.0, 0.5 * duration, duration], [R0, rotation_exp([0.0, 0.3, 0.2]) @ R0, R0])
        if slerp
        else ConstantOrientation(R0, duration)
    )
    lim = JointLimits.uniform(np.full(7, -3.0), np.full(7, 3.0), 2.0, 20.0, "A")
    return Task(sys, [pos], [lim], q0, orientations=[orient])


def test_pose_task_converges_from_an_error():
    """From a state 0.1 rad off the path (position and orientation), θ̈ from the exact QP closes the loop.

    With ρ_p = 100, ρ_v = 20 every task row obeys ë + 20ė + 100e = 0 to first order: from rest the
    error follows (1 + 10t)e^{−10t}, down to the floor of the 1 ms sampled-data loop.
    """
    task = _pose_task(2.0)
    settings = SchemeSettings(rho_p=100.0, rho_v=20.0)
    q = task.q0 + 0.1 * np.sin(np.arange(7) + 1.0)
    dq = np.zeros(7)
    solver = DualNewtonSolver()
    dt = 1e-3
    errs, times = [], []
    for i in range(2001):
        t = i * dt
        qp = build_qp(task, settings, t, q, dq)
        sol = solver.solve(qp)
        assert not sol.fell_back
        assert qp.kkt_residual(sol.x, sol.eta) < 1e-9
        if i % 250 == 0:
            sys = task.system
            f = sys.kinematics(q, dq, task.sample_orientations([t])[0])[0]
            errs.append(np.linalg.norm(task.sample_paths([t])[0][0] - f))
            times.append(t)
        q = q + dt * dq + 0.5 * dt * dt * sol.x
        dq = dq + dt * sol.x
    assert errs[0] > 0.05
    # 1.2: the orientation rows feed back through −J_ω, exact to first order in e_R only (‖e_R(0)‖ ≈
    # 0.2 rad, so a relative O(‖e_R‖) departure from the linear law); 1e-4: the 1 ms loop's floor
    for t, e in zip(times, errs, strict=True):
        assert e <= 1.2 * (1 + 10 * t) * np.exp(-10 * t) * errs[0] + 1e-4, (t, e)
    assert max(errs[4:]) < 1e-3 * errs[0]


@pytest.mark.parametrize(
    "solver,opts",
    [
        ("dual-newton", {}),
        ("exact", {}),
        ("lvi-pdnn", {}),
        ("lvi-pdnn", {"network_integrator": "backward-euler"}),
        ("lvi-pdnn", {"network_integrator": "euler", "network_dt": 1e-6}),
    ],
)
def test_every_solver_tracks_a_pose_path(solver, opts):
    duration = 2.0 if opts.get("network_integrator") != "euler" else 0.02
    task = _pose_task(2.0)
    res = simulate(task, SchemeSettings(), solver, SimulationOptions(duration=duration), **opts)
    m = res.metrics
    assert res.series["rd"].shape[1] == 6 and res.rd.shape[1] == 3
    assert m.max_position_error_m["A"] < 1e-5
    assert m.max_orientation_error_rad["A"] < 1e-5
    assert m.max_limit_excess.max() == 0.0
    # the orientation really turned: R_d went 0.36 rad away from R(q0) and back
    qt = task.sample_orientations(res.t)[:, 0]
    turn = [np.linalg.norm(orientation_error(matrix_from_quat(x), matrix_from_quat(qt[0]))) for x in qt]
    if duration == 2.0:
        assert max(turn) > 0.3
    rot = [
        np.linalg.norm(orientation_error(matrix_from_quat(qt[i]), task.system.arms[0].frame(res.q[i])[:3, :3]))
        for i in range(0, len(res.t), 20)
    ]
    assert max(rot) < 1e-5  # checked from θ directly, not only from the recorded rows
    assert "max_orientation_error_rad" in m.to_dict()
    assert "A.e_rx" in res.csv_columns()


def test_position_task_unchanged_by_pose_support():
    """A position task's QP equals the same rows of a pose task's QP at the same state."""
    task = _pose_task(1.0)
    pos = Task(MultiArm(task.system.arms), task.paths, task.limits, task.q0)
    q = task.q0 + 0.01
    dq = np.full(7, 0.1)
    a = build_qp(task, SchemeSettings(), 0.3, q, dq)
    b = build_qp(pos, SchemeSettings(), 0.3, q, dq)
    np.testing.assert_array_equal(a.C[:3], b.C)
    np.testing.assert_array_equal(a.h[:3], b.h)
    assert a.task_blocks == (0, 6) and b.task_blocks == (0, 3)


# --- experiment files ----------------------------------------------------------------------

EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


def test_shipped_pose_example_runs_inside_every_limit(tmp_path):
    import json

    from ndso.cli import main

    assert main(["run", os.path.join(EXAMPLES, "urdf", "panda_pose.yaml"), "--out", str(tmp_path), "--quiet"]) == 0
    (s,) = json.loads((tmp_path / "summary.json").read_text()).values()
    assert s["infeasible_steps"] == 0
    assert s["max_limit_excess"] == {"angle": 0.0, "velocity": 0.0, "acceleration": 0.0}
    assert s["outcome"]["max_orientation_error_rad"] < 1e-5
    assert max(s["max_position_error_m"].values()) < 1e-5
    for fig in ("3d.png", "error.png", "joints.png"):
        assert (tmp_path / "panda-pose" / fig).stat().st_size > 1000
    header = (tmp_path / "panda-pose" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-3:] == ["P.e_rx", "P.e_ry", "P.e_rz"]


def _panda_file(tmp_path, path_lines: str) -> str:
    src = os.path.join(EXAMPLES, "urdf", "panda.urdf")
    (tmp_path / "panda.urdf").write_text(open(src).read())
    text = f"""id: t
robot:
  urdf: panda.urdf
  arms:
    P: {{base: panda_link0, tip: panda_hand_tcp}}
initial_state:
  P: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]
paths:
  P:
    shape: circle
    radius: 0.05
    duration: 2.0
{path_lines}
simulation: {{duration: 2.0}}
"""
    (tmp_path / "t.yaml").write_text(text)
    return str(tmp_path / "t.yaml")


def test_task_axes_subset_from_a_file(tmp_path):
    from ndso.config import load_experiment

    exp = load_experiment(_panda_file(tmp_path, "    task: [x, y, z, rz]"))
    assert exp.task.system.task_axes == ((0, 1, 2, 5),)
    res = exp.run()
    assert res.series["rd"].shape[1] == 4
    assert res.metrics.max_position_error_m["P"] < 1e-5
    assert np.all(np.isnan(res.orientation_error("P")[:, :2]))  # rx, ry are not tracked
    # the tracked row is ω_z: it stays at ω_d,z = 0 while the hand turns freely about x and y (up to
    # ω_z ≈ (ρ_p/ρ_v) e_z: e_z = log(R_d Rᵀ)_z also moves with the free turns, by a few mrad here)
    sys = exp.task.system
    w = np.array([sys.kinematics(q, dq)[1][3] @ dq for q, dq in zip(res.q, res.dq, strict=True)])
    w_all = np.array([sys.pose_kinematics(q, dq)[1][3:5] @ dq for q, dq in zip(res.q, res.dq, strict=True)])
    assert np.abs(w_all).max() > 0.1
    assert np.abs(w).max() < 1e-4 * np.abs(w_all).max()


def test_shipped_yaw_subset_example_tracks_its_component_while_the_hand_tilts_freely(tmp_path):
    """panda_yaw.yaml, the subset the pose example points to, is judged tracked; its free turns are large."""
    import json

    from ndso.cli import main
    from ndso.outcome import ORIENTATION_TOL_RAD
    from ndso.result import SimulationResult

    assert main(["run", os.path.join(EXAMPLES, "urdf", "panda_yaw.yaml"), "--out", str(tmp_path), "--quiet",
                 "--no-figures"]) == 0  # fmt: skip
    (s,) = json.loads((tmp_path / "summary.json").read_text()).values()
    assert s["outcome"]["class"] == "tracked" and s["outcome"]["max_orientation_error_rad"] < ORIENTATION_TOL_RAD
    res = SimulationResult.load(tmp_path / "panda-yaw" / "result.npz")
    assert res.task_axes == ((0, 1, 2, 5),)
    chain = res._chain(0)
    R0 = chain.frame(res.q[0])[:3, :3]
    e = np.array([orientation_error(R0, chain.frame(q)[:3, :3]) for q in res.q])  # R_d = R0 (hold)
    np.testing.assert_allclose(e[:, 2], res.orientation_error("P")[:, 2], rtol=0, atol=1e-12)  # the judged e_z
    assert np.abs(e[:, :2]).max() > 100 * ORIENTATION_TOL_RAD  # x and y turn freely: a subset, not a pose
    assert np.abs(e[:, 2]).max() < ORIENTATION_TOL_RAD


@pytest.mark.parametrize(
    "lines,message",
    [
        ("    task: poses", "task must be position, pose or a list"),
        ("    task: [x, x]", "task must be position, pose or a list"),
        ("    orientation: hold", "orientation needs a task with orientation axes"),
        ("    task: pose\n    orientation: {waypoints: [[0, 0, 0], [0.2, 0, 0]]}", "needs times"),
        ("    task: pose\n    orientation: {waypoints: [[0.1, 0, 0], [0.2, 0, 0]], times: [0, 2]}",
         "starts 1.000e-01 rad away"),
        ("    task: pose\n    orientation: {waypoints: [[0, 0, 0], [0.2, 0, 0]], times: [0, 2]}",
         "paths.P.orientation: the orientation path of arm 'P' is not closed: its last orientation is 2.000e-01 rad"),
        ("    task: pose\n    orientation: {waypoints: [[0, 0, 0], [0.2, 0, 0], [0, 0, 0]], times: [0, 1, 3]}",
         "the orientation path of arm 'P' lasts 3 s, longer than its position path (2 s)"),
    ],
    ids=["task-typo", "task-list", "hold-without-pose", "no-times", "bad-start", "open", "too-long"],
)
def test_bad_pose_input_is_one_line_exit_2(tmp_path, capsys, lines, message):
    from ndso.cli import main

    code = main(["run", _panda_file(tmp_path, lines), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and message in err, err
    assert "t.yaml:" in err and not (tmp_path / "o").exists()


def test_a_task_refuses_an_orientation_path_that_does_not_close_or_outlasts_its_path():
    from ndso.exceptions import PathError

    arm = pa10_chain("L", transform_from_xyz_rpy([0.0, 0.0, 0.315]))
    q0 = np.array([0.0, 0.8, 0.0, 1.2, 0.0, 1.1, 0.0])
    system = MultiArm([arm], ["pose"])
    path = CirclePath(arm.frame(q0)[:3, 3], 0.04, 2.0)
    lim = JointLimits.uniform(np.full(7, -3.0), np.full(7, 3.0), 1.5, 6.0, "L")
    R0, turned = arm.frame(q0)[:3, :3], rotation_exp([0.0, 0.0, 0.2]) @ arm.frame(q0)[:3, :3]
    with pytest.raises(PathError, match=r"orientation path of arm 'L' is not closed: its last orientation is "
                                        r"2.000e-01 rad from its first \(at most 1e-09 rad\)"):  # fmt: skip
        Task(system, [path], [lim], q0, orientations=[SlerpOrientation([0.0, 2.0], [R0, turned])])
    with pytest.raises(PathError, match=r"orientation path of arm 'L' lasts 3 s, longer than its position path"):
        Task(system, [path], [lim], q0, orientations=[SlerpOrientation([0.0, 1.0, 3.0], [R0, turned, R0])])
    # closed and ending before the position path: held at its last (= first) orientation afterwards
    early = Task(system, [path], [lim], q0, orientations=[SlerpOrientation([0.0, 0.5, 1.5], [R0, turned, R0])])
    assert early.duration == 2.0


def test_orientations_by_arm_name_default_to_holding_the_start():
    L = pa10_chain("L", transform_from_xyz_rpy([-0.5, 0.0, 0.315]))
    R = pa10_chain("R", transform_from_xyz_rpy([0.5, 0.0, 0.315]))
    q0 = np.tile([0.0, 0.8, 0.0, 1.2, 0.0, 1.1, 0.0], 2)
    sys = MultiArm([L, R], ["pose", "pose"])
    paths = [CirclePath(a.frame(q0[:7])[:3, 3], 0.04, 2.0) for a in (L, R)]
    lim = JointLimits.uniform(np.full(7, -3.0), np.full(7, 3.0), 1.5, 6.0, "x")
    RL = L.frame(q0[:7])[:3, :3]
    turn = SlerpOrientation([0.0, 1.0, 2.0], [RL, rotation_exp([0.0, 0.0, 0.2]) @ RL, RL])
    task = Task(sys, paths, [lim, lim], q0, orientations={"L": turn})
    assert task.orientations[0] is turn
    held = task.orientations[1]  # R not named: it holds its start orientation
    assert isinstance(held, ConstantOrientation)
    np.testing.assert_allclose(matrix_from_quat(held.evaluate([1.0])[0][0]), R.frame(q0[7:])[:3, :3], atol=1e-12)
    with pytest.raises(ConfigError, match=r"orientation given for unknown arms \['Q'\]; arms: L, R"):
        Task(sys, paths, [lim, lim], q0, orientations={"Q": turn})
    with pytest.raises(ConfigError, match="expected one orientation per arm"):
        Task(sys, paths, [lim, lim], q0, orientations=[turn])


def test_a_duration_parameter_scales_the_orientation_turns_with_their_path():
    """`--set duration=2` (or a sweep's duration) on the Panda pose example: the turns keep their
    share of the path, so the orientation path still closes and fits, and the run tracks."""
    from ndso.config import build_experiment, load_experiment
    from ndso.sweep import apply_params

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "urdf",
                        "panda_pose.yaml")  # fmt: skip
    base = load_experiment(path).spec
    turns = base["paths"]["P"]["orientation"]["times"]
    spec = apply_params(base, {"duration": 2.0}, None)
    assert spec["paths"]["P"]["orientation"]["times"] == [t * 2.0 / base["paths"]["P"]["duration"] for t in turns]
    exp = build_experiment(spec)  # refused before: the turns lasted 4 s, the path 2 s
    assert exp.task.orientations[0].duration == pytest.approx(2.0 * turns[-1] / base["paths"]["P"]["duration"])


PLANAR = """id: planar
robot:
  dh: [[0.3, 0, 0, 0], [0.3, 0, 0, 0], [0.2, 0, 0, 0], [0.1, 0, 0, 0]]
  arms:
    A: {xyz: [0, 0, 0]}
initial_state:
  A: [0.3, 0.6, 0.6, 0.3]
limits:
  A: {angle_lower: [-3, -3, -3, -3], angle_upper: [3, 3, 3, 3], velocity_lower: [-2, -2, -2, -2],
      velocity_upper: [2, 2, 2, 2], acceleration_lower: [-10, -10, -10, -10], acceleration_upper: [10, 10, 10, 10]}
paths:
  A: {shape: circle, radius: 0.05, duration: 1.0, u_axis: [1, 0, 0], v_axis: [0, 1, 0], task: [x, y]}
simulation: {duration: 1.0}
"""


def test_a_task_that_leaves_z_untracked_is_drawn_animated_and_viewed(tmp_path, capsys):
    """``task: [x, y]`` records no z: the figures, the animation and the 3-D view draw the arm's z from
    forward kinematics (and the desired path at it) instead of failing on NaN axis limits."""
    from ndso.cli import main
    from ndso.config import load_experiment
    from ndso.report.scene import drawn_paths
    from ndso.result import SimulationResult

    (tmp_path / "planar.yaml").write_text(PLANAR)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "planar.yaml"), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    run = out / "planar"
    assert all((run / f).stat().st_size > 0 for f in ("3d.png", "path.png", "joints.png", "error.png"))
    assert main(["animate", str(run), "--quiet"]) == 0 and (run / "animation.gif").stat().st_size > 0
    assert main(["view", str(run)]) == 0 and (run / "view.html").stat().st_size > 0
    res = SimulationResult.load(run / "result.npz")
    system = load_experiment(str(tmp_path / "planar.yaml")).task.system
    assert np.isnan(res.r[:, 2]).all() and np.isnan(res.rd[:, 2]).all()  # nothing recorded on z
    rd, r = drawn_paths(res, system)
    assert np.isfinite(rd).all() and np.isfinite(r).all()
    for i in (0, len(res.t) // 2, len(res.t) - 1):
        assert np.allclose(r[i], system.positions(res.q[i]), atol=1e-12)
    assert np.array_equal(r[:, :2], res.r[:, :2]) and np.array_equal(rd[:, :2], res.rd[:, :2])  # tracked: as recorded
    assert np.array_equal(rd[:, 2], r[:, 2])  # the desired path is drawn at the arm's z
