"""The scheme in a real control loop: noise, delay, bias and model error, with the paper's gains,
the gains recommended without a filter and the filtered recommendation. Writes the tables and
figures of docs/real-loops.md.

Run:  python examples/real_loop_study.py [--out DIR] [--seeds 6]

About 3–5 minutes on two cores (about 150 runs of the 4 s pentagram at 1 kHz).
"""

from __future__ import annotations

import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ndso  # noqa: E402
from ndso.disturbance import Disturbances, plant_with_errors  # noqa: E402
from ndso.estimation import FilterSettings  # noqa: E402

TASK = ndso.tasks.paper_pentagram()
SIGMA_Q, SIGMA_DQ = 1e-4, 1e-3  # the sensors' noise [rad], [rad/s]
#: the filter of the recommendation: the sensors' σ, σ_a = 3e-4 rad/s², 2 s of measurements at rest
FILTER = FilterSettings(noise_q=SIGMA_Q, noise_dq=SIGMA_DQ, accel_noise=3e-4, warmup=2.0)
PAPER = "paper (ρ_p = 1, ρ_v = 200)"
#: label: (settings, filter)
GAINS = {
    PAPER: (ndso.SchemeSettings(), None),
    "no filter (ρ_p = 625, ρ_v = 50)": (ndso.SchemeSettings(rho_p=625.0, rho_v=50.0), None),
    "filtered (ρ_p = 2500, ρ_v = 200, filter)": (ndso.SchemeSettings(rho_p=2500.0, rho_v=200.0), FILTER),
}
BIAS = (1e-3,) + (0.0,) * 13
NOISE = "noise σ_q = 1e-4 rad, σ_q̇ = 1e-3 rad/s"
CONDITIONS = {
    "nominal": {},
    NOISE: {"disturbances": Disturbances(noise_q=SIGMA_Q, noise_dq=SIGMA_DQ)},
    "one-period delay": {"disturbances": Disturbances(delay=1)},
    "bias 1e-3 rad/s on measured θ̇₁": {"disturbances": Disturbances(bias_dq=BIAS)},
    "link lengths d3, d5 +1 %": {"plant": plant_with_errors(TASK.system, {2: 1.01, 4: 1.01})},
}
NOISE_LEVELS = (0.0, 3e-5, 1e-4, 3e-4)  # σ_q [rad]; σ_q̇ = 10 σ_q [rad/s]
DELAYS = (0, 1, 2, 4)  # control periods
ACCEL_NOISE = (1e-4, 3e-4, 1e-3, 1e-2, 1e-1)  # the filter's σ_a [rad/s²]


def run(gains: str, **kw: object) -> ndso.SimulationResult:
    settings, estimator = GAINS[gains]
    return ndso.simulate(TASK, settings, "dual-newton", estimator=kw.pop("estimator", estimator), **kw)


def error(res: ndso.SimulationResult) -> np.ndarray:
    """max over the arms of ‖r_d − f(θ)‖ on the real robot, over time [m]."""
    e = res.series["rd"] - res.series["r"]
    return np.max(np.linalg.norm(e.reshape(len(e), -1, 3), axis=2), axis=1)


