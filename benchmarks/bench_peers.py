"""ndso's controller step beside its peers on the same dual-arm task, timed in the same run.

Run:  pip install -e '.[bench]'            # pink (pin-pink) and mink
      python benchmarks/bench_peers.py [--steps 800] [--rounds 5] [--tsid-python PATH]

TSID in its own environment (its 1.7.1 wheels need Pinocchio 3.4 and matching cmeel libraries;
pip's default resolution builds from source or mixes library versions):
      python -m venv tsid-venv
      tsid-venv/bin/pip install --only-binary :all: tsid "pin==3.4.0" "cmeel-urdfdom<5" "cmeel-tinyxml2<11"

The task is the paper's: two PA10s drawing the 4 s pentagram (:func:`ndso.tasks.paper_pentagram`),
at the states of the exact solver's run, in order. Every peer gets the same robot (a URDF written
from ndso's DH tables), the same states and the same references r_d, ṙ_d, r̈_d. One "step" is all a
1 kHz loop would do with the state: kinematics, the problem, its solution.

- ndso: ``Controller.step(t, q, dq, out=buf)`` — the scheme's QP (56)–(58) at the acceleration
  level, solved exactly, compiled.
- TSID (``tsid``): the same QP at the acceleration level — the two tip positions as equality
  tasks (level 0, gains ρ_p, ρ_v), the repetitive criterion as a joint-posture cost (gains αβ,
  α + β), the box ζ± of the scheme as joint acceleration bounds, eiquadprog. Its θ̈ is compared
  with ndso's. TSID's wheels pin Pinocchio 3 and an older NumPy, so it runs in its own
  interpreter (``--tsid-python``, e.g. a venv with ``pip install tsid``); skipped without one.
- pink (``pin-pink``, Pinocchio) and mink (MuJoCo): differential IK at the velocity level — the
  two tip positions and a posture as least-squares costs, joint angle and velocity limits, DAQP
  through qpsolvers. Not the same problem: no acceleration bounds, soft tasks, θ̇ out.

Prints a Markdown table of the medians per step and their ratio to ndso's step measured in the
same rounds (the peers and ndso alternate, round by round). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from ndso import Controller, SchemeSettings, SimulationOptions, simulate  # noqa: E402
from ndso.scheme import build_qp  # noqa: E402
from ndso.tasks import paper_pentagram  # noqa: E402


# ---------------------------------------------------------------- the robot as a URDF
def _origin(T: np.ndarray) -> str:
    R = T[:3, :3]
    p, r, y = np.arcsin(-np.clip(R[2, 0], -1, 1)), np.arctan2(R[2, 1], R[2, 2]), np.arctan2(R[1, 0], R[0, 0])
    x = [float(v) for v in T[:3, 3]]
    return f'<origin xyz="{x[0]!r} {x[1]!r} {x[2]!r}" rpy="{float(r)!r} {float(p)!r} {float(y)!r}"/>'


def _rz(t: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    return T


def _dh_tail(a: float, alpha: float, d: float) -> np.ndarray:
    """Trans_z(d) Trans_x(a) Rot_x(alpha): the fixed part of a DH transform."""
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, np.cos(alpha), -np.sin(alpha)], [0, np.sin(alpha), np.cos(alpha)]]
    T[:3, 3] = [a, 0, d]
    return T


def dual_arm_urdf(task, mujoco: bool = False) -> str:
    """The task's arms in one URDF: links ``{arm}_l{i}``, revolute joints ``{arm}_j{i}``, tips ``{arm}_ee``.

    Joint limits are the task's angle and velocity limits. ``mujoco``: keep the fixed tip links as
    bodies (MuJoCo fuses them away by default).
    """
    inertial = (
        '<inertial><mass value="1"/><origin xyz="0 0 0"/>'
        '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'
    )
    parts = ['<robot name="ndso_dual_arm">', '<link name="world"/>']
    if mujoco:
        parts.append('<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>')
    for k, chain in enumerate(task.system.arms):
        dh, name, lim = chain.dh, chain.name, task.limits[k]
        parts.append(f'<link name="{name}_l0">{inertial}</link>')
        parts.append(f'<joint name="{name}_base" type="fixed"><parent link="world"/><child link="{name}_l0"/>'
                     f"{_origin(chain.transform_base_to_world)}</joint>")  # fmt: skip
        prev = np.eye(4)
        for i in range(dh.n_joints):
            parts.append(f'<link name="{name}_l{i + 1}">{inertial}</link>')
            parts.append(
                f'<joint name="{name}_j{i}" type="revolute"><parent link="{name}_l{i}"/>'
                f'<child link="{name}_l{i + 1}"/>{_origin(prev @ _rz(dh.offset[i]))}<axis xyz="0 0 1"/>'
                f'<limit lower="{float(lim.angle_lower[i])!r}" upper="{float(lim.angle_upper[i])!r}" effort="100" '
                f'velocity="{float(min(-lim.velocity_lower[i], lim.velocity_upper[i]))!r}"/></joint>'
            )
            prev = _dh_tail(dh.a[i], dh.alpha[i], dh.d[i])
        parts.append(f'<link name="{name}_ee"/>')
        parts.append(f'<joint name="{name}_tool" type="fixed"><parent link="{name}_l{dh.n_joints}"/>'
                     f'<child link="{name}_ee"/>{_origin(prev)}</joint>')  # fmt: skip
    parts.append("</robot>")
    return "".join(parts)


# ---------------------------------------------------------------- the peers
def pink_stepper(task, urdf: str, settings: SchemeSettings, dt: float):
    """pink's differential IK step at (t, q): returns a callable (i, t, q, dq, r_d) → θ̇."""
    import pinocchio as pin
    from pink import Configuration, solve_ik
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, PostureTask

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    names = [a.name for a in task.system.arms]
    tips = [FrameTask(f"{n}_ee", position_cost=1.0, orientation_cost=0.0) for n in names]
    posture = PostureTask(cost=1e-3)
    posture.set_target(task.q0)
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    config = Configuration(model, data, task.q0)
    targets = [pin.SE3.Identity() for _ in names]
    tip_now = np.concatenate([config.get_transform_frame_to_world(f"{n}_ee").translation for n in names])
    if not np.allclose(tip_now, task.system.positions(task.q0), atol=1e-9):  # the URDF is the task's robot
        raise SystemExit(f"the URDF's tips {tip_now} differ from ndso's {task.system.positions(task.q0)}")

    def step(t, q, dq, rd):
        config.update(q)
        for k, tip in enumerate(tips):
            targets[k].translation = rd[3 * k : 3 * k + 3]
            tip.set_target(targets[k])
        return solve_ik(config, [*tips, posture], dt, solver="daqp", limits=limits, safety_break=False)

    return step, f"pink {importlib.metadata.version('pin-pink')} (Pinocchio {pin.__version__})"


