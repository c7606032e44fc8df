"""Whole runs with collision avoidance: the margin holds, the same paths collide without it, bad input is refused."""

import copy
import json
import os

import numpy as np
import pytest

from ndso.cli import main
from ndso.collision import AvoidanceSettings, Collision, CollisionModel, measure
from ndso.config import build_experiment, load_experiment
from ndso.config.loader import load_yaml
from ndso.config.schema import validate_experiment
from ndso.exceptions import ConfigError
from ndso.metrics import compute_metrics
from ndso.outcome import COLLISION, INFEASIBLE, SUCCESS, classify, classify_values
from ndso.result import SimulationResult
from ndso.simulation import simulate

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CROSSING = os.path.join(ROOT, "examples", "crossing_arms.yaml")
CROSSING_AVOID = os.path.join(ROOT, "examples", "crossing_arms_avoid.yaml")
TABLE = os.path.join(ROOT, "examples", "table_circle.yaml")
TOL = 1e-6


def _run(path, tmp_path, capsys, printed: list | None = None):
    """``ndso run path``: (exit code, the summary entry, the saved result); its stdout into ``printed``."""
    out = tmp_path / os.path.basename(path)
    code = main(["run", path, "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    if printed is not None:
        printed.append(text)
    exp_id = load_experiment(path).id
    entry = json.loads((out / "summary.json").read_text())[exp_id]
    assert (out / exp_id / "distance.png").is_file()
    return code, entry, SimulationResult.load(out / exp_id / "result.npz")


def _distances(path, res):
    """The smallest distance over all pairs at each recorded state, measured again from the saved θ."""
    model = load_experiment(path).collision.model
    return np.array([float(measure(model, q, np.zeros_like(q)).d.min()) for q in res.q])


def _recomputed_min(path, res):
    """The smallest distance over all pairs and recorded states, measured again from the saved θ."""
    return float(_distances(path, res).min())


def test_crossing_paths_collide_without_avoidance(tmp_path, capsys):
    printed = []
    code, entry, res = _run(CROSSING, tmp_path, capsys, printed)
    c = entry["collision"]
    # the one line says what made it a collision: the distance and the pair
    assert f"min distance {c['min_distance_m']:.4g} m ({c['pair']}; floor 0 m)" in printed[0], printed[0]
    assert c["min_distance_m"] < 0.0 and c["floor_m"] == 0.0 and c["rows_given_up_instants"] == 0
    assert entry["outcome"]["class"] == COLLISION and not entry["outcome"]["ok"] and code == 3
    assert abs(_recomputed_min(CROSSING, res) - c["min_distance_m"]) < 1e-12
    assert entry["max_position_error_m"]["L"] < 1e-3  # the task itself was tracked: the hands went through


def test_crossing_paths_with_avoidance_never_go_below_the_margin(tmp_path, capsys):
    code, entry, res = _run(CROSSING_AVOID, tmp_path, capsys)
    c = entry["collision"]
    margin = load_experiment(CROSSING_AVOID).collision.settings.margin
    assert c["margin_m"] == margin == c["floor_m"]
    assert c["min_distance_m"] >= margin - TOL
    assert _recomputed_min(CROSSING_AVOID, res) >= margin - TOL
    assert c["min_distance_m"] < margin + 1e-3  # the rows were what held the arms apart: the margin is reached
    # the hands cannot pass 3 cm apart while keeping the margin: the loss of tracking is reported
    oc = entry["outcome"]
    assert not oc["ok"] and code == 3 and oc["infeasible_steps"] > 0 and INFEASIBLE in oc["flags"]
    assert COLLISION not in oc["flags"]
    # tracked until some pair comes within the influence distance (rows appear), then the loss shows
    influence = load_experiment(CROSSING_AVOID).collision.settings.influence
    near = np.flatnonzero(_distances(CROSSING_AVOID, res) <= influence)
    err = np.maximum(*(np.linalg.norm(res.position_error(a), axis=1) for a in ("L", "R")))
    assert near.size and err[: near[0]].max() < 1e-5 and err.max() > 1e-3 and "not-tracked" in oc["flags"]


def test_arm_draws_just_above_a_table_with_the_rows_in_every_qp(tmp_path, capsys):
    code, entry, res = _run(TABLE, tmp_path, capsys)
    c = entry["collision"]
    assert code == 0 and entry["outcome"]["class"] in SUCCESS
    assert c["pair"] == "A.link7 / table" and c["margin_m"] - TOL <= c["min_distance_m"] < c["margin_m"] + 0.01
    assert _recomputed_min(TABLE, res) >= c["margin_m"] - TOL


def test_rows_given_up_count_as_infeasible_never_as_success():
    """Rows that appear too late to brake (influence just above the margin, k₁ huge) are given up and reported."""
    spec = copy.deepcopy(load_experiment(TABLE).spec)
    spec["collision"].update(k1=1000.0, k2=1.0, influence=0.06, exclude=[("A.link3", "table")])
    spec["collision"]["obstacles"][0]["offset"] = 0.235  # the circle now dips below the margin
    res = build_experiment(spec).run()
    rec = res.collision
    given = rec.given_up > 0
    assert np.any(given) and np.all(res.infeasible[given])
    m = res.metrics
    assert m.collision.rows_given_up == int(np.count_nonzero(given)) and m.infeasible_steps >= m.collision.rows_given_up
    assert not classify(res).ok


def test_distance_below_the_floor_is_a_collision_class():
    assert classify_values(1e-6, 0.0, 0, 0, min_distance_m=0.05 - 2e-6, distance_floor_m=0.05)[0] == COLLISION
    assert classify_values(1e-6, 0.0, 0, 0, min_distance_m=0.05 - 0.5e-6, distance_floor_m=0.05)[0] in SUCCESS
    assert classify_values(1e-6, 0.0, 0, 0, min_distance_m=float("nan"), distance_floor_m=0.0)[0] == COLLISION


def test_metrics_without_collision_have_no_collision_key():
    t = np.linspace(0.0, 1.0, 3)
    z = np.zeros((3, 7))
    from ndso.robot import paper_limits

    m = compute_metrics(("L",), (0, 7), [paper_limits()["L"]], t, z + 0.5, z, z, np.zeros((3, 3)), np.zeros((3, 3)),
                        np.zeros(3, bool))  # fmt: skip
    assert m.collision is None and "collision" not in m.to_dict()


def test_avoidance_is_refused_for_solvers_that_ignore_rows():
    exp = load_experiment(TABLE)
    for name in ("dual-newton", "pinv"):  # the network takes the rows (tests/test_network_avoidance.py)
        with pytest.raises(ConfigError, match="use solver exact") as info:
            simulate(exp.task, exp.settings, name, exp.options, collision=exp.collision)
        assert "\n" not in str(info.value)
    other = CollisionModel(load_experiment(CROSSING).task.system)
    with pytest.raises(ConfigError, match="another system"):
        simulate(exp.task, exp.settings, "exact", exp.options, collision=Collision(other, AvoidanceSettings()))


def _file(tmp_path, text, name="bad.yaml"):
    base = open(TABLE, encoding="utf-8").read().split("collision:")[0]
    p = tmp_path / name
    p.write_text(base + text, encoding="utf-8")
    return str(p)


@pytest.mark.parametrize(
    ("section", "words"),
    [
        ("collision:\n  radius: -0.01\n", ["collision.radius", "radius", ">= 0"]),
        ("collision:\n  radii: {A.link5: -0.02}\n", ["collision.radii.A.link5", ">= 0"]),
        (
            "collision:\n  obstacles:\n    - {type: sphere, name: ball, center: [0.5, 0, 0.4], radius: -1}\n",
            ["ball", ">= 0"],
        ),
        (
            "collision:\n  obstacles:\n    - {type: sphere, name: post, center: [0, 0, 0.3], radius: 0.1}\n",
            ["post", "encloses the base of arm 'A'"],
        ),
        ("collision:\n  margin: -0.01\n", ["margin d_safe", "non-negative", "-0.01"]),
        ("collision:\n  pairs: [[A.link5, A.link9]]\n", ["unknown link or obstacle 'A.link9'", "A.link7"]),
        ("collision:\n  exclude: [[A.link7, shelf]]\n", ["unknown link or obstacle 'shelf'"]),
        ("collision:\n  obstacles:\n    - {type: cone, center: [1, 0, 0]}\n", ["one of sphere, capsule", "not 'cone'"]),
        ("collision:\n  influence: 0.04\n", ["influence", "must exceed the margin"]),
    ],
)
def test_bad_collision_input_is_one_line_and_exit_2(tmp_path, capsys, section, words):
    path = _file(tmp_path, section)
    assert main(["run", path, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "bad.yaml" in err
    for w in words:
        assert w in err


def test_avoidance_with_a_solver_that_ignores_rows_is_refused_in_the_file(tmp_path, capsys):
    text = open(TABLE, encoding="utf-8").read().replace("solver: {name: exact}", "solver: {name: dual-newton}")
    p = tmp_path / "net.yaml"
    p.write_text(text, encoding="utf-8")
    assert main(["run", str(p), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "solver: {name: exact}" in err


def test_collision_section_is_typed_and_the_defaults_are_documented():
    spec = validate_experiment(load_yaml(TABLE))
    exp = build_experiment(spec)
    s = exp.collision.settings
    assert (
        (s.margin, s.influence, s.k1, s.k2)
        == (0.05, 0.3, 20.0, 100.0)
        == tuple(getattr(AvoidanceSettings(), k) for k in ("margin", "influence", "k1", "k2"))
    )
    doc = open(os.path.join(ROOT, "docs", "collision.md"), encoding="utf-8").read()
    for key in (
        "avoid",
        "radius",
        "radii",
        "capsules",
        "obstacles",
        "pairs",
        "exclude",
        "margin",
        "influence",
        "k1",
        "k2",
    ):
        assert f"`{key}`" in doc
    explicit = validate_experiment(load_yaml(text=open(TABLE, encoding="utf-8").read().replace(
        "  obstacles:", "  capsules:\n    - {name: hand, arm: A, from: 5, to: 7, radius: 0.04}\n  obstacles:"),
        name="capsules.yaml"))  # fmt: skip
    model = build_experiment(explicit).collision.model
    assert model.link_names == ("hand",) and model.pair_names == ("hand / table",)


def test_summary_has_max_jerk_with_its_bound_and_collision_only_when_on():
    import dataclasses

    import ndso
    from ndso.report.reproduce import summary_entry
    from ndso.simulation import SimulationOptions

    task = ndso.tasks.paper_pentagram()
    opts = SimulationOptions(duration=0.2)
    plain = summary_entry("x", simulate(task, None, "dual-newton", opts), {})
    assert "max_jerk" not in plain and "collision" not in plain
    limits = [dataclasses.replace(lim, jerk=np.full(lim.n_joints, 80.0)) for lim in task.limits]
    res = simulate(ndso.Task(task.system, task.paths, limits, task.q0), None, "dual-newton", opts)
    entry = summary_entry("x", res, {})
    assert set(entry["max_jerk"]) == {"L", "R"}
    for peak in entry["max_jerk"].values():
        assert peak["bound_rad_s3"] == 80.0 and peak["max_rad_s3"] <= 80.0 * (1 + 1e-9)
    guard = Collision(CollisionModel(task.system), AvoidanceSettings(), avoid=False)
    measured = summary_entry("x", simulate(task, None, "lvi-pdnn", opts, collision=guard), {})
    assert measured["collision"]["floor_m"] == 0.0 and measured["collision"]["min_distance_m"] > 0.0
