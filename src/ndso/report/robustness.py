r"""§4.5 over many seeds: the stored Monte Carlo, the property of a draw of (64) that makes it fail,
and the check that re-runs a few stored seeds.

The perturbed network (62) is, on the free active set (no entry of z clamped), the linear field
u̇ = −γ G(t) M u + … with G(t) = I + Mᵀ + ΔD(t). It settles on the QP's solution only while every
eigenvalue of G(t) M has a positive real part. The *stability margin* of a draw is

    margin = min over t of min Re λ(G(t) M(t)),

with M(t) of the LVI (59) taken along a representative run (the shipped seed's, sampled every
:data:`MARGIN_DT_S`). A draw with margin < 0 has an instant at which the network's equilibrium is
unstable: η runs away, the QP answer is lost (infeasible instants) and the arm leaves its path.

Regenerate the stored study (after ``ndso sweep examples/sweeps/robustness_4.5.yaml``)::

    python -m ndso.report.robustness results/sweeps/robustness-4.5 \
        --out src/ndso/data/robustness_4.5.csv --figure docs/img/robustness-4.5-margin.png
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
from importlib import resources

import numpy as np

from ..outcome import PRECEDENCE, SUCCESS, wilson_interval

__all__ = [
    "STUDY_FILE", "STUDY_COLUMNS", "MARGIN_DT_S", "CHECK_SEEDS", "RTOL", "lvi_along", "stability_margin",
    "load_study", "monte_carlo", "check_seeds", "seeds_to_check", "compare_rerun", "margin_separation",
    "write_study", "figure_margin",
]  # fmt: skip

#: the stored 1,000-seed study of experiment 4.5, in ``ndso/data``
STUDY_FILE = "robustness_4.5.csv"
STUDY_COLUMNS = (
    "seed", "outcome", "max_error_m", "final_error_m", "max_abs_drift_rad", "drift_norm_rad", "excess_angle",
    "excess_velocity", "excess_acceleration", "infeasible_steps", "limits_active_steps", "margin", "margin_t_s",
)  # fmt: skip
#: time step [s] at which M(t) is sampled for the stability margin (401 instants over 4 s)
MARGIN_DT_S = 0.01
#: how many failing and passing seeds ``ndso reproduce`` re-runs against the stored rows
CHECK_SEEDS = 3
#: relative tolerance of a re-run metric against its stored value (the runs are deterministic;
#: this only absorbs BLAS round-off between machines)
RTOL = 1e-6
#: absolute floor of that comparison (a metric at 0 stays at 0)
ATOL = 1e-12
_COMPARED = ("max_error_m", "max_abs_drift_rad", "excess_acceleration", "excess_velocity", "infeasible_steps")


def lvi_along(exp, res, dt: float = MARGIN_DT_S) -> tuple[np.ndarray, np.ndarray]:
    """(t (k,), M (k, L, L)): the LVI matrix of :func:`ndso.build_qp` along the run ``res`` of ``exp``."""
    from ..scheme import build_qp

    step = max(1, round(dt / float(res.t[1] - res.t[0])))
    idx = np.arange(0, len(res.t), step)
    Ms = [build_qp(exp.task, exp.settings, float(res.t[k]), res.q[k], res.dq[k]).lvi()[0] for k in idx]
    return res.t[idx].copy(), np.array(Ms)


def stability_margin(seed: int, ts: np.ndarray, Ms: np.ndarray) -> tuple[float, float]:
    """(margin, t [s] where it is reached): min over t of min Re λ((I + Mᵀ + ΔD(t)) M) for ``seed``."""
    from ..network.perturbation import Perturbation

    L = Ms.shape[1]
    p = Perturbation(L, seed)
    dD = p.matrices(ts[:, None, None])[0]  # ΔD(t) of (64) at every t, (len(ts), L, L)
    G = np.eye(L)[None] + np.transpose(Ms, (0, 2, 1)) + dD
    lam = np.linalg.eigvals(G @ Ms).real.min(axis=1)
    k = int(np.argmin(lam))
    return float(lam[k]), float(ts[k])


def _num(v: str):
    if v in ("", "None"):
        return None
    x = float(v)
    return int(x) if x.is_integer() and abs(x) < 2**53 and "e" not in v and "." not in v else x


def load_study(path: str | os.PathLike | None = None) -> list[dict]:
    """The stored rows (one per seed), from ``path`` or the package's :data:`STUDY_FILE`."""
    if path is None:
        text = resources.files("ndso.data").joinpath(STUDY_FILE).read_text(encoding="utf-8")
    else:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    rows = []
    for r in csv.DictReader(io.StringIO(text)):
        rows.append({k: (v if k == "outcome" else _num(v)) for k, v in r.items()})
    return rows


