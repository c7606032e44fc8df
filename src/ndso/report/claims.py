"""The paper's statements about its experiments, judged on our own measured runs."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..outcome import EXCESS_TOL
from ..result import SimulationResult

__all__ = ["Claim", "judge", "CLAIMS", "EXCESS_TOL", "DRIFT_CEILING_RAD", "GROWTH_FACTOR", "NOT_APPLICABLE",
           "monte_carlo_claims", "CYCLE_GROWTH_TOL"]  # fmt: skip

#: "its error grows" holds when the largest error-norm of the last quarter of the run is at
#: least this multiple of the largest of the first quarter. A factor 1.5 is well above the
#: ±10 % wobble of a bounded error between quarters (set 4: 0.38×, 4.3: 1.06×, pinv: 1.07×)
#: and below set 3's 2.1×, whose error the paper calls diverging.
GROWTH_FACTOR = 1.5
#: The measured value of a claim whose quantity does not apply to the run (e.g. infeasible
#: instants of the pseudo-inverse, which has no box); such a claim neither holds nor fails.
NOT_APPLICABLE = "n/a"
#: The paper's drift ceilings [rad]: Table 3 (pentagram) and Table 4 ("47").
DRIFT_CEILING_RAD = {"table3": 6.2e-3, "table4": 2.4e-3}


@dataclass(frozen=True)
class Claim:
    """One of the paper's statements judged on our run: holds True/False, or None where it does not apply."""

    claim: str
    paper: str
    measured: object
    holds: bool | None  # None: does not apply (measured is NOT_APPLICABLE)
    note: str = ""

    def to_dict(self) -> dict:
        """The claim as written into summary.json."""
        holds = None if self.holds is None else bool(self.holds)
        d = {"claim": self.claim, "paper": self.paper, "measured": self.measured, "holds": holds}
        if self.note:
            d["note"] = self.note
        return d


def _err_norm(r: SimulationResult) -> np.ndarray:
    return np.max([np.linalg.norm(r.position_error(a), axis=1) for a in r.arm_names], axis=0)


