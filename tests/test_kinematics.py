"""Kinematics against finite differences, the PA10 model's known poses and the multi-arm stacking."""

import numpy as np
import pytest

from ndso import ConfigError, ShapeError
from ndso.robot import DHTable, MultiArm, SerialChain, dual_arm, pa10_chain


def rel_err(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12)


def test_jacobian_matches_central_differences(chain, rng):
    n, h = chain.n_joints, 1e-6
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, n)
        J = chain.jacobian(q)
        fd = np.column_stack([(chain.position(q + h * e) - chain.position(q - h * e)) / (2 * h) for e in np.eye(n)])
        assert rel_err(J, fd) < 1e-6


def test_jacobian_derivative_matches_differences_along_velocity(chain, rng):
    n, h = chain.n_joints, 1e-6
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, n)
        dq = rng.uniform(-2, 2, n)
        Jd = chain.jacobian_derivative(q, dq)
        fd = (chain.jacobian(q + h * dq) - chain.jacobian(q - h * dq)) / (2 * h)
        assert rel_err(Jd, fd) < 1e-6


def test_pa10_reference_positions():
    arm = pa10_chain()
    np.testing.assert_allclose(arm.position(np.zeros(7)), [0, 0, 1.03], atol=1e-12)
    q = [0, -np.pi / 4, 0, np.pi / 2, 0, -np.pi / 4, 0]
    np.testing.assert_allclose(arm.position(q), [0.03536, 0, 0.75175], atol=5e-6)


def test_pa10_seventh_jacobian_column_is_zero(rng):
    arm = pa10_chain()
    for _ in range(10):
        q, dq = rng.uniform(-np.pi, np.pi, 7), rng.uniform(-1, 1, 7)
        _, J, Jd = arm.kinematics(q, dq)
        assert np.max(np.abs(J[:, 6])) < 1e-15
        assert np.max(np.abs(Jd[:, 6])) < 1e-14
        assert np.max(np.abs(J[:, :6])) > 1e-3


def test_multi_arm_stacks_block_diagonal(rng):
    a, b = pa10_chain("A"), SerialChain(pa10_chain().dh, np.eye(4), "B")
    from tests.conftest import random_chain

    c = random_chain(rng, 4, "C")
    sys = MultiArm([a, c, b])
    q = rng.uniform(-1, 1, sys.n_joints)
    dq = rng.uniform(-1, 1, sys.n_joints)
    f, J, Jd = sys.kinematics(q, dq)
    assert J.shape == (9, 18)
    for k, arm in enumerate(sys.arms):
        s = sys.arm_slice(k)
        fk, Jk, Jdk = arm.kinematics(q[s], dq[s])
        np.testing.assert_allclose(f[3 * k : 3 * k + 3], fk, atol=1e-15)
        np.testing.assert_allclose(J[3 * k : 3 * k + 3, s], Jk, atol=1e-15)
        np.testing.assert_allclose(Jd[3 * k : 3 * k + 3, s], Jdk, atol=1e-15)
        mask = np.ones(J.shape[1], bool)
        mask[s] = False
        assert np.all(J[3 * k : 3 * k + 3, mask] == 0) and np.all(Jd[3 * k : 3 * k + 3, mask] == 0)


def test_bad_dh_tables_and_states_are_rejected():
    with pytest.raises(ShapeError, match=r"shape \(n, 4\)"):
        DHTable.from_rows([[0, 0, 0]])
    with pytest.raises(ShapeError, match="finite"):
        DHTable.from_rows([[0, np.nan, 0, 0]])
    arm = pa10_chain("L")
    with pytest.raises(ShapeError, match=r"arm 'L' must have shape \(7\)"):
        arm.position(np.zeros(6))
    with pytest.raises(ShapeError, match="finite"):
        arm.jacobian([0, 0, np.inf, 0, 0, 0, 0])
    with pytest.raises(ConfigError, match="rigid transform"):
        SerialChain(arm.dh, 2 * np.eye(4), "X")
    with pytest.raises(ConfigError, match="unique"):
        MultiArm([arm, arm])
    with pytest.raises(ConfigError, match="separation"):
        dual_arm(separation=-1)
