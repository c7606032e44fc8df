"""URDF chains: kinematics against Pinocchio on real robot descriptions, DH ≡ URDF, prismatic
joints, experiment files for any robot, and one-line errors for bad input."""

import json
import os
from importlib import metadata

import numpy as np
import pytest

from ndso.cli import main
from ndso.config import load_experiment
from ndso.exceptions import ConfigError, LimitError
from ndso.robot import REVOLUTE, JointModel, SerialChain, pa10_chain, transform_from_xyz_rpy
from ndso.robot.urdf import UrdfArm, urdf_arms

from .conftest import random_chain

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, "examples")


def _robots_dir() -> str:
    """The robots/ folder of the example-robot-data package (test extra)."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install -e '.[test]')")
    path = str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    if not os.path.isdir(path):
        pytest.skip(f"example-robot-data has no robots folder at {path}")
    return path


# (file in example-robot-data, arms (name, base, tip), joints per arm)
REAL_ROBOTS = {
    "panda-7dof": ("panda_description/urdf/panda.urdf", [("P", "panda_link0", "panda_hand_tcp")], [7]),
    "ur5-6dof": ("ur_description/urdf/ur5_robot.urdf", [("U", "base_link", "tool0")], [6]),
    "talos-two-arms-torso": (
        "talos_data/robots/talos_reduced.urdf",
        [("L", "base_link", "arm_left_7_link"), ("R", "base_link", "arm_right_7_link")],
        [7, 7],  # the two torso joints are on both chains: held fixed
    ),
    "baxter-two-arms": (
        "baxter_description/urdf/baxter.urdf",
        [("L", "base", "left_gripper"), ("R", "base", "right_gripper")],
        [7, 7],
    ),
}


def _pinocchio_check(path, arms, joints_per_arm, n_configs=6, seed=7, hold=None):
    pin = pytest.importorskip("pinocchio")
    system, _ = urdf_arms(path, arms)
    assert [a.n_joints for a in system.arms] == joints_per_arm
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    ours = [nm for arm in system.arms for nm in arm.joints.joint_names]
    assert len(set(ours)) == len(ours)  # no joint in two arms
    ids = [model.getJointId(nm) for nm in ours]
    assert all(i < model.njoints for i in ids)
    rng = np.random.default_rng(seed)
    for _ in range(n_configs):
        q = pin.neutral(model)
        v = np.zeros(model.nv)
        for nm, x in (hold or {}).items():
            q[model.joints[model.getJointId(nm)].idx_q] = x
        qs = rng.uniform(-2.5, 2.5, len(ours))
        dqs = rng.uniform(-1.5, 1.5, len(ours))
        for jid, x, dx in zip(ids, qs, dqs, strict=True):
            jm = model.joints[jid]
            q[jm.idx_q : jm.idx_q + jm.nq] = [x] if jm.nq == 1 else [np.cos(x), np.sin(x)]  # continuous: cos, sin
            v[model.joints[jid].idx_v] = dx
        f, J, Jd = system.kinematics(qs, dqs)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for k, arm in enumerate(arms):
            fid = model.getFrameId(arm.tip)
            cols = [model.joints[model.getJointId(nm)].idx_v for nm in system.arms[k].joints.joint_names]
            sl, rows = system.arm_slice(k), slice(3 * k, 3 * k + 3)
            Jp = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear  # J̇ θ̇
            np.testing.assert_allclose(f[rows], data.oMf[fid].translation, rtol=0, atol=1e-9)
            np.testing.assert_allclose(J[rows, sl], Jp[:, cols], rtol=0, atol=1e-9)
            np.testing.assert_allclose(Jd[rows, sl] @ dqs[sl], acc, rtol=0, atol=1e-9)
            assert np.abs(J[rows, sl]).max() > 0.05  # not a trivially zero comparison
    return system


@pytest.mark.parametrize("robot", sorted(REAL_ROBOTS))
def test_real_urdfs_match_pinocchio(robot):
    rel, arms, counts = REAL_ROBOTS[robot]
    path = os.path.join(_robots_dir(), rel)
    system = _pinocchio_check(path, [UrdfArm(*a) for a in arms], counts)
    if robot.startswith("talos"):
        names = {nm for a in system.arms for nm in a.joints.joint_names}
        assert not names & {"torso_1_joint", "torso_2_joint"}
        hold = {"torso_1_joint": 0.4, "torso_2_joint": -0.3}  # the torso held in another posture
        held = _pinocchio_check(path, [UrdfArm(*a, hold=hold) for a in arms], counts, hold=hold)
        q = np.zeros(14)
        assert np.abs(held.positions(q) - system.positions(q)).max() > 0.05


def test_shipped_panda_is_the_example_robot_data_panda():
    path = os.path.join(_robots_dir(), "panda_description/urdf/panda.urdf")
    arm = [UrdfArm("P", "panda_link0", "panda_hand_tcp")]
    ours, lim_ours = urdf_arms(os.path.join(EXAMPLES, "urdf", "panda.urdf"), arm)
    ref, lim_ref = urdf_arms(path, arm)
    q = np.random.default_rng(3).uniform(-2, 2, 7)
    for x, y in zip(ours.kinematics(q, q), ref.kinematics(q, q), strict=True):
        np.testing.assert_array_equal(x, y)
    for k in lim_ref["P"]:
        np.testing.assert_array_equal(lim_ours["P"][k], lim_ref["P"][k])


def _rz(t):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    return T


def _origin(T):
    R = T[:3, :3]
    p = np.arcsin(-np.clip(R[2, 0], -1, 1))
    r, y = np.arctan2(R[2, 1], R[2, 2]), np.arctan2(R[1, 0], R[0, 0])
    x = [float(v) for v in T[:3, 3]]
    return f'<origin xyz="{x[0]!r} {x[1]!r} {x[2]!r}" rpy="{float(r)!r} {float(p)!r} {float(y)!r}"/>'


def _urdf_from_dh(chain: SerialChain) -> str:
    """A URDF written from a DH chain: joint i's origin is the previous row's tail times Rot_z(offset)."""
    dh = chain.dh
    links = ['<link name="world"/>'] + [f'<link name="l{i}"/>' for i in range(dh.n_joints + 1)] + ['<link name="ee"/>']
    joints = [f'<joint name="base" type="fixed"><parent link="world"/><child link="l0"/>'
              f"{_origin(chain.transform_base_to_world)}</joint>"]  # fmt: skip
    prev = np.eye(4)
    for i in range(dh.n_joints):
        joints.append(
            f'<joint name="j{i}" type="continuous"><parent link="l{i}"/><child link="l{i + 1}"/>'
            f'{_origin(prev @ _rz(dh.offset[i]))}<axis xyz="0 0 1"/></joint>'
        )
        ca, sa = np.cos(dh.alpha[i]), np.sin(dh.alpha[i])
        prev = np.array([[1, 0, 0, dh.a[i]], [0, ca, -sa, 0], [0, sa, ca, dh.d[i]], [0, 0, 0, 1.0]])
    last = f'<parent link="l{dh.n_joints}"/><child link="ee"/>{_origin(prev)}'
    joints.append(f'<joint name="tool" type="fixed">{last}</joint>')
    return '<robot name="dh">' + "".join(links + joints) + "</robot>"


def test_dh_chain_and_the_urdf_written_from_it_agree(tmp_path, rng):
    # the shipped PA10 URDF against the DH preset on its pedestal: the same kernel output
    urdf, lim = urdf_arms(os.path.join(EXAMPLES, "urdf", "pa10.urdf"), [UrdfArm("A", "world", "tool")])
    dh = pa10_chain("A", transform_from_xyz_rpy([0, 0, 0.315]))
    assert lim["A"]["velocity_upper"].tolist() == [1.5] * 7
    for _ in range(5):
        q, dq = rng.uniform(-2, 2, 7), rng.uniform(-1, 1, 7)
        for x, y in zip(urdf.arms[0].kinematics(q, dq), dh.kinematics(q, dq), strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-14)
    # random DH tables (offsets, a, alpha, d, placement) written as URDF
    for n in (3, 6, 9):
        chain = random_chain(rng, n)
        path = tmp_path / f"dh{n}.urdf"
        path.write_text(_urdf_from_dh(chain))
        sys_, _ = urdf_arms(path, [UrdfArm("X", "world", "ee")])
        q, dq = rng.uniform(-3, 3, n), rng.uniform(-1, 1, n)
        for x, y in zip(sys_.arms[0].kinematics(q, dq), chain.kinematics(q, dq), strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


MIXED = """<?xml version="1.0"?>
<robot name="mixed">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
  <link name="tool"/>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="a"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-0.5" upper="0.5" velocity="0.3" effort="1"/></joint>
  <joint name="turn" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.2 0.1" rpy="-0.4 0.1 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="rigid" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0.05 0 0.2" rpy="0 0.7 0"/></joint>
  <joint name="spin" type="continuous"><parent link="c"/><child link="d"/>
    <origin xyz="0.2 0 0" rpy="0 0 0.3"/><axis xyz="0 -1 0"/><limit velocity="2" effort="1"/></joint>
  <joint name="lift" type="prismatic"><parent link="d"/><child link="e"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 -1"/><limit lower="0" upper="0.3" velocity="0.2" effort="1"/></joint>
  <joint name="wrist" type="revolute"><parent link="e"/><child link="tool"/>
    <origin xyz="0.1 0.1 0" rpy="0.2 0.3 0.4"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