def monte_carlo(rows: list[dict], worst: int = 10) -> dict:
    """The ``monte_carlo`` entry of summary.json: runs, failed, failure_rate, ci95 (Wilson),
    worst_seeds (failing seeds, largest max position error first, at most ``worst``), by_class,
    failing_seeds (all of them).
    """
    n = len(rows)
    failing = [r for r in rows if r["outcome"] not in SUCCESS]
    lo, hi = wilson_interval(len(failing), n)
    by_class = {c: sum(r["outcome"] == c for r in rows) for c in PRECEDENCE}
    ranked = sorted(failing, key=lambda r: -(r["max_error_m"] if r["max_error_m"] is not None else math.inf))
    return {
        "runs": n,
        "failed": len(failing),
        "failure_rate": len(failing) / n if n else math.nan,
        "ci95": [lo, hi],
        "worst_seeds": [int(r["seed"]) for r in ranked[:worst]],
        "failing_seeds": sorted(int(r["seed"]) for r in failing),
        "by_class": {c: v for c, v in by_class.items() if v},
    }


def margin_separation(rows: list[dict], threshold: float = 0.0) -> dict:
    """How the stability margin separates failing from passing seeds: ROC AUC (margin low = fails)
    and the confusion counts of "fails when margin < threshold".
    """
    m = np.array([r["margin"] for r in rows], dtype=float)
    fail = np.array([r["outcome"] not in SUCCESS for r in rows])
    pos, neg = m[fail], m[~fail]
    auc = math.nan
    if len(pos) and len(neg):
        auc = float(np.mean((pos[:, None] < neg[None, :]) + 0.5 * (pos[:, None] == neg[None, :])))
    pred = m < threshold
    return {
        "threshold": threshold,
        "roc_auc": auc,
        "true_positive": int(np.sum(pred & fail)), "false_positive": int(np.sum(pred & ~fail)),
        "false_negative": int(np.sum(~pred & fail)), "true_negative": int(np.sum(~pred & ~fail)),
        "max_margin_failing": float(pos.max()) if len(pos) else math.nan,
        "min_margin_passing": float(neg.min()) if len(neg) else math.nan,
    }  # fmt: skip


