"""Link capsules from a URDF's <collision> elements, and bad collision input (one line, exit 2)."""

import os
from importlib import metadata

import numpy as np
import pytest

from ndso.cli import main
from ndso.collision.urdf_capsules import CYLINDER_SIDES, collision_shapes, segment_bound, urdf_link_capsules
from ndso.config import load_experiment
from ndso.exceptions import ConfigError
from ndso.robot.urdf import UrdfArm, urdf_arms

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, "examples")
TABLE = os.path.join(EXAMPLES, "table_circle.yaml")

# base → joint1 (z, at 0.1 m) → upper → joint2 (y, 0.4 m up) → fore → fixed 0.3 m up → tool (the tip)
ARM_URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"><collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision></link>
  <link name="upper">
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.04" length="0.2"/></geometry></collision>
  </link>
  <link name="fore">
    <collision><origin xyz="0 0 0.15"/><geometry><box size="0.02 0.04 0.2"/></geometry></collision>
    <collision><origin xyz="0 0.01 0.05"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <link name="tool">{tool}</link>
  <joint name="j1" type="revolute"><origin xyz="0 0 0.1"/><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit effort="1" lower="-2" upper="2" velocity="1"/></joint>
  <joint name="j2" type="revolute"><origin xyz="0 0 0.4"/><parent link="upper"/><child link="fore"/>
    <axis xyz="0 1 0"/><limit effort="1" lower="-2" upper="2" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><origin xyz="0 0 0.3"/><parent link="fore"/><child link="tool"/></joint>
</robot>
"""
SPHERE_TOOL = '<collision><origin xyz="0 0.02 0"/><geometry><sphere radius="0.05"/></geometry></collision>'
ARM = [UrdfArm("A", "base", "tool")]


def _write(tmp_path, text, name="two.urdf"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def test_capsules_of_a_hand_written_urdf(tmp_path):
    path = _write(tmp_path, ARM_URDF.format(tool=SPHERE_TOOL))
    system, _ = urdf_arms(path, ARM)
    caps = {c.name: c for c in urdf_link_capsules(path, system, ARM)}
    assert sorted(caps) == ["A.link1", "A.link2"]  # the base link does not move: no capsule
    upper, fore = caps["A.link1"], caps["A.link2"]
    assert (upper.a, upper.b, fore.a, fore.b) == (0, 1, 1, 2)
    # the cylinder lies along the segment inside it: r is its radius, up to the circumscribed polygon
    assert 0.04 <= upper.radius <= 0.04 / np.cos(np.pi / CYLINDER_SIDES) + 1e-15
    # fore: box corners at hypot(0.01, 0.02), a sphere 0.01 off + 0.02, the tool's sphere (fixed to
    # fore) 0.02 off the end-effector + 0.05: the largest wins
    assert fore.radius == pytest.approx(max(np.hypot(0.01, 0.02), 0.01 + 0.02, 0.02 + 0.05), abs=1e-12)


def test_segment_bound_holds_every_point_of_the_shape_and_is_reached():
    """Random shapes and segments: sampled surface points lie within the bound, and some come close to it."""
    rng = np.random.default_rng(5)
    for _ in range(40):
        a, b = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = Q * np.sign(np.linalg.det(Q)), rng.normal(size=3) * 0.2
        u = rng.normal(size=(4000, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        rho, half = rng.uniform(0.01, 0.1), rng.uniform(0.0, 0.2)
        z = rng.uniform(-1.0, 1.0, 4000)
        rim = np.where(np.abs(z) > 0.5, np.sign(z), z)  # half the side points on the end circles
        cases = {
            "sphere": ({"radius": rho}, rho * u),
            "capsule": ({"radius": rho, "length": 2 * half}, rho * u + np.outer(np.sign(z) * half, [0, 0, 1])),
            "box": ({"x": 2 * rho, "y": 3 * rho, "z": 2 * half + 0.01}, np.clip(u * 10, -1, 1) * [rho, 1.5 * rho,
                                                                                                 half + 0.005]),
            "cylinder": ({"radius": rho, "length": 2 * half},
                         np.column_stack([rho * u[:, :2] / np.linalg.norm(u[:, :2], axis=1)[:, None], half * rim])),
        }  # fmt: skip
        for kind, (sizes, local) in cases.items():
            world = T[:3, 3] + local @ T[:3, :3].T
            ab = b - a
            t = np.clip((world - a) @ ab / (ab @ ab), 0.0, 1.0)
            dist = np.linalg.norm(world - a - t[:, None] * ab, axis=1)
            bound = segment_bound(kind, T, sizes, a, b)
            assert dist.max() <= bound + 1e-12, kind
            assert dist.max() >= bound - 0.02 * rho - 1e-3 * bound, kind  # tight up to the sampling


def _robots_dir() -> str:
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install -e '.[test]')")
    return str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))


def test_panda_capsules_hold_its_collision_shapes_at_any_configuration():
    """example-robot-data's panda_collision.urdf (cylinders and spheres), placed by Pinocchio at random θ."""
    pin = pytest.importorskip("pinocchio")
    path = os.path.join(_robots_dir(), "panda_description/urdf/panda_collision.urdf")
    arm = [UrdfArm("P", "panda_link0", "panda_hand_tcp")]
    system, _ = urdf_arms(path, arm)
    caps = {c.name: c for c in urdf_link_capsules(path, system, arm)}
    assert sorted(caps) == [f"P.link{j}" for j in range(1, 8)]
    model = pin.buildModelFromUrdf(path)
    geom = pin.buildGeomFromUrdf(model, path, pin.GeometryType.COLLISION)
    data, gdata = model.createData(), pin.GeometryData(geom)
    rng = np.random.default_rng(2)
    u = rng.normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    checked = 0
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, 7)
        pts = system.arms[0].frame_origins(q)
        pin.updateGeometryPlacements(model, data, geom, gdata, np.concatenate([q, [0.0, 0.0]]))
        for k, obj in enumerate(geom.geometryObjects):
            joint = obj.parentJoint  # 1..7 the arm's joints; 0 the base; 8, 9 the fingers (not on the chain)
            if not 1 <= joint <= 7:
                continue
            g, M = obj.geometry, gdata.oMg[k]
            if type(g).__name__ == "Sphere":
                local = g.radius * u
            else:  # Cylinder: its rim and side
                side = np.column_stack([u[:, :2] / np.linalg.norm(u[:, :2], axis=1)[:, None], np.sign(u[:, 2])])
                local = side * [g.radius, g.radius, g.halfLength]
            world = M.translation + local @ M.rotation.T
            c = caps[f"P.link{joint}"]
            a, b = pts[joint - 1], pts[joint]
            ab = b - a
            t = np.zeros(len(world)) if ab @ ab == 0 else np.clip((world - a) @ ab / (ab @ ab), 0.0, 1.0)
            dist = np.linalg.norm(world - a - t[:, None] * ab, axis=1)
            assert dist.max() <= c.radius + 1e-9, obj.name
            checked += 1
    assert checked >= 5 * 30


