"""The NDSO controller step for a real control loop: state and time in, θ̈ out, compiled.

:class:`Controller` folds kinematics, the scheme's QP and its exact solution (the compiled
dual Newton solver, :mod:`ndso.solvers.dual_newton`) into one Numba function. The path is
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
from .solvers.dual_newton import dual_newton_solve
from .solvers.exact import ExactQPSolver
from .task import Task

__all__ = ["Controller"]

_F64 = np.dtype(np.float64)


class _Rows(NamedTuple):
    """The task rows' column ranges, the part of :class:`ndso.scheme.terms.Sparsity` qp_terms reads."""

    rlo: np.ndarray
    rhi: np.ndarray


@njit(cache=True)
def _core(q, dq, rd, drd, ddrd, rows, flat, zo, Ttmp, frames, ints, x):
    """One step on packed arrays.

    The controller is the one kernel called from Python at 1 kHz, so it keeps its arguments
    flat: Numba's dispatch costs ~0.1 µs per array argument, and a NamedTuple argument from
    Python ~2 µs more; inside, the arrays are unpacked into the bundles the shared kernels take.

    rows (9 + 2m, n): joint offsets, 6 limit rows, q_ref, w, then J and J̇ (scratch).
    frames (n + 2K, 4, 4): the joints' constant transforms, the K tip transforms, the K bases
    (the fields pre, tip, bases of :class:`ndso.robot.kernels.Chains`).
    flat: path node spacing, the scheme's 11 scalars (the order of :class:`ndso.scheme.terms.SchemeParams`),
    then f (m), d (n), h (m), ζ⁻ (n), ζ⁺ (n), η (m), η one step back (m), the times of
    the last two steps (2); η is the warm start (see :func:`_step_at`).
    ints: starts (K+1), rlo (m), rhi (m), joint kinds (n). zo: z over o (2n, 3); Ttmp: T over tmp (8, 4).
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
    K = (frames.shape[0] - n) // 2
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
        Chains(frames[:n], ints[K + 1 + 2 * m :], frames[n : n + K], rows[0], frames[n + K :], starts), q, dq, f, J, Jd,
        KinematicsScratch(zo[:n], zo[n:], Ttmp[:4], Ttmp[4:]),
    )  # fmt: skip
    scheme = SchemeParams(flat[1], flat[2], flat[3], flat[4], flat[5] != 0.0, flat[6] != 0.0, flat[7], flat[8],
                          flat[9], flat[10], flat[11], rows[7], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6])
    qp_terms(q, dq, f, J, Jd, Reference(rd, drd, ddrd), scheme, _Rows(rlo, rhi), QPTerms(dvec, h, lo, hi))
    return dual_newton_solve(rows[8], dvec, J, h, lo, hi, starts, x, eta, 1e-12, 60)


@njit(cache=True)
def _step_at(t, q, dq, paths, ref, rows, flat, zo, Ttmp, frames, ints, x):
    """Interpolate the sampled path (3, nodes, m) at t into ref (3, m), then :func:`_core`.

    The warm start η is extrapolated linearly from the last two steps' multipliers (at most
    twice their spacing ahead), which saves about one Newton iteration per arm at 1 kHz.
    """
    if not np.isfinite(t):
        return -1  # the caller raises
    m = ref.shape[1]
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
    k = min(int(u), paths.shape[1] - 2)
    wgt = min(u - k, 1.0)
    for i in range(3):
        for r in range(paths.shape[2]):
            ref[i, r] = (1.0 - wgt) * paths[i, k, r] + wgt * paths[i, k + 1, r]
    return _core(q, dq, ref[0], ref[1], ref[2], rows, flat, zo, Ttmp, frames, ints, x)


class Controller:
    """θ̈ = NDSO(t, θ, θ̇) for the arms of ``task``, solved exactly; one call per control period.

    ``step(t, q, dq)`` returns a new array the caller owns; ``step(t, q, dq, out=buf)`` writes
    into the caller's ``buf`` (N,) instead and returns it (no allocation, for the tightest
    loops). The controller takes any t, in any order and at any period: the path is
    interpolated at t. The scheme's weight must be diagonal. Where the compiled solver cannot
    answer (an infeasible QP, a singular free set), the exact qpsolvers solver does, and
    ``last_status`` says so.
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
        self._flat = np.concatenate(
            [[self.path_node_dt], np.array(args[:11], float), np.zeros(4 * m + 3 * n), [-np.inf, -np.inf]]
        )
        self._ints = np.concatenate([starts, sp.rlo, sp.rhi, kind]).astype(np.int64)
        self._frames = np.ascontiguousarray(np.concatenate([pre, tip, bases]))
        nodes = np.arange(int(np.ceil(task.duration / self.path_node_dt)) + 2) * self.path_node_dt
        self._paths = np.ascontiguousarray(np.stack(task.sample_paths(nodes)))
        self._ref = np.empty((3, m))
        self._zo = np.empty((2 * n, 3))
        self._Ttmp = np.empty((8, 4))
        v = self._flat[12:]  # views of the kernel's outputs, for the fallback and the caller
        self._J = self._rows[9 : 9 + m]
        self._d, self._h = v[m : m + n], v[m + n : 2 * m + n]
        self._lo, self._hi = v[2 * m + n : 2 * m + 2 * n], v[2 * m + 2 * n : 2 * m + 3 * n]
        self._eta = v[2 * m + 3 * n : 3 * m + 3 * n]
        self._history = v[3 * m + 3 * n :]  # η one step back, t_last, t_prev
        self._fallback = ExactQPSolver()
        self.last_status = "ok"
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
        it = _step_at(t, q, dq, self._paths, self._ref, self._rows, self._flat, self._zo, self._Ttmp,
                      self._frames, self._ints, x)  # fmt: skip
        if it < 0:
            if not math.isfinite(t):
                raise ShapeError(f"t must be a finite time [s], got {t!r}")
            self._fall_back(q, dq, self._ref, x)
        else:
            self.last_status = "ok"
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
        it = _core(q, dq, rd, drd, ddrd, self._rows, self._flat, self._zo, self._Ttmp, self._frames, self._ints, x)
        if it < 0:
            self._fall_back(q, dq, np.stack([rd, drd, ddrd]), x)
        else:
            self.last_status = "ok"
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
        self.last_status = f"fallback: {sol.status}"
