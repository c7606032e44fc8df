"""The feasibility of a network run's recorded instants, decided in compiled code.

After a run of the continuous-time networks, :func:`ndso.simulation.sampled.flag_infeasible`
rebuilds the QP (56)–(58) of every recorded instant whose task residual ‖Cθ̈ − h‖ exceeds
10⁻⁶ m/s² (and that the run did not already flag or certify), and calls it infeasible when no
θ̈ in the box reaches Cθ̈ = h: ‖C x* − h‖₂ > 10⁻⁹ (1 + ‖h‖₂) with x* the box point closest to
the task (bounded least squares). That check runs in Python, one SciPy ``lsq_linear`` per
instant. :func:`decide_instants` makes the same decision for those instants in one compiled
call: the same QP (the same kinematics and QP-term kernels as :func:`ndso.scheme.build_qp`,
the path sampled at the same instants), x* from the compiled least-violation solve
(:func:`ndso.solvers.lexicographic.least_violation_blocks`, whose stage 1 is that bounded least
squares problem, so ‖C x* − h‖ is the same minimum), and the same threshold. It writes its
answers into the series the way the run itself would: ``infeasible`` where no point reaches
the task, ``_certified`` (feasible) where one does; ``flag_infeasible`` then has nothing left
to check. An instant the compiled solve cannot settle (its iteration cap) is left to
``flag_infeasible``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..robot.kernels import task_kinematics
from ..scheme import SchemeSettings, scheme_params
from ..scheme.terms import Reference, SchemeParams, Sparsity, qp_terms, qp_terms_buffers, structure
from ..solvers.exact import INFEASIBLE_TOL, SUSPECT_RESIDUAL
from ..solvers.lexicographic import least_violation_blocks
from ..task import Task

__all__ = ["Instants", "feasibility_flags", "recorded_instants", "decide_instants", "SUSPECT_RESIDUAL", "MAX_ITER"]

#: active-set iterations per stage of the compiled least-violation solve before it gives up
MAX_ITER = 100


class Instants(NamedTuple):
    """The recorded instants to decide: q, dq (k, N); the path sample R, dR, ddR (k, M); Q (k, K, 4) R_d."""

    q: np.ndarray
    dq: np.ndarray
    R: np.ndarray
    dR: np.ndarray
    ddR: np.ndarray
    Q: np.ndarray


@njit(cache=True)
def feasibility_flags(chains, sp, scheme, w, blocks, inst, tol, max_iter, out):
    """out[i] = 1 if instant i's QP has no point of the box on Cx = h, 0 if it has, −1 if undecided.

    ``chains``: the system's kinematic chains; ``sp``: :class:`ndso.scheme.terms.Sparsity`, whose
    task-row fields the kinematics read (so they take the build the integrator's steps compiled);
    ``scheme``: :class:`ndso.scheme.terms.SchemeParams`; ``w`` (N,): the positive diagonal of W;
    ``blocks`` = (starts, tstarts): the first joint and the first task row of each block of C, and
    the totals; ``inst``: :class:`Instants`; infeasible means ‖C x* − h‖₂ > ``tol`` (1 + ‖h‖₂).
    """
    starts, tstarts = blocks
    k_all = inst.q.shape[0]
    n = inst.q.shape[1]
    m = inst.R.shape[1]
    f = np.empty(m)
    J = np.empty((m, n))
    Jd = np.empty((m, n))
    terms = qp_terms_buffers(n, m)
    x = np.empty(n)
    eta = np.empty(m)
    for i in range(k_all):
        q = inst.q[i]
        dq = inst.dq[i]
        task_kinematics(chains, sp, q, dq, inst.Q[i], f, J, Jd)
        qp_terms(q, dq, f, J, Jd, Reference(inst.R[i], inst.dR[i], inst.ddR[i]), scheme, sp, terms)
        for j in range(n):
            x[j] = 0.0
        if least_violation_blocks(w, terms.d, J, terms.h, terms.lower, terms.upper, starts, tstarts, x, eta,
                                  max_iter) < 0:  # fmt: skip
            out[i] = -1
            continue
        res = 0.0
        hn = 0.0
        for r in range(m):
            s = -terms.h[r]
            for j in range(n):
                s += J[r, j] * x[j]
            res += s * s
            hn += terms.h[r] * terms.h[r]
        out[i] = 1 if np.sqrt(res) > tol * (1.0 + np.sqrt(hn)) else 0


def recorded_instants(task: Task, settings: SchemeSettings, series: dict[str, np.ndarray],
                      idx: np.ndarray) -> tuple[Instants, Sparsity, SchemeParams]:  # fmt: skip
    """What rebuilds the QPs of the recorded instants ``idx`` of ``series`` (at their recorded states).

    The :class:`Instants` (states, path samples and desired orientations at those times), and
    the :class:`ndso.scheme.terms.Sparsity` and :class:`ndso.scheme.terms.SchemeParams` that
    :func:`ndso.robot.kernels.task_kinematics` and :func:`ndso.scheme.terms.qp_terms` take.
    """
    sys = task.system
    ts = series["t"][idx]
    R, dR, ddR = task.sample_paths(ts)
    inst = Instants(np.ascontiguousarray(series["q"][idx]), np.ascontiguousarray(series["dq"][idx]), R, dR, ddR,
                    np.ascontiguousarray(task.sample_orientations(ts)))  # fmt: skip
    W = settings.weight_matrix(sys.n_joints)
    sp = structure(W, np.zeros((sys.n_task, sys.n_joints)), sys.starts, sys.rows)
    return inst, sp, scheme_params(settings, task.stacked_limits, task.q0)


def decide_instants(task: Task, settings: SchemeSettings, series: dict[str, np.ndarray]) -> int:
    """Decide in compiled code the recorded instants ``flag_infeasible`` would check; return how many.

    ``series``: the recorded series of a network run (:func:`ndso.network.integrate.integrate_network`),
    updated in place (``infeasible``, ``_certified``). Nothing is decided (0) where
    ``flag_infeasible`` checks other QPs than the recorded state's (a jerk-folded box, a measured
    state), without limits (no instant is checked then), or for a QP the compiled solve does not
    take (a non-diagonal W).
    """
    if not settings.limits or "_certified" not in series or "_jerk_box" in series or "_q_qp" in series:
        return 0
    sys = task.system
    n = sys.n_joints
    W = settings.weight_matrix(n)
    w = np.diag(W).copy()
    starts, tstarts = (np.asarray(b, np.int64) for b in sys.blocks)
    if np.any(W - np.diag(w)) or not np.all(w > 0):
        return 0
    infeasible, certified = series["infeasible"], series["_certified"]
    idx = np.flatnonzero((series["residual"] > SUSPECT_RESIDUAL) & ~infeasible & ~certified)
    if not len(idx):
        return 0
    inst, sp, scheme = recorded_instants(task, settings, series, idx)
    out = np.empty(len(idx), np.int64)
    feasibility_flags(sys.chains, sp, scheme, w, (starts, tstarts), inst, INFEASIBLE_TOL, MAX_ITER, out)
    infeasible[idx[out == 1]] = True
    certified[idx[out == 0]] = True
    return int(np.count_nonzero(out >= 0))
