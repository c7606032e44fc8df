"""The NDSO controller step for a real control loop: state and time in, θ̈ out, compiled.

:class:`Controller` folds kinematics, the scheme's QP and its exact solution (the compiled
dual Newton solver, :mod:`ndso.solvers.dual_newton`, and for an infeasible QP the compiled
least-violation solve, :mod:`ndso.solvers.lexicographic`) into one Numba function. The path is
sampled once on a uniform grid (``path_node_dt``) and interpolated linearly, as in the network
simulation; :meth:`Controller.step_reference` takes r_d, ṙ_d, r̈_d from the caller instead.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ._validate import finite_array, positive
from .exceptions import ConfigError, ShapeError
from .robot.kernels import Chains, KinematicsScratch, multi_kinematics_into
from .scheme import QP, SchemeSettings, scheme_params
from .scheme.terms import QPTerms, Reference, SchemeParams, qp_terms, structure
from .solvers.base import SolveStatus
from .solvers.dual_newton import dual_newton_solve
from .solvers.exact import INFEASIBLE_TOL, ExactQPSolver
from .solvers.lexicographic import least_violation_solve
from .task import Task

__all__ = ["Controller"]

_F64 = np.dtype(np.float64)
_SOLVED, _INFEASIBLE = SolveStatus.SOLVED, SolveStatus.INFEASIBLE


class _Rows(NamedTuple):
    """The task rows' column ranges, the part of :class:`ndso.scheme.terms.Sparsity` qp_terms reads."""

    rlo: np.ndarray
    rhi: np.ndarray


@njit(cache=True)
def _core(q, dq, rd, drd, ddrd, rows, flat, zo, frames, ints, x):
    """One step on packed arrays.

    The controller is the one kernel called from Python at 1 kHz, so it keeps its arguments
    flat: Numba's dispatch costs ~0.1 µs per array argument, and a NamedTuple argument from
    Python ~2 µs more; inside, the arrays are unpacked into the bundles the shared kernels take.

    rows (9 + 2m, n): joint offsets, 6 limit rows, q_ref, w, then J and J̇ (scratch).
    frames (n + 2K + 2, 4, 4): the joints' constant transforms, the K tip transforms, the K bases
    (the fields pre, tip, bases of :class:`ndso.robot.kernels.Chains`).
    flat: path node spacing, the scheme's 11 scalars (the order of :class:`ndso.scheme.terms.SchemeParams`),
    then f (m), d (n), h (m), ζ⁻ (n), ζ⁺ (n), η (m), η one step back (m), the times of
    the last two steps (2); η is the warm start (see :func:`_step_at`); then the arms' rescue
    flags (K) and last least-violation θ̈ (n) (see :func:`_rescue`).
    ints: starts (K+1), rlo (m), rhi (m), joint kinds (n). zo: z over o (2n, 3).
    x (n): θ̈ is written here, the caller's array (no copy on the way out).
    Packing by shape, not by reshaping one buffer: Numba's reshape costs more than it saves.
    """
    n = q.shape[0]
    m = rd.shape[0]
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(dq[i])):
            return -1  # the caller's fallback validates and raises
    for r in range(m):
        if not (np.isfinite(rd[r]) and np.isfinite(drd[r]) and np.isfinite(ddrd[r])):
            return -1
    K = (frames.shape[0] - n - 2) // 2
    starts = ints[: K + 1]
    rlo = ints[K + 1 : K + 1 + m]
    rhi = ints[K + 1 + m : K + 1 + 2 * m]
    J = rows[9 : 9 + m]
    Jd = rows[9 + m : 9 + 2 * m]
    o = 12
    f = flat[o : o + m]
    dvec = flat[o + m : o + m + n]
    h = flat[o + m + n : o + 2 * m + n]
    lo = flat[o + 2 * m + n : o + 2 * m + 2 * n]
    hi = flat[o + 2 * m + 2 * n : o + 2 * m + 3 * n]
    eta = flat[o + 2 * m + 3 * n : o + 3 * m + 3 * n]
    multi_kinematics_into(
        Chains(frames[:n], ints[K + 1 + 2 * m :], frames[n : n + K], rows[0], frames[n + K : n + 2 * K], starts), q, dq,
        f, J, Jd, KinematicsScratch(zo[:n], zo[n:], frames[n + 2 * K], frames[n + 2 * K + 1]),
    )  # fmt: skip
    scheme = SchemeParams(flat[1], flat[2], flat[3], flat[4], flat[5] != 0.0, flat[6] != 0.0, flat[7], flat[8],
                          flat[9], flat[10], flat[11], rows[7], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6])
    qp_terms(q, dq, f, J, Jd, Reference(rd, drd, ddrd), scheme, _Rows(rlo, rhi), QPTerms(dvec, h, lo, hi))
    w = rows[8]
    held = o + 4 * m + 3 * n + 2  # per arm 1.0 while its QP was infeasible, then each arm's last such θ̈
    flags = flat[held : held + K]
    first = -1
    rescued = False
    for k in range(K):
        rescued = rescued or flags[k] != 0.0
    if not rescued:
        it = dual_newton_solve(w, dvec, J, h, lo, hi, starts, x, eta, 1e-12, 60)
        if it >= 0:
            return it
        first = 0
        while first < K - 1 and _met(J[3 * first : 3 * first + 3], h[3 * first : 3 * first + 3], starts[first],
                                     starts[first + 1], x):  # fmt: skip
            first += 1  # the arms before the first unmet one converged
    flat[o + 4 * m + 3 * n] = -np.inf  # the next step starts the dual iteration afresh, without extrapolation
    flat[o + 4 * m + 3 * n + 1] = -np.inf
    return _rescue(w, dvec, J, h, lo, hi, starts, x, eta, flags, flat[held + K : held + K + n], first)


