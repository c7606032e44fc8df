"""The compiled check of a network run's infeasible instants on pose tasks (6-row blocks) is the Python check."""

import os

import numpy as np

from ndso.config.build import build_experiment
from ndso.config.loader import load_yaml
from ndso.config.schema import validate_experiment
from ndso.network.feasibility import decide_instants
from ndso.simulation.sampled import flag_infeasible
from ndso.solvers import get_solver
from ndso.solvers.exact import SUSPECT_RESIDUAL

POSE = os.path.join(os.path.dirname(__file__), "..", "examples", "urdf", "panda_pose.yaml")


def test_compiled_instant_check_gives_the_python_checks_flags_on_a_pose_task():
    # the example's circle and turn in 1 s instead of 4, by the network: most instants out of reach, not all
    text = open(POSE).read()
    edits = (("acceleration_limit: 8", "acceleration_limit: 10"),
             ("duration: 4.0\n    task", "duration: 1.0\n    task"), ("times: [0, 2, 4]", "times: [0, 0.5, 1]"),
             ("simulation: {duration: 4.0}", "simulation: {duration: 1.0}\nsolver: {name: lvi-pdnn}"))  # fmt: skip
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    exp = build_experiment(validate_experiment(load_yaml(text=text, name=os.path.abspath(POSE))))
    assert exp.task.system.n_task == 6
    series = get_solver(exp.solver, **exp.solver_options).integrate(exp.task, exp.settings, 1.0, exp.options.record_dt)
    python = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in series.items()}
    suspect = (series["residual"] > SUSPECT_RESIDUAL) & ~series["infeasible"] & ~series["_certified"]
    assert suspect.sum() > 100
    flag_infeasible(exp.task, exp.settings, python)
    assert decide_instants(exp.task, exp.settings, series) == suspect.sum()  # every one decided in compiled code
    assert np.array_equal(series["infeasible"], python["infeasible"])
    n_inf = int(python["infeasible"].sum())
    assert 0 < n_inf < suspect.sum()  # both answers occur