def test_prismatic_and_any_axis_against_finite_differences(tmp_path, rng):
    path = tmp_path / "mixed.urdf"
    path.write_text(MIXED)
    system, lim = urdf_arms(path, [UrdfArm("M", "base", "tool", tip_offset=(0.05, -0.02, 0.1))])
    arm = system.arms[0]
    assert arm.joints.kind.tolist() == [1, REVOLUTE, REVOLUTE, 1, REVOLUTE]
    assert np.isnan(lim["M"]["angle_lower"][2]) and lim["M"]["velocity_upper"].tolist() == [0.3, 1, 2, 0.2, 1]
    h = 1e-6
    for _ in range(5):
        q, dq = rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5)
        f, J, Jd = arm.kinematics(q, dq)
        J_fd = np.column_stack([(arm.position(q + h * e) - arm.position(q - h * e)) / (2 * h) for e in np.eye(5)])
        Jd_fd = (arm.jacobian(q + h * dq) - arm.jacobian(q - h * dq)) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-8)
        np.testing.assert_allclose(Jd, Jd_fd, atol=1e-7)
        assert np.abs(Jd[:, [0, 3]]).max() > 1e-3  # prismatic columns move with the rotations before them
    _pinocchio_check(str(path), [UrdfArm("M", "base", "tool")], [5])


