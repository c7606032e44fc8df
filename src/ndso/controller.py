"""The NDSO controller step for a real control loop: state and time in, θ̈ out, compiled.

:class:`Controller` folds kinematics, the scheme's QP and its exact solution (the compiled
dual Newton solver, :mod:`ndso.solvers.dual_newton`, and for an infeasible QP the compiled
least-violation solve, :mod:`ndso.solvers.lexicographic`) into one Numba function. The path is
sampled once on a uniform grid (``path_node_dt``) and interpolated linearly, as in the network
simulation; :meth:`Controller.step_reference` takes r_d, ṙ_d, r̈_d from the caller instead.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types

from ._validate import finite_array, positive
from .exceptions import ConfigError, ShapeError
from .robot.kernels import Chains, KinematicsScratch, PoseScratch, TaskRows, multi_kinematics_into, task_kinematics_into
from .scheme import QP, SchemeSettings, scheme_params
from .scheme.terms import QPTerms, Reference, SchemeParams, qp_terms, structure
from .solvers.base import SolveStatus
from .solvers.dual_newton import (
    dual_newton_solve,
    dual_newton_solve6_into,
    dual_newton_solve_into,
    dual_newton_solve_rows,
)
from .solvers.exact import INFEASIBLE_TOL, ExactQPSolver
from .solvers.lexicographic import least_violation_blocks
from .task import Task

__all__ = ["Controller"]

_F64 = np.dtype(np.float64)
_SOLVED, _INFEASIBLE = SolveStatus.SOLVED, SolveStatus.INFEASIBLE


def _inlined(kernel: Any) -> Any:
    """``kernel`` compiled again from its own source, to be inlined where :func:`_core` calls it.

    The step builds the shared kernels' bundles from views of the packed arrays on every call;
    passed to a separately compiled function, each bundle's arrays are reference-counted in and
    out. Inlined (Numba IR level) into :func:`_core`, the compiler sees the bundles' fields as
    the packed arrays' views and drops that bookkeeping. The same Python function, so the same
    numbers; the shared kernel keeps its own compiled form for every other caller.
    """
    return njit(inline="always")(kernel.py_func)


_qp_terms = _inlined(qp_terms)
_multi_kinematics_into = _inlined(multi_kinematics_into)
_dual_newton_solve_into = _inlined(dual_newton_solve_into)
_dual_newton_solve6_into = _inlined(dual_newton_solve6_into)
_task_kinematics_into = _inlined(task_kinematics_into)


class _Rows(NamedTuple):
    """The task rows' column ranges, the part of :class:`ndso.scheme.terms.Sparsity` qp_terms reads."""

    rlo: np.ndarray
    rhi: np.ndarray