def test_a_mesh_on_a_link_that_gets_no_capsule_is_not_read(tmp_path):
    base_mesh = '<link name="base"><collision><geometry><mesh filename="base.stl"/></geometry></collision></link>'
    text = ARM_URDF.format(tool=SPHERE_TOOL)
    path = _write(tmp_path, text.replace(text.splitlines()[2].strip(), base_mesh))
    want = _write(tmp_path, text, "plain.urdf")
    system, _ = urdf_arms(path, ARM)
    got = urdf_link_capsules(path, system, ARM)  # the base does not move: its mesh is not looked at
    assert got == urdf_link_capsules(want, urdf_arms(want, ARM)[0], ARM)
    with pytest.raises(ConfigError, match=r"link 'base' collision: mesh geometry"):
        collision_shapes(path)  # asked for every link, it is


def test_meshes_and_urdfs_without_collision_are_refused_in_one_line(tmp_path):
    mesh = ARM_URDF.format(tool='<collision><geometry><mesh filename="hand.stl"/></geometry></collision>')
    path = _write(tmp_path, mesh)
    system, _ = urdf_arms(path, ARM)
    with pytest.raises(ConfigError, match=r"link 'tool' collision: mesh geometry \('hand.stl'\) is not supported"):
        urdf_link_capsules(path, system, ARM)
    panda = os.path.join(EXAMPLES, "urdf", "panda.urdf")  # the shipped Panda has no <collision> elements
    arm = [UrdfArm("P", "panda_link0", "panda_hand_tcp")]
    with pytest.raises(ConfigError, match=r"panda.urdf has no <collision> element on a moving link of arms P"):
        urdf_link_capsules(panda, urdf_arms(panda, arm)[0], arm)
    assert collision_shapes(panda) == {}
    bad = _write(tmp_path, ARM_URDF.format(tool='<collision><geometry><sphere radius="-1"/></geometry></collision>'),
                 "bad.urdf")  # fmt: skip
    with pytest.raises(ConfigError, match=r"link 'tool' collision: sphere sizes must be >= 0"):
        collision_shapes(bad)


