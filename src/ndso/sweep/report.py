"""Sweep summaries a person can read: outcome counts, worst runs, quantiles and figures, from stored rows."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from ..outcome import PRECEDENCE, SUCCESS, wilson_interval
from ..report.figures import plt, save  # pyplot on the Agg backend, imported when a figure is drawn
from ..result import atomic_write
from .spec import replay_command
from .store import METRIC_COLUMNS, RowStore

__all__ = ["summarise", "write_sweep_report", "map_cells", "QUANTILES", "WORST_RUNS", "outcome_counts"]

#: axis label of each sweep parameter, with its unit (docs/equations.md, :class:`ndso.SchemeSettings`)
PARAM_LABELS = {
    "alpha": "alpha [1/s]", "beta": "beta [1/s]", "rho_p": "rho_p [1/s²]", "rho_v": "rho_v [1/s]",
    "lambda_v": "lambda_v [1/s]", "lambda_p": "lambda_p [1/s²]", "gamma": "gamma [1/s]", "solver": "solver",
    "path_scale": "path_scale [× the base path's size]", "duration": "duration T [s]",
}  # fmt: skip
#: the yes/no map's categories: (value in the grid, legend label, colour)
DONE_CATEGORIES = ((1.0, "task done inside the limits", "tab:green"), (0.0, "not done (any other outcome)", "tab:red"),
                   (np.nan, "no result (the run raised)", "0.85"))  # fmt: skip
QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)
#: how many of the worst runs (by max position error, by max |drift|) summary.md lists
WORST_RUNS = 5
OUTCOME_COLOURS = {
    "tracked": "tab:green", "tracked-limits-active": "tab:olive", "infeasible": "tab:orange",
    "not-tracked": "tab:red", "limit-broken": "tab:purple", "diverged": "black", "error": "tab:gray",
}  # fmt: skip


def outcome_counts(rows: list[dict]) -> dict[str, int]:
    """Runs per outcome class, in :data:`ndso.outcome.PRECEDENCE` order (classes with no run left out)."""
    counts = {c: sum(r["outcome"] == c for r in rows) for c in PRECEDENCE}
    return {c: n for c, n in counts.items() if n}


def _fmt(v) -> str:
    return "n/a" if v is None else (f"{v:.3e}" if isinstance(v, float) else str(v))


def summarise(rows: list[dict], base_ref: str = "", sweep_runs: int | None = None) -> tuple[str, str]:
    """(Markdown, CSV) of a sweep: runs per outcome class, the failure rate with its 95 % Wilson
    interval, the worst runs with the command that replays each alone, and quantiles of every
    metric over the runs that finished (whatever their outcome).

    ``sweep_runs`` is the number of runs the sweep file defines (None: not known, as in a folder
    of an older ndso). When ``rows`` cover fewer (``--count``, or a sweep stopped early), the first
    line says "N of M runs" and how many did not run, and the failure rate says it is over the
    runs done only; summary.csv gets ``sweep_runs`` rows (done, not run) whenever it is known.
    """
    n = len(rows)
    not_run = max(sweep_runs - n, 0) if sweep_runs is not None else 0
    counts = outcome_counts(rows)
    failed = sum(v for c, v in counts.items() if c not in SUCCESS)
    lo, hi = wilson_interval(failed, n)
    finished = [r for r in rows if r["status"] == "ok"]
    first = (f"{n} of {sweep_runs} runs: " if not_run else f"{n} runs: ") + ", ".join(
        f"{v} {c}" for c, v in counts.items()
    )
    rate = f"Failure rate over the {n} runs done" if not_run else "Failure rate"
    rate += (f" (runs not in {' / '.join(SUCCESS)}): {failed}/{n} = {100 * failed / max(n, 1):.2f} % "
             f"(95 % Wilson interval {100 * lo:.2f}–{100 * hi:.2f} %)")  # fmt: skip
    if not_run:  # a partial sweep must not read as a complete one
        first += f"; {not_run} not run (--count, or the sweep stopped early)"
        rate += f"; the {not_run} not run are not in it: the same sweep into this folder without --count runs them"
    md = [
        first,
        "",
        rate,
        "",
        "| outcome | runs | share |",
        "|---|---|---|",
    ]
    md += [f"| {c} | {v} | {100 * v / n:.2f} % |" for c, v in counts.items()]
    buf = io.StringIO()
    w = csv.writer(buf)
    head = ["table", "name", "runs", "value", "low95", "high95"] + [f"q{int(q * 100)}" for q in QUANTILES]
    w.writerow(head)
    pad = [""] * len(QUANTILES)
    if sweep_runs is not None:  # how many of the sweep's runs these rows are
        w.writerow(["sweep_runs", "done", sweep_runs, n, "", "", *pad])
        w.writerow(["sweep_runs", "not run", sweep_runs, not_run, "", "", *pad])
    for c, v in counts.items():
        w.writerow(["outcome", c, n, v, "", "", *pad])
    w.writerow(["failure_rate", "not " + "/".join(SUCCESS), n, repr(failed / n if n else float("nan")),
                repr(lo), repr(hi), *pad])  # fmt: skip
    for key, label in (("max_error_m", "max position error [m]"), ("max_abs_drift_rad", "max |drift| [rad]")):
        worst = sorted(finished, key=lambda r: -(r[key] if r[key] is not None else -np.inf))[:WORST_RUNS]
        if not worst:
            continue
        md += ["", f"## Worst runs by {label}", "",
               "| seed | params | outcome | max error [m] | max \\|drift\\| [rad] | infeasible instants | replay |",
               "|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in worst:
            cmd = replay_command(base_ref, r["params"], r["seed"])
            params = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in r["params"].items())
            md.append(f"| {_fmt(r['seed'])} | {params or '—'} | {r['outcome']} | {_fmt(r['max_error_m'])} | "
                      f"{_fmt(r['max_abs_drift_rad'])} | {_fmt(r['infeasible_steps'])} | `{cmd}` |")  # fmt: skip
            w.writerow([f"worst_{key}", cmd, 1, repr(float(r[key])), "", "", *pad])
    raised = [r for r in rows if r["status"] != "ok"]
    if raised:
        md += ["", f"## Runs that raised ({len(raised)})", "", "| seed | outcome | error | replay |",
               "|---|---|---|---|"]  # fmt: skip
        for r in raised[:WORST_RUNS]:
            err = (r["error"] or "").replace("|", "\\|")
            cmd = replay_command(base_ref, r["params"], r["seed"])
            md.append(f"| {_fmt(r['seed'])} | {r['outcome']} | {err} | `{cmd}` |")
    qhead = ["metric", "runs"] + [f"q{int(q * 100)}" for q in QUANTILES]
    md += ["", f"## Quantiles over the {len(finished)} runs that finished (any outcome)", "",
           "| " + " | ".join(qhead) + " |", "|" + "---|" * len(qhead)]  # fmt: skip
    for c in METRIC_COLUMNS + ("wall_time_s",):
        vals = np.array([r[c] for r in finished if r.get(c) is not None], dtype=float)
        qs = np.quantile(vals, QUANTILES) if vals.size else [np.nan] * len(QUANTILES)
        md.append(f"| {c} | {vals.size} | " + " | ".join(f"{v:.3e}" for v in qs) + " |")
        w.writerow(["quantile", c, vals.size, "", "", "", *(repr(float(v)) for v in qs)])
    return "\n".join(md) + "\n", buf.getvalue()


def _swept(rows: list[dict]) -> list[str]:
    names = sorted({k for r in rows for k in r["params"]})
    return [n for n in names if len({r["params"].get(n) for r in rows}) > 1]


def _log_histogram(ax, rows: list[dict], key: str, label: str) -> None:
    """Stacked histogram of ``key`` by outcome class on log-spaced bins, log counts: a few failing
    runs decades away from the bulk stay visible.
    """
    vals = np.array([r[key] for r in rows], dtype=float)
    pos = vals[np.isfinite(vals) & (vals > 0)]
    if not pos.size:
        ax.text(0.5, 0.5, "no positive values", ha="center", transform=ax.transAxes)
        return
    floor = pos.min() / 2
    lo, hi = np.log10(floor), np.log10(pos.max() * 1.01)
    bins = np.logspace(lo, hi if hi > lo else lo + 1, 40)
    data, labels, colours = [], [], []
    for c in PRECEDENCE:
        v = np.array([r[key] for r in rows if r["outcome"] == c], dtype=float)
        if v.size:
            data.append(np.clip(np.nan_to_num(v, nan=pos.max(), posinf=pos.max()), floor, None))
            labels.append(f"{c} ({v.size})")
            colours.append(OUTCOME_COLOURS.get(c, "k"))
    ax.hist(data, bins=bins, stacked=True, label=labels, color=colours)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(label + " (log bins; 0 drawn at the left edge)")
    ax.set_ylabel("runs (log)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _tick(v) -> str:
    return f"{v:g}" if isinstance(v, float | int) else str(v)


def _done_map(ax, feas: np.ndarray) -> None:
    """The yes/no map: one colour per category (:data:`DONE_CATEGORIES`) and a legend, no colour bar."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    code = np.where(np.isnan(feas), 2, np.where(feas == 1.0, 0, 1))  # index into DONE_CATEGORIES
    colours = [c for _, _, c in DONE_CATEGORIES]
    ax.imshow(code, origin="lower", aspect="auto", cmap=ListedColormap(colours), vmin=-0.5, vmax=2.5,
              interpolation="nearest")  # fmt: skip
    shown = sorted(set(code.ravel().tolist()))
    ax.legend(handles=[Patch(color=colours[k], label=DONE_CATEGORIES[k][1]) for k in shown], fontsize=7,
              loc="upper left", bbox_to_anchor=(0.0, -0.28), ncol=len(shown), frameon=False)  # fmt: skip
    ax.set_title(f"task done inside the limits? (outcome {' / '.join(SUCCESS)})", fontsize=9)