@njit(cache=True)
def _core(q, dq, rd, drd, ddrd, rows, flat, zo, frames, ints, x):
    """One step on packed arrays.

    The controller is the one kernel called from Python at 1 kHz, so it keeps its arguments
    flat (the packed arrays below, on purpose): Numba's dispatch costs ~0.1 µs per array
    argument, and a NamedTuple argument from Python ~2 µs more; inside, the arrays are unpacked
    into the bundles the shared kernels take, and the hot ones (kinematics, QP terms, dual
    Newton, :func:`_solve`) are inlined here (:func:`_inlined`), so the bundles cost nothing.

    rows (21 + 2M, N): joint offsets, 6 limit rows, q_ref, w, then J, J̇ (M rows each) and the
    pose scratch J6, J̇6 (6 rows each).
    frames (N + 5K + 3, 4, 4): the joints' constant transforms, the K tip transforms, the K bases
    (the fields pre, tip, bases of :class:`ndso.robot.kernels.Chains`), 2 scratch transforms,
    K rotations R_k (scratch), one slot for two scratch quaternions, K desired orientations
    (row 0 of each slot: R_d as a quaternion), K relative poses (the first 7 entries of each
    slot: ``TaskRows.rel``).
    flat: path node spacing, the scheme's 11 scalars (the order of :class:`ndso.scheme.terms.SchemeParams`),
    then f (M), d (N), h (M), ζ⁻ (N), ζ⁺ (N), η (M), η one step back (M), the times of
    the last two steps (2); η is the warm start (see :func:`_step_at`); then the blocks' rescue
    flags (G) and last least-violation θ̈ (N) (see :func:`_rescue`); then the jerk bound
    (see :func:`_fold_jerk`): on (1.0) or off, the first step's period, the last step's time,
    this step's period [s], j (N) [rad/s³], the previous command (N).
    ints: starts (K+1), rlo (M), rhi (M), joint kinds (N), then :class:`ndso.robot.kernels.TaskRows`'
    tstarts (K+1), axis (M), partner (K), gstarts (G+1), gtstarts (G+1): the G blocks of C
    (an arm, or an arm with its relative partner); then the 6 entries of the one-buffer packing
    (:func:`_step_packed`); then 4 constants of the task's layout, fixed
    when the controller is built: K, G, ``plain`` (1: rows x, y, z on every arm, no other rows;
    else 0) and the blocks' common row count m_k (3 or 6; 0 when they differ or are neither).
    zo (2N + K + 35, 3): joint axes z and origins o, the arms' positions P (K), f3, e, then the
    3-row dual Newton's work (9 rows) and the 6-row one's (24 rows, read as 12 × 6) (scratch).
    x (N): θ̈ is written here, the caller's array (no copy on the way out).
    Packed by shape, each array a view of the controller's one buffer: :func:`_step_packed`,
    called from Python, takes that buffer and reshapes it (fewer array arguments to dispatch);
    kernels called from compiled code (:func:`_step_at`) take the views.
    """
    n = q.shape[0]
    m = rd.shape[0]
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(dq[i])):
            return -1  # the caller's fallback validates and raises
    for r in range(m):
        if not (np.isfinite(rd[r]) and np.isfinite(drd[r]) and np.isfinite(ddrd[r])):
            return -1
    L = ints.shape[0]
    K = ints[L - 4]
    G = ints[L - 3]
    starts = ints[: K + 1]
    rlo = ints[K + 1 : K + 1 + m]
    rhi = ints[K + 1 + m : K + 1 + 2 * m]
    a = K + 1 + 2 * m + n  # TaskRows
    b = a + 2 * K + 1 + m  # gstarts
    gstarts = ints[b : b + G + 1]
    gtstarts = ints[b + G + 1 : b + 2 * G + 2]
    J = rows[9 : 9 + m]
    Jd = rows[9 + m : 9 + 2 * m]
    o = 12
    f = flat[o : o + m]
    dvec = flat[o + m : o + m + n]
    h = flat[o + m + n : o + 2 * m + n]
    lo = flat[o + 2 * m + n : o + 2 * m + 2 * n]
    hi = flat[o + 2 * m + 2 * n : o + 2 * m + 3 * n]
    eta = flat[o + 2 * m + 3 * n : o + 3 * m + 3 * n]
    s = n + 2 * K + 2  # the pose scratch and task data in frames
    chains = Chains(frames[:n], ints[K + 1 + 2 * m : a], frames[n : n + K], rows[0], frames[n + K : n + 2 * K], starts)
    if ints[L - 2] != 0:  # position rows x, y, z on every arm, no relative rows: the same numbers as
        # task_kinematics_into, ≈0.5–1 µs sooner (a smaller compiled function)
        _multi_kinematics_into(chains, q, dq, f, J, Jd, KinematicsScratch(zo[:n], zo[n : 2 * n], frames[s - 2],
                                                                          frames[s - 1]))  # fmt: skip
    else:
        _task_kinematics(chains, q, dq, f, J, Jd, frames, zo, ints, rows, a, b, G, K, m)
    scheme = SchemeParams(flat[1], flat[2], flat[3], flat[4], flat[5] != 0.0, flat[6] != 0.0, flat[7], flat[8],
                          flat[9], flat[10], flat[11], rows[7], rows[1], rows[2], rows[3], rows[4], rows[5],
                          rows[6])  # fmt: skip
    _qp_terms(q, dq, f, J, Jd, Reference(rd, drd, ddrd), scheme, _Rows(rlo, rhi), QPTerms(dvec, h, lo, hi))
    held = o + 4 * m + 3 * n + 2  # per block 1.0 while its QP was infeasible, then each block's last such θ̈
    jb = held + G + n
    jerk = flat[jb] != 0.0
    if jerk:
        _fold_jerk(lo, hi, flat[jb + 4 + n : jb + 4 + 2 * n], flat[jb + 4 : jb + 4 + n], flat[jb + 3])
    work = zo[2 * n + K + 2 : 2 * n + K + 11]
    work6 = zo[2 * n + K + 11 : 2 * n + K + 35].reshape(12, 6)
    it = _solve(rows[8], dvec, J, h, lo, hi, gstarts, gtstarts, x, eta, flat, held, G, ints[L - 1], (work, work6))
    if jerk and it != -1 and it != -2:
        for i in range(n):
            flat[jb + 4 + n + i] = x[i]
    return it


