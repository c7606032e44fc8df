"""Repetition over cycles: RepeatedPath, the `repeat`/`settle` keys, and drift per cycle with and
without the repetitive criterion (3 cycles here; the shipped 4.1-cycles runs 10)."""

import numpy as np
import pytest

from ndso import ConfigError, PathError
from ndso.config import load_experiment
from ndso.paths import RepeatedPath, WaypointPath, number_47, pentagram
from ndso.report.claims import CYCLE_GROWTH_TOL
from ndso.report.cycles import cycle_drift, cycle_table, cycles_of

START = np.array([-0.44, 0.0, 1.06])


@pytest.mark.parametrize("make", [lambda: pentagram(START), lambda: number_47(START)], ids=["pentagram", "47"])
def test_repeated_path_is_periodic_and_continuous_at_the_joins(make):
    base = make()
    T = base.duration
    rep = RepeatedPath(base, 3, settle=0.5)
    assert rep.duration == pytest.approx(3 * T + 0.5)
    t = np.linspace(0.0, T, 97)
    for k in (1, 2):
        for a, b in zip(rep.evaluate(t + k * T), base.evaluate(t), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
    # r, ṙ, r̈ continuous at each join kT: the strokes start and end at rest
    assert max(rep.join_jump) < 1e-9
    for k in (1, 2):
        before, after = rep.evaluate(k * T - 1e-7), rep.evaluate(k * T + 1e-7)
        for a, b, tol in zip(before, after, (1e-8, 1e-5, 1e-3), strict=True):
            assert np.linalg.norm(a - b) < tol
    # then the end point, at rest, through the settle time and after
    for tt in (3 * T + 0.2, 3 * T + 0.5, 3 * T + 5.0):
        r, dr, ddr = rep.evaluate(tt)
        np.testing.assert_allclose(r, base.evaluate(T)[0], atol=1e-12)
        assert not dr.any() and not ddr.any()


def test_repeated_path_refuses_bad_input():
    with pytest.raises(PathError, match="positive integer"):
        RepeatedPath(pentagram(START), 0)
    with pytest.raises(PathError, match="settle"):
        RepeatedPath(pentagram(START), 2, settle=-1.0)
    with pytest.raises(PathError, match="not closed"):
        RepeatedPath(WaypointPath(START + [[0, 0, 0], [0.05, 0, 0]], 1.0), 2)


def _file(tmp_path, base_id, repeat, settle, record_dt="0.01"):
    text = open(load_experiment(base_id).spec["_file"]).read()
    text = text.replace("duration: 4.0, u_axis", f"duration: 4.0, repeat: {repeat}, settle: {settle}, u_axis")
    total = 4.0 * repeat + settle
    old = "simulation: {duration: 4.0, record_dt: 0.001"
    text = text.replace(old, f"simulation: {{duration: {total}, record_dt: {record_dt}")
    text = text.replace(f'id: "{base_id}"', f'id: "{base_id}-x{repeat}"')
    f = tmp_path / f"{base_id}-x{repeat}.yaml"
    f.write_text(text)
    return f


def test_repeat_and_settle_keys(tmp_path):
    exp = load_experiment(_file(tmp_path, "4.1-set4", 3, 0.5))
    assert cycles_of(exp.spec) == (4.0, 3, 0.5)
    for p in exp.task.paths:  # L, and R mirrored from it, which inherits the cycles
        assert p.duration == pytest.approx(12.5)
    bad = _file(tmp_path, "4.1-set4", 3, 0.5)
    bad.write_text(bad.read_text().replace("repeat: 3", "repeat: 0"))
    with pytest.raises(ConfigError, match="repeat must be a positive integer"):
        load_experiment(bad)
    bad.write_text(bad.read_text().replace("repeat: 0", "repeats: 3"))
    with pytest.raises(ConfigError, match="did you mean 'repeat'"):
        load_experiment(bad)


def test_drift_per_cycle_does_not_grow_with_the_criterion_and_does_without(tmp_path):
    full = load_experiment(_file(tmp_path, "4.1-set4", 3, 2.0)).run()
    none = load_experiment(_file(tmp_path, "4.1-set1", 3, 0.0)).run()
    d4, d1 = cycle_drift(full, 4.0, 3, 2.0), cycle_drift(none, 4.0, 3)
    # set 4: the joints come back every cycle; the drift stays that of one cycle
    assert max(d4["cumulative"]) <= CYCLE_GROWTH_TOL * d4["cumulative"][0]
    assert max(d4["per_cycle"][1:]) <= 0.1 * d4["cumulative"][0]
    assert d4["after_settle"] < d4["cumulative"][-1]
    assert full.metrics.max_limit_excess.max() <= 1e-9
    # set 1: every cycle adds drift, orders of magnitude above set 4's
    assert min(d1["per_cycle"]) >= 10 * max(d4["per_cycle"][1:])
    assert min(d1["per_cycle"]) > 0.1
    md, csv_text = cycle_table({"set4": d4, "set1": d1})
    assert md.count("\n") == 2 + 3 + 1 and csv_text.startswith("cycle k,")


def test_shipped_cycle_experiments_are_valid():
    for i in ("4.1-cycles", "4.1-cycles-set1"):
        exp = load_experiment(i)
        assert cycles_of(exp.spec) == (4.0, 10, 2.0)
        assert exp.options.duration == pytest.approx(42.0)
        assert [p.duration for p in exp.task.paths] == pytest.approx([42.0, 42.0])