def test_joint_model_rows_round_trip(rng):
    chain = random_chain(rng, 4)
    m = chain.joints
    back = JointModel.from_rows(m.rows())
    q = rng.uniform(-1, 1, 4)
    np.testing.assert_array_equal(SerialChain(back, chain.transform_base_to_world).position(q), chain.position(q))


# ---- experiment files ------------------------------------------------------------------------

EXAMPLE_FILES = ["pa10_single_arm.yaml", "panda_circle.yaml", "three_arms.yaml"]


@pytest.mark.parametrize("name", EXAMPLE_FILES)
def test_example_files_run_inside_every_limit(name, tmp_path):
    assert main(["run", os.path.join(EXAMPLES, name), "--out", str(tmp_path), "--quiet"]) == 0
    (s,) = json.loads((tmp_path / "summary.json").read_text()).values()
    assert s["infeasible_steps"] == 0
    assert s["max_limit_excess"] == {"angle": 0.0, "velocity": 0.0, "acceleration": 0.0}
    assert max(s["max_position_error_m"].values()) < 1e-4


def test_urdf_limits_and_file_limits_combine(tmp_path):
    (tmp_path / "panda.urdf").write_text(open(os.path.join(EXAMPLES, "urdf", "panda.urdf")).read())
    vel = "{velocity_lower: [-1, -1, -1, -1, -1, -1, -1], velocity_upper: [1, 1, 1, 1, 1, 1, 1]}"
    text = _panda_yaml(limits=f"limits:\n  P: {vel}")
    exp = _load(tmp_path, text)
    (lim,) = exp.task.limits
    assert lim.velocity_upper.tolist() == [1.0] * 7  # the file wins
    assert lim.angle_upper[3] == -0.0698  # from the URDF
    assert lim.acceleration_upper.tolist() == [10.0] * 7  # the documented default
    assert exp.task.system.names == ("P",)