@njit(cache=True, inline="always")
def _task_kinematics(chains, q, dq, f, J, Jd, frames, zo, ints, rows, a, b, G, K, m):
    """:func:`ndso.robot.kernels.task_kinematics_into` on the packed arrays of :func:`_core` (pose, relative rows)."""
    n = q.shape[0]
    s = n + 2 * K + 2
    gstarts = ints[b : b + G + 1]
    gtstarts = ints[b + G + 1 : b + 2 * G + 2]
    _task_kinematics_into(
        chains,
        TaskRows(ints[a : a + K + 1], ints[a + K + 1 : a + K + 1 + m], ints[a + K + 1 + m : b],
                 frames[s + 2 * K + 1 : s + 3 * K + 1].reshape(K, 16), gstarts, gtstarts),
        q, dq, frames[s + K + 1 : s + 2 * K + 1, 0], f, J, Jd,
        PoseScratch(KinematicsScratch(zo[:n], zo[n : 2 * n], frames[s - 2], frames[s - 1]), zo[2 * n : 2 * n + K],
                    frames[s : s + K, :3, :3], rows[9 + 2 * m : 15 + 2 * m], rows[15 + 2 * m : 21 + 2 * m],
                    zo[2 * n + K], zo[2 * n + K + 1], frames[s + K, 0], frames[s + K, 1]),
    )  # fmt: skip


@njit(cache=True)
def _fold_jerk(lo, hi, last, jerk, period):
    """Fold |θ⃛| ≤ j into the box ζ⁻, ζ⁺ in place, the rule of :func:`ndso.simulation.sampled.fold_jerk`.

    ζ⁻ ← max(ζ⁻, θ̈_prev − j·period), ζ⁺ ← min(ζ⁺, θ̈_prev + j·period) where the two intervals
    meet; where they do not, both collapse to the box's end nearest to the jerk window.
    """
    for i in range(lo.shape[0]):
        step = jerk[i] * period
        lo_j = last[i] - step
        hi_j = last[i] + step
        if lo_j > hi[i]:
            lo[i] = hi[i]
        elif hi_j < lo[i]:
            hi[i] = lo[i]
        else:
            lo[i] = max(lo[i], lo_j)
            hi[i] = min(hi[i], hi_j)


@njit(cache=True, inline="always")
def _solve(w, dvec, J, h, lo, hi, gstarts, gtstarts, x, eta, flat, held, G, mk, works):
    """Dual Newton per block of C, and the compiled rescue where it gives up.

    mk: the blocks' common row count (3 or 6, the kernels' unrolled specialisations), or 0;
    works = (work (9, 3), work6 (12, 6)): the 3-row and 6-row kernels' scratch. Returns as :func:`_rescue`.
    """
    work, work6 = works
    o = 12
    m = h.shape[0]
    n = x.shape[0]
    flags = flat[held : held + G]
    first = -1
    rescued = False
    for k in range(G):
        rescued = rescued or flags[k] != 0.0
    if not rescued:
        # every block has 3 rows (position tasks) or 6 (pose): a fixed size lets the compiler unroll the loops
        if mk == 3:
            it = _dual_newton_solve_into(w, dvec, J, h, lo, hi, gstarts, x, eta, 1e-12, 60, work)
        elif mk == 6:  # pose tasks
            it = _dual_newton_solve6_into(w, dvec, J, h, lo, hi, gstarts, x, eta, 1e-12, 60, work6)
        else:
            it = dual_newton_solve_rows(w, dvec, J, h, lo, hi, gstarts, gtstarts, x, eta, 1e-12, 60)
        if it >= 0:
            return it
        first = 0
        while first < G - 1 and _met(J[gtstarts[first] : gtstarts[first + 1]], h[gtstarts[first] : gtstarts[first + 1]],
                                     gstarts[first], gstarts[first + 1], x):  # fmt: skip
            first += 1  # the blocks before the first unmet one converged
    flat[o + 4 * m + 3 * n] = -np.inf  # the next step starts the dual iteration afresh, without extrapolation
    flat[o + 4 * m + 3 * n + 1] = -np.inf
    return _rescue(w, dvec, J, h, lo, hi, gstarts, gtstarts, x, eta, flags, flat[held + G : held + G + n], first)


