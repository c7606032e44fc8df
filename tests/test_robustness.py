"""§4.5 over 1,000 seeds: the stored study, its Monte Carlo summary, the stability margin that
separates failing from passing draws of (64), and the re-run check that never hides a mismatch."""

import pytest

from ndso.config import load_experiment
from ndso.outcome import SUCCESS
from ndso.report.claims import monte_carlo_claims
from ndso.report.robustness import (
    check_seeds,
    compare_rerun,
    load_study,
    lvi_along,
    margin_separation,
    monte_carlo,
    seeds_to_check,
    stability_margin,
)

FAILING = [4, 58, 66, 86, 100, 169, 191, 199, 218, 283, 301, 325, 381, 417, 422, 537, 555, 642, 651, 652, 776, 802, 828]


@pytest.fixture(scope="module")
def study():
    return load_study()


def test_stored_study_and_its_monte_carlo(study):
    assert [r["seed"] for r in study] == list(range(1000))
    mc = monte_carlo(study)
    assert mc["runs"] == 1000 and mc["failed"] == 23 and mc["failure_rate"] == pytest.approx(0.023)
    assert mc["ci95"] == pytest.approx([0.0154, 0.0343], abs=5e-5)
    assert mc["failing_seeds"] == FAILING
    assert mc["by_class"] == {"limit-broken": 3, "not-tracked": 20, "tracked-limits-active": 977}
    assert mc["worst_seeds"][0] == 381 and set(mc["worst_seeds"]) <= set(FAILING)


def test_stability_margin_separates_failing_from_passing_seeds(study):
    sep = margin_separation(study)
    assert sep["roc_auc"] == 1.0  # every failing draw has a lower margin than every passing one
    assert sep["false_negative"] == 0 and sep["true_positive"] == 23  # margin < 0 catches every failure
    assert sep["false_positive"] <= 2  # and flags 2 of 977 passing draws (their unstable spells are short)
    assert sep["max_margin_failing"] < sep["min_margin_passing"]


def test_stored_margins_recompute(study):
    exp = load_experiment("4.5")
    ts, Ms = lvi_along(exp, exp.run())
    for seed in (381, 4, 914, 0):
        margin, t = stability_margin(seed, ts, Ms)
        assert margin == pytest.approx(study[seed]["margin"], rel=1e-6, abs=1e-9)
        assert t == pytest.approx(study[seed]["margin_t_s"])
    assert stability_margin(2018, ts, Ms)[0] > 0  # the paper's (and our shipped) seed is stable


def test_rerun_seeds_match_and_a_mismatch_is_a_failed_claim(study):
    spec = load_experiment("4.5").spec
    chosen = seeds_to_check(study, 1)
    assert chosen[0]["outcome"] not in SUCCESS and chosen[1]["outcome"] in SUCCESS
    check = check_seeds(study, spec, 1)  # one failing and one passing seed, re-run now
    assert check["matched"], check["mismatches"]
    mc = monte_carlo(study)
    robust, reproduced = monte_carlo_claims(mc, check)
    assert robust.holds is False and "2.3 %" in robust.note  # the paper's claim, judged honestly
    assert reproduced.holds is True
    stored = dict(chosen[0])
    row = dict(stored, outcome="tracked", max_error_m=stored["max_error_m"] * 2)
    diffs = compare_rerun(stored, row)
    assert {d["field"] for d in diffs} == {"outcome", "max_error_m"}
    bad = {"seeds": [stored["seed"]], "matched": False, "mismatches": diffs}
    claim = monte_carlo_claims(mc, bad)[1]
    assert claim.holds is False and f"seed {stored['seed']} outcome" in claim.note
    assert monte_carlo_claims(None, None)[0].holds is None
