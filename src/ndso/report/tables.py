"""Drift tables in the layout of the paper's Tables 3, 4 and 6, with the paper's values beside ours."""

from __future__ import annotations

import csv
import io

import numpy as np

from ..result import SimulationResult
from ..robot.presets import _data

__all__ = ["drift_table", "PAPER_TABLE_OF"]

#: experiment id → the paper's drift table it corresponds to
PAPER_TABLE_OF = {"4.1-set4": "table3", "4.2": "table4", "4.5": "table6"}


def drift_table(exp_id: str, res: SimulationResult) -> tuple[str, str]:
    """(Markdown, CSV) of θ_i(T) − θ_i(0) per joint in rad and degrees, ours and the paper's."""
    table = PAPER_TABLE_OF.get(exp_id)
    paper = _data("paper")["drift_tables"].get(table, {}) if table else {}
    T = res.t[-1]
    rows = []
    for name in res.arm_names:
        ours = res.metrics.drift_rad[name]
        theirs = paper.get(name, [None] * len(ours))
        for j, (o, p) in enumerate(zip(ours, theirs, strict=False)):
            rows.append((name, j + 1, o, np.degrees(o), p, None if p is None else np.degrees(p)))
    head = ["arm", "joint", "ndso drift [rad]", "ndso drift [deg]", "paper drift [rad]", "paper drift [deg]"]
    md = [
        f"Joint drift θ(T) − θ(0), T = {T:g} s" + (f" (paper: {table.replace('table', 'Table ')})" if table else ""),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(head)

    def fmt(v: float | None, sci: bool = True) -> str:
        return "—" if v is None else (f"{v:+.5e}" if sci else f"{v:+.5f}")

    for arm, j, o, od, p, pd in rows:
        md.append(f"| {arm} | {j} | {fmt(o)} | {fmt(od, False)} | {fmt(p)} | {fmt(pd, False)} |")
        w.writerow(
            [
                arm,
                j,
                repr(float(o)),
                repr(float(od)),
                "" if p is None else repr(float(p)),
                "" if pd is None else repr(float(pd)),
            ]
        )
    return "\n".join(md) + "\n", buf.getvalue()
