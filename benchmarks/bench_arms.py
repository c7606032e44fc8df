"""How the default simulation's cost grows with the number of arms (and joints per arm).

Run:  python benchmarks/bench_arms.py [--repeat 3] [--against REV]
      python benchmarks/bench_arms.py --joints 30 50 100 [--repeat 3] [--against REV]
      python benchmarks/bench_arms.py --pose [--repeat 5]

K PA10 arms stand on a grid, each drawing a 2 cm circle in 1 s (BDF2 at 200 µs, the
default). Prints the median wall time per K and its ratio to K = 2 ("linear" would be K / 2).

``--joints N...``: two arms of N revolute joints each instead (a 1.2 m spatial "snake": equal
links, twists alternating ±90°, every fourth joint bent at the start), the same circle;
prints the medians per N and their ratio to the first N.
With ``--against REV`` the same runs are timed, interleaved, on the source tree of git
revision REV (checked out into a temporary worktree): the before/after of a change measured in
one session. Not part of the test suite: medians and ratios only.

``--pose``: the default simulation of two 7-DOF URDF arms (Pandas from
examples/urdf/panda.urdf) with pose tasks (m = 6 each: a 2 cm circle in 1 s, orientation held)
beside the m = 3 row of two PA10s, runs interleaved; prints the medians and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: the measurement, run in a fresh interpreter against one source tree (argv: src, K, repeat,
#: joints: "pa10" for PA10 arms, or N for arms of N joints)
CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from ndso.paths import circle
from ndso.robot import DHTable, MultiArm, SerialChain, pa10_chain, paper_limits, transform_from_xyz_rpy
from ndso.limits import JointLimits
from ndso.task import Task
try:
    from ndso.simulation import simulate, SimulationOptions
except ImportError:  # ndso before the layout by stage
    from ndso.simulate import simulate, SimulationOptions
K, repeat, joints = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
side = int(np.ceil(np.sqrt(K)))
bases = [transform_from_xyz_rpy([2.5 * (k % side), 2.5 * (k // side), 0.315]) for k in range(K)]
if joints == "pa10":
    arms = MultiArm([pa10_chain(f"A{k}", bases[k]) for k in range(K)])
    q0 = np.tile([0, -np.pi / 4, 0, np.pi / 2, 0, -np.pi / 6, 0], K)
    lim = paper_limits("table1")["L"]
else:
    N = int(joints)
    dh = DHTable.from_rows([[1.2 / N, np.pi / 2 * (-1) ** i, 0.0, 0.0] for i in range(N)])
    arms = MultiArm([SerialChain(dh, bases[k], f"A{k}") for k in range(K)])
    q0 = np.tile(np.where(np.arange(N) % 4 == 1, 4.2 / N, 0.0), K)
    lim = JointLimits(*(np.full(N, v) for v in (-3.0, 3.0, -2.0, 2.0, -20.0, 20.0)))
start = arms.positions(q0)
paths = [circle(start[3 * k: 3 * k + 3], radius=0.02, duration=1.0) for k in range(K)]
task = Task(arms, paths, [lim] * K, q0)
simulate(task, options=SimulationOptions(duration=0.01))  # compile
times = []
for _ in range(repeat):
    t0 = time.perf_counter()
    res = simulate(task)
    times.append(time.perf_counter() - t0)
m = res.metrics  # a dict in older trees
errors = m["max_position_error_m"] if isinstance(m, dict) else m.max_position_error_m
print(json.dumps({"times": times, "drift": float(np.abs(res.q[-1] - res.q[0]).max()), "error": max(errors.values())}))
"""


#: two arms, one run kind per process (argv: src, kind "pa10-m3" | "panda-m6", repeat, examples dir)
CHILD_POSE = r"""
import json, os, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from ndso.paths import circle
from ndso.robot import MultiArm, pa10_chain, paper_limits, transform_from_xyz_rpy
from ndso.robot.urdf import UrdfArm, urdf_arms
from ndso.limits import JointLimits
from ndso.simulation import simulate, SimulationOptions
from ndso.task import Task
kind, repeat = sys.argv[2], int(sys.argv[3])
if kind == "pa10-m3":
    arms = MultiArm([pa10_chain(f"A{k}", transform_from_xyz_rpy([2.5 * k, 0, 0.315])) for k in range(2)])
    q0 = np.tile([0, -np.pi / 4, 0, np.pi / 2, 0, -np.pi / 6, 0], 2)
    lims = [paper_limits("table1")["L"]] * 2
else:
    path = os.path.join(sys.argv[4], "urdf", "panda.urdf")
    specs = [UrdfArm(f"A{k}", "panda_link0", "panda_hand_tcp", xyz=(2.5 * k, 0, 0)) for k in range(2)]
    base, ulim = urdf_arms(path, specs)
    arms = MultiArm(base.arms, ["pose", "pose"])
    q0 = np.tile([0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4], 2)
    lims = []
    for k in range(2):
        d = {f: np.asarray(v, float) for f, v in ulim[f"A{k}"].items()}
        d["acceleration_lower"], d["acceleration_upper"] = np.full(7, -10.0), np.full(7, 10.0)
        lims.append(JointLimits.from_dict(d, name=f"A{k}"))
start = arms.positions(q0)
paths = [circle(start[3 * k: 3 * k + 3], radius=0.02, duration=1.0) for k in range(2)]
task = Task(arms, paths, lims, q0)
simulate(task, options=SimulationOptions(duration=0.01))  # compile
times = []
for _ in range(repeat):
    t0 = time.perf_counter()
    res = simulate(task)
    times.append(time.perf_counter() - t0)
m = res.metrics
print(json.dumps({"times": times, "error": m.max_error_m,
                  "rot": max((m.max_orientation_error_rad or {"": 0.0}).values())}))
"""


