"""Shipped robot data, paper limits and initial states, the mirror layout."""

import numpy as np
import pytest

from ndso import LimitError
from ndso.robot import dual_arm, mirror_configuration, paper_initial_state, paper_limits


def _frame_origins(chain, q):
    """World positions of every joint origin and the end-effector, by truncating the chain."""
    from ndso.robot import DHTable, SerialChain

    pts = []
    for k in range(1, chain.n_joints + 1):
        sub = DHTable(chain.dh.a[:k], chain.dh.alpha[:k], chain.dh.d[:k], chain.dh.offset[:k])
        pts.append(SerialChain(sub, chain.transform_base_to_world).position(q[:k]))
    return np.array(pts)


def test_right_arm_is_mirror_of_left_through_x0(rng):
    sys = dual_arm()
    left, right = sys.arms
    for _ in range(10):
        qL = rng.uniform(-2, 2, 7)
        pL = _frame_origins(left, qL)
        pR = _frame_origins(right, mirror_configuration(qL))
        np.testing.assert_allclose(pR, pL * [-1, 1, 1], atol=1e-12)


def test_paper_initial_states_are_mirrored_and_inside_table1():
    lim = paper_limits("table1")
    for which in ("s4.1", "s4.3"):
        q = paper_initial_state(which)
        np.testing.assert_allclose(q["R"], mirror_configuration(q["L"]), atol=1e-15)
        for arm in ("L", "R"):
            lim[arm].check_state(q[arm], np.zeros(7), margin=0.01)


def test_table_values():
    t1, t5 = paper_limits("table1"), paper_limits("table5")
    assert t1["L"].angle_upper[3] == 3 and t1["R"].angle_lower[0] == -5
    np.testing.assert_array_equal(t1["L"].velocity_upper, 1.5)
    np.testing.assert_array_equal(t1["R"].acceleration_lower, -6)
    assert t5["R"].velocity_upper[4] == 0.4 and t5["R"].velocity_lower[5] == -0.4
    assert t5["L"].velocity_lower[0] == -0.5
    np.testing.assert_allclose(paper_initial_state("s4.3")["L"][3], 3 * np.pi / 4)


def test_limits_validate_themselves():
    t1 = paper_limits("table1")["L"].to_dict()
    bad = dict(t1, angle_lower=[2, -2, -1, 1, -1, -2, -1])
    from ndso import JointLimits

    with pytest.raises(LimitError, match="joint 1: angle lower limit 2.0 must be below"):
        JointLimits.from_dict(bad, name="L")
    with pytest.raises(LimitError, match="contain 0"):
        JointLimits.from_dict(dict(t1, velocity_lower=[0.1] * 7), name="L")
    with pytest.raises(LimitError, match="has 6 joints"):
        JointLimits.from_dict(dict(t1, velocity_upper=[1.5] * 6), name="L")
    with pytest.raises(LimitError, match="unknown keys"):
        JointLimits.from_dict(dict(t1, snap=[1] * 7), name="L")
    from ndso import ShapeError

    with pytest.raises(ShapeError, match="finite"):
        JointLimits.from_dict(dict(t1, angle_upper=[np.nan] * 7), name="L")


def test_initial_state_outside_limits_names_arm_and_joint():
    lim = paper_limits("table1")["R"]
    q = paper_initial_state("s4.1")["R"].copy()
    q[1] = 0.5  # R2 upper limit is 0
    with pytest.raises(LimitError, match=r"arm 'R' joint 2: angle 0.5 rad is outside"):
        lim.check_state(q)