def test_inline_dh_robot_with_two_named_arms(tmp_path):
    text = """id: dh2
robot:
  dh: [[0.3, 0, 0, 0], [0.25, 0, 0, 0], [0.1, pi/2, 0, 0]]
  arms: {first: {xyz: [0, 0, 0]}, second: {xyz: [1, 0, 0], rpy: [0, 0, pi]}}
initial_state: {first: [0.3, 0.5, 0.2], second: [0.3, 0.5, 0.2]}
limits:
  first: &lim {angle_lower: [-3, -3, -3], angle_upper: [3, 3, 3], velocity_lower: [-2, -2, -2],
               velocity_upper: [2, 2, 2], acceleration_lower: [-9, -9, -9], acceleration_upper: [9, 9, 9]}
  second: *lim
paths:
  first: {waypoints: [[0, 0, 0], [-0.02, -0.02, 0]], duration: 0.5, close: true}
  second: {mirror_of: first}
simulation: {duration: 0.5}
"""
    exp = _load(tmp_path, text)
    f = exp.task.system.positions(exp.task.q0)
    np.testing.assert_allclose(f[3:] + f[:3], [1, 0, 0], atol=1e-12)  # the second arm is turned by pi about z


# ---- bad input: one line, file (and line), exit 2 --------------------------------------------


def _panda_yaml(arms="P: {base: panda_link0, tip: panda_hand_tcp}", paths="P: {shape: circle, radius: 0.05}",
                limits="", urdf="panda.urdf") -> str:  # fmt: skip
    return (
        f"id: bad\nrobot:\n  urdf: {urdf}\n  arms:\n    {arms}\n"
        "initial_state:\n  P: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]\n"
        f"{limits}\npaths:\n  {paths}\n"
    )


def _load(tmp_path, text, name="exp.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return load_experiment(str(path))


def _one_line_error(tmp_path, capsys, text, urdf_text=None, urdf_name="panda.urdf"):
    (tmp_path / urdf_name).write_text(urdf_text or open(os.path.join(EXAMPLES, "urdf", "panda.urdf")).read())
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_experiment(str(path))
    msg = str(info.value)
    assert "\n" not in msg
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1
    return msg


def test_urdf_that_does_not_parse_names_file_and_line(tmp_path, capsys):
    broken = '<?xml version="1.0"?>\n<robot name="x">\n  <link name="a"/>\n  <joint name="j" type="fixed">\n</robot>\n'
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(urdf="broken.urdf"), broken, "broken.urdf")
    assert "broken.urdf:5" in msg and "malformed URDF: " in msg and "(XML error at column" in msg
    no_type = MIXED.replace(' type="continuous"', "")
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(urdf="notype.urdf"), no_type, "notype.urdf")
    assert "notype.urdf" in msg and "invalid URDF" in msg


def test_tip_not_below_base(tmp_path, capsys):
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(arms="P: {base: panda_link4, tip: panda_link2}"))
    assert "exp.yaml:5" in msg and "not below base link 'panda_link4'" in msg
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(arms="P: {base: panda_link0, tip: hand}"))
    assert "tip link 'hand' is not in the URDF" in msg


def test_closed_loops_and_mimic_joints_are_not_supported(tmp_path, capsys):
    back = '<joint name="back" type="fixed"><parent link="tool"/><child link="b"/></joint>'
    loop = MIXED.replace("</robot>", back + "</robot>")
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(urdf="loop.urdf"), loop, "loop.urdf")
    assert "closed kinematic loops are not supported" in msg
    mimic = MIXED.replace('<axis xyz="1 0 0"/>', '<axis xyz="1 0 0"/><mimic joint="slide"/>')
    arms = "P: {base: base, tip: tool}"
    text = _panda_yaml(arms=arms, urdf="mimic.urdf").replace("[0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]", "[0, 0, 0, 0]")
    msg = _one_line_error(tmp_path, capsys, text, mimic, "mimic.urdf")
    assert "joint 'turn' mimics 'slide': mimic joints are not supported" in msg