@njit(cache=True)
def _met(C, h, s, e, x):
    """True when one arm's C x = h holds to dual Newton's own tolerance (C, h: the arm's 3 rows)."""
    hn = 1.0 + max(abs(h[0]), max(abs(h[1]), abs(h[2])))
    gmax = 0.0
    for a in range(3):
        cx = 0.0
        for j in range(s, e):
            cx += C[a, j] * x[j]
        gmax = max(gmax, abs(h[a] - cx))
    return gmax <= 1e-12 * hn  # False for NaN


@njit(cache=True)
def _rescue(w, d, C, h, lo, hi, starts, x, eta, flags, xlast, first):
    """Each arm's answer when dual Newton gave up on one (an infeasible or degenerate QP).

    ``first`` ≥ 0: dual Newton ran on all arms and stopped at arm ``first`` (the arms before it
    converged); −1: it has not run. An arm it gave up on gets :func:`least_violation_solve`
    (its η reset to 0) and is flagged in ``flags``; while flagged, later steps try the
    least-violation solve first, warm-started from ``xlast``, and return to dual Newton (from
    η = 0, as after any rescue) once the arm's QP is feasible again. Returns 0 (solved), −3
    (answered, and the QP is infeasible as the exact solver counts it: ‖Cx − h‖₂ >
    INFEASIBLE_TOL·(1 + ‖h‖₂)) or −2 (the least-violation kernel hit its cap).
    """
    K = starts.shape[0] - 1
    for k in range(max(first, 0), K):
        r = 3 * k
        s, e = starts[k], starts[k + 1]
        Ck, hk, ek, sk = C[r : r + 3], h[r : r + 3], eta[r : r + 3], starts[k : k + 2]
        if k == first or flags[k] == 0.0:
            if k != first and dual_newton_solve(w, d, Ck, hk, lo, hi, sk, x, ek, 1e-12, 60) >= 0:
                continue
        else:
            x[s:e] = xlast[s:e]
        if least_violation_solve(w, d, Ck, hk, lo, hi, sk, x, ek, 100) < 0:
            return -2
        ek[:] = 0.0
        xlast[s:e] = x[s:e]
        flags[k] = 0.0 if _met(Ck, hk, s, e, x) else 1.0
        if flags[k] == 0.0 and k != first:  # feasible again: dual Newton answers, as it did before the rescue
            if dual_newton_solve(w, d, Ck, hk, lo, hi, sk, x, ek, 1e-12, 60) < 0:
                x[s:e] = xlast[s:e]  # a degenerate QP: the least-violation answer stands
                ek[:] = 0.0
    viol = 0.0
    hh = 0.0
    for r in range(h.shape[0]):
        cx = 0.0
        for j in range(x.shape[0]):
            cx += C[r, j] * x[j]
        viol += (cx - h[r]) ** 2
        hh += h[r] ** 2
    return -3 if np.sqrt(viol) > INFEASIBLE_TOL * (1.0 + np.sqrt(hh)) else 0