@njit(cache=True)
def _met(C, h, s, e, x):
    """True when one block's C x = h holds to dual Newton's own tolerance (C, h: the block's rows)."""
    hmax = 0.0
    for a in range(h.shape[0]):
        hmax = max(hmax, abs(h[a]))
    hn = 1.0 + hmax
    gmax = 0.0
    for a in range(h.shape[0]):
        cx = 0.0
        for j in range(s, e):
            cx += C[a, j] * x[j]
        gmax = max(gmax, abs(h[a] - cx))
    return gmax <= 1e-12 * hn  # False for NaN


@njit(cache=True)
def _block_newton(w, d, C, h, lo, hi, sk, tk, x, eta):
    """Dual Newton on one block (C, h, eta: its rows; sk, tk: its joint and row ranges): the 3-row kernel for 3 rows."""
    if tk[1] == 3:
        return dual_newton_solve(w, d, C, h, lo, hi, sk, x, eta, 1e-12, 60)
    return dual_newton_solve_rows(w, d, C, h, lo, hi, sk, tk, x, eta, 1e-12, 60)


# _nrt=True stated: the step (compiled without Numba's reference counting) calls this rare path, which allocates
@njit(cache=True, _nrt=True)
def _rescue(w, d, C, h, lo, hi, starts, tstarts, x, eta, flags, xlast, first):
    """Each block's answer when dual Newton gave up on one (an infeasible or degenerate QP).

    Block k: joints starts[k]:starts[k+1], task rows tstarts[k]:tstarts[k+1] (3 for a position
    task, 6 for a pose task, more for arms a relative task couples). ``first`` ≥ 0: dual Newton
    ran on all blocks and stopped at block ``first`` (the blocks before it converged); −1: it
    has not run. A block it gave up on gets :func:`least_violation_blocks` (its η reset to 0)
    and is flagged in ``flags``; while flagged, later steps try the least-violation solve first,
    warm-started from ``xlast``, and return to dual Newton (from η = 0, as after any rescue)
    once the block's QP is feasible again. Returns 0 (solved), −3 (answered, and the QP is
    infeasible as the exact solver counts it: ‖Cx − h‖₂ > INFEASIBLE_TOL·(1 + ‖h‖₂)) or −2
    (the least-violation kernel hit its cap).
    """
    K = starts.shape[0] - 1
    tk = np.zeros(2, np.int64)  # one block's row range, relative to its first row
    for k in range(max(first, 0), K):
        r0, r1 = tstarts[k], tstarts[k + 1]
        s, e = starts[k], starts[k + 1]
        Ck, hk, ek, sk = C[r0:r1], h[r0:r1], eta[r0:r1], starts[k : k + 2]
        tk[1] = r1 - r0
        if k == first or flags[k] == 0.0:
            if k != first and _block_newton(w, d, Ck, hk, lo, hi, sk, tk, x, ek) >= 0:
                continue
        else:
            x[s:e] = xlast[s:e]
        if least_violation_blocks(w, d, Ck, hk, lo, hi, sk, tk, x, ek, 100) < 0:
            return -2
        ek[:] = 0.0
        xlast[s:e] = x[s:e]
        flags[k] = 0.0 if _met(Ck, hk, s, e, x) else 1.0
        if flags[k] == 0.0 and k != first:  # feasible again: dual Newton answers, as it did before the rescue
            if _block_newton(w, d, Ck, hk, lo, hi, sk, tk, x, ek) < 0:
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


