"""Sweep summaries a person can read: quantile tables and figures, redrawn from stored rows."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..report.figures import save  # noqa: E402
from .store import METRIC_COLUMNS, RowStore  # noqa: E402

__all__ = ["summarise", "write_sweep_report", "QUANTILES"]

QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)


def summarise(rows: list[dict]) -> tuple[str, str]:
    """(Markdown, CSV) quantile table of every metric over the successful runs."""
    ok = [r for r in rows if r["status"] == "ok"]
    head = ["metric", "runs"] + [f"q{int(q * 100)}" for q in QUANTILES]
    md = [f"{len(rows)} runs, {len(ok)} ok, {len(rows) - len(ok)} failed", "",
          "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]  # fmt: skip
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(head)
    for c in METRIC_COLUMNS + ("wall_time_s",):
        vals = np.array([r[c] for r in ok if r[c] is not None], dtype=float)
        qs = np.quantile(vals, QUANTILES) if vals.size else [np.nan] * len(QUANTILES)
        md.append(f"| {c} | {vals.size} | " + " | ".join(f"{v:.3e}" for v in qs) + " |")
        w.writerow([c, vals.size, *(repr(float(v)) for v in qs)])
    return "\n".join(md) + "\n", buf.getvalue()


def _swept(rows: list[dict]) -> list[str]:
    names = sorted({k for r in rows for k in r["params"]})
    return [n for n in names if len({r["params"].get(n) for r in rows}) > 1]


def write_sweep_report(folder: str | os.PathLike, fmt: str = "png") -> dict[str, str]:
    """Write summary.md, summary.csv and figures into ``folder`` from its stored rows."""
    folder = Path(folder)
    store = RowStore(folder, "", "", create=False)
    try:
        rows = store.rows()
        name = store.meta.get("name", "")
    finally:
        store.close()
    md, csv_text = summarise(rows)
    (folder / "summary.md").write_text(f"# Sweep {name}\n\n{md}", encoding="utf-8")
    (folder / "summary.csv").write_text(csv_text, encoding="utf-8")
    out = {"summary": "summary.md"}
    ok = [r for r in rows if r["status"] == "ok"]
    if ok:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
        for ax, key, label in ((axes[0], "drift_norm_rad", "‖θ(T) − θ(0)‖ [rad]"),
                               (axes[1], "max_error_m", "max position error [m]")):  # fmt: skip
            vals = np.array([r[key] for r in ok], dtype=float)
            ax.hist(vals, bins=min(50, max(5, len(vals) // 5)), color="tab:blue", alpha=0.8)
            ax.set_xlabel(label)
            ax.set_ylabel("runs")
            ax.grid(alpha=0.3)
        fig.suptitle(f"{name}: distribution over {len(ok)} runs", fontsize=10)
        out["distribution"] = os.path.basename(save(fig, os.fspath(folder / f"distribution.{fmt}")))
    swept = _swept(rows)
    if len(swept) >= 2:
        a, b = swept[:2]
        xs = sorted({r["params"][a] for r in rows})
        ys = sorted({r["params"][b] for r in rows})
        feas = np.full((len(ys), len(xs)), np.nan)
        drift = np.full_like(feas, np.nan)
        for r in rows:
            i, j = ys.index(r["params"][b]), xs.index(r["params"][a])
            if r["status"] == "ok":
                feas[i, j] = 1.0 if r["infeasible_steps"] == 0 and r["excess_acceleration"] <= 1e-9 else 0.0
                drift[i, j] = r["max_abs_drift_rad"]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, data, title, cmap in ((axes[0], feas, "feasible at every instant (1) or not (0)", "RdYlGn"),
                                      (axes[1], np.log10(drift), "log10 max |drift| [rad]", "viridis")):  # fmt: skip
            im = ax.imshow(data, origin="lower", aspect="auto", cmap=cmap)
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], rotation=45)
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
            ax.set_xlabel(a)
            ax.set_ylabel(b)
            ax.set_title(title, fontsize=9)
            fig.colorbar(im, ax=ax)
        out["map"] = os.path.basename(save(fig, os.fspath(folder / f"map.{fmt}")))
    return out