def test_crossed_urdf_range_is_refused_as_crossed(tmp_path, capsys):
    """lower > upper in the URDF is the file's error, named as such (not "has no angle_lower")."""
    urdf = open(os.path.join(EXAMPLES, "urdf", "panda.urdf")).read()
    start = urdf.index('<joint name="panda_joint2" type="revolute">')
    lim = urdf.index("<limit ", start)
    end = urdf.index("/>", lim)
    urdf = urdf[:lim] + '<limit effort="87" lower="1.0" upper="-1.0" velocity="2.175"' + urdf[end:]
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(), urdf)
    assert "exp.yaml:3" in msg  # robot.urdf's line
    assert "joint 2: angle lower limit 1.0 must be below the upper limit -1.0" in msg
    assert "read from the URDF: correct its <limit>, or give limits.P.angle_lower and _upper" in msg
    # the file's limits.P gives other levels only: the angle range is still the URDF's, named at its line
    eights = ", ".join(["8"] * 7)
    limits = f"limits:\n  P: {{acceleration_lower: [-{eights.replace(', ', ', -')}], acceleration_upper: [{eights}]}}"
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(limits=limits), urdf)
    assert "exp.yaml:3" in msg and "read from the URDF" in msg, msg
    # a caller acting on the fields still can: the refusal is a LimitError with them
    (tmp_path / "exp.yaml").write_text(_panda_yaml())
    with pytest.raises(LimitError) as info:
        load_experiment(str(tmp_path / "exp.yaml"))
    assert (info.value.arm, info.value.joint, info.value.level) == ("P", 2, "angle")
    assert (info.value.lower, info.value.upper) == (1.0, -1.0)


@pytest.mark.parametrize(
    "hold, message",
    [("{panda_joint9: 0.3}", "hold names joint 'panda_joint9', which the URDF does not have (did you mean"),
     ("{panda_joint8: 0.3}", "hold names joint 'panda_joint8', which is on no arm's chain from the URDF's root to "
                             "its tip (fixed, or on another branch); joints it can hold: panda_joint1, ")],
)  # fmt: skip
def test_a_hold_of_a_joint_no_arm_moves_is_refused_at_its_line(tmp_path, capsys, hold, message):
    text = _panda_yaml().replace("  arms:\n", f"  hold: {hold}\n  arms:\n")
    msg = _one_line_error(tmp_path, capsys, text)
    assert "exp.yaml:4: " in msg and message in msg, msg


def test_a_held_joint_of_the_arm_is_named_when_the_initial_state_counts_it(tmp_path, capsys):
    text = _panda_yaml().replace("  arms:\n", "  hold: {panda_joint1: 0.3}\n  arms:\n")
    msg = _one_line_error(tmp_path, capsys, text)
    assert "arm 'P' has 6 joints, initial_state gives 7 (robot.hold holds panda_joint1: a held joint is not" in msg


def test_arm_name_in_paths_not_defined(tmp_path, capsys):
    text = _panda_yaml(paths="P: {shape: circle, radius: 0.05}\n  Q: {mirror_of: P}")
    msg = _one_line_error(tmp_path, capsys, text)
    assert "exp.yaml:11" in msg and "paths names arm 'Q', which the robot does not define; arms: P" in msg


def test_limit_missing_from_urdf_and_file(tmp_path, capsys):
    urdf = open(os.path.join(EXAMPLES, "urdf", "panda.urdf")).read()
    urdf = urdf.replace('<joint name="panda_joint3" type="revolute">', '<joint name="panda_joint3" type="continuous">')
    msg = _one_line_error(tmp_path, capsys, _panda_yaml(), urdf)
    assert "joint 3 (panda_joint3) has no angle_lower in the URDF; give limits.P.angle_lower" in msg
    # a DH robot: the file must give every limit
    text = "id: x\nrobot:\n  preset: pa10\n  arms: {A: }\ninitial_state: {A: [0, 0, 0, 1, 0, -1, 0]}\n"
    text += "limits:\n  A: {angle_lower: [-1, -1, -1, -1, -1, -1, -1]}\npaths: {A: {shape: circle}}\n"
    msg = _one_line_error(tmp_path, capsys, text)
    assert "exp.yaml:7" in msg and "limits.A misses angle_upper" in msg