# Compiled without Numba's reference counting (_nrt=False, passed on to the kernels it calls that
# do not state their own): the step allocates nothing (its scratch is in zo and frames), and an
# atomic incref/decref per array view and call was about a fifth of its compiled time. What
# allocates states _nrt=True: the rescue (_rescue), and dual_newton_solve_rows, which blocks of
# different row counts (relative tasks) take every step.
@njit(cache=True, _nrt=False)
def _step_at(t, q, dq, paths, rows, flat, zo, frames, ints, x):
    """Interpolate the sampled path (3, nodes + 1, M [+ 4K]) at t into its last node, then :func:`_core`.

    Columns M… of ``paths[0]`` hold the arms' desired orientations as quaternions (pose tasks
    only), interpolated and normalised as :func:`ndso.network.coupled.path_at` does (nlerp),
    into the desired orientations' slots of ``frames``.
    The warm start η is extrapolated linearly from the last two steps' multipliers (at most
    twice their spacing ahead), which saves about one Newton iteration per arm at 1 kHz.
    With a jerk bound, this step's period is t minus the last step's t (the first step's
    period when t is not later).
    """
    if not np.isfinite(t):
        return -1  # the caller raises
    m = (rows.shape[0] - 21) // 2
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
    L = ints.shape[0]
    K = ints[L - 4]
    jb = o + 2 * m + 2 + ints[L - 3] + n
    if flat[jb] != 0.0:
        flat[jb + 3] = t - flat[jb + 2] if t > flat[jb + 2] else flat[jb + 1]
        flat[jb + 2] = t
    u = max(t / flat[0], 0.0)
    last = paths.shape[1] - 1  # the reference r_d, ṙ_d, r̈_d at t goes into the last node
    k = min(int(u), last - 2)
    wgt = min(u - k, 1.0)
    for i in range(3):
        for r in range(m):
            paths[i, last, r] = (1.0 - wgt) * paths[i, k, r] + wgt * paths[i, k + 1, r]
    if paths.shape[2] > m:
        s = n + 3 * K + 3  # the desired orientations' slots
        for a in range(K):
            nrm = 0.0
            for c in range(4):
                v = (1.0 - wgt) * paths[0, k, m + 4 * a + c] + wgt * paths[0, k + 1, m + 4 * a + c]
                frames[s + a, 0, c] = v
                nrm += v * v
            nrm = np.sqrt(nrm)
            for c in range(4):
                frames[s + a, 0, c] /= nrm
    return _core(q, dq, paths[0, last, :m], paths[1, last, :m], paths[2, last, :m], rows, flat, zo, frames, ints, x)


#: the one signature of :func:`_step_packed`: t [s], then float64 C-contiguous vectors (and the int64 layout);
#: q and dq read-only, so that read-only arrays match too (a writable array converts to it for free)
_VEC = types.float64[::1]
_STATE = types.Array(types.float64, 1, "C", readonly=True)
_STEP_SIGNATURE = types.int64(types.float64, _STATE, _STATE, _VEC, types.int64[::1], _VEC)
#: what :func:`_step_packed` returns when q, dq or x do not have the controller's N entries
_BAD_LENGTH = -4
#: :meth:`Controller.step`'s own code for inputs that match no signature of :func:`_step_packed`
_NO_MATCH = -100