def measure_pose(kind: str, repeat: int) -> dict:
    src = os.path.join(ROOT, "src")
    out = subprocess.run([sys.executable, "-c", CHILD_POSE, src, kind, str(repeat), os.path.join(ROOT, "examples")],
                         capture_output=True, text=True)  # fmt: skip
    if out.returncode != 0:
        raise SystemExit(f"measurement failed for {kind}:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def pose_rows(repeat: int) -> None:
    """Two PA10s (m = 3) beside two URDF Pandas (m = 6), interleaved one run per process."""
    kinds = ("pa10-m3", "panda-m6")
    times: dict[str, list[float]] = {k: [] for k in kinds}
    last: dict[str, dict] = {}
    for _ in range(repeat):
        for k in kinds:
            last[k] = measure_pose(k, 1)
            times[k] += last[k]["times"]
    med = {k: statistics.median(v) for k, v in times.items()}
    print("| default simulation, 1 s | median [s] | × PA10 m = 3 | max error [m] | max orientation error [rad] |")
    print("|---|---|---|---|---|")
    for k, label in zip(kinds, ("2 PA10, m = 3 (DH)", "2 Panda, m = 6 (URDF)"), strict=True):
        e, rot = last[k]["error"], last[k]["rot"]
        print(f"| {label} | {med[k]:.3f} | {med[k] / med[kinds[0]]:.2f}× | {e:.1e} | {rot:.1e} |")


def measure(src: str, K: int, repeat: int, joints: str = "pa10") -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, src, str(K), str(repeat), joints], capture_output=True,
                         text=True)  # fmt: skip
    if out.returncode != 0:
        raise SystemExit(f"measurement failed for K = {K}, joints {joints} on {src}:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--arms", type=int, nargs="+", default=[2, 8, 32, 64])
    ap.add_argument("--joints", type=int, nargs="+", help="two arms of N joints each, for each N given")
    ap.add_argument("--against", help="a git revision to time beside the working tree")
    ap.add_argument("--pose", action="store_true", help="two URDF arms with m = 6 beside two PA10s with m = 3")
    args = ap.parse_args()
    if args.pose:
        pose_rows(args.repeat)
        return
    trees = {"this tree": os.path.join(ROOT, "src")}
    tmp = None
    if args.against:
        tmp = tempfile.mkdtemp(prefix="ndso-bench-")
        subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", tmp, args.against], check=True,
                       capture_output=True)  # fmt: skip
        trees = {args.against: os.path.join(tmp, "src"), **trees}
    try:
        # (arms, joints per arm) of each case, and the label of its row
        cases = [(2, str(N)) for N in args.joints] if args.joints else [(K, "pa10") for K in args.arms]
        label = "joints per arm (2 arms)" if args.joints else "arms"
        size = [int(j) if args.joints else K for K, j in cases]
        medians: dict[str, list[float]] = {name: [] for name in trees}
        for (K, joints), x in zip(cases, size, strict=True):
            for name, src in trees.items():
                r = measure(src, K, args.repeat, joints)
                medians[name].append(statistics.median(r["times"]))
                print(f"  {label} {x:3d}, {name}: median {medians[name][-1]:.3f} s (max drift {r['drift']:.1e} rad, "
                      f"max error {r['error']:.1e} m)", file=sys.stderr, flush=True)  # fmt: skip
        print(f"| {label} | " + " | ".join(f"{n} [s] | × {size[0]}" for n in trees) + " | linear would be |")
        print("|---|" + "---|---|" * len(trees) + "---|")
        for i, x in enumerate(size):
            cells = " | ".join(f"{medians[n][i]:.3f} | {medians[n][i] / medians[n][0]:.1f}×" for n in trees)
            print(f"| {x} | {cells} | {x / size[0]:.1f}× |")
    finally:
        if tmp:
            subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", tmp], capture_output=True)


if __name__ == "__main__":
    main()