def mink_stepper(task, urdf: str, settings: SchemeSettings, dt: float):
    """mink's differential IK step (MuJoCo kinematics): returns a callable like :func:`pink_stepper`'s."""
    import mink
    import mujoco

    model = mujoco.MjModel.from_xml_string(dual_arm_urdf(task, mujoco=True))
    names = [a.name for a in task.system.arms]
    tips = [mink.FrameTask(f"{n}_ee", "body", position_cost=1.0, orientation_cost=0.0) for n in names]
    posture = mink.PostureTask(model, cost=1e-3)
    config = mink.Configuration(model)
    config.update(task.q0)
    posture.set_target_from_configuration(config)
    tip_now = np.concatenate([config.get_transform_frame_to_world(f"{n}_ee", "body").translation() for n in names])
    if not np.allclose(tip_now, task.system.positions(task.q0), atol=1e-9):
        raise SystemExit(f"MuJoCo's tips {tip_now} differ from ndso's {task.system.positions(task.q0)}")
    vmax = {f"{a.name}_j{i}": float(task.limits[k].velocity_upper[i])
            for k, a in enumerate(task.system.arms) for i in range(a.n_joints)}  # fmt: skip
    limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, vmax)]
    rot = mink.SO3.identity()

    def step(t, q, dq, rd):
        config.update(q)
        for k, tip in enumerate(tips):
            tip.set_target(mink.SE3.from_rotation_and_translation(rot, rd[3 * k : 3 * k + 3]))
        return mink.solve_ik(config, [*tips, posture], dt, solver="daqp", limits=limits)

    return step, f"mink {importlib.metadata.version('mink')} (MuJoCo {mujoco.__version__})"