@njit([_STEP_SIGNATURE], cache=True, _nrt=False)
def _step_packed(t, q, dq, buf, ints, x):
    """:func:`_step_at` on the controller's arrays packed end to end in ``buf`` (one array argument, not five).

    buf: paths, rows, flat, zo, frames (C order, the layouts of :func:`_step_at` and
    :func:`_core`); the 6 entries of ``ints`` before its last 4 are where rows, flat, zo and
    frames start and paths' last two dimensions (nodes + 1, columns). Numba's dispatch costs
    ≈0.1 µs per array argument from Python, more than the four reshapes here. Compiled for one
    signature only (:data:`_STEP_SIGNATURE`): other argument types raise TypeError at dispatch
    instead of compiling another specialisation, and :meth:`Controller.step` converts them.
    Returns :data:`_BAD_LENGTH` when q, dq or x do not have N = starts[K] entries.
    """
    L = ints.shape[0]
    n = ints[ints[L - 4]]  # starts[K]
    if q.shape[0] != n or dq.shape[0] != n or x.shape[0] != n:
        return _BAD_LENGTH
    a, b, c, d = ints[L - 10], ints[L - 9], ints[L - 8], ints[L - 7]
    paths = buf[:a].reshape(3, ints[L - 6], ints[L - 5])
    rows = buf[a:b].reshape((b - a) // n, n)
    zo = buf[c:d].reshape((d - c) // 3, 3)
    frames = buf[d:].reshape((buf.shape[0] - d) // 16, 4, 4)
    return _step_at(t, q, dq, paths, rows, buf[b:c], zo, frames, ints, x)


def _as_vector(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 C-contiguous array (itself when it is one already); ShapeError if it is not numeric."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
        return np.ascontiguousarray(value, dtype=_F64)
    return finite_array(name, value)


class Controller:
    """θ̈ = NDSO(t, θ, θ̇) for the arms of ``task``, solved exactly; one call per control period.

    ``step(t, q, dq)`` returns a new array the caller owns; ``step(t, q, dq, out=buf)`` writes
    into the caller's ``buf`` (N,) instead and returns it (no allocation, for the tightest
    loops). The controller takes any t, in any order and at any period: the path (positions,
    and for pose tasks the orientations) is interpolated at t. Position, pose (m = 6), task-axis
    subsets and relative (cooperative) tasks: each block of C (an arm, or an arm with its
    relative partner) is solved by the compiled per-block dual Newton. The scheme's weight must
    be diagonal. An infeasible QP (no θ̈ in the box meets the task) gets the exact solver's
    answer, θ̈ of least task violation (:mod:`ndso.solvers.lexicographic`), in compiled code
    for blocks of any row count; ``last_status`` (a :class:`ndso.solvers.SolveStatus`) says
    SOLVED or INFEASIBLE. Should the compiled solvers give up (a degenerate QP on which the
    least-violation solve reaches its iteration cap), the exact qpsolvers solver answers in
    Python and ``fallbacks`` counts it.

    Jerk bounds (``JointLimits.jerk``, with the scheme's limits on) are folded into the box of
    θ̈ through the previous command, the rule of :func:`ndso.simulation.sampled.fold_jerk`: the
    window is j·(t − t_prev), t_prev the last step's time; on the first step (after
    construction or :meth:`reset`), when t is not later than t_prev, and in
    :meth:`step_reference` it is j·``control_dt`` (required then), and the previous command of
    the first step is θ̈ = 0 (the robot at rest), as in the sampled-data simulation.
    """

    def __init__(self, task: Task, settings: SchemeSettings | None = None, path_node_dt: float = 1e-4,
                 control_dt: float | None = None):  # fmt: skip
        self.task = task
        self.settings = SchemeSettings() if settings is None else settings
        sys = task.system
        n, m = sys.n_joints, sys.n_task
        W = self.settings.weight_matrix(n)
        if np.any(W - np.diag(np.diag(W))):
            raise ConfigError("the controller needs a diagonal weight W")
        self._W = W
        pre, kind, tip, offset, bases, starts = sys.chains
        rows = sys.rows
        sp = structure(W, np.zeros((m, n)), sys.starts, rows)
        K, G = len(starts) - 1, len(rows.gstarts) - 1
        self.path_node_dt = positive("path_node_dt", path_node_dt)
        jerk = task.stacked_limits.jerk if self.settings.limits else None
        if jerk is not None and control_dt is None:
            raise ConfigError("the task has jerk bounds: give Controller(..., control_dt=...) [s], the period of "
                              "the first step's jerk window")  # fmt: skip
        self.control_dt = None if control_dt is None else positive("control_dt", control_dt)
        # the scheme's 11 scalars and 6 limit vectors, in the order of SchemeParams
        args = scheme_params(self.settings, task.stacked_limits, task.q0)
        consts = np.vstack([offset, *args[12:], task.q0, np.diag(W)])
        self._rows = np.ascontiguousarray(np.vstack([consts, np.zeros((2 * m + 12, n))]))  # + J, J̇, J6, J̇6
        jerk_block = np.concatenate([[0.0 if jerk is None else 1.0, self.control_dt or 0.0, -np.inf, 0.0],
                                     np.zeros(n) if jerk is None else jerk, np.zeros(n)])  # fmt: skip
        self._flat = np.concatenate(
            [[self.path_node_dt], np.array(args[:11], float), np.zeros(4 * m + 3 * n), [-np.inf, -np.inf],
             np.zeros(G + n), jerk_block]
        )  # fmt: skip
        plain = m == 3 * K and np.array_equal(rows.axis, np.arange(m) % 3)  # position rows x, y, z on every arm
        sizes = set(np.diff(rows.gtstarts).tolist())
        mk = sizes.pop() if len(sizes) == 1 and sizes <= {3, 6} else 0
        layout = np.concatenate([starts, sp.rlo, sp.rhi, kind, rows.tstarts, rows.axis, rows.partner, rows.gstarts,
                                 rows.gtstarts])  # fmt: skip
        slots = np.zeros((3 * K + 3, 4, 4))  # scratch T, tmp; R_k; two quaternions; R_d; relative poses
        slots[K + 3 : 2 * K + 3, 0, 0] = 1.0  # R_d = identity until a path sets it
        slots[2 * K + 3 :].reshape(K, 16)[:, :7] = rows.rel
        self._frames = np.ascontiguousarray(np.concatenate([pre, tip, bases, slots]))
        nodes = np.arange(int(np.ceil(task.duration / self.path_node_dt)) + 2) * self.path_node_dt
        sampled = np.stack(task.sample_paths(nodes))  # (3, nodes, M), then one node for the reference at t
        self._oriented = bool(np.any((rows.axis >= 3) & (rows.axis < 6)))
        if self._oriented:  # R_d as quaternions in columns M… of paths[0], one hemisphere from node to node
            Q = task.sample_orientations(nodes)
            flip = np.cumprod(np.where(np.sum(Q[1:] * Q[:-1], axis=2) < 0.0, -1.0, 1.0), axis=0)
            Q[1:] *= flip[:, :, None]
            extra = np.zeros((3, len(nodes), 4 * K))
            extra[0] = Q.reshape(len(nodes), 4 * K)
            sampled = np.concatenate([sampled, extra], axis=2)
        self._paths = np.ascontiguousarray(np.concatenate([sampled, np.zeros((3, 1, sampled.shape[2]))], axis=1))
        self._zo = np.zeros((2 * n + K + 35, 3))
        # one buffer holds paths, rows, flat, zo, frames end to end (see _step_packed); the attributes are views
        parts = [self._paths, self._rows, self._flat, self._zo, self._frames]
        ends = np.cumsum([a.size for a in parts])
        self._buf = np.concatenate([a.ravel() for a in parts])
        self._paths, self._rows, self._flat, self._zo, self._frames = (
            self._buf[e - a.size : e].reshape(a.shape) for a, e in zip(parts, ends, strict=True)
        )
        self._ints = np.concatenate([layout, ends[:4], self._paths.shape[1:], [K, G, int(plain), mk]]).astype(np.int64)
        self._quat_d = self._frames[n + 3 * K + 3 : n + 4 * K + 3, 0]
        self._ref = self._paths[:, -1, :m]
        v = self._flat[12:]  # views of the kernel's outputs, for the fallback and the caller
        self._J = self._rows[9 : 9 + m]
        self._d, self._h = v[m : m + n], v[m + n : 2 * m + n]
        self._lo, self._hi = v[2 * m + n : 2 * m + 2 * n], v[2 * m + 2 * n : 2 * m + 3 * n]
        self._eta = v[2 * m + 3 * n : 3 * m + 3 * n]
        self._history = v[3 * m + 3 * n : 4 * m + 3 * n + 2]  # η one step back, t_last, t_prev
        self._rescue = v[4 * m + 3 * n + 2 : 4 * m + 4 * n + 2 + G]  # the blocks' flags, their last θ̈
        self._jerk = v[4 * m + 4 * n + 2 + G :]  # on, first period, t_prev, period, j (N), last command (N)
        self._fallback = ExactQPSolver()
        #: how the last step's answer came about: SOLVED, or INFEASIBLE (θ̈ of least violation, physical limits first)
        self.last_status = _SOLVED
        #: steps answered in Python by the exact qpsolvers solver (the compiled solvers could not)
        self.fallbacks = 0
        self.n, self.m, self.n_arms = n, m, K
        self._shape = (n,)
        #: set once a step's inputs matched no compiled signature: steps are converted first from then on
        self._converting = False

    def reset(self) -> None:
        """Forget the past steps: warm start, rescue state and (jerk bounds) the previous command and time.

        The next step is then a first step: η from 0, and with a jerk bound the robot taken at
        rest (previous θ̈ = 0) with the window j·``control_dt``.
        """
        self._eta[:] = 0.0
        self._history[:] = 0.0
        self._history[-2:] = -np.inf
        self._rescue[:] = 0.0
        self._jerk[2] = -np.inf
        self._jerk[4 + self.n :] = 0.0
        self.last_status = _SOLVED

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """θ̈ [rad/s²] (N,) at time t [s] and stacked state q [rad], dq [rad/s] (float64, shape (N,)).

        Returns a new array, or ``out`` (float64, shape (N,), not q or dq) filled with θ̈ when
        given. The compiled step writes θ̈ straight into that array (no copy on the way out).
        float64 C-contiguous arrays take the fastest path; other array-likes (lists, other
        dtypes, strided views) are converted first. A wrong shape or a value that is not a
        finite number raises :class:`ndso.ShapeError`.
        """
        if out is None:
            out = np.empty(self.n)
        if self._converting:
            return self._step_converted(t, q, dq, out)
        try:  # float64 C-contiguous vectors go straight in; the compiled step checks their lengths
            it = _step_packed(t, q, dq, self._buf, self._ints, out)
        except TypeError:  # no match for Numba's one signature (Numba takes ≈0.2 ms to say so)
            it = _NO_MATCH
        if it == _NO_MATCH:  # from now on every step is checked and converted first (≈1 µs)
            self._converting = True
            return self._step_converted(t, q, dq, out)
        if it >= 0:
            self.last_status = _SOLVED
            return out
        if it == _BAD_LENGTH:
            raise self._bad_shapes(q, dq, out)
        self._after(it, float(t), q, dq, out)
        return out

    def _step_converted(self, t: Any, q: Any, dq: Any, out: Any) -> np.ndarray:
        """:meth:`step` for inputs that are not float64 C-contiguous vectors (lists, other dtypes, strided views)."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise ShapeError(f"t must be a finite time [s], got {t!r}") from None
        qa, dqa = _as_vector("q", q), _as_vector("dq", dq)
        if not isinstance(out, np.ndarray) or out.shape != self._shape or out.dtype != _F64:
            raise self._bad_out(out)
        if not out.flags.writeable:
            raise ShapeError("out must be a writable array: θ̈ is written into it")
        if qa.shape != self._shape or dqa.shape != self._shape:
            raise self._bad_shapes(qa, dqa, out)
        x = out if out.flags.c_contiguous else np.empty(self.n)
        it = _step_packed(t, qa, dqa, self._buf, self._ints, x)
        if it >= 0:
            self.last_status = _SOLVED
        else:
            self._after(it, t, qa, dqa, x)
        if x is not out:
            out[:] = x
        return out

    def _bad_shapes(self, q: np.ndarray, dq: np.ndarray, out: np.ndarray) -> ShapeError:
        if q.shape != self._shape or dq.shape != self._shape:
            return ShapeError(f"q and dq must have shape {self._shape}, got {q.shape} and {dq.shape}")
        return self._bad_out(out)

    def _after(self, it: int, t: float, q: np.ndarray, dq: np.ndarray, x: np.ndarray) -> None:
        """The rare outcomes of a step: an infeasible QP answered in compiled code, bad input, or the fallback."""
        if it == -3:
            self.last_status = _INFEASIBLE
            return
        if not math.isfinite(t):
            raise ShapeError(f"t must be a finite time [s], got {t!r}")
        self._fall_back(q, dq, self._ref, x)

    def step_reference(self, q: np.ndarray, dq: np.ndarray, rd: np.ndarray, drd: np.ndarray, ddrd: np.ndarray,
                       out: np.ndarray | None = None, quat_d: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """θ̈ for a reference given by the caller; ``out`` as in :meth:`step`.

        rd, drd, ddrd (M,): the task rows' r_d, ṙ_d, r̈_d as :meth:`ndso.Task.sample_paths` gives
        them (position rows [m], [m/s], [m/s²]; orientation rows 0, ω_d [rad/s], ω̇_d [rad/s²];
        relative rows 0). ``quat_d`` (K, 4): every arm's desired orientation R_d as a unit
        quaternion (w, x, y, z), required when the task has orientation rows.
        """
        if q.shape != self._shape or dq.shape != self._shape or rd.shape != drd.shape or rd.shape != ddrd.shape:
            raise ShapeError(f"q, dq must have shape {self._shape} and r_d, ṙ_d, r̈_d shape ({self.m},)")
        if rd.shape != (self.m,):
            raise ShapeError(f"r_d, ṙ_d, r̈_d must have shape ({self.m},), got {rd.shape}")
        if self._oriented:
            if quat_d is None:
                raise ShapeError(f"the task has orientation rows: give quat_d ({self.n_arms}, 4), R_d per arm")
            qd = finite_array("quat_d", quat_d, (self.n_arms, 4))
            self._quat_d[:] = qd / np.linalg.norm(qd, axis=1)[:, None]
        x = np.empty(self.n) if out is None else out
        if x.shape != self._shape or (x.dtype is not _F64 and x.dtype != _F64):
            raise self._bad_out(x)
        self._history[-2:] = -np.inf  # no time here: the next step() does not extrapolate η
        self._jerk[3] = self._jerk[1]  # the jerk window of control_dt
        it = _core(q, dq, rd, drd, ddrd, self._rows, self._flat, self._zo, self._frames, self._ints, x)
        if it >= 0:
            self.last_status = _SOLVED
        elif it == -3:
            self.last_status = _INFEASIBLE
        else:
            self._fall_back(q, dq, np.stack([rd, drd, ddrd]), x)
        return x

    def _bad_out(self, out: Any) -> ShapeError:
        got = f"{out.shape} {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
        return ShapeError(f"out must have shape {self._shape} and dtype float64, got {got}")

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
        if self._jerk[0] != 0.0:
            self._jerk[4 + self.n :] = sol.x  # the previous command of the next step's jerk window
        self.last_status = sol.status
        self.fallbacks += 1
