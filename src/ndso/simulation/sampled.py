"""The sampled-data loop of the simulator, and the feasibility check of recorded instants."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..collision.monitor import Collision, CollisionLoop
from ..disturbance import Disturbances, Measurement
from ..estimation import FilterSettings
from ..exceptions import ConfigError, IntegrationError, ShapeError
from ..robot import MultiArm
from ..robot.kernels import task_kinematics
from ..scheme import QP, SchemeSettings, build_qp, scheme_params
from ..scheme.terms import Reference, qp_terms, qp_terms_buffers, structure
from ..solvers import Solver, is_infeasible
from ..solvers.exact import SUSPECT_RESIDUAL
from ..task import Task
from ..timegrid import check_budget, new_series
from .options import SimulationOptions

__all__ = ["run_sampled", "flag_infeasible", "record_every", "fold_jerk"]

#: progress(fraction_done in [0, 1], simulated time [s])
Progress = Callable[[float, float], None]


def run_sampled(
    task: Task,
    settings: SchemeSettings,
    slv: Solver,
    opt: SimulationOptions,
    T: float,
    progress: Progress | None,
    disturbances: Disturbances | None = None,
    plant: MultiArm | None = None,
    estimator: FilterSettings | None = None,
    collision: Collision | None = None,
) -> dict[str, np.ndarray]:
    """The sampled-data loop: one ``slv.solve`` per control period, θ̈ held over the period.

    The control period is ``opt.control_dt`` (the last one shortened when T is not a whole
    multiple of it); a record is taken every round(record_dt / control_dt) periods and at T.
    With ``disturbances`` the QP is built from the measured state and the command reaches the
    robot as :class:`ndso.disturbance.Measurement` says; with ``plant`` the recorded
    end-effector positions ``r`` are the real robot's f(θ), not the model's. With ``estimator``
    the QP is built from the estimate of a :class:`ndso.estimation.KalmanFilter` fed with the
    measurement and with the command the controller computed ``delay`` periods before the last
    one (what it knows it sent; a dropped command is not known to it). With ``collision``
    (:class:`ndso.collision.monitor.Collision`) each QP gets the barrier rows of the pairs within
    the influence distance at the state it is built at (none when only measuring), and every
    recorded instant the smallest distance over all pairs at the true state; an instant at which
    the solver gave up some row (since the previous record) is recorded as infeasible. The
    record is returned under ``"_collision"`` (a :class:`ndso.collision.monitor.CollisionRecord`).
    """
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    check_budget(T, min(opt.record_dt, opt.control_dt), opt.control_dt)  # before np.arange allocates
    times = _control_instants(T, opt.control_dt)
    n_steps = len(times) - 1
    rec_every = record_every(opt)
    recorded = [k for k in range(n_steps + 1) if k % rec_every == 0 or k == n_steps]
    R, dR, ddR = task.sample_paths(times)
    Qd = task.sample_orientations(times)
    scheme = scheme_params(settings, task.stacked_limits, task.q0)
    W = settings.weight_matrix(n)
    q, dq = task.q0.copy(), task.dq0.copy()
    f, J, Jd = np.empty(m), np.empty((m, n)), np.empty((m, n))
    sp = structure(W, J, sys.starts, sys.rows)
    blocks, task_blocks = sys.blocks
    terms = qp_terms_buffers(n, m)
    d, h, lo, hi = terms
    rec = new_series(len(recorded), n, m)
    loop = Measurement(disturbances, n) if disturbances is not None and disturbances.active else None
    kf = None if estimator is None else estimator.build(n, opt.control_dt)
    delay = 0 if loop is None else loop.d.delay
    # the filter's input: the command computed `delay` periods before the one just applied (zero before t = 0)
    sent = deque([np.zeros(n)] * (delay + 1), maxlen=delay + 1)
    measured = loop is not None or kf is not None
    jerk = task.stacked_limits.jerk if settings.limits else None
    if jerk is not None:  # the box each QP was solved with (jerk-folded), for flag_infeasible
        rec["_jerk_box"] = np.ones(1)
        rec["_jerk_conflicts"] = np.zeros(len(recorded), dtype=np.int64)
        last = np.zeros(n)  # the previous command: the robot rests with θ̈ = 0 before t = 0
    if kf is not None and estimator is not None and estimator.warmup > 0.0:
        if np.any(dq != 0.0):
            raise ConfigError("filter warmup feeds the filter with the robot at rest; the task starts with θ̇(0) ≠ 0")
        rest = None if loop is None else Measurement(loop.d, n, stream=1)  # the run's own noise stays as without
        for _ in range(int(round(estimator.warmup / opt.control_dt))):
            kf.update(*((q, dq) if rest is None else rest.measure(q, dq)), np.zeros(n))
    if measured:  # the state each QP was built at, for flag_infeasible to check that QP
        rec["_q_qp"], rec["_dq_qp"] = np.empty((len(recorded), n)), np.empty((len(recorded), n))
    if plant is not None and (plant.n_joints != n or plant.n_task != m):
        raise ShapeError(f"the plant has {plant.n_joints} joints and {plant.n_task} task rows, the model {n} and {m}")
    guard = None if collision is None else CollisionLoop(collision, len(recorded))
    ri = 0
    report_every = max(1, n_steps // 50)
    warm = None
    dt = opt.control_dt
    for k in range(n_steps + 1):
        qm, dqm = (q, dq) if loop is None else loop.measure(q, dq)
        if kf is not None:
            qm, dqm = kf.update(qm, dqm, sent[0], dt)  # dt: the period that just ended
        task_kinematics(sys.chains, sp, qm, dqm, Qd[k], f, J, Jd)
        crossed = qp_terms(qm, dqm, f, J, Jd, Reference(R[k], dR[k], ddR[k]), scheme, sp, terms)
        if jerk is not None:
            conflicts = fold_jerk(lo, hi, last, jerk * dt)  # dt: the period the last command was held
        labels: tuple[str, ...] = ()
        if guard is None:
            qp = QP(W, d, J, h, lo, hi, int(crossed), blocks, task_blocks)
        else:
            A, b, labels = guard.rows(qm, dqm)
            qp = QP(W, d, J, h, lo, hi, int(crossed), blocks, task_blocks, *((A, b, labels) if labels else ()))
        sol = slv.solve(qp, warm)
        warm = sol.x
        if guard is not None and sol.infeasible:
            guard.given_up_rows(labels, sol.violations)
        if not np.all(np.isfinite(sol.x)):
            raise IntegrationError(f"solver {slv.name} returned a non-finite θ̈ at t = {times[k]:.4f} s")
        if jerk is not None:
            last = np.array(sol.x)
        acc = sol.x if loop is None else loop.apply(sol.x)
        if kf is not None:
            sent.append(np.array(sol.x))
        if ri < len(recorded) and k == recorded[ri]:
            rec["t"][ri] = times[k]
            rec["q"][ri], rec["dq"][ri], rec["ddq"][ri] = q, dq, acc
            rec["rd"][ri], rec["r"][ri] = R[k], (f if plant is None and not measured else _true_position(sys, plant, q))
            rec["lower"][ri], rec["upper"][ri] = lo, hi
            rec["residual"][ri] = np.linalg.norm(J @ sol.x - h)  # the answer to this QP, not the delayed command
            if measured:
                rec["_q_qp"][ri], rec["_dq_qp"][ri] = qm, dqm
            if jerk is not None:
                rec["_jerk_conflicts"][ri] = conflicts
            rec["solver_error"][ri] = sol.kkt
            rec["crossed"][ri] = crossed
            rec["iterations"][ri] = sol.iterations
            rec["infeasible"][ri] = sol.infeasible
            if guard is not None:
                guard.record(ri, times[k], q)
                rec["infeasible"][ri] |= guard.given_up[ri] > 0  # a row given up between records counts too
            ri += 1
        if k == n_steps:
            break
        # whole periods are exactly control_dt (bit-for-bit the grid k·dt); only a last, shorter one differs
        dt = opt.control_dt if times[k + 1] - times[k] > opt.control_dt * (1.0 - 1e-9) else times[k + 1] - times[k]
        q = q + dt * dq + 0.5 * dt * dt * acc
        dq = dq + dt * acc
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / n_steps, times[k + 1])
    if guard is not None:
        rec["_collision"] = guard.result()  # type: ignore[assignment]  # popped by simulate()
    return rec


def record_every(opt: SimulationOptions) -> int:
    """Control periods between two records: round(record_dt / control_dt), at least 1.

    The recorded spacing is this times control_dt (reported as ``record_dt_used`` in the
    result's config), not record_dt itself when record_dt is not a whole multiple of control_dt.
    """
    return max(1, int(round(opt.record_dt / opt.control_dt)))


def fold_jerk(lower: np.ndarray, upper: np.ndarray, last: np.ndarray, step: np.ndarray) -> int:
    """Fold a jerk bound into the box of θ̈ in place; return the joints where it conflicts.

    ``step`` = j·Δt [rad/s²] (N,): how far θ̈ may move from the previous command ``last`` in one
    period. ζ⁻ ← max(ζ⁻, θ̈_prev − jΔt), ζ⁺ ← min(ζ⁺, θ̈_prev + jΔt) where the two intervals
    meet. Where they do not (the angle, velocity or acceleration bounds demand a faster change
    than the jerk bound allows), the box wins: ζ± collapse to the box's end nearest to the
    jerk window (the jerk bound is broken by as little as the box allows there).
    """
    lo_j, hi_j = last - step, last + step
    above, below = lo_j > upper, hi_j < lower
    new_lo = np.where(above, upper, np.where(below, lower, np.maximum(lower, lo_j)))
    new_hi = np.where(above, upper, np.where(below, lower, np.minimum(upper, hi_j)))
    lower[:] = new_lo
    upper[:] = new_hi
    return int(np.count_nonzero(above | below))


def _control_instants(T: float, dt: float) -> np.ndarray:
    """0, dt, 2dt, … and T [s]: the last period shortened when T is not a whole multiple of dt."""
    n_full = int(np.floor(T / dt * (1.0 + 1e-9)))
    times = np.arange(n_full + 1) * dt
    if T - times[-1] > 1e-9 * T:
        times = np.append(times, T)
    return times


def _true_position(model: MultiArm, plant: MultiArm | None, q: np.ndarray) -> np.ndarray:
    """The real end-effector positions [m] at the true state q: the plant's f(q), or the model's."""
    return (model if plant is None else plant).positions(q)


def flag_infeasible(task: Task, settings: SchemeSettings, rec: dict[str, np.ndarray]) -> None:
    """Mark recorded instants whose QP has no feasible point (checked where the residual is large).

    The QP is rebuilt at the state it was built at: the measured one (``_q_qp``, ``_dq_qp``) in a
    disturbed loop, else the recorded one.
    """
    certified = rec.pop("_certified", np.zeros(len(rec["t"]), dtype=bool))
    q_qp, dq_qp = rec.pop("_q_qp", rec["q"]), rec.pop("_dq_qp", rec["dq"])
    jerk_box = "_jerk_box" in rec  # the recorded box is the jerk-folded one the QP was solved with
    rec.pop("_jerk_box", None)
    if not settings.limits:
        return  # the box is ±ϖ: every QP with full-rank J is feasible
    for i in np.flatnonzero(rec["residual"] > SUSPECT_RESIDUAL):
        if not (rec["infeasible"][i] or certified[i]):
            qp = build_qp(task, settings, rec["t"][i], q_qp[i], dq_qp[i])
            if jerk_box:
                qp = replace(qp, lower=rec["lower"][i].copy(), upper=rec["upper"][i].copy())
            rec["infeasible"][i] = is_infeasible(qp)