def map_cells(rows: list[dict], a: str, b: str, xs: list, ys: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The map's cells: ``(done, runs, drift)``, each of shape (len(ys), len(xs)), cell [i, j] at
    ``b = ys[i]``, ``a = xs[j]``, over every row with those two values (its seeds, the other
    parameters' values).

    ``runs`` counts the cell's rows; ``done`` those whose outcome is a success (:data:`SUCCESS`;
    a run that raised counts as not done), NaN where every run of the cell raised or there is
    none; ``drift`` the worst (largest) max |θ(T) − θ(0)| [rad] over the cell's finished runs, NaN
    where none finished or none has a number.
    """
    done = np.zeros((len(ys), len(xs)))
    runs = np.zeros_like(done, dtype=int)
    finished = np.zeros_like(runs)
    drift = np.full_like(done, np.nan)
    for r in rows:
        i, j = ys.index(r["params"][b]), xs.index(r["params"][a])
        runs[i, j] += 1
        done[i, j] += r["outcome"] in SUCCESS
        if r["status"] == "ok":
            finished[i, j] += 1
            drift[i, j] = np.fmax(drift[i, j], r["max_abs_drift_rad"])  # NaN only where no run has a number
    done[finished == 0] = np.nan
    return done, runs, drift


def _pooled(rows: list[dict], others: list[str]) -> str:
    """What a cell of the map pools besides its two values: the seeds and the other swept parameters."""
    parts = (["seeds"] if len({r["seed"] for r in rows}) > 1 else []) + others
    return " and ".join(parts) if parts else "repeated runs"


def _share_map(ax, done: np.ndarray, runs: np.ndarray, pooled: str) -> None:
    """The map of several runs per cell: coloured by the share done, "k of n" written in each cell."""
    from matplotlib.colors import LinearSegmentedColormap

    cmap = LinearSegmentedColormap.from_list("done-share", ["tab:red", "gold", "tab:green"]).with_extremes(
        bad=DONE_CATEGORIES[2][2]  # every run of the cell raised, or no run
    )
    share = np.ma.masked_invalid(done / np.maximum(runs, 1))
    im = ax.imshow(share, origin="lower", aspect="auto", cmap=cmap, vmin=0.0, vmax=1.0, interpolation="nearest")
    for (i, j), n in np.ndenumerate(runs):
        if n:
            text = f"0 of {n}, all raised" if np.isnan(done[i, j]) else f"{int(done[i, j])} of {n}"
            ax.text(j, i, text, ha="center", va="center", fontsize=8)
    ax.figure.colorbar(im, ax=ax, label="share of the cell's runs done [0–1]")
    ax.set_title(f"share of each cell's runs (over {pooled}) done inside the limits (outcome {' / '.join(SUCCESS)})",
                 fontsize=9)  # fmt: skip


#: the figures of a sweep's report, each drawn where the rows allow (``<name>.<fmt>``)
REPORT_FIGURES = ("distribution", "map")


def write_sweep_report(folder: str | os.PathLike, fmt: str = "png") -> dict[str, str]:
    """Write summary.md, summary.csv and figures into ``folder`` from its stored rows.

    The figures are :data:`REPORT_FIGURES`: the distribution where some run finished, the map
    where two parameters are swept; one that this report does not draw is removed (an earlier
    report's would describe other rows).

    The number of runs the sweep defines is the store's meta ``runs`` (written by
    :func:`ndso.sweep.runner.run_sweep`): rows that cover fewer are summarised as a partial sweep
    (:func:`summarise`).
    """
    folder = Path(folder)
    store = RowStore(folder, "", "", create=False)
    try:
        rows = store.rows()
        name = store.meta.get("name", "")
        base_ref = store.meta.get("base", "")
        sweep_runs = store.meta.get("runs")
    finally:
        store.close()
    md, csv_text = summarise(rows, base_ref, int(sweep_runs) if sweep_runs and sweep_runs.isdigit() else None)
    for file, text in (("summary.md", f"# Sweep {name}\n\n{md}"), ("summary.csv", csv_text)):  # each whole or not
        atomic_write(folder / file, lambda tmp, text=text: Path(tmp).write_text(text, encoding="utf-8"))
    out = {"summary": "summary.md"}
    ok = [r for r in rows if r["status"] == "ok"]
    if ok:
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
        _log_histogram(axes[0], ok, "drift_norm_rad", "‖θ(T) − θ(0)‖ [rad]")
        _log_histogram(axes[1], ok, "max_error_m", "max position error [m]")
        fig.suptitle(f"{name}: distribution over {len(ok)} finished runs, by outcome", fontsize=10)
        out["distribution"] = os.path.basename(save(fig, os.fspath(folder / f"distribution.{fmt}")))
    swept = _swept(rows)
    if len(swept) >= 2:
        a, b = swept[:2]
        xs = sorted({r["params"][a] for r in rows})
        ys = sorted({r["params"][b] for r in rows})
        done, runs, drift = map_cells(rows, a, b, xs, ys)
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
        if runs.max() == 1:  # one run per cell: yes, no, or no result
            _done_map(axes[0], done)
            axes[1].set_title("max |drift| of the runs that finished", fontsize=9)
        else:
            _share_map(axes[0], done, runs, _pooled(rows, swept[2:]))
            axes[1].set_title("worst max |drift| of each cell's runs that finished", fontsize=9)
        with np.errstate(divide="ignore"):
            im = axes[1].imshow(np.log10(drift), origin="lower", aspect="auto", cmap="viridis")
        fig.colorbar(im, ax=axes[1], label="log10 max |θ(T) − θ(0)| [log10 rad]")
        for ax in axes:
            ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], rotation=45)
            ax.set_yticks(range(len(ys)), [_tick(v) for v in ys])
            ax.set_xlabel(PARAM_LABELS.get(a, a))
            ax.set_ylabel(PARAM_LABELS.get(b, b))
        fig.tight_layout()
        out["map"] = os.path.basename(save(fig, os.fspath(folder / f"map.{fmt}")))
    for figure in REPORT_FIGURES:  # one an earlier report drew and this one does not would be stale
        if figure not in out:
            (folder / f"{figure}.{fmt}").unlink(missing_ok=True)
    return out
