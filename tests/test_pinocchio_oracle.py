"""FK, J and J̇ against Pinocchio, loading a URDF generated from the same DH table."""

import numpy as np
import pytest

from ndso.robot import SerialChain, pa10_chain, transform_from_xyz_rpy

pin = pytest.importorskip("pinocchio")


def _origin(T: np.ndarray) -> str:
    R = T[:3, :3]
    # roll-pitch-yaw from R = Rz(y) Ry(p) Rx(r)
    p = np.arcsin(-np.clip(R[2, 0], -1, 1))
    r = np.arctan2(R[2, 1], R[2, 2])
    y = np.arctan2(R[1, 0], R[0, 0])
    x = [float(v) for v in T[:3, 3]]
    r, p, y = float(r), float(p), float(y)
    return f'<origin xyz="{x[0]!r} {x[1]!r} {x[2]!r}" rpy="{r!r} {p!r} {y!r}"/>'


def _rz(t):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    return T


def _tail(a, alpha, d):
    """Trans_z(d) Trans_x(a) Rot_x(alpha): the fixed part of a DH transform."""
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, np.cos(alpha), -np.sin(alpha)], [0, np.sin(alpha), np.cos(alpha)]]
    T[:3, 3] = [a, 0, d]
    return T


def urdf_from_chain(chain: SerialChain) -> str:
    dh = chain.dh
    inertial = (
        '<inertial><mass value="1"/><origin xyz="0 0 0"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
    )
    links = ['<link name="world"/>'] + [f'<link name="l{i}">{inertial}</link>' for i in range(dh.n_joints + 1)]
    joints = [
        f'<joint name="base" type="fixed"><parent link="world"/><child link="l0"/>'
        f"{_origin(chain.transform_base_to_world)}</joint>"
    ]
    prev = np.eye(4)
    for i in range(dh.n_joints):
        T = prev @ _rz(dh.offset[i])
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
            f'{_origin(T)}<axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="1" velocity="1"/></joint>'
        )
        prev = _tail(dh.a[i], dh.alpha[i], dh.d[i])
    links.append('<link name="ee"/>')
    joints.append(
        f'<joint name="tool" type="fixed"><parent link="l{dh.n_joints}"/><child link="ee"/>{_origin(prev)}</joint>'
    )
    return '<robot name="dh">' + "".join(links + joints) + "</robot>"


@pytest.mark.parametrize("which", ["pa10", "random"])
def test_kinematics_agree_with_pinocchio(which, rng):
    from tests.conftest import random_chain

    if which == "pa10":
        chain = pa10_chain("L", transform_from_xyz_rpy([-0.5, 0.1, 0.315], [0.0, 0.1, 0.4]))
    else:
        chain = random_chain(rng, 6)
    model = pin.buildModelFromXML(urdf_from_chain(chain))
    data = model.createData()
    fid = model.getFrameId("ee")
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, chain.n_joints)
        dq = rng.uniform(-2, 2, chain.n_joints)
        f, J, Jd = chain.kinematics(q, dq)
        pin.computeJointJacobians(model, data, q)
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        pin.updateFramePlacements(model, data)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        np.testing.assert_allclose(f, data.oMf[fid].translation, atol=1e-9)
        np.testing.assert_allclose(J, pin.getFrameJacobian(model, data, fid, frame)[:3], atol=1e-9)
        # classical end-effector acceleration with q̈ = 0 is J̇ q̇
        pin.forwardKinematics(model, data, q, dq, np.zeros(chain.n_joints))
        acc = pin.getFrameClassicalAcceleration(model, data, fid, frame).linear
        np.testing.assert_allclose(Jd @ dq, acc, atol=1e-9)
        Jd_pin = pin.getFrameJacobianTimeVariation(model, data, fid, frame)[:3]
        np.testing.assert_allclose(Jd, Jd_pin, atol=1e-9)
