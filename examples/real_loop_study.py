"""The scheme in a real control loop: noise, delay, bias and model error, with the paper's gains
and with the gains recommended for real loops. Writes the tables and figures of docs/real-loops.md.

Run:  python examples/real_loop_study.py [--out DIR] [--seeds 3]

About 2–3 minutes on two cores (about 90 runs of the 4 s pentagram at 1 kHz).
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

TASK = ndso.tasks.paper_pentagram()
GAINS = {
    "paper (ρ_p = 1, ρ_v = 200)": ndso.SchemeSettings(),
    "recommended (ρ_p = 625, ρ_v = 50)": ndso.SchemeSettings(rho_p=625.0, rho_v=50.0),
}
BIAS = (1e-3,) + (0.0,) * 13
CONDITIONS = {
    "nominal": {},
    "noise σ_q = 1e-4 rad, σ_q̇ = 1e-3 rad/s": {"disturbances": Disturbances(noise_q=1e-4, noise_dq=1e-3)},
    "one-period delay": {"disturbances": Disturbances(delay=1)},
    "bias 1e-3 rad/s on measured θ̇₁": {"disturbances": Disturbances(bias_dq=BIAS)},
    "link lengths d3, d5 +1 %": {"plant": plant_with_errors(TASK.system, {2: 1.01, 4: 1.01})},
}
NOISE_LEVELS = (0.0, 3e-5, 1e-4, 3e-4)  # σ_q [rad]; σ_q̇ = 10 σ_q [rad/s]
DELAYS = (0, 1, 2, 4)  # control periods


def run(settings: ndso.SchemeSettings, **kw: object) -> ndso.SimulationResult:
    return ndso.simulate(TASK, settings, "dual-newton", **kw)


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
    ap.add_argument("--seeds", type=int, default=3, help="seeds of the noise per noisy condition")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    total = len(GAINS) * (len(CONDITIONS) + (args.seeds - 1) + len(NOISE_LEVELS) * len(DELAYS))
    done = 0

    def tick(what: str) -> None:
        nonlocal done
        done += 1
        print(f"\r[{done}/{total}] {what[:60]:<60}", end="", file=sys.stderr, flush=True)

    rows = ["| condition | gains | max error [m] | error at T [m] | max drift [rad] | limit excess | infeasible |",
            "|---|---|---|---|---|---|---|"]  # fmt: skip
    fig, axes = plt.subplots(len(CONDITIONS), 1, figsize=(8, 2.2 * len(CONDITIONS)), sharex=True)
    for ax, (cond, kw) in zip(axes, CONDITIONS.items(), strict=True):
        for colour, (gname, settings) in zip(("tab:red", "tab:blue"), GAINS.items(), strict=True):
            noisy = "disturbances" in kw and kw["disturbances"].noise_q
            results = [run(settings, **with_seed(kw, s)) for s in range(1, args.seeds + 1 if noisy else 2)]
            for _ in results:
                tick(f"{cond}, {gname}")
            worst = max(results, key=lambda r: error(r).max())
            m = worst.metrics
            seeds = f" (worst of {len(results)} seeds)" if len(results) > 1 else ""
            rows.append(
                f"| {cond}{seeds} | {gname} | {error(worst).max():.2e} | {error(worst)[-1]:.2e} | "
                f"{m.max_abs_drift_rad:.2e} | {m.max_limit_excess.max():.1e} | {m.infeasible_steps} |"
            )
            ax.semilogy(worst.t, np.maximum(error(worst), 1e-9), color=colour, lw=1, label=gname)
        ax.set_title(cond, fontsize=9)
        ax.set_ylabel("error [m]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "real-loop-error.png"), dpi=110)
    plt.close(fig)

    sweep_rows = ["| gains | σ_q [rad] \\ delay [periods] | " + " | ".join(str(d) for d in DELAYS) + " |",
                  "|---|---|" + "---|" * len(DELAYS)]  # fmt: skip
    fig, axes = plt.subplots(1, len(GAINS), figsize=(10, 4), sharey=True)
    for ax, (gname, settings) in zip(axes, GAINS.items(), strict=True):
        grid = np.empty((len(NOISE_LEVELS), len(DELAYS)))
        for i, sq in enumerate(NOISE_LEVELS):
            for j, delay in enumerate(DELAYS):
                d = Disturbances(noise_q=sq, noise_dq=10 * sq, delay=delay, seed=1)
                res = run(settings, disturbances=d)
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
    print(file=sys.stderr)
    text = "\n".join(rows) + "\n\n" + "\n".join(sweep_rows) + "\n"
    with open(os.path.join(args.out, "real-loop.md"), "w", encoding="utf-8") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