def _close(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return abs(float(a) - float(b)) <= ATOL + RTOL * abs(float(b))


def seeds_to_check(rows: list[dict], n_each: int = CHECK_SEEDS) -> list[dict]:
    """The stored rows ``ndso reproduce`` re-runs: ``n_each`` failing seeds, those with the fewest
    infeasible instants (a failing run's cost grows with them: each infeasible network step is split,
    so the worst seeds take ~10× a passing run), and the ``n_each`` passing seeds closest to failing
    (lowest stability margin).
    """
    failing = sorted((r for r in rows if r["outcome"] not in SUCCESS), key=lambda r: r["infeasible_steps"] or 0)
    passing = sorted((r for r in rows if r["outcome"] in SUCCESS), key=lambda r: r["margin"])
    return failing[:n_each] + passing[:n_each]


def compare_rerun(stored: dict, row: dict) -> list[dict]:
    """Differences between a stored row and its re-run (a row of :func:`ndso.sweep.runner.run_one`):
    the outcome class and each compared metric (relative tolerance :data:`RTOL`).
    """
    seed = int(stored["seed"])
    out = []
    if row["outcome"] != stored["outcome"]:
        out.append({"seed": seed, "field": "outcome", "stored": stored["outcome"], "rerun": row["outcome"]})
    for f in _COMPARED:
        if not _close(row.get(f), stored.get(f)):
            out.append({"seed": seed, "field": f, "stored": stored.get(f), "rerun": row.get(f)})
    return out


def check_seeds(rows: list[dict], base_spec: dict, n_each: int = CHECK_SEEDS, reruns: dict | None = None) -> dict:
    """Re-run :func:`seeds_to_check` (or take their re-runs from ``reruns``: seed → row) and
    compare each with its stored row: ``{"seeds", "matched", "mismatches", "rerun"}``; a mismatch
    names the seed, the field, the stored and the re-run value.
    """
    from ..sweep.runner import run_one

    chosen = seeds_to_check(rows, n_each)
    mismatches, rerun = [], []
    for stored in chosen:
        seed = int(stored["seed"])
        row = (reruns or {}).get(seed) or run_one(base_spec, f"check-{seed}", {}, seed)
        rerun.append({"seed": seed, "outcome": row["outcome"], "stored_outcome": stored["outcome"],
                      "max_error_m": row.get("max_error_m"),
                      "stored_max_error_m": stored.get("max_error_m")})  # fmt: skip
        mismatches += compare_rerun(stored, row)
    return {"seeds": [int(r["seed"]) for r in chosen], "matched": not mismatches, "mismatches": mismatches,
            "rerun": rerun}  # fmt: skip


def write_study(sweep_folder: str | os.PathLike, out: str | os.PathLike, progress=print) -> list[dict]:
    """Read a finished ``robustness-4.5`` sweep, add each seed's stability margin, write the CSV."""
    from ..config import load_experiment
    from ..sweep.store import RowStore

    store = RowStore(sweep_folder, "", "", create=False)
    try:
        swept = [r for r in store.rows() if r["seed"] is not None]
    finally:
        store.close()
    exp = load_experiment("4.5")
    ts, Ms = lvi_along(exp, exp.run())
    rows = []
    for k, r in enumerate(sorted(swept, key=lambda r: r["seed"])):
        margin, t_m = stability_margin(int(r["seed"]), ts, Ms)
        rows.append({c: r.get(c) for c in STUDY_COLUMNS[:11]} | {"margin": margin, "margin_t_s": t_m})
        if progress is not None and (k + 1) % 100 == 0:
            progress(f"{k + 1}/{len(swept)} margins")
    with open(out, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(STUDY_COLUMNS)
        for r in rows:
            w.writerow([_cell(r[c]) for c in STUDY_COLUMNS])
    return rows


def _cell(v) -> str:
    return "" if v is None else (f"{v:.9g}" if isinstance(v, float) else str(v))


def figure_margin(rows: list[dict]):
    """Histogram of the stability margin over the seeds, passing and failing apart, and max error against it."""
    from .figures import plt  # the Agg backend, set there

    m = np.array([r["margin"] for r in rows], dtype=float)
    err = np.array([r["max_error_m"] for r in rows], dtype=float)
    fail = np.array([r["outcome"] not in SUCCESS for r in rows])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    bins = np.linspace(m.min(), m.max(), 60)
    a.hist(m[~fail], bins, color="tab:olive", label=f"tracked ({int((~fail).sum())})")
    a.hist(m[fail], bins, color="tab:red", label=f"failed ({int(fail.sum())})")
    a.axvline(0.0, color="k", lw=0.8, ls="--")
    a.set_yscale("log")
    a.set_xlabel("stability margin  min_t min Re λ((I + Mᵀ + ΔD(t)) M)")
    a.set_ylabel("seeds")
    a.legend()
    colours = {"tracked": "tab:green", "tracked-limits-active": "tab:olive", "not-tracked": "tab:red",
               "limit-broken": "tab:purple", "infeasible": "tab:orange"}  # fmt: skip
    for c in dict.fromkeys(r["outcome"] for r in rows):
        sel = np.array([r["outcome"] == c for r in rows])
        b.scatter(m[sel], err[sel], s=8 if c in SUCCESS else 18, color=colours.get(c, "k"), label=c)
    b.axvline(0.0, color="k", lw=0.8, ls="--")
    b.axhline(1e-3, color="gray", lw=0.8, ls=":")
    b.set_yscale("log")
    b.set_xlabel("stability margin")
    b.set_ylabel("max position error [m]")
    b.legend(fontsize=8)
    fig.suptitle(f"§4.5 over {len(rows)} seeds of (64): a draw fails when the network's field loses stability")
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ndso.report.robustness", description=__doc__.split("\n")[0])
    ap.add_argument("sweep", help="folder of a finished robustness-4.5 sweep (rows.sqlite)")
    ap.add_argument("--out", default=STUDY_FILE, help="CSV to write")
    ap.add_argument("--figure", default=None, help="also draw the margin figure into this file")
    args = ap.parse_args(argv)
    rows = write_study(args.sweep, args.out)
    mc, sep = monte_carlo(rows), margin_separation(rows)
    print(f"{mc['failed']}/{mc['runs']} failed ({100 * mc['failure_rate']:.2f} %, 95 % Wilson "
          f"{100 * mc['ci95'][0]:.2f}–{100 * mc['ci95'][1]:.2f} %); by class {mc['by_class']}")  # fmt: skip
    print(
        f"margin < 0 predicts failure: AUC {sep['roc_auc']:.4f}, TP {sep['true_positive']}, FP "
        f"{sep['false_positive']}, FN {sep['false_negative']}, TN {sep['true_negative']}; largest margin of a "
        f"failing seed {sep['max_margin_failing']:.3e}, smallest of a passing one {sep['min_margin_passing']:.3e}"
    )
    if args.figure:
        from .figures import save

        save(figure_margin(rows), args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
