"""report.md and a self-contained report.html (figures embedded) from a reproduce run."""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path

from .. import __version__

__all__ = ["write_report"]


def _fmt(v: object) -> str:
    if v is None or v == "n/a":
        return "n/a"
    if isinstance(v, float):
        return f"{v:.3e}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    return json.dumps(v)


#: what each figure of an experiment shows (its caption; the paper's figure is added beside it)
CAPTIONS = {
    "joints": "joint angles θ, velocities θ̇ and accelerations θ̈ (rows) of each arm (columns), each row on one "
              "scale; limits dashed in their joint's colour (black: a limit every joint shares); an inset zooms "
              "on the largest excess over a limit, where there is one",
    "3d": "the arms at five instants, desired paths dashed and tracked paths solid",
    "path": "desired against tracked path in the plane it is drawn in, and a close-up of each path in 3-D",
    "error": "position error ε = r_d − f(θ) of each arm, on one scale",
}  # fmt: skip


def write_report(folder: Path, summary: dict, figures: dict, tables: dict, comparisons: dict,
                 viewers: dict[str, str] | None = None) -> None:  # fmt: skip
    """Write report.md and the self-contained report.html (images inlined) into ``folder``.

    ``viewers``: experiment id → the HTML fragment of its interactive 3-D view
    (:func:`ndso.report.viewer.viewer_div`), placed in report.html with the library embedded once.
    """
    from .figures import PAPER_FIGURES

    viewers = viewers or {}
    n_claims = sum(c["holds"] is not None for s in summary.values() for c in s["claims"])
    n_hold = sum(c["holds"] is True for s in summary.values() for c in s["claims"])
    md = [
        f"# ndso {__version__}: reproduction of the NDSO paper",
        "",
        f"{n_hold} of {n_claims} claims hold on our own runs. Numbers are measured, not copied: the "
        "paper's paths are unknown, so its figures are ceilings to beat, not values to match.",
        "",
        "| experiment | outcome | claims held | max drift [rad] | max error [m] | infeasible instants |",
        "|---|---|---|---|---|---|",
    ]
    for i, s in summary.items():
        held = sum(c["holds"] is True for c in s["claims"])
        judged = sum(c["holds"] is not None for c in s["claims"])
        drift = max(abs(v) for arm in s["drift_rad"].values() for v in arm)
        err = max(s["max_position_error_m"].values())
        inf = "n/a" if s["infeasible_steps"] is None else s["infeasible_steps"]
        oc = s.get("outcome", {}).get("class", "—")
        md.append(f"| {i} | {oc} | {held}/{judged} | {drift:.3e} | {err:.3e} | {inf} |")
    md.append("")
    for i, s in summary.items():
        md += [f"## {i}: {s['title']}", ""]
        if "outcome" in s:
            oc = s["outcome"]
            md += [f"Outcome: **{oc['class']}** (flags: {', '.join(oc['flags'])}; see ndso.outcome).", ""]
        md += ["| claim | paper | measured | holds |", "|---|---|---|---|"]
        for c in s["claims"]:
            verdict = "n/a" if c["holds"] is None else ("yes" if c["holds"] else "**no**")
            cells = (c["claim"], c["paper"], _fmt(c["measured"]), verdict)
            md.append("| " + " | ".join(_cell(str(x)) for x in cells) + " |")
        md.append("")
        md += [f"*Note on “{c['claim']}”:* {c['note']}" for c in s["claims"] if c.get("note")]
        md.append("")
        lim = s["max_limit_excess"]
        md.append(
            f"Largest limit excess: angle {lim['angle']:.3e} rad, velocity {lim['velocity']:.3e} rad/s, "
            f"acceleration {lim['acceleration']:.3e} rad/s². Wall time {s['wall_time_s']:.1f} s."
        )
        md.append("")
        if "monte_carlo" in s:
            md += _monte_carlo_md(s.get("monte_carlo")) + [""]
        if "cycles" in s:
            md += _cycles_md(s["cycles"]) + [""]
        if i in tables:
            md += [(folder / tables[i]).read_text(encoding="utf-8"), ""]
        for key, rel in figures.get(i, {}).items():
            theirs = PAPER_FIGURES.get(i, {}).get(key)
            md += [f"![{i} {key}]({rel})", "",
                   f"{i} {key}: {CAPTIONS.get(key, key)}. " + (f"The paper's: {theirs}." if theirs else
                                                                "Not shown in the paper."), ""]  # fmt: skip
        if i in viewers:
            md += [f"Interactive 3-D view (report.html, or `ndso view RUN_DIR/{i}`):", "", _VIEWER.format(i), ""]
        md.append("")
    if comparisons:
        from .reproduce import COMPARISONS

        paper = {c[0]: c[4] for c in COMPARISONS}
        md += ["## Comparisons", ""]
        for k, v in comparisons.items():
            md += [f"![{k}]({v})", ""]
            if k in paper:
                md += [f"{k}: the paper's {paper[k]}, on one shared scale.", ""]
    md += [
        "## Beyond the paper: a real control loop",
        "",
        "The paper's runs have no sensor noise, delay, bias or model error. The same pentagram under each "
        "of them, with the paper's gains and with gains recommended for real loops, and a sweep over "
        "noise level and delay: `python examples/real_loop_study.py` (about 3 minutes), written up in "
        "docs/real-loops.md of the repository. Any run can also be viewed in 3-D: `ndso view RUN_DIR`.",
        "",
    ]
    text = "\n".join(md)
    (folder / "report.md").write_text(text, encoding="utf-8")
    (folder / "report.html").write_text(_html(text, folder, viewers), encoding="utf-8")