@njit(cache=True)
def _step_at(t, q, dq, paths, rows, flat, zo, frames, ints, x):
    """Interpolate the sampled path (3, nodes + 1, m) at t into its last node, then :func:`_core`.

    The warm start η is extrapolated linearly from the last two steps' multipliers (at most
    twice their spacing ahead), which saves about one Newton iteration per arm at 1 kHz.
    """
    if not np.isfinite(t):
        return -1  # the caller raises
    m = paths.shape[2]
    n = q.shape[0]
    o = 12 + 2 * m + 3 * n  # η, then η one step back, then t_last, t_prev
    t_last = flat[o + 2 * m]
    t_prev = flat[o + 2 * m + 1]
    ratio = 0.0
    if t > t_last > t_prev:
        ratio = min((t - t_last) / (t_last - t_prev), 2.0)
    for r in range(m):
        e = flat[o + r]
        flat[o + r] = e + ratio * (e - flat[o + m + r])
        flat[o + m + r] = e
    flat[o + 2 * m + 1] = t_last
    flat[o + 2 * m] = t
    u = max(t / flat[0], 0.0)
    last = paths.shape[1] - 1  # the reference r_d, ṙ_d, r̈_d at t goes into the last node
    k = min(int(u), last - 2)
    wgt = min(u - k, 1.0)
    for i in range(3):
        for r in range(paths.shape[2]):
            paths[i, last, r] = (1.0 - wgt) * paths[i, k, r] + wgt * paths[i, k + 1, r]
    return _core(q, dq, paths[0, last], paths[1, last], paths[2, last], rows, flat, zo, frames, ints, x)


