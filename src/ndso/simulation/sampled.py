"""The sampled-data loop of the simulator, and the feasibility check of recorded instants."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..exceptions import IntegrationError
from ..robot.kernels import multi_kinematics
from ..scheme import QP, SchemeSettings, build_qp, scheme_params
from ..scheme.terms import QPTerms, Reference, qp_terms, structure
from ..solvers import Solver, is_infeasible
from ..task import Task
from ..timegrid import new_series, time_grid
from .options import SimulationOptions

__all__ = ["run_sampled", "flag_infeasible"]

#: progress(fraction_done in [0, 1], simulated time [s])
Progress = Callable[[float, float], None]


def run_sampled(
    task: Task, settings: SchemeSettings, slv: Solver, opt: SimulationOptions, T: float, progress: Progress | None
) -> dict[str, np.ndarray]:
    """The sampled-data loop: one ``slv.solve`` per control period, θ̈ held over the period."""
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    dt = opt.control_dt
    n_steps, rec_every, n_rec = time_grid(T, dt, "control_dt", opt.record_dt)
    R, dR, ddR = task.sample_paths(np.arange(n_steps + 1) * dt)
    scheme = scheme_params(settings, task.stacked_limits, task.q0)
    W = settings.weight_matrix(n)
    q, dq = task.q0.copy(), task.dq0.copy()
    f, J, Jd = np.empty(m), np.empty((m, n)), np.empty((m, n))
    sp = structure(W, J, sys.starts)
    blocks = tuple(sys.starts.tolist())
    terms = QPTerms(np.empty(n), np.empty(m), np.empty(n), np.empty(n))
    d, h, lo, hi = terms
    rec = new_series(n_rec, n, m)
    ri = 0
    report_every = max(1, n_steps // 50)
    warm = None
    for k in range(n_steps + 1):
        multi_kinematics(sys.chains, q, dq, f, J, Jd)
        crossed = qp_terms(q, dq, f, J, Jd, Reference(R[k], dR[k], ddR[k]), scheme, sp, terms)
        sol = slv.solve(QP(W, d, J, h, lo, hi, int(crossed), blocks), warm)
        acc = sol.x
        warm = acc
        if not np.all(np.isfinite(acc)):
            raise IntegrationError(f"solver {slv.name} returned a non-finite θ̈ at t = {k * dt:.4f} s")
        if k % rec_every == 0:
            rec["t"][ri] = k * dt
            rec["q"][ri], rec["dq"][ri], rec["ddq"][ri] = q, dq, acc
            rec["rd"][ri], rec["r"][ri] = R[k], f
            rec["lower"][ri], rec["upper"][ri] = lo, hi
            rec["residual"][ri] = np.linalg.norm(J @ acc - h)
            rec["solver_error"][ri] = sol.kkt
            rec["crossed"][ri] = crossed
            rec["iterations"][ri] = sol.iterations
            rec["infeasible"][ri] = sol.infeasible
            ri += 1
        if k == n_steps:
            break
        q = q + dt * dq + 0.5 * dt * dt * acc
        dq = dq + dt * acc
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / n_steps, (k + 1) * dt)
    return rec


#: Task residual ‖Cx − h‖ [m/s²] above which a recorded instant is checked for feasibility.
_SUSPECT_RESIDUAL = 1e-6


def flag_infeasible(task: Task, settings: SchemeSettings, rec: dict[str, np.ndarray]) -> None:
    """Mark recorded instants whose QP has no feasible point (checked where the residual is large)."""
    certified = rec.pop("_certified", np.zeros(len(rec["t"]), dtype=bool))
    if not settings.limits:
        return  # the box is ±ϖ: every QP with full-rank J is feasible
    for i in np.flatnonzero(rec["residual"] > _SUSPECT_RESIDUAL):
        if not (rec["infeasible"][i] or certified[i]):
            qp = build_qp(task, settings, rec["t"][i], rec["q"][i], rec["dq"][i])
            rec["infeasible"][i] = is_infeasible(qp)
