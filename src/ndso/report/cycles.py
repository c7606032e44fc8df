"""Repetitive motion over cycles: drift θ(kT) − θ(0) after each of N runs of a closed path, and
the single-cycle drift against the path's duration T.

Draw the duration figure of docs/robustness.md::

    python -m ndso.report.cycles --durations 3 4 5 6 7 8 --figure docs/img/drift-vs-duration.png
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..result import SimulationResult

__all__ = ["CycleDrift", "cycles_of", "cycle_drift", "cycle_table", "figure_cycles", "drift_against_duration",
           "figure_drift_vs_duration"]  # fmt: skip


class CycleDrift(dict):
    """``period`` [s], ``cycles`` n, ``settle`` [s], and per cycle k = 1..n: ``cumulative`` =
    max over joints |θ(kT) − θ(0)| [rad], ``per_cycle`` = max |θ(kT) − θ((k−1)T)| [rad];
    ``after_settle`` = max |θ(end) − θ(0)| [rad] after the hold at rest.
    """


def cycles_of(spec: dict) -> tuple[float, int, float] | None:
    """(T [s], n, settle [s]) of an experiment document whose first own path has ``repeat``; else None."""
    for p in spec.get("paths", {}).values():
        if "repeat" in p or "settle" in p:
            dur = p.get("duration", 2.0 if p.get("shape") == "number47" else 4.0)
            return float(dur), int(p.get("repeat", 1)), float(p.get("settle", 0.0))
    return None


def cycle_drift(res: SimulationResult, period: float, n: int, settle: float = 0.0) -> CycleDrift:
    """The drift after each cycle of ``res`` (recorded on a uniform grid from t = 0)."""
    dt = float(res.t[1] - res.t[0])
    ks = [int(round(k * period / dt)) for k in range(n + 1)]
    if ks[-1] >= len(res.t):
        raise ValueError(f"the run ends at {res.t[-1]:.3f} s, before {n} cycles of {period} s")
    q = res.q
    return CycleDrift(
        period=period, cycles=n, settle=settle,
        cumulative=[float(np.abs(q[ks[k]] - q[0]).max()) for k in range(1, n + 1)],
        per_cycle=[float(np.abs(q[ks[k]] - q[ks[k - 1]]).max()) for k in range(1, n + 1)],
        after_settle=float(np.abs(q[-1] - q[0]).max()),
    )  # fmt: skip


def cycle_table(drifts: dict[str, CycleDrift]) -> tuple[str, str]:
    """(Markdown, CSV): one row per cycle, for each experiment the cumulative and per-cycle drift
    (max over joints of |·| [rad]), then the drift after the settle time.
    """
    ids = list(drifts)
    n = max(d["cycles"] for d in drifts.values())
    # Markdown cells cannot hold "|": the columns are max over joints of the absolute value
    head = ["cycle k"] + [f"{i} {what}" for i in ids for what in ("θ(kT)−θ(0) [rad]", "θ(kT)−θ((k−1)T) [rad]")]
    rows = []
    for k in range(n):
        row = [str(k + 1)]
        for i in ids:
            d = drifts[i]
            row += [f"{d['cumulative'][k]:.3e}", f"{d['per_cycle'][k]:.3e}"] if k < d["cycles"] else ["", ""]
        rows.append(row)
    end = ["end"]
    for i in ids:
        end += [f"{drifts[i]['after_settle']:.3e}", f"(after {drifts[i]['settle']:g} s at rest)"]
    rows.append(end)
    md = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]
    csv_text = "\n".join(",".join(x.replace(",", ";") for x in r) for r in [head] + rows) + "\n"
    return "\n".join(md) + "\n", csv_text


def figure_cycles(drifts: dict[str, CycleDrift]):
    """Cumulative and per-cycle drift against the cycle number, log scale, one line per experiment."""
    from .figures import plt

    fig, ax = plt.subplots(figsize=(10, 4))
    for (i, d), col in zip(drifts.items(), ("tab:blue", "tab:red", "tab:green", "tab:purple"), strict=False):
        k = np.arange(1, d["cycles"] + 1)
        ax.semilogy(k, d["cumulative"], "-o", color=col, label=f"{i}: |θ(kT) − θ(0)|")
        ax.semilogy(k, d["per_cycle"], "--s", color=col, ms=4, alpha=0.7, label=f"{i}: |θ(kT) − θ((k−1)T)|")
        if d["settle"] > 0:
            ax.semilogy([d["cycles"] + 0.5], [d["after_settle"]], "*", color=col, ms=12,
                        label=f"{i}: after {d['settle']:g} s at rest")  # fmt: skip
    ax.set_xlabel("cycle k")
    ax.set_ylabel("max over joints [rad]")
    ax.set_title("Pentagram repeated: joint drift per cycle")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig


def drift_against_duration(durations, base: str = "4.1-set4", progress=None) -> list[dict]:
    """One cycle of ``base`` at each path duration T [s] (the sweep's ``duration`` parameter):
    [{T, max_abs_drift_rad, max_error_m, outcome, wall_time_s}].
    """
    from ..config import build_experiment, load_experiment
    from ..outcome import classify
    from ..sweep.spec import apply_params

    spec = load_experiment(base).spec
    out = []
    for T in durations:
        t0 = time.perf_counter()
        res = build_experiment(apply_params(spec, {"duration": float(T)}, None)).run()
        m = res.metrics
        out.append({"T": float(T), "max_abs_drift_rad": float(m.max_abs_drift_rad), "max_error_m": float(m.max_error_m),
                    "outcome": classify(res).name, "wall_time_s": time.perf_counter() - t0})  # fmt: skip
        if progress is not None:
            progress(f"T = {T:g} s: drift {out[-1]['max_abs_drift_rad']:.3e} rad, {out[-1]['outcome']}")
    return out


def figure_drift_vs_duration(points: list[dict], base: str = "4.1-set4"):
    """The figure of one cycle's drift [rad] against the path's duration T [s]."""
    from .figures import plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    T = [p["T"] for p in points]
    ax.semilogy(T, [p["max_abs_drift_rad"] for p in points], "-o", label="max |θ(T) − θ(0)| [rad]")
    ax.semilogy(T, [p["max_error_m"] for p in points], "-s", label="max position error [m]")
    ax.set_xlabel("path duration T [s]")
    ax.set_ylabel("drift [rad] and error [m]")
    ax.set_title(f"{base}: one pentagram at each duration")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ndso.report.cycles", description="drift against the path's duration")
    ap.add_argument("--durations", type=float, nargs="+", default=[3, 4, 5, 6, 7, 8])
    ap.add_argument("--base", default="4.1-set4")
    ap.add_argument("--figure", default="drift-vs-duration.png")
    args = ap.parse_args(argv)
    pts = drift_against_duration(args.durations, args.base, progress=print)
    from .figures import save

    save(figure_drift_vs_duration(pts, args.base), args.figure)
    print("| T [s] | max drift [rad] | max error [m] | outcome |\n|---|---|---|---|")
    for p in pts:
        print(f"| {p['T']:g} | {p['max_abs_drift_rad']:.2e} | {p['max_error_m']:.2e} | {p['outcome']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
