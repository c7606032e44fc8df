"""Sweep throughput on a local Dask cluster: runs per second with 1 and 2 workers, and the ratio.

Run:  python benchmarks/bench_sweep.py [--runs 16] [--base 4.2]
      python benchmarks/bench_sweep.py --study 16 [--phases 4] [--batch B]
      python benchmarks/bench_sweep.py --study 40 --phases 0 --against /tmp/base [--rounds 3]

Each configuration computes the same runs into a fresh folder; the time includes starting the
local cluster. ``--study N`` times the first N seeds of the §4.5 Monte Carlo study
(examples/sweeps/robustness_4.5.yaml) on two workers instead, and first where one run's time
goes, in this process (medians over ``--phases`` seeds after a warm-up run, CPU seconds of
this process, so other load on the machine counts less): set-up (the parameters applied, the
experiment built), the network's integration, the check of infeasible instants (compiled,
then what is left to the Python check), the rest of ``simulate`` (metrics), and the row
(outcome class). ``--against DIR`` times the study with the source tree DIR (another commit,
e.g. ``git archive <commit> | tar -x -C DIR``) and with this one, alternately, ``--rounds``
times each, each in a fresh process, and prints the medians and their ratio; the rows of the
two trees are compared too. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

# the tree to time (--against runs this script once per tree); its Dask workers get it as PYTHONPATH too
sys.path.insert(0, os.environ.get("NDSO_BENCH_SRC", os.path.join(os.path.dirname(__file__), "..", "src")))

from ndso.sweep import load_sweep, run_sweep  # noqa: E402

STUDY = os.path.join(os.path.dirname(__file__), "..", "examples", "sweeps", "robustness_4.5.yaml")


def _phases(spec, n: int) -> None:
    """Where one run of ``spec`` goes: medians over ``n`` seeds (after a warm-up that loads the kernels).

    The phases are timed inside one ``run_one`` call each, by wrapping the functions it calls.
    """
    import ndso.config
    import ndso.config.build as build
    import ndso.network.feasibility as feas
    import ndso.simulation as sim
    import ndso.solvers.lvi_pdnn as lvi
    from ndso.sweep.runner import run_one

    spent: dict[str, float] = {}

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[name] = spent.get(name, 0.0) + time.process_time() - t0

        return wrapper

    tasks = spec.tasks()[: n + 1]
    t0 = time.perf_counter()
    run_one(spec.base, *tasks[0])
    print(f"first run in a fresh process (Numba kernels loaded from the cache): {time.perf_counter() - t0:.2f} s")
    targets = ((ndso.config, "build_experiment", "set-up"), (build, "simulate", "simulate"),
               (lvi, "integrate_network", "integration"), (feas, "decide_instants", "compiled check"),
               (sim, "flag_infeasible", "infeasible-instant check"))  # fmt: skip
    real = [getattr(mod, attr) for mod, attr, _ in targets]
    for mod, attr, name in targets:
        setattr(mod, attr, timed(name, getattr(mod, attr)))
    per_run: dict[str, list[float]] = {}
    try:
        for rid, params, seed in tasks[1:]:
            spent.clear()
            t0 = time.process_time()
            row = run_one(spec.base, rid, params, seed)
            whole = time.process_time() - t0
            assert row["status"] == "ok", row
            inner = spent["integration"] + spent["compiled check"] + spent["infeasible-instant check"]
            parts = {"set-up (parameters applied, experiment built)": spent["set-up"],
                     "integration (robot and network)": spent["integration"],
                     "infeasible-instant check, compiled": spent["compiled check"],
                     "infeasible-instant check, left to Python": spent["infeasible-instant check"],
                     "rest of simulate (metrics)": spent["simulate"] - inner,
                     "outcome and row": whole - spent["set-up"] - spent["simulate"],
                     "whole run_one": whole}  # fmt: skip
            for k, v in parts.items():
                per_run.setdefault(k, []).append(v)
    finally:
        for (mod, attr, _), fn in zip(targets, real, strict=True):
            setattr(mod, attr, fn)
    whole = statistics.median(per_run["whole run_one"])
    print(f"| one run, median of {n} seeds | CPU seconds | share of run_one |")
    print("|---|---|---|")
    for k, v in per_run.items():
        print(f"| {k} | {statistics.median(v):.3f} | {100 * statistics.median(v) / whole:.1f} % |")


def _study(n: int, phases: int, batch: int | None = None) -> None:
    spec = load_sweep(STUDY)
    if phases:
        _phases(spec, phases)
    try:
        from ndso.sweep.runner import _client, _quiet_close
    except ImportError:  # an older tree (--against): no cluster timing of its own
        pass
    else:
        t0 = time.perf_counter()
        _quiet_close(*_client(None, 2, 5.0))
        print(f"starting and closing a 2-worker local cluster alone: {time.perf_counter() - t0:.1f} s")
    with tempfile.TemporaryDirectory() as d:
        # the study's file with its first n seeds (a tree older than ``run_sweep(count=)`` runs it too)
        with open(STUDY) as fh:
            text = fh.read()
        first = os.path.join(d, "study.yaml")
        with open(first, "w") as fh:
            fh.write(text.replace("seeds: {start: 0, count: 1000}", f"seeds: {{start: 0, count: {n}}}"))
        spec = load_sweep(first)
        out = os.path.join(d, "out")
        t0 = time.perf_counter()
        stats = run_sweep(spec, out, workers=2, **({"batch": batch} if batch else {}))
        wall = time.perf_counter() - t0
        from ndso.sweep.store import RowStore

        store = RowStore(out, spec.name, spec.hash)
        rows = store.rows()
        store.close()
    inside = sum(r["wall_time_s"] for r in rows)
    print(f"§4.5 study, first {stats['computed']} seeds on 2 workers: {wall:.1f} s wall (cluster start included), "
          f"{stats['computed'] / wall:.2f} runs/s; the runs themselves took {inside:.1f} worker-s of the "
          f"{2 * wall:.1f} worker-s available ({100 * inside / (2 * wall):.0f} %)")  # fmt: skip
    keep = [{k: v for k, v in r.items() if k not in ("wall_time_s", "invocation")} for r in rows]
    print("ROWS " + json.dumps({"wall_s": wall, "rows": keep}, sort_keys=True, default=str))


def _against(n: int, other: str, rounds: int) -> None:
    """The study with the tree ``other`` and with this one, alternately, each in a fresh process."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    walls: dict[str, list[float]] = {"other": [], "this": []}
    rows: dict[str, str] = {}
    stored: dict[str, str] = {}
    for _ in range(rounds):
        for name, tree in (("other", os.path.abspath(other)), ("this", here)):
            src = os.path.join(tree, "src")
            env = {**os.environ, "PYTHONPATH": src, "NDSO_BENCH_SRC": src}
            cmd = [sys.executable, os.path.join(here, "benchmarks", "bench_sweep.py"), "--study", str(n),
                   "--phases", "0"]  # fmt: skip
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd=tree).stdout
            line = next(x for x in out.splitlines() if x.startswith("ROWS "))
            data = json.loads(line[5:])
            walls[name].append(data["wall_s"])
            rows.setdefault(name, json.dumps(data["rows"], sort_keys=True))
            stored.setdefault(name, _against_stored(data["rows"]))
            print(f"{name}: {data['wall_s']:.1f} s", flush=True)
    m_other, m_this = statistics.median(walls["other"]), statistics.median(walls["this"])
    print(f"§4.5 study, first {n} seeds, 2 workers, cluster start included, medians of {rounds} interleaved rounds:")
    print(f"| tree | wall [s] | runs/s |\n|---|---|---|\n| {other} | {m_other:.1f} | {n / m_other:.2f} |\n"
          f"| this | {m_this:.1f} | {n / m_this:.2f} |")  # fmt: skip
    print(f"ratio (other / this): {m_other / m_this:.2f}×; rows identical: {rows['other'] == rows['this']}")
    print(
        f"against the stored study (ndso.report.robustness.compare_rerun): other {stored['other']}; "
        f"this {stored['this']}"
    )