#: the line of report.md where report.html places an experiment's 3-D view (an HTML comment in Markdown)
_VIEWER = "<!-- ndso-viewer: {} -->"


def _cell(text: str) -> str:
    """A Markdown table cell: a '|' in the text (|θ̇(T)|) must not split the row."""
    return text.replace("|", "\\|")


def _monte_carlo_md(mc: dict | None) -> list[str]:
    if mc is None:
        return ["**Monte Carlo: not available** — the stored study ndso/data/robustness_4.5.csv could not be read."]
    lo, hi = mc["ci95"]
    by = ", ".join(f"{v} {c}" for c, v in mc["by_class"].items())
    pred, chk = mc.get("predictor", {}), mc.get("check", {})
    lines = [
        f"**Monte Carlo over {mc['runs']} seeds of (64)** (stored study, `{mc.get('command', '')}`): {by}. "
        f"Failure rate **{100 * mc['failure_rate']:.2f} %** (95 % Wilson {100 * lo:.2f}–{100 * hi:.2f} %); "
        f"worst seeds {', '.join(map(str, mc['worst_seeds']))} (replay: `ndso run 4.5 --seed N`).",
        "",
        "Cause: a draw fails when ΔD makes the network's field unstable at some instant — the stability "
        "margin min over t of min Re λ((I + Mᵀ + ΔD(t)) M) is below 0 for every failing seed "
        f"(ROC AUC {pred.get('roc_auc', float('nan')):.3f}; margin < 0 flags {pred.get('true_positive', '?')} of "
        f"{mc['failed']} failing seeds and {pred.get('false_positive', '?')} passing ones). See docs/robustness.md.",
    ]
    if chk:
        verdict = "all match" if chk["matched"] else f"**{len(chk['mismatches'])} mismatches**"
        lines += ["", f"Re-run now: {len(chk['seeds'])} of the stored seeds ({', '.join(map(str, chk['seeds']))}): "
                  f"outcome classes and metrics against the stored rows — {verdict}."]  # fmt: skip
    return lines


def _cycles_md(c: dict) -> list[str]:
    return [
        f"**Over {c['cycles']} cycles** of T = {c['period']:g} s: |θ(kT) − θ(0)| from {c['cumulative'][0]:.3e} rad "
        f"(k = 1) to {c['cumulative'][-1]:.3e} rad (k = {c['cycles']}), largest {max(c['cumulative']):.3e} rad; "
        f"the largest drift of a single later cycle |θ(kT) − θ((k−1)T)| is {max(c['per_cycle'][1:], default=0):.3e} "
        f"rad; after {c['settle']:g} s at rest {c['after_settle']:.3e} rad."
    ]


def _html(md: str, folder: Path, viewers: dict[str, str] | None = None) -> str:
    """A small Markdown subset to HTML, images inlined as data URIs, one <section id=...> per ``## ``
    heading, the 3-D views at their markers with the Plotly library embedded once in the page."""
    viewers = viewers or {}
    out, in_table, in_section = [], False, False
    for line in md.splitlines():
        v = re.fullmatch(r"<!-- ndso-viewer: (.+) -->", line)
        if v:
            if v.group(1) in viewers:
                out.append(f'<div class="viewer">{viewers[v.group(1)]}</div>')
            continue
        if line.startswith("|"):
            cells = [c.strip().replace("\\|", "|") for c in _split_row(line)]
            if all(re.fullmatch(r"-+", c) for c in cells):
                continue
            tag = "th" if not in_table else "td"
            if not in_table:
                out.append("<table>")
                in_table = True
            out.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        m = re.fullmatch(r"!\[(.*)\]\((.*)\)", line)
        if m:
            path = folder / m.group(2)
            mime = {"png": "image/png", "svg": "image/svg+xml"}.get(path.suffix[1:])
            if mime and path.exists():
                data = base64.b64encode(path.read_bytes()).decode()
                alt = html.escape(m.group(1))
                out.append(f'<p><img alt="{alt}" src="data:{mime};base64,{data}" style="max-width:100%"></p>')
            else:
                out.append(f'<p><a href="{html.escape(m.group(2))}">{html.escape(m.group(1))}</a></p>')
        elif line.startswith("## "):
            if in_section:
                out.append("</section>")
            sid = re.sub(r"[^\w.-]+", "-", line[3:].split(":")[0].strip()).strip("-").lower()
            out.append(f'<section id="{html.escape(sid)}"><h2>{html.escape(line[3:])}</h2>')
            in_section = True
        elif line.startswith("# "):
            out.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    if in_table:
        out.append("</table>")
    if in_section:
        out.append("</section>")
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 6px;"
        "font-size:0.9em}th{background:#eee}"
    )
    library = ""
    if viewers:
        from .viewer import plotly_script

        library = plotly_script()
    head = f"<head><meta charset='utf-8'><title>ndso report</title><style>{style}</style>{library}</head>"
    return f"<!doctype html><html>{head}<body>{''.join(out)}</body></html>"


def _split_row(line: str) -> list[str]:
    r"""The cells of a Markdown table row; ``\|`` is a "|" inside a cell."""
    inner = line.strip()
    inner = inner[1:] if inner.startswith("|") else inner
    inner = inner[:-1] if inner.endswith("|") and not inner.endswith("\\|") else inner
    return re.split(r"(?<!\\)\|", inner)


def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    return re.sub(r"(?<![*\w])\*(?!\s)(.+?)(?<!\s)\*(?![*\w])", r"<i>\1</i>", t)