#: TSID in its own interpreter (argv: urdf, data.npz, rounds, settings json): one JSON line per round
TSID_CHILD = r"""
import json, sys, time
import numpy as np
import pinocchio as pin
import tsid
if not hasattr(tsid, "RobotWrapper"):  # the tsid 1.7.1 wheel puts its extension beside its package
    import tsid.tsid_pywrap as tsid
urdf, data, rounds, s = sys.argv[1], np.load(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4])
robot = tsid.RobotWrapper(urdf, [], False)
n = robot.nv
form = tsid.InverseDynamicsFormulationAccForce("ndso", robot, False)
q0 = data["q0"]
form.computeProblemData(0.0, q0, np.zeros(n))
tips, samples = [], []
for name in s["arms"]:
    task = tsid.TaskSE3Equality(f"{name}_tip", robot, f"{name}_ee")
    task.setKp(s["rho_p"] * np.ones(6))
    task.setKd(s["rho_v"] * np.ones(6))
    task.setMask(np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]))
    task.useLocalFrame(False)
    form.addMotionTask(task, 1.0, 0, 0.0)  # level 0: an equality, as C θ̈ = h
    tips.append(task)
    samples.append(tsid.TrajectorySample(12, 6))
posture = tsid.TaskJointPosture("posture", robot)
posture.setKp(s["alpha"] * s["beta"] * np.ones(n))
posture.setKd((s["alpha"] + s["beta"]) * np.ones(n))
form.addMotionTask(posture, 1.0, 1, 0.0)  # level 1: ‖θ̈ + d‖², the scheme's objective with W = I
ref = tsid.TrajectorySample(n)
ref.value(q0)
ref.derivative(np.zeros(n))
ref.second_derivative(np.zeros(n))
posture.setReference(ref)
bounds = tsid.TaskJointBounds("box", robot, 1e-3)
form.addMotionTask(bounds, 1.0, 0, 0.0)
solver = tsid.SolverHQuadProgFast("qp")
solver.resize(form.nVar, form.nEq, form.nIn)
T, Q, DQ, RD, DRD, DDRD, LO, HI = (data[k] for k in ("t", "q", "dq", "rd", "drd", "ddrd", "lo", "hi"))
eye = np.eye(3)
for r in range(rounds + 1):
    times, acc = [], []
    for i in range(len(T)):
        t0 = time.perf_counter()
        for k, task in enumerate(tips):
            sm = samples[k]
            sm.value(np.concatenate([RD[i, 3 * k: 3 * k + 3], eye.ravel()]))
            sm.derivative(np.concatenate([DRD[i, 3 * k: 3 * k + 3], np.zeros(3)]))
            sm.second_derivative(np.concatenate([DDRD[i, 3 * k: 3 * k + 3], np.zeros(3)]))
            task.setReference(sm)
        bounds.setAccelerationBounds(LO[i], HI[i])
        hqp = form.computeProblemData(float(T[i]), Q[i], DQ[i])
        sol = solver.solve(hqp)
        dv = form.getAccelerations(sol)
        times.append(time.perf_counter() - t0)
        acc.append(dv.copy())
    if r:
        print(json.dumps({"median": float(np.median(times)), "acc": np.array(acc).tolist() if r == 1 else None}))
    sys.stdout.flush()
from importlib.metadata import version
print(json.dumps({"version": version("tsid"), "pin": pin.__version__}))
"""