def with_seed(kw: dict, seed: int) -> dict:
    d = kw.get("disturbances")
    if d is None or not (d.noise_q or d.noise_dq):
        return kw
    return {**kw, "disturbances": Disturbances(**{**d.to_dict(), "seed": seed})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/real-loop")
    ap.add_argument("--seeds", type=int, default=6, help="seeds of the noise per noisy condition")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    seeds = range(1, args.seeds + 1)
    total = len(GAINS) * (len(CONDITIONS) + (args.seeds - 1) + len(NOISE_LEVELS) * len(DELAYS))
    total += len(ACCEL_NOISE) * 2 * args.seeds
    done = 0

    def tick(what: str) -> None:
        nonlocal done
        done += 1
        print(f"\r[{done}/{total}] {what[:60]:<60}", end="", file=sys.stderr, flush=True)

    rows = ["| condition | gains | max error [m] | error at T [m] | max drift [rad] | limit excess | infeasible |",
            "|---|---|---|---|---|---|---|"]  # fmt: skip
    per_seed: dict[str, np.ndarray] = {}
    fig, axes = plt.subplots(len(CONDITIONS), 1, figsize=(8, 2.2 * len(CONDITIONS)), sharex=True)
    for ax, (cond, kw) in zip(axes, CONDITIONS.items(), strict=True):
        for colour, gname in zip(("tab:red", "tab:blue", "tab:green"), GAINS, strict=True):
            noisy = "disturbances" in kw and kw["disturbances"].noise_q
            results = [run(gname, **with_seed(kw, s)) for s in (seeds if noisy else [1])]
            for _ in results:
                tick(f"{cond}, {gname}")
            errs = np.array([error(r).max() for r in results])
            if noisy:
                per_seed[gname] = errs
            worst = results[int(np.argmax(errs))]
            m = worst.metrics
            seeds_note = f" (worst of {len(results)} seeds; infeasible: all seeds)" if len(results) > 1 else ""
            rows.append(
                f"| {cond}{seeds_note} | {gname} | {errs.max():.2e} | {error(worst)[-1]:.2e} | "
                f"{m.max_abs_drift_rad:.2e} | {max(r.metrics.max_limit_excess.max() for r in results):.1e} | "
                f"{sum(r.metrics.infeasible_steps for r in results)} |"
            )
            ax.semilogy(worst.t, np.maximum(error(worst), 1e-9), color=colour, lw=1, label=gname)
        ax.set_title(cond, fontsize=9)
        ax.set_ylabel("error [m]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "real-loop-error.png"), dpi=110)
    plt.close(fig)

    ratio_rows = [
        f"Under the noise, seeds {seeds.start}–{seeds.stop - 1} (ratio: the paper gains' max error over these gains'"
        " on the same seed):",
        "",
        "| gains | max error per seed [m] | median | worst | ratio to the paper's: median | worst |",
        "|---|---|---|---|---|---|",
    ]
    for gname, errs in per_seed.items():
        ratio = per_seed[PAPER] / errs
        each = " ".join(f"{e:.2e}" for e in errs)
        ratio_rows.append(f"| {gname} | {each} | {np.median(errs):.2e} | {errs.max():.2e} | "
                          f"{np.median(ratio):.1f}× | {ratio.min():.1f}× |")  # fmt: skip

    sweep_rows = ["| gains | σ_q [rad] \\ delay [periods] | " + " | ".join(str(d) for d in DELAYS) + " |",
                  "|---|---|" + "---|" * len(DELAYS)]  # fmt: skip
    fig, axes = plt.subplots(1, len(GAINS), figsize=(13, 4), sharey=True)
    for ax, gname in zip(axes, GAINS, strict=True):
        grid = np.empty((len(NOISE_LEVELS), len(DELAYS)))
        for i, sq in enumerate(NOISE_LEVELS):
            for j, delay in enumerate(DELAYS):
                d = Disturbances(noise_q=sq, noise_dq=10 * sq, delay=delay, seed=1)
                est = GAINS[gname][1]
                if est is not None and sq > 0:  # the filter is told the sensors' noise
                    est = FilterSettings(sq, 10 * sq, est.accel_noise, est.warmup)
                res = run(gname, disturbances=d, estimator=est if sq > 0 else None)
                tick(f"sweep σ_q = {sq:g}, delay {delay}, {gname}")
                grid[i, j] = error(res).max()
            sweep_rows.append(f"| {gname} | {sq:g} | " + " | ".join(f"{v:.1e}" for v in grid[i]) + " |")
        im = ax.imshow(np.log10(grid), origin="lower", cmap="viridis", vmin=-6, vmax=-2, aspect="auto")
        ax.set_xticks(range(len(DELAYS)), [str(d) for d in DELAYS])
        ax.set_yticks(range(len(NOISE_LEVELS)), [f"{s:g}" for s in NOISE_LEVELS])
        ax.set_xlabel("delay [control periods of 1 ms]")
        ax.set_title(gname, fontsize=9)
        for i in range(len(NOISE_LEVELS)):
            for j in range(len(DELAYS)):
                ax.text(j, i, f"{grid[i, j]:.0e}", ha="center", va="center", color="w", fontsize=7)
    axes[0].set_ylabel("σ_q [rad] (σ_q̇ = 10 σ_q [rad/s])")
    fig.colorbar(im, ax=axes, label="log10 max position error [m]")
    fig.savefig(os.path.join(args.out, "real-loop-sweep.png"), dpi=110)
    plt.close(fig)

    filtered = list(GAINS)[-1]
    tune_rows = ["| σ_a [rad/s²] | θ̂ error σ [rad] (DARE) | noise: median, worst max error [m] | "
                 "noise + 5 % commands lost: median, worst [m] | infeasible |", "|---|---|---|---|---|"]  # fmt: skip
    for sa in ACCEL_NOISE:
        est = FilterSettings(SIGMA_Q, SIGMA_DQ, sa, FILTER.warmup)
        cells, infeasible = [], 0
        for dropout in (0.0, 0.05):
            res = [run(filtered, disturbances=Disturbances(noise_q=SIGMA_Q, noise_dq=SIGMA_DQ, dropout=dropout, seed=s),
                       estimator=est) for s in seeds]  # fmt: skip
            for _ in res:
                tick(f"filter σ_a = {sa:g}, dropout {dropout:g}")
            e = np.array([error(r).max() for r in res])
            infeasible += sum(r.metrics.infeasible_steps for r in res)
            cells.append(f"{np.median(e):.2e}, {e.max():.2e}")
        sd = np.sqrt(est.build(TASK.system.n_joints, 1e-3).covariance[0, 0])
        tune_rows.append(f"| {sa:g} | {sd:.1e} | {cells[0]} | {cells[1]} | {infeasible} |")
    print(file=sys.stderr)
    text = "\n".join(rows) + "\n\n" + "\n".join(ratio_rows) + "\n\n" + "\n".join(sweep_rows) + "\n\n"
    text += f"The filter's σ_a ({filtered}, {args.seeds} seeds):\n\n" + "\n".join(tune_rows) + "\n"
    with open(os.path.join(args.out, "real-loop.md"), "w", encoding="utf-8") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