def _against_stored(rows: list[dict]) -> str:
    """How the rows compare with the stored study's (outcome class and metrics, its relative tolerance)."""
    from ndso.report.robustness import compare_rerun, load_study

    study = {int(r["seed"]): r for r in load_study()}
    differ = [
        r["seed"] for r in rows if compare_rerun(study[int(r["seed"])], {"outcome": None, **r})
    ]  # old trees: no outcome
    return f"{len(rows) - len(differ)} of {len(rows)} seeds match" + (f" (differ: {differ[:8]})" if differ else "")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--base", default="4.2")
    ap.add_argument("--study", type=int, default=None, metavar="N", help="time N seeds of the §4.5 study instead")
    ap.add_argument("--phases", type=int, default=4, metavar="K", help="with --study: seeds of the phase breakdown")
    ap.add_argument("--batch", type=int, default=None, help="with --study: runs per Dask task (default: automatic)")
    ap.add_argument("--against", default=None, metavar="DIR", help="with --study: also time the source tree DIR")
    ap.add_argument("--rounds", type=int, default=3, help="with --against: interleaved rounds per tree")
    args = ap.parse_args()
    if args.study and args.against:
        _against(args.study, args.against, args.rounds)
        return
    if args.study:
        _study(args.study, args.phases, args.batch)
        return
    scales = [round(0.5 + 0.5 * k / max(args.runs - 1, 1), 4) for k in range(args.runs)]
    with tempfile.TemporaryDirectory() as d:
        spec_file = os.path.join(d, "bench.yaml")
        with open(spec_file, "w") as fh:
            fh.write(f'sweep: bench\nbase: "{args.base}"\ngrid:\n  path_scale: {scales}\n')
        spec = load_sweep(spec_file)
        rows = ["| workers | runs | wall [s] | runs/s | ratio to 1 worker |", "|---|---|---|---|---|"]
        rate1 = None
        for workers in (1, 2):
            out = os.path.join(d, f"out{workers}")
            t0 = time.perf_counter()
            stats = run_sweep(spec, out, workers=workers)
            wall = time.perf_counter() - t0
            rate = stats["computed"] / wall
            rate1 = rate1 or rate
            rows.append(f"| {workers} | {stats['computed']} | {wall:.1f} | {rate:.2f} | {rate / rate1:.2f}× |")
    print(f"base experiment {args.base}, path_scale grid of {args.runs} points (wall includes cluster start)")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