def time_steps(step, states, refs) -> float:
    """Median wall time [s] of ``step`` over the states, in order."""
    times = []
    for (t, q, dq), rd in zip(states, refs, strict=True):
        t0 = time.perf_counter()
        step(t, q, dq, rd)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=800, help="states of the pentagram run, every 4 ms")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--tsid-python", help="an interpreter with tsid installed (TSID is skipped without one)")
    args = ap.parse_args()
    task, settings = paper_pentagram(), SchemeSettings()
    ref = simulate(task, None, "exact", SimulationOptions(duration=task.duration))
    idx = np.linspace(0, len(ref.t) - 1, min(args.steps, len(ref.t))).astype(int)
    states = [(float(ref.t[i]), ref.q[i].copy(), ref.dq[i].copy()) for i in idx]
    rd, drd, ddrd = task.sample_paths(ref.t[idx])
    refs = list(rd)
    dt = 1e-3
    urdf = dual_arm_urdf(task)

    ctl = Controller(task)
    buf = np.empty(task.system.n_joints)
    ndso_acc = np.array([ctl.step(t, q, dq).copy() for t, q, dq in states])
    ctl = Controller(task)

    def ndso_step(t, q, dq, rd):
        return ctl.step(t, q, dq, out=buf)

    peers: dict[str, object] = {}
    notes: dict[str, str] = {}
    for name, make in (("pink", pink_stepper), ("mink", mink_stepper)):
        try:
            peers[name], notes[name] = make(task, urdf, settings, dt)
            peers[name](*states[0], refs[0])  # type: ignore[operator]
        except ImportError as exc:
            print(f"{name}: not installed ({exc}); pip install -e '.[bench]'", file=sys.stderr)
            peers.pop(name, None)
    medians: dict[str, list[float]] = {"ndso": [], **{k: [] for k in peers}}
    tsid_med: list[float] = []
    tsid_note, tsid_err = "", float("nan")
    tmp = tempfile.mkdtemp(prefix="ndso-peers-")
    if args.tsid_python:
        path = os.path.join(tmp, "dual_arm.urdf")
        with open(path, "w") as fh:
            fh.write(urdf)
        boxes = [build_qp(task, settings, ref.t[i], ref.q[i], ref.dq[i]) for i in idx]
        data = os.path.join(tmp, "data.npz")
        np.savez(data, t=ref.t[idx], q=ref.q[idx], dq=ref.dq[idx], rd=rd, drd=drd, ddrd=ddrd, q0=task.q0,
                 lo=np.array([b.lower for b in boxes]), hi=np.array([b.upper for b in boxes]))  # fmt: skip
        rho_p, rho_v = settings.effective_rho
        sj = json.dumps({"arms": [a.name for a in task.system.arms], "rho_p": rho_p, "rho_v": rho_v,
                         "alpha": settings.alpha, "beta": settings.beta})  # fmt: skip
    for r in range(args.rounds):
        medians["ndso"].append(time_steps(ndso_step, states, refs))
        for name, step in peers.items():
            medians[name].append(time_steps(step, states, refs))
            medians["ndso"].append(time_steps(ndso_step, states, refs))
        if args.tsid_python:
            out = subprocess.run([args.tsid_python, "-c", TSID_CHILD, path, data, "1", sj], capture_output=True,
                                 text=True)  # fmt: skip
            if out.returncode != 0:
                raise SystemExit(f"TSID failed:\n{out.stderr[-2000:]}")
            lines = [json.loads(x) for x in out.stdout.strip().splitlines()]
            tsid_med.append(lines[0]["median"])
            tsid_note = f"TSID {lines[-1]['version']} (Pinocchio {lines[-1]['pin']})"
            tsid_err = float(np.max(np.abs(np.array(lines[0]["acc"]) - ndso_acc)))
            medians["ndso"].append(time_steps(ndso_step, states, refs))
        print(f"  round {r + 1}/{args.rounds}: " + ", ".join(f"{k} {1e6 * v[-1]:.1f} µs" for k, v in medians.items())
              + (f", TSID {1e6 * tsid_med[-1]:.1f} µs" if tsid_med else ""), file=sys.stderr)  # fmt: skip
    base = statistics.median(medians["ndso"])
    print(f"| one step, 2 × PA10 (14 joints), {len(states)} states of the 4 s pentagram | level | median [µs] "
          "| × ndso | notes |")  # fmt: skip
    print("|---|---|---|---|---|")
    print(f"| **ndso** `Controller.step(t, q, dq, out=buf)` | acceleration | {1e6 * base:.1f} | 1 | "
          f"exact QP (56)–(58), compiled; ndso {importlib.metadata.version('ndso')} |")
    if tsid_med:
        m = statistics.median(tsid_med)
        print(f"| TSID, the same QP (`computeProblemData` + eiquadprog) | acceleration | {1e6 * m:.1f} | "
              f"{m / base:.1f} | {tsid_note}; its θ̈ within {tsid_err:.1e} rad/s² of ndso's |")
    for name in peers:
        m = statistics.median(medians[name])
        print(f"| {name} `solve_ik` (+ `update(q)`) | velocity | {1e6 * m:.1f} | {m / base:.1f} | {notes[name]}; "
              "tips and posture as costs, angle and velocity limits, DAQP |")
    print(f"\nmedians over {args.rounds} rounds; ndso timed between the peers in every round "
          f"(its per-round medians {1e6 * min(medians['ndso']):.1f}–{1e6 * max(medians['ndso']):.1f} µs)")


if __name__ == "__main__":
    main()