class Controller:
    """θ̈ = NDSO(t, θ, θ̇) for the arms of ``task``, solved exactly; one call per control period.

    ``step(t, q, dq)`` returns a new array the caller owns; ``step(t, q, dq, out=buf)`` writes
    into the caller's ``buf`` (N,) instead and returns it (no allocation, for the tightest
    loops). The controller takes any t, in any order and at any period: the path is
    interpolated at t. The scheme's weight must be diagonal. An infeasible QP (no θ̈ in the
    box meets the task) gets the exact solver's answer, θ̈ of least task violation
    (:mod:`ndso.solvers.lexicographic`), still compiled; ``last_status`` (a
    :class:`ndso.solvers.SolveStatus`) says SOLVED or INFEASIBLE. Should the compiled solvers
    both give up (a degenerate QP), the exact qpsolvers solver answers in Python and
    ``fallbacks`` counts it.
    """

    def __init__(self, task: Task, settings: SchemeSettings | None = None, path_node_dt: float = 1e-4):
        self.task = task
        self.settings = SchemeSettings() if settings is None else settings
        sys = task.system
        n, m = sys.n_joints, sys.n_task
        W = self.settings.weight_matrix(n)
        if np.any(W - np.diag(np.diag(W))):
            raise ConfigError("the controller needs a diagonal weight W")
        self._W = W
        pre, kind, tip, offset, bases, starts = sys.chains
        sp = structure(W, np.zeros((m, n)), sys.starts)
        self.path_node_dt = positive("path_node_dt", path_node_dt)
        # the scheme's 11 scalars and 6 limit vectors, in the order of SchemeParams
        args = scheme_params(self.settings, task.stacked_limits, task.q0)
        consts = np.vstack([offset, *args[12:], task.q0, np.diag(W)])
        self._rows = np.ascontiguousarray(np.vstack([consts, np.zeros((2 * m, n))]))  # + J, J̇
        K = len(starts) - 1
        self._flat = np.concatenate(
            [[self.path_node_dt], np.array(args[:11], float), np.zeros(4 * m + 3 * n), [-np.inf, -np.inf],
             np.zeros(K + n)]
        )  # fmt: skip
        self._ints = np.concatenate([starts, sp.rlo, sp.rhi, kind]).astype(np.int64)
        self._frames = np.ascontiguousarray(np.concatenate([pre, tip, bases, np.zeros((2, 4, 4))]))  # + scratch
        nodes = np.arange(int(np.ceil(task.duration / self.path_node_dt)) + 2) * self.path_node_dt
        sampled = np.stack(task.sample_paths(nodes))  # (3, nodes, m), then one node for the reference at t
        self._paths = np.ascontiguousarray(np.concatenate([sampled, np.zeros((3, 1, m))], axis=1))
        self._ref = self._paths[:, -1, :]
        self._zo = np.empty((2 * n, 3))
        v = self._flat[12:]  # views of the kernel's outputs, for the fallback and the caller
        self._J = self._rows[9 : 9 + m]
        self._d, self._h = v[m : m + n], v[m + n : 2 * m + n]
        self._lo, self._hi = v[2 * m + n : 2 * m + 2 * n], v[2 * m + 2 * n : 2 * m + 3 * n]
        self._eta = v[2 * m + 3 * n : 3 * m + 3 * n]
        self._history = v[3 * m + 3 * n : 4 * m + 3 * n + 2]  # η one step back, t_last, t_prev
        self._fallback = ExactQPSolver()
        #: how the last step's answer came about: SOLVED, or INFEASIBLE (θ̈ of least violation, physical limits first)
        self.last_status = _SOLVED
        #: steps answered in Python by the exact qpsolvers solver (the compiled solvers could not)
        self.fallbacks = 0
        self.n, self.m = n, m
        self._shape = (n,)

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """θ̈ [rad/s²] (N,) at time t [s] and stacked state q [rad], dq [rad/s] (float64, shape (N,)).

        Returns a new array, or ``out`` (float64, shape (N,), not q or dq) filled with θ̈ when
        given. The compiled step writes θ̈ straight into that array (no copy on the way out).
        """
        if q.shape != self._shape or dq.shape != self._shape:
            raise ShapeError(f"q and dq must have shape {self._shape}, got {q.shape} and {dq.shape}")
        if out is None:
            x = np.empty(self.n)
        elif out.shape != self._shape or (out.dtype is not _F64 and out.dtype != _F64):
            raise self._bad_out(out)
        else:
            x = out
        t = float(t)
        it = _step_at(t, q, dq, self._paths, self._rows, self._flat, self._zo, self._frames, self._ints, x)
        if it >= 0:
            self.last_status = _SOLVED
        elif it == -3:
            self.last_status = _INFEASIBLE
        else:
            if not math.isfinite(t):
                raise ShapeError(f"t must be a finite time [s], got {t!r}")
            self._fall_back(q, dq, self._ref, x)
        return x

    def step_reference(self, q: np.ndarray, dq: np.ndarray, rd: np.ndarray, drd: np.ndarray, ddrd: np.ndarray,
                       out: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """θ̈ for a reference r_d [m], ṙ_d [m/s], r̈_d [m/s²] (3K,) given by the caller; ``out`` as in :meth:`step`."""
        if q.shape != self._shape or dq.shape != self._shape or rd.shape != drd.shape or rd.shape != ddrd.shape:
            raise ShapeError(f"q, dq must have shape {self._shape} and r_d, ṙ_d, r̈_d shape ({self.m},)")
        if rd.shape != (self.m,):
            raise ShapeError(f"r_d, ṙ_d, r̈_d must have shape ({self.m},), got {rd.shape}")
        x = np.empty(self.n) if out is None else out
        if x.shape != self._shape or (x.dtype is not _F64 and x.dtype != _F64):
            raise self._bad_out(x)
        self._history[-2:] = -np.inf  # no time here: the next step() does not extrapolate η
        it = _core(q, dq, rd, drd, ddrd, self._rows, self._flat, self._zo, self._frames, self._ints, x)
        if it >= 0:
            self.last_status = _SOLVED
        elif it == -3:
            self.last_status = _INFEASIBLE
        else:
            self._fall_back(q, dq, np.stack([rd, drd, ddrd]), x)
        return x

    def _bad_out(self, out: np.ndarray) -> ShapeError:
        return ShapeError(f"out must have shape {self._shape} and dtype float64, got {out.shape} {out.dtype}")

    def _fall_back(self, q: np.ndarray, dq: np.ndarray, ref: np.ndarray, x: np.ndarray) -> None:
        finite_array("q", q, (self.n,))
        finite_array("dq", dq, (self.n,))
        finite_array("reference r_d, ṙ_d, r̈_d", ref, (3, self.m))
        sol = self._fallback.solve(
            QP(self._W, self._d.copy(), self._J.copy(), self._h.copy(), self._lo.copy(), self._hi.copy())
        )
        self._eta[:] = 0.0  # the next step starts the dual iteration afresh, without extrapolation
        self._history[-2:] = -np.inf
        x[:] = sol.x
        self.last_status = sol.status
        self.fallbacks += 1