def _grows(r: SimulationResult) -> tuple[float, float]:
    """Largest position-error norm over the first and over the last quarter of the run [m]."""
    e = _err_norm(r)
    k = max(1, len(e) // 4)
    return float(e[:k].max()), float(e[-k:].max())


def _growth_claim(r: SimulationResult, claim: str, paper: str, note: str = "") -> Claim:
    first, last = _grows(r)
    return Claim(
        f"{claim} (max of last quarter >= {GROWTH_FACTOR:g} x max of first quarter)",
        paper,
        {"first_quarter_max_m": first, "last_quarter_max_m": last, "ratio": last / first if first > 0 else None},
        last >= GROWTH_FACTOR * first,
        note,
    )


def _max_err(r: SimulationResult) -> float:
    return r.metrics.max_error_m


def _inside(r: SimulationResult) -> Claim:
    ex = r.metrics.max_limit_excess
    return Claim(
        "inside every joint limit (angle, velocity, acceleration)",
        "never exceeded",
        ex.to_dict(),
        ex.max() <= EXCESS_TOL,
    )


def _feasible(r: SimulationResult) -> Claim:
    n = r.metrics.infeasible_steps
    if n is None:
        return Claim("QP feasible at every instant", "feasible", NOT_APPLICABLE, None, "the solver has no box")
    return Claim("QP feasible at every instant", "feasible", n, n == 0)


def _drift_below(r: SimulationResult, ceiling: float, table: str) -> Claim:
    d = r.metrics.max_abs_drift_rad
    return Claim(
        f"every |joint drift| below the paper's ceiling ({table})", f"<= {ceiling:g} rad", float(d), d <= ceiling
    )


def _err_below(r: SimulationResult, ceiling: float) -> Claim:
    e = _max_err(r)
    return Claim("position error below the paper's figure", f"<= {ceiling:g} m", float(e), e <= ceiling)


def _converging(r: SimulationResult) -> Claim:
    e = _err_norm(r)
    return Claim(
        "position error converging at the end (error at T below its maximum)",
        "convergent",
        {"max_m": float(e.max()), "final_m": float(e[-1])},
        bool(e[-1] < e.max()),
    )


def _reaches_limits(r: SimulationResult) -> Claim:
    peak = float(np.max(np.abs(r.ddq)))
    lim = min(float(np.min(np.abs(lm.acceleration_upper))) for lm in r.limits)
    return Claim("joint accelerations reach the ±6 rad/s² limits", "reach but never exceed", peak, peak >= lim - 1e-6)


def _ends_at_rest(r: SimulationResult, with_acc: bool) -> Claim:
    v0, vT = float(np.abs(r.dq[0]).max()), float(np.abs(r.dq[-1]).max())
    meas = {"max|dq(0)|": v0, "max|dq(T)|": vT}
    ok = v0 <= 1e-9 and vT <= 1e-2
    what = "joint velocities"
    if with_acc:
        a0, aT = float(np.abs(r.ddq[0]).max()), float(np.abs(r.ddq[-1]).max())
        meas |= {"max|ddq(0)|": a0, "max|ddq(T)|": aT}
        ok = ok and a0 <= 1e-9 and aT <= 5e-2
        what += " and accelerations"
    note = (
        ""
        if ok
        else (
            "the joints are still settling at T: after the path stops, the drift-free term (30) brings θ̇ to rest "
            "only like exp(−βt), β = 4 s⁻¹; the paper's plots cannot resolve 0.01 rad/s"
        )
    )
    return Claim(
        f"{what} start and end at 0 (|dq(T)| <= 1e-2 rad/s, |ddq(T)| <= 5e-2 rad/s²)", "0 at both ends", meas, ok, note
    )


def _set1(r, others):
    base = others["4.1-set4"].metrics.max_abs_drift_rad
    d = r.metrics.max_abs_drift_rad
    return [
        Claim(
            "final joint state differs from the initial one (drift at least 10x set 4's)",
            "joint drift (Fig. 3A)",
            {"max_abs_drift_rad": d, "ratio_to_set4": d / base},
            d >= 10 * base,
        )
    ]


def _set2(r, others):
    ex = r.metrics.max_limit_excess.acceleration
    return [
        _ends_at_rest(r, False),
        Claim(
            "some joint acceleration exceeds ±6 rad/s²",
            "exceeds (Fig. 4E,F)",
            {"max_acceleration_excess": ex, "max|ddq|": float(np.abs(r.ddq).max())},
            ex > EXCESS_TOL,
        ),
    ]


def _set3(r, others):
    e4 = _max_err(others["4.1-set4"])
    return [
        Claim(
            "position error larger than with feedback (set 4)",
            "up to 6e-4 m (Fig. 6)",
            {"max_error_m": _max_err(r), "set4_max_error_m": e4},
            _max_err(r) > e4,
        ),
        _growth_claim(r, "position error grows over the run", "diverging"),
    ]


def _set4(r, others):
    return [
        _drift_below(r, DRIFT_CEILING_RAD["table3"], "Table 3"),
        _inside(r),
        _reaches_limits(r),
        _err_below(r, 6e-4),
        _converging(r),
        _feasible(r),
    ]


def _s42(r, others):
    return [
        _drift_below(r, DRIFT_CEILING_RAD["table4"], "Table 4"),
        _err_below(r, 3e-4),
        _inside(r),
        _ends_at_rest(r, True),
    ]


def _s43(r, others):
    return [_err_below(r, 6e-4), _converging(r), _drift_below(r, DRIFT_CEILING_RAD["table3"], "Table 3"), _inside(r)]


def _s44(r, others):
    ex = r.metrics.max_limit_excess.acceleration
    first, last = _grows(r)
    change = 100 * (last / first - 1) if first > 0 else float("inf")
    ndso = others["4.3"]
    return [
        Claim(
            "pseudo-inverse exceeds an acceleration limit",
            "exceeds (Fig. 10A)",
            {"max_acceleration_excess": ex},
            ex > EXCESS_TOL,
        ),
        _growth_claim(
            r,
            "pseudo-inverse position error grows",
            "divergent (Fig. 10C)",
            "with a full-rank J, (63) is exactly the solution of the QP without limits, so its error behaves "
            f"like set 2's and does not diverge in any meaningful sense ({change:+.1f} % "
            "between the largest errors of the first and the last quarter)",
        ),
        Claim(
            "NDSO on the same task stays inside every limit",
            "stays inside (Fig. 10B,D)",
            ndso.metrics.max_limit_excess.to_dict(),
            ndso.metrics.max_limit_excess.max() <= EXCESS_TOL,
        ),
    ]


def _s45(r, others):
    d45 = np.concatenate([r.metrics.drift_rad[a] for a in r.arm_names])
    base = others["4.1-set4"]
    d4 = np.concatenate([base.metrics.drift_rad[a] for a in base.arm_names])
    diff = float(np.abs(d45 - d4).max())
    acc = r.metrics.max_limit_excess.acceleration
    e = _max_err(r)
    return [
        Claim(
            "drifts close to the unperturbed run (max difference below a tenth of Table 3's ceiling)",
            "almost no change (Table 6 vs 3)",
            {"max_abs_difference_rad": diff},
            diff <= 6.2e-4,
        ),
        Claim(
            "accelerations inside ±6 rad/s²",
            "constrained within the limits (Fig. 12A,B)",
            float(acc),
            acc <= EXCESS_TOL,
        ),
        Claim("position error below 1e-3 m", "< 1e-3 m (Fig. 12C,D)", float(e), e < 1e-3),
        _converging(r),
    ]


#: "drift does not grow over the cycles": the largest |θ(kT) − θ(0)| over k is at most this
#: multiple of the first cycle's (set 4 over 10 cycles: 1.004×)
CYCLE_GROWTH_TOL = 1.1


def _cycles(r: SimulationResult):
    from .cycles import cycle_drift, cycles_of

    cyc = cycles_of(r.config.get("experiment", {}))
    return None if cyc is None else cycle_drift(r, *cyc)


def _cycles_full(r, others):
    # drifts are max over joints of the absolute value (no "|" in claim texts: they are table cells)
    d = _cycles(r)
    if d is None:
        return [Claim("drift over cycles", "-", NOT_APPLICABLE, None, "the run has no repeated path")]
    first, worst = d["cumulative"][0], max(d["cumulative"])
    later = max(d["per_cycle"][1:], default=0.0)
    return [
        Claim(
            f"drift does not grow over {d['cycles']} cycles "
            f"(largest drift θ(kT) − θ(0) <= {CYCLE_GROWTH_TOL:g} x cycle 1's)",
            "repetitive motion (§4.1)",
            {"cycle_1_rad": first, "max_over_cycles_rad": worst, "ratio": worst / first if first > 0 else None},
            worst <= CYCLE_GROWTH_TOL * first,
        ),
        Claim(
            "each later cycle ends where the previous one ended "
            "(largest θ(kT) − θ((k−1)T), k > 1, below a tenth of cycle 1's drift)",
            "repetitive motion (§4.1)",
            {"max_later_cycle_rad": later, "cycle_1_rad": first},
            later <= 0.1 * first,
        ),
        Claim(
            f"drift after {d['settle']:g} s at rest below the drift at the last cycle",
            "-",
            {"after_settle_rad": d["after_settle"], "last_cycle_rad": d["cumulative"][-1]},
            d["after_settle"] < d["cumulative"][-1],
        ),
        _inside(r),
    ]


def _cycles_set1(r, others):
    d, full = _cycles(r), _cycles(others["4.1-cycles"])
    if d is None or full is None:
        return [Claim("drift over cycles", "-", NOT_APPLICABLE, None, "the runs have no repeated path")]
    least = min(d["per_cycle"])
    ref = max(full["per_cycle"][1:], default=full["per_cycle"][0])
    return [
        Claim(
            "without the repetitive criterion every cycle drifts (smallest θ(kT) − θ((k−1)T) >= 10 x set 4's largest)",
            "joint drift (Fig. 3A), over cycles",
            {"min_per_cycle_rad": least, "set4_max_later_cycle_rad": ref, "per_cycle_rad": d["per_cycle"]},
            least >= 10 * ref,
        ),
        Claim(
            f"drift after {d['cycles']} cycles larger than after one",
            "accumulates",
            {"cycle_1_rad": d["cumulative"][0], "last_cycle_rad": d["cumulative"][-1]},
            d["cumulative"][-1] > d["cumulative"][0],
            "the drift piles the joints on their angle limits, where it cannot grow further; the QP is then "
            "infeasible at some instants",
        ),
        _inside(r),
    ]


def monte_carlo_claims(mc: dict | None, check: dict | None) -> list[Claim]:
    """The robustness claims of §4.5 judged over the stored Monte Carlo study (``monte_carlo`` of
    summary.json) and the check that re-ran some of its seeds.
    """
    if mc is None:
        return [Claim("§4.5 robust over the Monte Carlo study", "robust (one seed)", NOT_APPLICABLE, None,
                      "the stored study ndso/data/robustness_4.5.csv could not be read")]  # fmt: skip
    lo, hi = mc["ci95"]
    pred = mc.get("predictor", {})
    check = check if check is not None else {"seeds": [], "mismatches": [], "matched": None}
    return [
        Claim(
            f"§4.5 robust: every one of {mc['runs']} seeds of (64) tracked inside the limits",
            "robust (Fig. 12, Table 6: one draw)",
            {"failed": mc["failed"], "runs": mc["runs"], "failure_rate": mc["failure_rate"], "ci95": [lo, hi]},
            mc["failed"] == 0,
            f"the paper's claim holds for the shipped seed and fails for {100 * mc['failure_rate']:.1f} % of draws "
            f"(95 % Wilson {100 * lo:.2f}–{100 * hi:.2f} %): each failing draw makes the network's field unstable "
            f"at some instant (stability margin min_t min Re λ((I + Mᵀ + ΔD(t)) M) < 0; ROC AUC "
            f"{pred.get('roc_auc', float('nan')):.3f}); see docs/robustness.md",
        ),
        Claim(
            f"stored Monte Carlo rows reproduced ({len(check['seeds'])} seeds re-run: outcome and metrics)",
            "-",
            {"seeds": check["seeds"], "mismatches": len(check["mismatches"])},
            check["matched"],
            ""
            if check["matched"]
            else "mismatches: "
            + "; ".join(
                f"seed {m['seed']} {m['field']}: stored {m['stored']}, re-run {m['rerun']}"
                for m in check["mismatches"][:5]
            ),
        ),
    ]


Judge = Callable[[SimulationResult, Mapping[str, SimulationResult]], list[Claim]]
#: experiment id → (the ids it needs, judge)
CLAIMS: dict[str, tuple[tuple[str, ...], Judge]] = {
    "4.1-set1": (("4.1-set4",), _set1),
    "4.1-set2": ((), _set2),
    "4.1-set3": (("4.1-set4",), _set3),
    "4.1-set4": ((), _set4),
    "4.2": ((), _s42),
    "4.3": ((), _s43),
    "4.4": (("4.3",), _s44),
    "4.5": (("4.1-set4",), _s45),
    "4.1-cycles": ((), _cycles_full),
    "4.1-cycles-set1": (("4.1-cycles",), _cycles_set1),
}


def judge(exp_id: str, result: SimulationResult, others: Mapping[str, SimulationResult]) -> list[Claim]:
    """The claims of ``exp_id`` judged on ``result`` (``others`` holds the runs it compares with).

    Experiments without shipped claims (a user's own) get the generic checks: limits and feasibility.
    """
    if exp_id not in CLAIMS:
        return [_inside(result), _feasible(result)]
    needs, fn = CLAIMS[exp_id]
    missing = [n for n in needs if n not in others]
    if missing:
        return [Claim(f"(needs the run of {', '.join(missing)} to be judged)", "-", NOT_APPLICABLE, None)]
    return fn(result, others)