def test_controller_on_urdf_chains_with_prismatic_joints_matches_the_exact_solver(tmp_path):
    from ndso.controller import Controller
    from ndso.scheme import SchemeSettings, build_qp
    from ndso.solvers import SolveStatus, get_solver

    (tmp_path / "mixed.urdf").write_text(MIXED)
    text = """id: mixed
robot:
  urdf: mixed.urdf
  arms:
    A: {base: base, tip: tool, tip_offset: [0.05, 0, 0.1]}
    B: {base: base, tip: tool, xyz: [1, 0, 0], rpy: [0, 0, pi/2]}
initial_state: {A: [0.1, 0.3, -0.5, 0.1, 0.2], B: [0.0, -0.2, 0.4, 0.15, -0.3]}
limits:
  A: {angle_lower: [-0.5, -2, -3, 0, -1], angle_upper: [0.5, 2, 3, 0.3, 1]}
  B: {angle_lower: [-0.5, -2, -3, 0, -1], angle_upper: [0.5, 2, 3, 0.3, 1]}
paths: {A: {shape: circle, radius: 0.02, duration: 1.0}, B: {mirror_of: A}}
"""
    task = _load(tmp_path, text).task
    assert task.system.names == ("A", "B") and task.system.n_joints == 10  # copies: nothing shared
    from ndso.simulation import SimulationOptions, simulate

    ref = simulate(task, None, "exact", SimulationOptions(duration=0.3))
    assert ref.metrics.infeasible_steps == 0
    ctl, exact = Controller(task), get_solver("exact")
    for i in range(0, len(ref.t), 25):
        x = ctl.step(ref.t[i], ref.q[i].copy(), ref.dq[i].copy()).copy()
        qp = build_qp(task, SchemeSettings(), ref.t[i], ref.q[i], ref.dq[i])
        np.testing.assert_allclose(x, exact.solve(qp).x, atol=1e-9)
        assert ctl.last_status == SolveStatus.SOLVED and ctl.fallbacks == 0


RRRP = """<robot name="rrrp">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" velocity="2" effort="1"/></joint>
  <joint name="j4" type="prismatic"><parent link="l3"/><child link="tip"/><origin xyz="0.3 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.1" upper="0.1" velocity="0.5" effort="1"/></joint>
</robot>
"""


def test_a_sliding_joint_is_spoken_of_in_metres(tmp_path, capsys):
    """A prismatic joint outside its range is a position in m, not an angle in rad; the run's line
    says its drift mixes the two."""
    (tmp_path / "rrrp.urdf").write_text(RRRP)
    text = ("id: rrrp\nrobot:\n  urdf: rrrp.urdf\n  arms:\n    A: {base: base, tip: tip}\n  acceleration_limit: 5\n"
            "initial_state: {A: [0.2, 0.4, 0.8, Q4]}\npaths:\n  A: {shape: circle, radius: 0.04, duration: 3.0}\n"
            "simulation: {duration: 3.0}\n")  # fmt: skip
    (tmp_path / "out.yaml").write_text(text.replace("Q4", "0.2"))
    assert main(["run", str(tmp_path / "out.yaml"), "--out", str(tmp_path / "o1"), "--quiet"]) == 2
    assert "joint 4: position 0.2 m is outside its limits [-0.1, 0.1] m" in capsys.readouterr().err
    (tmp_path / "in.yaml").write_text(text.replace("Q4", "0.05"))
    assert main(["run", str(tmp_path / "in.yaml"), "--out", str(tmp_path / "o2"), "--quiet", "--no-figures"]) == 0
    assert " rad (m for sliding joints); wrote " in capsys.readouterr().out
