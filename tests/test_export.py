"""Exports in the forms robot software reads."""

import numpy as np
import pytest

import ndso

TASK = ndso.tasks.paper_pentagram()


def test_joint_trajectory_export_holds_the_run(tmp_path):
    import json

    import yaml

    res = ndso.simulate(TASK, None, "dual-newton", ndso.SimulationOptions(duration=0.05))
    res.to_joint_trajectory(tmp_path / "traj.json")
    data = json.loads((tmp_path / "traj.json").read_text())
    assert data["format"] == "trajectory_msgs/JointTrajectory" and [a["arm"] for a in data["arms"]] == ["L", "R"]
    right = data["arms"][1]
    assert right["joint_names"][0] == "R_joint1" and len(right["points"]) == len(res.t)
    p = right["points"][-1]
    np.testing.assert_array_equal(p["positions"], res.q[-1, 7:])
    np.testing.assert_array_equal(p["accelerations"], res.ddq[-1, 7:])
    assert p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 == pytest.approx(res.t[-1], abs=1e-9)
    res.to_joint_trajectory(tmp_path / "traj.yaml", {"L": [f"l{i}" for i in range(7)]})
    back = yaml.safe_load((tmp_path / "traj.yaml").read_text())
    assert back["arms"][0]["joint_names"][0] == "l0" and back["arms"][1]["joint_names"][0] == "R_joint1"
    with pytest.raises(ndso.ConfigError, match="7 joints, 2 joint names"):
        res.joint_trajectories({"L": ["a", "b"]})
