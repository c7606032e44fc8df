"""The NDSO controller step for a real control loop: state and time in, θ̈ out, compiled.

:class:`Controller` folds kinematics, the scheme's QP and its exact solution (the compiled
dual Newton solver, :mod:`ndso.solvers.dual_newton`) into one Numba function. The path is
sampled once on a uniform grid (``path_node_dt``) and interpolated linearly, as in the network
simulation; :meth:`Controller.step_reference` takes r_d, ṙ_d, r̈_d from the caller instead.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._validate import finite_array, positive
from .exceptions import ConfigError, ShapeError
from .robot.kernels import multi_kinematics_into
from .scheme import QP, SchemeSettings, scheme_args
from .scheme_kernels import qp_terms, structure
from .solvers.dual_newton import dual_newton_solve
from .solvers.exact import ExactQPSolver
from .task import Task

__all__ = ["Controller"]


@njit(cache=True)
def _core(q, dq, rd, drd, ddrd, consts, bases, ints, par, Jpack, vecs, zo, Ttmp, x, eta):
    """One step on packed arrays (few arguments: Numba's dispatch costs ~0.1 µs per argument).

    consts rows: a, alpha, d, offset, 6 limit rows, q_ref, w; ints: starts (K+1), rlo (m), rhi (m);
    Jpack: J over J̇ (2m, n); vecs: f (m), d (n), h (m), lo (n), hi (n); zo: z over o (2n, 3);
    Ttmp: T over tmp (8, 4).
    """
    n = q.shape[0]
    m = rd.shape[0]
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(dq[i])):
            return -1  # the caller's fallback validates and raises
    for r in range(m):
        if not (np.isfinite(rd[r]) and np.isfinite(drd[r]) and np.isfinite(ddrd[r])):
            return -1
    K = bases.shape[0]
    starts = ints[: K + 1]
    rlo = ints[K + 1 : K + 1 + m]
    rhi = ints[K + 1 + m : K + 1 + 2 * m]
    J = Jpack[:m]
    Jd = Jpack[m:]
    f = vecs[:m]
    dvec = vecs[m : m + n]
    h = vecs[m + n : 2 * m + n]
    lo = vecs[2 * m + n : 2 * m + 2 * n]
    hi = vecs[2 * m + 2 * n : 2 * m + 3 * n]
    multi_kinematics_into(
        consts[0], consts[1], consts[2], consts[3], bases, starts, q, dq, f, J, Jd, zo[:n], zo[n:], Ttmp[:4], Ttmp[4:]
    )
    qp_terms(
        q, dq, consts[10], f, J, Jd, rd, drd, ddrd, par[0], par[1], par[2], par[3], par[4] != 0.0, par[5] != 0.0,
        par[6], par[7], par[8], par[9], par[10], consts[4], consts[5], consts[6], consts[7], consts[8], consts[9],
        dvec, h, lo, hi, rlo, rhi,
    )  # fmt: skip
    return dual_newton_solve(consts[11], dvec, J, h, lo, hi, starts, x, eta, 1e-12, 60)


@njit(cache=True)
def _step_at(t, nodes_dt, paths, ref, q, dq, consts, bases, ints, par, Jpack, vecs, zo, Ttmp, x, eta):
    """Interpolate the sampled path at t (into ref: rd, ṙd, r̈d rows), then :func:`_core`."""
    u = max(t / nodes_dt, 0.0)
    k = min(int(u), paths.shape[1] - 2)
    wgt = min(u - k, 1.0)
    for i in range(3):
        for r in range(paths.shape[2]):
            ref[i, r] = (1.0 - wgt) * paths[i, k, r] + wgt * paths[i, k + 1, r]
    return _core(q, dq, ref[0], ref[1], ref[2], consts, bases, ints, par, Jpack, vecs, zo, Ttmp, x, eta)


class Controller:
    """θ̈ = NDSO(t, θ, θ̇) for the arms of ``task``, solved exactly; one call per control period.

    ``step(t, q, dq)`` returns a view of an internal array (copy it to keep it). The scheme's
    weight must be diagonal. Where the compiled solver cannot answer (an infeasible QP, a
    singular free set), the exact qpsolvers solver does, and ``last_status`` says so.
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
        a_, alpha_, d_, off_, self._bases, starts = sys.kernel_arrays()
        _, _, rlo, rhi, _, _ = structure(W, np.zeros((m, n)), sys.starts)
        # the scheme's 11 scalars and 6 limit vectors, in the order of scheme_args (and of qp_terms)
        args = scheme_args(self.settings, task.stacked_limits)
        self._par = np.array(args[:11], dtype=float)
        self._consts = np.ascontiguousarray(np.vstack([a_, alpha_, d_, off_, *args[11:], task.q0, np.diag(W)]))
        self._ints = np.concatenate([starts, rlo, rhi]).astype(np.int64)
        self.path_node_dt = positive("path_node_dt", path_node_dt)
        nodes = np.arange(int(np.ceil(task.duration / self.path_node_dt)) + 2) * self.path_node_dt
        self._paths = np.ascontiguousarray(np.stack(task.sample_paths(nodes)))
        self._ref = np.empty((3, m))
        self._Jpack = np.zeros((2 * m, n))
        self._vecs = np.empty(2 * m + 3 * n)
        self._zo = np.empty((2 * n, 3))
        self._Ttmp = np.empty((8, 4))
        self._x, self._eta = np.zeros(n), np.zeros(m)
        self._fallback = ExactQPSolver()
        self.last_status = "ok"
        self.n, self.m = n, m
        self._shape = (n,)

    def step(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """θ̈ [rad/s²] (N,) at time t [s] and stacked state q [rad], dq [rad/s] (float64, shape (N,))."""
        if q.shape != self._shape or dq.shape != self._shape:
            raise ShapeError(f"q and dq must have shape {self._shape}, got {q.shape} and {dq.shape}")
        it = _step_at(float(t), self.path_node_dt, self._paths, self._ref, q, dq, self._consts,
                      self._bases, self._ints, self._par, self._Jpack, self._vecs, self._zo, self._Ttmp,
                      self._x, self._eta)  # fmt: skip
        return self._finish(it, q, dq, self._ref)

    def step_reference(self, q: np.ndarray, dq: np.ndarray, rd: np.ndarray, drd: np.ndarray,
                       ddrd: np.ndarray) -> np.ndarray:  # fmt: skip
        """θ̈ for a reference r_d [m], ṙ_d [m/s], r̈_d [m/s²] (3K,) supplied by the caller."""
        if q.shape != self._shape or dq.shape != self._shape or rd.shape != drd.shape or rd.shape != ddrd.shape:
            raise ShapeError(f"q, dq must have shape {self._shape} and r_d, ṙ_d, r̈_d shape ({self.m},)")
        if rd.shape != (self.m,):
            raise ShapeError(f"r_d, ṙ_d, r̈_d must have shape ({self.m},), got {rd.shape}")
        it = _core(q, dq, rd, drd, ddrd, self._consts, self._bases, self._ints, self._par, self._Jpack,
                   self._vecs, self._zo, self._Ttmp, self._x, self._eta)  # fmt: skip
        return self._finish(it, q, dq, np.stack([rd, drd, ddrd]) if it < 0 else None)

    def _finish(self, it: int, q: np.ndarray, dq: np.ndarray, ref: np.ndarray | None) -> np.ndarray:
        if it < 0:
            return self._fall_back(q, dq, ref)
        self.last_status = "ok"
        return self._x

    def _fall_back(self, q: np.ndarray, dq: np.ndarray, ref: np.ndarray) -> np.ndarray:
        finite_array("q", q, (self.n,))
        finite_array("dq", dq, (self.n,))
        finite_array("reference r_d, ṙ_d, r̈_d", ref, (3, self.m))
        m, n = self.m, self.n
        v = self._vecs
        sol = self._fallback.solve(
            QP(self._W, v[m : m + n].copy(), self._Jpack[:m].copy(), v[m + n : 2 * m + n].copy(),
               v[2 * m + n : 2 * m + 2 * n].copy(), v[2 * m + 2 * n :].copy())
        )  # fmt: skip
        self._eta[:] = 0.0  # the next step starts the dual iteration afresh
        self._x[:] = sol.x
        self.last_status = f"fallback: {sol.status}"
        return self._x
