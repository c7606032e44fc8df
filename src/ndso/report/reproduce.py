"""Run experiments and write their series, figures, tables, summary and report into one folder."""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from ..config import Experiment, load_experiment, shipped_ids
from ..exceptions import ConfigError
from ..outcome import classify
from ..result import SimulationResult, atomic_write
from .claims import judge
from .figures import figure_3d, figure_compare, figure_error, figure_joints, save
from .tables import PAPER_TABLE_OF, drift_table

__all__ = ["reproduce", "run_experiments", "summary_entry", "ProgressLine", "COMPARISONS"]

#: (name, experiment a, experiment b, quantity): the paper's comparison figures
COMPARISONS = (
    ("set1_vs_set4_drift", "4.1-set1", "4.1-set4", "drift"),
    ("set2_vs_set4_acceleration", "4.1-set2", "4.1-set4", "ddq"),
    ("set3_vs_set4_error", "4.1-set3", "4.1-set4", "error"),
    ("pinv_vs_ndso_acceleration", "4.4", "4.3", "ddq"),
    ("pinv_vs_ndso_error", "4.4", "4.3", "error"),
)


class ProgressLine:
    """A one-line progress display on stderr (rewritten in place on a terminal)."""

    def __init__(self, stream=None, quiet: bool = False):
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = -1.0

    def __call__(self, text: str, fraction: float | None = None, done: bool = False) -> None:
        if self.quiet:
            return
        pct = "" if fraction is None else f" {100 * fraction:5.1f}%"
        if self.tty:
            self.stream.write(f"\r\033[K{text}{pct}")
            if done:
                self.stream.write("\n")
        elif done or fraction is None or fraction - self._last >= 0.25:
            self.stream.write(f"{text}{pct}\n")
            self._last = -1.0 if done else (fraction or 0.0)
        self.stream.flush()


def _writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".ndso-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"cannot write to output folder {os.fspath(out)!r}: {exc.strerror or exc}") from exc


def run_experiments(
    experiments: Sequence[Experiment], progress: ProgressLine | None = None
) -> dict[str, SimulationResult]:
    """Run each experiment in order, with a progress line; returns id → result."""
    out: dict[str, SimulationResult] = {}
    n = len(experiments)
    for k, exp in enumerate(experiments):
        label = f"[{k + 1}/{n}] {exp.id}: {exp.spec.get('title', '')}"
        t0 = time.perf_counter()
        cb = None if progress is None else (lambda f, t, label=label: progress(label, f))
        out[exp.id] = exp.run(cb)
        if progress is not None:
            progress(f"{label} — {time.perf_counter() - t0:.1f} s", 1.0, done=True)
    return out


def summary_entry(exp_id: str, res: SimulationResult, others: dict[str, SimulationResult]) -> dict:
    m = res.metrics.to_dict()
    return {
        "title": res.config.get("experiment", {}).get("title", ""),
        "outcome": classify(res).to_dict(),
        "drift_rad": m["drift_rad"],
        "max_position_error_m": m["max_position_error_m"],
        "final_position_error_m": m["final_position_error_m"],
        "max_limit_excess": m["max_limit_excess"],
        "infeasible_steps": m["infeasible_steps"],  # None (null) where the solver has no box
        "claims": [c.to_dict() for c in judge(exp_id, res, others)],
        "wall_time_s": res.wall_time_s,
    }


def _setup(res: SimulationResult) -> dict:
    cfg = dict(res.config)
    cfg["note"] = (
        "f(θ) of each arm: standard DH chain (rows a, alpha, d, offset) placed by "
        "transform_base_to_world; recompute r_x, r_y, r_z of trajectory.csv from its q columns."
    )
    return cfg


def _write_json(path: Path, data: object) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, allow_nan=True)

    atomic_write(path, write)


def write_experiment(stage: Path, exp: Experiment, res: SimulationResult, fmt: str) -> dict[str, str]:
    """Write one experiment's folder; returns the figure paths relative to the output folder."""
    d = stage / exp.id
    d.mkdir(parents=True, exist_ok=True)
    res.to_csv(d / "trajectory.csv")
    res.save(d / "result.npz")
    _write_json(d / "setup.json", _setup(res))
    title = f"{exp.id}: {exp.spec.get('title', '')}"
    figs = {
        "3d": save(figure_3d(res, exp.task.system, title), os.fspath(d / f"3d.{fmt}")),
        "joints": save(figure_joints(res, exp.id), os.fspath(d / f"joints.{fmt}")),
        "error": save(figure_error(res, exp.id), os.fspath(d / f"error.{fmt}")),
    }
    return {k: os.path.relpath(v, stage) for k, v in figs.items()}


def reproduce(
    out: str | os.PathLike = "results",
    only: Sequence[str] | None = None,
    fmt: str = "png",
    progress: ProgressLine | None = None,
    experiments: Sequence[Experiment] | None = None,
) -> dict:
    """Run the shipped experiments (or ``only`` those ids) and write everything into ``out``.

    Files are produced in a staging folder and moved into place at the end, ``summary.json``
    last: an interrupted run leaves the previous results untouched and no partial summary.
    Returns the summary dictionary.
    """
    from .html import write_report

    if fmt not in ("png", "svg", "pdf"):
        raise ConfigError(f"unknown figure format {fmt!r}; valid: png, svg, pdf")
    valid = shipped_ids()
    if experiments is None:
        ids = list(only) if only else valid
        unknown = [i for i in ids if i not in valid]
        if unknown:
            raise ConfigError(f"unknown experiment id {unknown[0]!r}; valid ids: {', '.join(valid)}")
        needed = list(dict.fromkeys(ids + [n for i in ids for n in _needs(i) if n not in ids]))
        experiments = [load_experiment(i) for i in sorted(needed, key=valid.index)]
        ids = [i for i in valid if i in ids]
    else:
        ids = [e.id for e in experiments]
    out = Path(out)
    _writable(out)
    stage = Path(tempfile.mkdtemp(dir=out, prefix=".staging-"))
    try:
        results = run_experiments(experiments, progress)
        by_id = {e.id: e for e in experiments}
        summary: dict = {}
        figures: dict[str, dict[str, str]] = {}
        tables: dict[str, str] = {}
        for i in ids:
            if progress is not None:
                progress(f"writing {i}", None)
            summary[i] = summary_entry(i, results[i], results)
            figures[i] = write_experiment(stage, by_id[i], results[i], fmt)
            if i in PAPER_TABLE_OF:
                md, csv_text = drift_table(i, results[i])
                (stage / "tables").mkdir(exist_ok=True)
                name = f"drift_{i}_{PAPER_TABLE_OF[i]}"
                (stage / "tables" / f"{name}.md").write_text(md, encoding="utf-8")
                (stage / "tables" / f"{name}.csv").write_text(csv_text, encoding="utf-8")
                tables[i] = f"tables/{name}.md"
        comp_dir = stage / "comparisons"
        comp_dir.mkdir(exist_ok=True)
        comparisons = {}
        for name, a, b, what in COMPARISONS:
            if a in results and b in results and (a in ids or b in ids):
                fig = figure_compare(results[a], results[b], a, b, what)
                save(fig, os.fspath(comp_dir / f"{name}.{fmt}"))
                comparisons[name] = f"comparisons/{name}.{fmt}"
        write_report(stage, summary, figures, tables, comparisons)
        for item in sorted(stage.iterdir()):
            target = out / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
            os.replace(item, target)
        _write_json(out / "summary.json", summary)
        return summary
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _needs(exp_id: str) -> tuple[str, ...]:
    from .claims import CLAIMS

    return CLAIMS.get(exp_id, ((), None))[0]
