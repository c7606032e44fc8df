r"""The compiled controller step with collision avoidance: the barrier rows joined to the scheme's QP.

:class:`AvoidingController` is :class:`ndso.Controller` plus, in the same compiled call, the
rows −J_d θ̈ ≤ J̇_dθ̇ + k₁ḋ + k₂(d − d_safe) of every pair within the influence distance
(:func:`ndso.collision.rows.barrier_rows`), solved with the QP by the projected dual Newton
method of :mod:`ndso.solvers.dual_newton_rows`. One step:

1. the barrier rows at (θ, θ̇) — P of them;
2. the plain controller step (:func:`ndso.controller._step_at`: path at t, kinematics, the
   QP's terms, jerk folding, the per-arm dual Newton); with P = 0 its answer is the step's,
   bit for bit the same as :meth:`ndso.Controller.step`;
3. with P > 0: if the plain θ̈ meets every row it is also the solution with the rows (μ = 0);
   otherwise the QP with the rows is solved, warm-started from the last step's multipliers
   (μ remembered per pair).

When the compiled solvers cannot answer — the QP with the rows is infeasible (the rows, the
box and the task cannot all be met; the dual iteration does not settle) or degenerate — the
exact qpsolvers solver answers in Python with the rows (limits first, then the rows, then the
task; :mod:`ndso.solvers.exact`): ``last_status`` is then INFEASIBLE, ``last_violations``
names the rows or task rows given up, and ``fallbacks`` counts the step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..controller import Controller, _step_at
from ..exceptions import ConfigError, ShapeError
from ..robot.kernels import Chains
from ..scheme import QP, SchemeSettings
from ..solvers.base import SolveStatus, Violation
from ..solvers.dual_newton_rows import RowsWork, dual_newton_rows_solve
from ..solvers.exact import ExactQPSolver
from ..task import Task
from .avoidance import AvoidanceSettings
from .distance import Geometry, LinkPoints, PairScratch, PairTerms
from .model import CollisionModel
from .rows import BarrierParams, CollisionScratch, barrier_rows

__all__ = ["AvoidingController"]

_F64 = np.dtype(np.float64)
#: return codes of :func:`_avoid_step` beyond those of the plain step
_ROWS_FALLBACK = -4
#: the rows' dual iteration: tolerance (relative KKT residual) and cap
_TOL, _MAX_ITER = 1e-12, 100


@njit(cache=True)
def _avoid_step(t, q, dq, paths, rows, flat, zo, frames, ints, x, cints, cflat, c3, cmats, ptsJ, obs_data, c4, G):
    """One avoiding step on the controller's packed arrays (:func:`ndso.controller._core`) and the collision ones.

    cints: L, O, Q, then link_a, link_b (L), obs_kind (O), pair_kind, pair_i, pair_j, keep,
    pair_out (Q each), the row count P of this step, 1 when the last step solved with rows
    (else 0), the free-set work (M + Q).
    cflat: d_safe, influence, k₁, k₂, link radii (L), the obstacles' bounding radii (O), per
    pair d, ḋ, J̇_dθ̇, b (Q each), μ per pair (Q), the last η with rows (M), then y, g, g_try,
    step, y_try (M + Q each), v (N).
    c3 (2K_p + O + 9, 3): chain points P and J̇θ̇ (K_p each), obstacle centres (O), the pair
    work α, ė₁, ė₂, w, ṙ, acc, then its sliding axes (3 rows).
    cmats (2Q + 3, N): J_d (Q), A (Q), J_p₁ − J_p₂ (3). ptsJ (K_p, 3, N); obs_data (O, 15);
    c4 (6, 4): the free columns E_F, Ė_F; G (M + Q, M + Q): the Newton matrix.
    Returns the plain step's code (≥ 0 solved, −1/−2 Python fallback, −3 infeasible) or −4:
    the QP with its rows needs the Python fallback.
    """
    n = q.shape[0]
    m = (rows.shape[0] - 21) // 2
    L, O, Q = cints[0], cints[1], cints[2]
    kp = ptsJ.shape[0]
    K = (frames.shape[0] - n - 3) // 5
    G_blocks = (ints.shape[0] - 3 * K - 3 * m - n - 4) // 2
    i = 3
    link_a, link_b = cints[i : i + L], cints[i + L : i + 2 * L]
    i += 2 * L
    obs_kind = cints[i : i + O]
    i += O
    pair_kind, pair_i, pair_j = cints[i : i + Q], cints[i + Q : i + 2 * Q], cints[i + 2 * Q : i + 3 * Q]
    keep, pair_out = cints[i + 3 * Q : i + 4 * Q], cints[i + 4 * Q : i + 5 * Q]
    i += 5 * Q
    slot = i  # P, then the rows-warm flag
    free = cints[i + 2 : i + 2 + m + Q]
    f = 4
    link_radius = cflat[f : f + L]
    obs_radius = cflat[f + L : f + L + O]
    f += L + O
    dist, ddot, jdot, bvec, mu_pair = (cflat[f : f + Q], cflat[f + Q : f + 2 * Q], cflat[f + 2 * Q : f + 3 * Q],
                                       cflat[f + 3 * Q : f + 4 * Q], cflat[f + 4 * Q : f + 5 * Q])  # fmt: skip
    f += 5 * Q
    eta_rows = cflat[f : f + m]
    f += m
    k = m + Q
    y, g, g_try = cflat[f : f + k], cflat[f + k : f + 2 * k], cflat[f + 2 * k : f + 3 * k]
    step, y_try, v = cflat[f + 3 * k : f + 4 * k], cflat[f + 4 * k : f + 5 * k], cflat[f + 5 * k : f + 5 * k + n]
    s = 2 * kp + O
    geom = Geometry(link_a, link_b, link_radius, obs_kind, obs_data, pair_kind, pair_i, pair_j)
    pair = PairScratch(cmats[2 * Q : 2 * Q + 3], c3[s], c3[s + 1], c3[s + 2], c3[s + 3], c3[s + 4], c3[s + 5],
                       c3[s + 6 : s + 9], c4[:3], c4[3:])  # fmt: skip
    scratch = CollisionScratch(LinkPoints(c3[:kp], ptsJ, c3[kp : 2 * kp]), PairTerms(dist, cmats[:Q], ddot, jdot),
                               keep, c3[2 * kp : 2 * kp + O], obs_radius, pair)  # fmt: skip
    starts = ints[: K + 1]
    chains = Chains(frames[:n], ints[K + 1 + 2 * m : K + 1 + 2 * m + n], frames[n : n + K], rows[0],
                    frames[n + K : n + 2 * K], starts)  # fmt: skip
    if not np.isfinite(t):
        return -1
    for j in range(n):
        if not (np.isfinite(q[j]) and np.isfinite(dq[j])):
            return -1  # the caller validates and raises
    A = cmats[Q : 2 * Q]
    p = barrier_rows(chains, geom, BarrierParams(cflat[0], cflat[1], cflat[2], cflat[3]), q, dq, scratch, A, bvec,
                     pair_out)  # fmt: skip
    cints[slot] = p
    it = _step_at(t, q, dq, paths, rows, flat, zo, frames, ints, x)
    if p == 0:
        cints[slot + 1] = 0
        for r in range(Q):
            mu_pair[r] = 0.0
        return it
    if it < 0:
        cints[slot + 1] = 0
        return _ROWS_FALLBACK if it != -1 else -1  # the plain QP is infeasible or needs Python: so does this one
    meets = True
    for r in range(p):
        ax = 0.0
        for j in range(n):
            ax += A[r, j] * x[j]
        meets = meets and ax <= bvec[r]
    o = 12
    eta = flat[o + 2 * m + 3 * n : o + 3 * m + 3 * n]
    if meets:  # the plain answer meets the rows: it solves the QP with them (μ = 0)
        for a in range(m):
            eta_rows[a] = eta[a]
        for r in range(Q):
            mu_pair[r] = 0.0
        cints[slot + 1] = 1
        return it
    warm = cints[slot + 1] != 0
    for a in range(m):
        y[a] = eta_rows[a] if warm else eta[a]
    for r in range(p):
        y[m + r] = mu_pair[pair_out[r]] if warm else 0.0
    yk = y[: m + p]
    work = RowsWork(G, g[: m + p], g_try[: m + p], step[: m + p], y_try[: m + p], free[: m + p], v)
    J = rows[9 : 9 + m]
    dvec = flat[o + m : o + m + n]
    h = flat[o + m + n : o + 2 * m + n]
    lo = flat[o + 2 * m + n : o + 2 * m + 2 * n]
    hi = flat[o + 2 * m + 2 * n : o + 2 * m + 3 * n]
    it_rows = dual_newton_rows_solve(rows[8], dvec, J, h, A[:p], bvec[:p], lo, hi, x, yk, _TOL, _MAX_ITER, work)
    for r in range(Q):
        mu_pair[r] = 0.0
    if it_rows < 0:
        cints[slot + 1] = 0
        return _ROWS_FALLBACK
    for a in range(m):
        eta_rows[a] = yk[a]
    for r in range(p):
        mu_pair[pair_out[r]] = yk[m + r]
    cints[slot + 1] = 1
    jb = o + 4 * m + 3 * n + 2 + G_blocks + n
    if flat[jb] != 0.0:  # the jerk window's previous command is the answer with the rows
        for j in range(n):
            flat[jb + 4 + n + j] = x[j]
    return it_rows


class AvoidingController(Controller):
    """:class:`ndso.Controller` whose QP also has the barrier rows of the pairs of ``model`` within reach.

    ``avoidance``: the barrier's margin, influence distance and gains (default
    :class:`AvoidanceSettings`); ``model``: the link capsules, obstacles and pairs (default:
    ``CollisionModel(task.system)``, the default pairs and link radius). Other arguments as
    :class:`ndso.Controller`. ``step(t, q, dq, out=...)`` as there; after each step
    ``last_rows`` is the number of barrier rows in its QP, ``last_status`` SOLVED or
    INFEASIBLE (answered by the exact solver with the rows, ``last_violations`` naming what it
    gave up), ``fallbacks`` the steps answered in Python. See the module docstring for how a
    step is computed, docs/collision.md for the barrier.
    """

    def __init__(self, task: Task, settings: SchemeSettings | None = None, avoidance: AvoidanceSettings | None = None,
                 model: CollisionModel | None = None, path_node_dt: float = 1e-4,
                 control_dt: float | None = None):  # fmt: skip
        super().__init__(task, settings, path_node_dt=path_node_dt, control_dt=control_dt)
        self.avoidance = AvoidanceSettings() if avoidance is None else avoidance
        if not isinstance(self.avoidance, AvoidanceSettings):
            raise ConfigError(f"avoidance must be AvoidanceSettings, got {type(self.avoidance).__name__}")
        self.model = CollisionModel(task.system) if model is None else model
        if self.model.system is not task.system:
            raise ConfigError("the collision model was built for another system; build it with "
                              "CollisionModel(task.system, ...)")  # fmt: skip
        self._pack()
        #: the number of barrier rows in the last step's QP
        self.last_rows = 0
        #: the rows or task rows the last step could not meet (an infeasible QP), largest first
        self.last_violations: tuple[Violation, ...] = ()

    def _pack(self) -> None:
        g: Geometry = self.model.geometry
        n, m = self.n, self.m
        L, O, Q = len(g.link_a), len(g.obs_kind), len(g.pair_kind)
        kp = n + self.n_arms
        k = m + Q
        spheres = [o.bounding_sphere() for o in self.model.obstacles]
        centers = np.array([c for c, _ in spheres], float).reshape(-1, 3)
        radii = np.array([r for _, r in spheres], float)
        a = self.avoidance
        self._cints = np.concatenate([[L, O, Q], g.link_a, g.link_b, g.obs_kind, g.pair_kind, g.pair_i, g.pair_j,
                                      np.zeros(2 * Q + 2 + k)]).astype(np.int64)  # fmt: skip
        self._cflat = np.concatenate([[a.margin, a.influence, a.k1, a.k2], g.link_radius, radii,
                                      np.zeros(5 * Q + m + 5 * k + n)])  # fmt: skip
        self._c3 = np.zeros((2 * kp + O + 9, 3))
        self._c3[2 * kp : 2 * kp + O] = centers
        self._cmats = np.zeros((2 * Q + 3, n))
        self._ptsJ = np.zeros((kp, 3, n))
        self._obs = np.ascontiguousarray(g.obs_data, dtype=float)
        self._c4 = np.zeros((6, 4))
        self._G = np.zeros((k, k))
        i = 3 + 2 * L + O + 3 * Q
        self._pair_out = self._cints[i + Q : i + 2 * Q]
        self._slot = i + 2 * Q
        f = 4 + L + O
        self._A = self._cmats[Q : 2 * Q]
        self._b = self._cflat[f + 3 * Q : f + 4 * Q]
        self._warm = self._cflat[f + 4 * Q : f + 5 * Q + m]  # μ per pair, η with rows
        self._names = self.model.pair_names
        self._rows_fallback = ExactQPSolver()

    def reset(self) -> None:
        """As :meth:`ndso.Controller.reset`, and the rows' warm start forgotten."""
        super().reset()
        self._warm[:] = 0.0
        self._cints[self._slot : self._slot + 2] = 0
        self.last_rows = 0
        self.last_violations = ()

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """θ̈ [rad/s²] (N,) at t [s], q [rad], dq [rad/s], with the barrier rows; ``out`` as in Controller.step."""
        if q.shape != self._shape or dq.shape != self._shape:
            raise ShapeError(f"q and dq must have shape {self._shape}, got {q.shape} and {dq.shape}")
        if out is None:
            x = np.empty(self.n)
        elif out.shape != self._shape or (out.dtype is not _F64 and out.dtype != _F64):
            raise self._bad_out(out)
        else:
            x = out
        t = float(t)
        it = _avoid_step(t, q, dq, self._paths, self._rows, self._flat, self._zo, self._frames, self._ints, x,
                         self._cints, self._cflat, self._c3, self._cmats, self._ptsJ, self._obs, self._c4,
                         self._G)  # fmt: skip
        p = int(self._cints[self._slot])
        self.last_rows = p
        self.last_violations = ()
        if it >= 0:
            self.last_status = SolveStatus.SOLVED
        elif it == -3:
            self.last_status = SolveStatus.INFEASIBLE
        elif it == _ROWS_FALLBACK:
            self._fall_back_rows(x, p)
        else:  # invalid input (the checks raise), or the plain step needs Python and there are no rows
            if not math.isfinite(t):
                raise ShapeError(f"t must be a finite time [s], got {t!r}")
            self._fall_back(q, dq, self._ref, x)
        return x

    def step_reference(self, *args, **kwargs) -> np.ndarray:
        """Not offered: the avoiding step takes its reference from the task's path (use :meth:`step`)."""
        raise ConfigError("AvoidingController takes its reference from the task's path: call step(t, q, dq)")

    def _fall_back_rows(self, x: np.ndarray, p: int) -> None:
        """The exact solver on this step's QP with its p rows (terms as the compiled step left them)."""
        idx = self._pair_out[:p]
        qp = QP(self._W, self._d.copy(), self._J.copy(), self._h.copy(), self._lo.copy(), self._hi.copy(),
                A=self._A[:p].copy(), b=self._b[:p].copy(), labels=tuple(self._names[k] for k in idx))  # fmt: skip
        sol = self._rows_fallback.solve(qp)
        self._eta[:] = 0.0  # the next step starts the dual iterations afresh, without extrapolation
        self._history[-2:] = -np.inf
        self._warm[:] = 0.0
        x[:] = sol.x
        if self._jerk[0] != 0.0:
            self._jerk[4 + self.n :] = sol.x  # the previous command of the next step's jerk window
        self.last_status = sol.status
        self.last_violations = sol.violations
        self.fallbacks += 1
