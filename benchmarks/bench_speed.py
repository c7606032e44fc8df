"""Speed and memory of ndso against baselines measured in the same process.

Run:  python benchmarks/bench_speed.py [--repeat 5] [--skip-reproduce]
      python benchmarks/bench_speed.py --against REV [--rounds 12]
      python benchmarks/bench_speed.py --pose-rows [--repeat 5]

Prints one table (median, min, max, ratio to the baseline). Not part of the test suite:
machines here are shared and noisy, so read medians and ratios, not single numbers.

With ``--pose-rows`` only the controller step on two 7-DOF Panda arms (URDF) with pose tasks
(m = 6 per arm) is timed, interleaved pass by pass with the PA10 pentagram (m = 3 per arm).
With ``--against REV`` only the controller step is timed, on this tree and on the source tree
of git revision REV (checked out into a temporary worktree), in fresh interpreters that
alternate round by round: the before/after of a change measured in one session.

Baselines:
  (a) the coupled state [θ; θ̇; u] of (61) integrated by SciPy's solve_ivp (LSODA, rtol 1e-6,
      atol 1e-8, as the authors' ode15s) with NumPy kinematics. It is far too slow for a 4 s
      run, so it runs over a short horizon and its time is scaled to 4 s (stated in the table).
  (b) one controller step built from NumPy kinematics and qpsolvers with DAQP.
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
import tracemalloc

import numpy as np
import qpsolvers
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from ndso import Controller, SchemeSettings, SimulationOptions, Task, simulate  # noqa: E402
from ndso.config import load_experiment  # noqa: E402
from ndso.tasks import paper_pentagram  # noqa: E402

# the network solvers' integration options
FAST: dict = {}  # BDF2 on the network's piecewise-linear field, 200 µs steps (the default)
EULER_5US = {"network_integrator": "euler", "network_dt": 5e-6, "kin_every": 20}
FINE = {"network_integrator": "euler", "network_dt": 1e-6, "kin_every": 1}


# ---------------------------------------------------------------- NumPy baseline kinematics
def np_kinematics(task: Task, q: np.ndarray, dq: np.ndarray):
    """f, J, J̇ of all arms with plain NumPy (the baseline's kinematics)."""
    sys_ = task.system
    m, n = sys_.n_task, sys_.n_joints
    f, J, Jd = np.zeros(m), np.zeros((m, n)), np.zeros((m, n))
    for k, arm in enumerate(sys_.arms):
        s = sys_.arm_slice(k)
        qq, dd = q[s], dq[s]
        T = arm.transform_base_to_world.copy()
        zs, os_ = [], []
        for i in range(arm.n_joints):
            zs.append(T[:3, 2].copy())
            os_.append(T[:3, 3].copy())
            th = qq[i] + arm.dh.offset[i]
            ct, st = np.cos(th), np.sin(th)
            ca, sa = np.cos(arm.dh.alpha[i]), np.sin(arm.dh.alpha[i])
            A = np.array(
                [
                    [ct, -st * ca, st * sa, arm.dh.a[i] * ct],
                    [st, ct * ca, -ct * sa, arm.dh.a[i] * st],
                    [0, sa, ca, arm.dh.d[i]],
                    [0, 0, 0, 1.0],
                ]
            )
            T = T @ A
        p = T[:3, 3]
        Z, O = np.array(zs), np.array(os_)
        Jk = np.cross(Z, p - O).T
        w = np.cumsum(dd[:, None] * Z, axis=0) - dd[:, None] * Z  # ω_i = Σ_{j<i}
        Zd = np.cross(w, Z)
        Od = np.array(
            [
                sum(dd[j] * np.cross(Z[j], O[i] - O[j]) for j in range(i)) if i else np.zeros(3)
                for i in range(arm.n_joints)
            ]
        )
        pd = Jk @ dd
        Jdk = (np.cross(Zd, p - O) + np.cross(Z, pd - Od)).T
        f[3 * k : 3 * k + 3], J[3 * k : 3 * k + 3, s], Jd[3 * k : 3 * k + 3, s] = p, Jk, Jdk
    return f, J, Jd


def np_qp(task: Task, s: SchemeSettings, t: float, q: np.ndarray, dq: np.ndarray):
    f, J, Jd = np_kinematics(task, q, dq)
    rd, drd, ddrd = (a[0] for a in task.sample_paths(np.array([t])))
    b = (s.alpha + s.beta) * dq + s.alpha * s.beta * (q - task.q0)
    h = ddrd - Jd @ dq + s.rho_v * (drd - J @ dq) + s.rho_p * (rd - f)
    L = task.stacked_limits
    lo = np.maximum.reduce(
        [L.acceleration_lower, s.lambda_v * (L.velocity_lower - dq), s.lambda_p * (L.angle_lower + s.vartheta - q)]
    )
    hi = np.minimum.reduce(
        [L.acceleration_upper, s.lambda_v * (L.velocity_upper - dq), s.lambda_p * (L.angle_upper - s.vartheta - q)]
    )
    return b, J, h, lo, hi


def baseline_solve_ivp(task: Task, horizon: float) -> float:
    """Wall time [s] of solve_ivp (LSODA) on [θ; θ̇; u] over ``horizon`` seconds."""
    s = SchemeSettings()
    n, m = task.system.n_joints, task.system.n_task
    gamma, varpi = 1e5, 1e10

    def rhs(t, y):
        q, dq, u = y[:n], y[n : 2 * n], y[2 * n :]
        b, J, h, lo, hi = np_qp(task, s, t, q, dq)
        M = np.block([[np.eye(n), -J.T], [J, np.zeros((m, m))]])
        qv = np.concatenate([b, -h])
        ulo = np.concatenate([lo, -varpi * np.ones(m)])
        uhi = np.concatenate([hi, varpi * np.ones(m)])
        e = np.clip(u - (M @ u + qv), ulo, uhi) - u
        acc = np.clip(u[:n], lo, hi)
        return np.concatenate([dq, acc, gamma * (np.eye(n + m) + M.T) @ e])

    y0 = np.concatenate([task.q0, np.zeros(n), np.zeros(n + m)])
    t0 = time.perf_counter()
    solve_ivp(rhs, (0.0, horizon), y0, method="LSODA", rtol=1e-6, atol=1e-8)
    return time.perf_counter() - t0


def baseline_step(task: Task, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    b, J, h, lo, hi = np_qp(task, SchemeSettings(), t, q, dq)
    return qpsolvers.solve_qp(np.eye(len(q)), b, None, None, J, h, lo, hi, solver="daqp")


def timed(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def row(name: str, times: list[float], unit: str, base: float | None, note: str = "") -> str:
    scale = {"s": 1.0, "µs": 1e6, "MB": 1.0}[unit]
    med = statistics.median(times)
    ratio = f"{base / med:,.0f}×" if base else "—"
    return (
        f"| {name} | {med * scale:,.3g} {unit} | {min(times) * scale:,.3g} | {max(times) * scale:,.3g} | "
        f"{ratio} | {note} |"
    )


#: the controller step timed in a fresh interpreter on one source tree (argv: src, states.npz, passes,
#: hard.npz, hard duration [s]): the 4 s pentagram's states in order, then those of the faster one
#: (infeasible instants)
CONTROLLER_CHILD = r"""
import inspect, json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from ndso.controller import Controller
from ndso.paths import MirroredPath, pentagram
from ndso.robot import dual_arm, paper_initial_state, paper_limits
from ndso.task import Task

def pentagram_task(duration):
    arms = dual_arm()
    q0 = paper_initial_state("s4.1")
    start = arms.positions(np.concatenate([q0["L"], q0["R"]]))
    left = pentagram(start[:3], duration=duration)
    return Task(arms, {"L": left, "R": MirroredPath(left, start[3:])}, paper_limits("table1"), q0)

def load(path):
    data = np.load(path)
    return [(float(t), q.copy(), dq.copy()) for t, q, dq in zip(data["t"], data["q"], data["dq"])], data

task = pentagram_task(4.0)
states, _ = load(sys.argv[2])
buf = np.empty(task.system.n_joints)
out = {"into": [], "own": [], "hard_feasible": [], "hard_infeasible": []}
has_out = "out" in inspect.signature(Controller.step).parameters  # before out=, step returned its own buffer
passes = int(sys.argv[3])
for rep in range(2 * passes + 1):
    ctl = Controller(task)
    into = rep % 2 == 1 and has_out
    times = []
    for t, q, dq in states:
        t0 = time.perf_counter()
        if into:
            ctl.step(t, q, dq, out=buf)
        else:
            ctl.step(t, q, dq)
        times.append(time.perf_counter() - t0)
    if rep:  # the first pass compiles and warms up
        out["into" if rep % 2 == 1 else "own"].append(float(np.median(times)))
hard = pentagram_task(float(sys.argv[5]))
states, data = load(sys.argv[4])
for rep in range(passes + 1):
    ctl = Controller(hard)
    for (t, q, dq), bad in zip(states, data["infeasible"]):
        t0 = time.perf_counter()
        ctl.step(t, q, dq)
        if rep:
            out["hard_infeasible" if bad else "hard_feasible"].append(time.perf_counter() - t0)
print(json.dumps(out))
"""

#: the pentagram drawn in 3.4 s instead of 4: 985 of its 3,401 instants (≥ 25 %) are infeasible
HARD_DURATION = 3.4


def controller_against(rev: str, rounds: int, passes: int) -> None:
    """Median controller step on this tree and on ``rev``, alternating fresh interpreters."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    task = paper_pentagram()
    ref = simulate(task, None, "exact", SimulationOptions(duration=task.duration))
    hard = simulate(paper_pentagram(duration=HARD_DURATION), None, "exact", SimulationOptions(duration=HARD_DURATION))
    tmp = tempfile.mkdtemp(prefix="ndso-bench-")
    subprocess.run(["git", "-C", root, "worktree", "add", "--detach", tmp, rev], check=True, capture_output=True)
    trees = {rev: os.path.join(tmp, "src"), "this tree": os.path.join(root, "src")}
    keys = ("into", "own", "hard_feasible", "hard_infeasible")
    medians: dict[str, dict[str, list[float]]] = {name: {k: [] for k in keys} for name in trees}
    try:
        states, hard_states = os.path.join(tmp, "states.npz"), os.path.join(tmp, "hard.npz")
        np.savez(states, t=ref.t, q=ref.q, dq=ref.dq)
        np.savez(hard_states, t=hard.t, q=hard.q, dq=hard.dq, infeasible=hard.infeasible)
        for r in range(rounds):
            for name in list(trees)[:: 1 if r % 2 == 0 else -1]:  # alternate which tree goes first
                cmd = [sys.executable, "-c", CONTROLLER_CHILD, trees[name], states, str(passes), hard_states,
                       str(HARD_DURATION)]  # fmt: skip
                res = subprocess.run(cmd, capture_output=True, text=True)
                if res.returncode != 0:
                    raise SystemExit(f"controller timing failed on {name}:\n{res.stderr[-2000:]}")
                got = json.loads(res.stdout.strip().splitlines()[-1])
                for k in keys:
                    medians[name][k] += got[k]
                into, own = (1e6 * statistics.median(got[k]) for k in ("into", "own"))
                print(f"  round {r + 1}/{rounds}, {name}: out= {into:.2f} µs, new array {own:.2f} µs", file=sys.stderr)
    finally:
        subprocess.run(["git", "-C", root, "worktree", "remove", "--force", tmp], capture_output=True)
    print(f"| controller step ({len(ref.t)} states of the 4 s pentagram, in order) | {rev} [µs] | this tree [µs] "
          f"| this tree / {rev} |")  # fmt: skip
    print("|---|---|---|---|")
    for k, label in (("into", "step(t, q, dq, out=buf)"), ("own", "step(t, q, dq), a new array")):
        a, b = statistics.median(medians[rev][k]), statistics.median(medians["this tree"][k])
        print(f"| {label} | {1e6 * a:.2f} | {1e6 * b:.2f} | {b / a:.3f} |")
    bad = int(np.sum(hard.infeasible))
    print(f"\n| {HARD_DURATION} s pentagram, {bad} of {len(hard.t)} instants infeasible | {rev} [µs] | this tree [µs] "
          f"| this tree / {rev} |")  # fmt: skip
    print("|---|---|---|---|")
    for k, label in (("hard_feasible", "feasible steps"), ("hard_infeasible", "infeasible steps")):
        for stat, fn in (("median", np.median), ("p99", lambda a: np.percentile(a, 99)), ("max", np.max)):
            a, b = float(fn(medians[rev][k])), float(fn(medians["this tree"][k]))
            print(f"| {label}, {stat} | {1e6 * a:.1f} | {1e6 * b:.1f} | {b / a:.3f} |")
    print(f"\nmedians over {rounds} rounds × {passes} passes per tree; per-pass medians "
          f"this tree {min(medians['this tree']['into']) * 1e6:.2f}–{max(medians['this tree']['into']) * 1e6:.2f} µs, "
          f"{rev} {min(medians[rev]['into']) * 1e6:.2f}–{max(medians[rev]['into']) * 1e6:.2f} µs (out=)")


#: two Pandas (examples/urdf/panda.urdf) facing each other, each tracking a pose (m = 6): a 10 cm
#: circle while its hand turns 0.3 rad and back
TWO_PANDAS = """id: two-pandas-pose
robot:
  urdf: {urdf}
  arms:
    A: {{base: panda_link0, tip: panda_hand_tcp, xyz: [-0.6, 0, 0]}}
    B: {{base: panda_link0, tip: panda_hand_tcp, xyz: [0.6, 0, 0], rpy: [0, 0, pi]}}
  acceleration_limit: 8
initial_state:
  A: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]
  B: [0, -pi/4, 0, -3*pi/4, 0, pi/2, pi/4]
paths:
  A: {{shape: circle, radius: 0.1, duration: 4.0, task: pose,
       orientation: {{waypoints: [[0, 0, 0], [0.3, 0, 0], [0, 0, 0]], times: [0, 2, 4]}}}}
  B: {{shape: circle, radius: 0.1, duration: 4.0, task: pose,
       orientation: {{waypoints: [[0, 0, 0], [0, 0.3, 0], [0, 0, 0]], times: [0, 2, 4]}}}}
simulation: {{duration: 4.0}}
"""


def two_pandas_pose():
    """The experiment of :data:`TWO_PANDAS` (written to a temporary file: the URDF path is absolute)."""
    urdf = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "urdf", "panda.urdf")
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "two_pandas.yaml")
        with open(path, "w") as fh:
            fh.write(TWO_PANDAS.format(urdf=os.path.abspath(urdf)))
        return load_experiment(path)


def controller_pose_rows(repeat: int) -> list[str]:
    """Controller step on two Pandas with pose tasks and on the PA10 pentagram, passes interleaved."""
    exp = two_pandas_pose()
    cases = {"pa10": (paper_pentagram(), None), "panda": (exp.task, exp.settings)}
    states, times, fallbacks = {}, {k: [] for k in cases}, dict.fromkeys(cases, 0)
    for name, (task, settings) in cases.items():
        ref = simulate(task, settings, "exact", SimulationOptions(duration=task.duration))
        assert ref.metrics.infeasible_steps == 0, name
        states[name] = [(float(ref.t[i]), ref.q[i].copy(), ref.dq[i].copy()) for i in range(len(ref.t))]
    buf = np.empty(14)
    for rep in range(repeat + 1):
        for name in list(cases)[:: 1 if rep % 2 == 0 else -1]:  # alternate which goes first
            task, settings = cases[name]
            ctl = Controller(task, settings)
            for t, q, dq in states[name]:
                t0 = time.perf_counter()
                ctl.step(t, q, dq, out=buf)
                if rep:  # the first pass compiles and warms up
                    times[name].append(time.perf_counter() - t0)
            fallbacks[name] += ctl.fallbacks if rep else 0
    pa10, panda = (statistics.median(times[k]) for k in ("pa10", "panda"))
    return [
        row("controller step, PA10 pentagram, m = 3 per arm (out=buf)", times["pa10"], "µs", None,
            f"14 joints, M = 6; {fallbacks['pa10']} fell back to Python"),
        row("controller step, two Pandas (URDF), pose tasks m = 6 per arm (out=buf)", times["panda"], "µs", None,
            f"14 joints, M = 12, 4 s circle while the hands turn; {panda / pa10:.2f}× the PA10 row "
            f"(passes interleaved); {fallbacks['panda']} fell back to Python"),
    ]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--horizon", type=float, default=0.02, help="solve_ivp baseline horizon [s]")
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--against", help="time only the controller step, here and on this git revision")
    ap.add_argument("--rounds", type=int, default=12, help="alternating rounds for --against")
    ap.add_argument("--pose-rows", action="store_true", help="time only the controller on m = 6 against m = 3")
    args = ap.parse_args()
    if args.pose_rows:
        print("\n".join(["| what | median | min | max | ratio to baseline | notes |", "|---|---|---|---|---|---|",
                         *controller_pose_rows(args.repeat)]))  # fmt: skip
        return
    if args.against:
        controller_against(args.against, args.rounds, args.repeat)
        return
    task = paper_pentagram()
    T = task.duration
    rows = ["| what | median | min | max | ratio to baseline | notes |", "|---|---|---|---|---|---|"]

    t_c0 = time.perf_counter()
    for opt in (FAST, EULER_5US):
        simulate(task, None, "lvi-pdnn", SimulationOptions(duration=0.01), **opt)
    compile_s = time.perf_counter() - t_c0

    base_a = baseline_solve_ivp(task, args.horizon) * T / args.horizon
    rows.append(
        row(
            "(a) solve_ivp LSODA, NumPy kinematics, 4 s pentagram",
            [base_a],
            "s",
            None,
            f"measured over {args.horizon} s, scaled ×{T / args.horizon:.0f}",
        )
    )
    fine = simulate(task, None, "lvi-pdnn", **FINE)
    rows.append(row("LVI-PDNN fine reference (Euler 1 µs, kinematics every step)", [fine.wall_time_s], "s", base_a))
    for label, opt in (
        ("LVI-PDNN, Euler 5 µs, kinematics every 20 steps (ndso 0.1's fast path)", EULER_5US),
        ("**LVI-PDNN, BDF2 200 µs on the active set (default)**", FAST),
    ):
        res = {}
        ts = timed(lambda opt=opt, res=res: res.update(r=simulate(task, None, "lvi-pdnn", **opt)), args.repeat)
        err = float(np.max(np.abs(res["r"].q[-1] - fine.q[-1])))
        err_all = float(np.max(np.abs(res["r"].q - fine.q)))
        rows.append(row(label, ts, "s", base_a, f"θ(T) within {err:.1e} rad of the reference, all along {err_all:.1e}"))
    fine_p = simulate(task, None, "lvi-pdnn-perturbed", **FINE, seed=2018)
    rows.append(row("perturbed LVI-PDNN (62) fine reference (Euler 1 µs)", [fine_p.wall_time_s], "s", base_a))
    res = {}
    tp = timed(lambda: res.update(r=simulate(task, None, "lvi-pdnn-perturbed", **FAST, seed=2018)), args.repeat)
    err = float(np.max(np.abs(res["r"].q[-1] - fine_p.q[-1])))
    err_all = float(np.max(np.abs(res["r"].q - fine_p.q)))
    rows.append(
        row(
            "**perturbed LVI-PDNN (62), BDF2 200 µs (default)**",
            tp,
            "s",
            base_a,
            f"θ(T) within {err:.1e} rad of its reference, all along {err_all:.1e}",
        )
    )

    # controller step as in a 1 kHz control loop: the states of a real trajectory, in order
    ref = simulate(task, None, "exact", SimulationOptions(duration=T))
    states = [(float(ref.t[i]), ref.q[i].copy(), ref.dq[i].copy()) for i in range(len(ref.t))]
    ctl_times, own_times, base_times, fallbacks = [], [], [], 0
    buf = np.empty(task.system.n_joints)
    for rep in range(2 * args.repeat + 1):
        ctl = Controller(task)
        into = rep % 2 == 1  # alternate passes: out= (no allocation) and a new array the caller owns
        for t, q, dq in states:
            t0 = time.perf_counter()
            if into:
                ctl.step(t, q, dq, out=buf)
            else:
                ctl.step(t, q, dq)
            if rep:  # the first pass compiles and warms up
                (ctl_times if into else own_times).append(time.perf_counter() - t0)
        fallbacks += ctl.fallbacks if rep else 0
    for t, q, dq in states[::20]:
        t0 = time.perf_counter()
        baseline_step(task, t, q, dq)
        base_times.append(time.perf_counter() - t0)
    bmed = statistics.median(base_times)
    rows.append(row("(b) controller step: NumPy kinematics + qpsolvers/DAQP", base_times, "µs", None))
    rows.append(
        row(
            "controller step: ndso.Controller.step(t, q, dq, out=buf) (compiled dual Newton)",
            ctl_times,
            "µs",
            bmed,
            f"14 joints, {len(states)} steps in order; {fallbacks} fell back to Python (DAQP)",
        )
    )
    rows.append(row("controller step returning a new array (step(t, q, dq))", own_times, "µs", bmed))
    rows += controller_pose_rows(args.repeat)
    # the pentagram in HARD_DURATION s: ≥ 25 % of its instants are infeasible (least violation, compiled)
    hard_task = paper_pentagram(duration=HARD_DURATION)
    hard = simulate(hard_task, None, "exact", SimulationOptions(duration=HARD_DURATION))
    feasible_t, infeasible_t, fallbacks = [], [], 0
    for rep in range(args.repeat + 1):
        ctl = Controller(hard_task)
        for i in range(len(hard.t)):
            q, dq = hard.q[i].copy(), hard.dq[i].copy()
            t0 = time.perf_counter()
            ctl.step(float(hard.t[i]), q, dq, out=buf)
            if rep:
                (infeasible_t if hard.infeasible[i] else feasible_t).append(time.perf_counter() - t0)
        fallbacks += ctl.fallbacks if rep else 0
    p99 = 1e6 * float(np.percentile(infeasible_t, 99))
    rows.append(row(f"controller step, {HARD_DURATION} s pentagram: its {int(hard.infeasible.sum())} infeasible "
                    "instants (least violation, compiled)", infeasible_t, "µs", bmed,
                    f"p99 {p99:.1f} µs; {fallbacks} fell back to Python"))  # fmt: skip
    rows.append(row(f"controller step, {HARD_DURATION} s pentagram: its feasible instants", feasible_t, "µs", bmed))

    tracemalloc.start()
    simulate(task, None, "lvi-pdnn", **FAST)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rows.append(
        row(
            "peak traced memory of a 4 s run recorded at 1 kHz",
            [peak / 2**20],
            "MB",
            None,
            "tracemalloc, above the interpreter baseline",
        )
    )

    if not args.skip_reproduce:
        # whole commands, as a user runs them: once with an empty Numba cache, then again
        with tempfile.TemporaryDirectory() as d:
            src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
            path = os.pathsep.join(p for p in (src, os.environ.get("PYTHONPATH", "")) if p)
            env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(d, "numba-cache"), "PYTHONPATH": path}
            cmd = [sys.executable, "-m", "ndso", "reproduce", "--out", os.path.join(d, "results")]
            for label in ("first run, empty Numba cache (compiles)", "second run, cache warm"):
                t0 = time.perf_counter()
                subprocess.run(cmd, env=env, check=True, capture_output=True)
                rows.append(
                    row(
                        f"`python -m ndso reproduce`, all 8 experiments, {label}", [time.perf_counter() - t0], "s", None
                    )
                )
    rows.append(row("first call in this process (Numba cache already on disk)", [compile_s], "s", None))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