def _experiment(tmp_path, urdf_text, collision, name="arm.yaml"):
    urdf = _write(tmp_path, urdf_text)
    text = f"""id: urdf-capsules
robot:
  urdf: {os.path.basename(urdf)}
  arms:
    A: {{base: base, tip: tool}}
initial_state: {{A: [0, 0.3]}}
paths:
  A: {{waypoints: [[0, 0, 0], [0.0, 0.02, 0], [0, 0, 0]], duration: 1.0}}
solver: {{name: exact}}
simulation: {{duration: 1.0, control_dt: 0.001, record_dt: 0.001}}
collision:
{collision}
"""
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def test_experiment_file_takes_the_capsules_from_the_urdf(tmp_path):
    text = ARM_URDF.format(tool=SPHERE_TOOL)
    ball = "  obstacles:\n    - {type: sphere, name: ball, center: [0.5, 0, 0.3], radius: 0.05}"
    path = _experiment(tmp_path, text, "  links: from_urdf\n  avoid: false\n" + ball)
    model = load_experiment(path).collision.model
    urdf = str(tmp_path / "two.urdf")
    system, _ = urdf_arms(urdf, ARM)
    want = {c.name: c.radius for c in urdf_link_capsules(urdf, system, ARM)}
    assert {c.name: c.radius for c in model.links} == want
    assert model.pair_names == ("A.link1 / ball", "A.link2 / ball")
    # radii still override by name
    path = _experiment(tmp_path, text, "  links: from_urdf\n  avoid: false\n  radii: {A.link1: 0.07}", "r.yaml")
    assert {c.name: c.radius for c in load_experiment(path).collision.model.links}["A.link1"] == 0.07


@pytest.mark.parametrize(
    ("collision", "words"),
    [
        ("  links: from_urdf\n  radius: 0.04", ["collision.links: from_urdf takes the radii", "collision.radius"]),
        ("  links: from_urdf\n  pairs: [[A.link1, A.link9]]", ["unknown link or obstacle 'A.link9'", "A.link2"]),
        ("  links: urdf", ["collision.links must be one of chain, from_urdf"]),
        ("  links: from_urdf\n  margin: -0.02", ["margin d_safe", "-0.02"]),
    ],
)
def test_bad_urdf_collision_input_is_one_line_and_exit_2(tmp_path, capsys, collision, words):
    path = _experiment(tmp_path, ARM_URDF.format(tool=SPHERE_TOOL), collision)
    assert main(["run", path, "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "arm.yaml" in err
    for w in words:
        assert w in err


def _table_file(tmp_path, section):
    base = open(TABLE, encoding="utf-8").read().split("collision:")[0]
    p = tmp_path / "bad.yaml"
    p.write_text(base + section, encoding="utf-8")
    return str(p)


@pytest.mark.parametrize(
    ("section", "words"),
    [
        # a capsule with a negative radius
        ("collision:\n  capsules:\n    - {name: hand, arm: A, from: 5, to: 7, radius: -0.04}\n",
         ["collision.capsules[0] ('hand')", "radius must be a finite number >= 0", "-0.04"]),
        # an obstacle inside an arm's base (the PA10's base sits at z = 0.315 m)
        ("collision:\n  obstacles:\n    - {type: box, name: crate, center: [0, 0, 0.3], half_extents: [0.2, 0.2, 0.2]}"
         "\n",
         ["obstacle 'crate' encloses the base of arm 'A'"]),
        ("collision:\n  obstacles:\n    - {type: plane, name: floor, normal: [0, 0, 1], offset: 0.5}\n",
         ["obstacle 'floor' encloses the base of arm 'A'", "0.185 m inside"]),
        # a margin below zero
        ("collision:\n  margin: -0.001\n", ["collision margin d_safe [m] must be a non-negative", "-0.001"]),
        # an unknown link name in a pair
        ("collision:\n  pairs: [[A.link5, B.link3]]\n", ["unknown link or obstacle 'B.link3'", "known: A.link3"]),
        ("collision:\n  links: from_urdf\n", ["collision.links: from_urdf needs a robot read from a URDF"]),
    ],
)  # fmt: skip
def test_the_four_bad_inputs_of_the_issue_are_one_line_and_exit_2(tmp_path, capsys, section, words):
    path = _table_file(tmp_path, section)
    assert main(["run", path, "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "bad.yaml" in err
    for w in words:
        assert w in err
