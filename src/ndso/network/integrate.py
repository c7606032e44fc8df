"""The coupled robot + network run over [0, T]: chunks of compiled steps, progress, divergence checks."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from .._validate import positive
from ..collision.monitor import Collision
from ..exceptions import ConfigError, IntegrationError, ShapeError
from ..robot.kernels import task_kinematics
from ..scheme import SchemeSettings, scheme_params
from ..scheme.terms import structure
from ..task import Task
from ..timegrid import new_series, time_grid
from .coupled import PathTable, Recorder, StepRange, held_kinematics_buffers, raise_stiffness
from .explicit import EulerState, network_run
from .field import NetworkParams
from .implicit import ImplicitOptions, ImplicitState, network_run_implicit
from .perturbation import Perturbation, perturbation_table
from .rows import network_rows, row_blocks

__all__ = ["NetworkIntegration", "NETWORK_INTEGRATORS", "integrate_network", "check_euler_step",
           "euler_rate_at_start"]  # fmt: skip

#: integrators of the network's continuous-time field (NetworkIntegration.integrator)
NETWORK_INTEGRATORS = ("euler", "backward-euler", "bdf2")

#: Linear solves per implicit step before the active-set search gives up (keeps the last solve).
MAX_ACTIVE_SETS = 8
#: An implicit step that starts with the network's error ‖e‖∞ above REFINE_ERROR is split into
#: REFINE substeps. Tracking a feasible QP keeps ‖e‖∞ near 1e-3 (at most 0.03 on the pentagram);
#: where the QP is infeasible η runs away, ‖e‖∞ reaches 0.1–30, and the trajectory depends on
#: the step far more (200 µs steps were 7e-2 rad off a 2 µs run there, 50 µs ones 1e-3).
REFINE = 4
REFINE_ERROR = 0.05


@dataclass(frozen=True)
class NetworkIntegration:
    """How the network's continuous-time field (61)/(62) is integrated with the robot.

    network_integrator:

    * ``"bdf2"`` (default): BDF2 on the field's piecewise-linear form, each step solved exactly
      on the projection's active set (:mod:`ndso.network.implicit`). A-stable, so the step is
      set by accuracy, not by γ: at 2e-4 s the 4 s pentagram stays within 3e-7 rad of the
      1 µs Euler reference all along. A step that starts with the network far from
      equilibrium (‖e‖∞ > 0.05, in practice where the QP is infeasible) is split into 4.
    * ``"backward-euler"``: the same, first order (about 1e-6 rad at 2e-4 s).
    * ``"euler"``: explicit Euler, the fine-step reference at network_dt = 1e-6 s; it is stable
      only while network_dt · γ(2 + ‖J‖_F²) < 2 (about 7 µs at γ = 1e5) and stops with a
      :class:`ConfigError` naming a safe step otherwise (before the run where the initial
      state already shows it, :func:`check_euler_step`).

    network_dt [s]: the integration step. kin_every: steps between exact kinematics
    evaluations (1 = every step). path_node_dt [s]: spacing of the path samples the network
    interpolates between.
    """

    network_integrator: str = "bdf2"
    network_dt: float = 2e-4
    kin_every: int = 1
    path_node_dt: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("network_dt", "path_node_dt"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if isinstance(self.kin_every, bool) or int(self.kin_every) != self.kin_every or self.kin_every < 1:
            raise ConfigError(f"kin_every must be a positive integer, got {self.kin_every!r}")
        object.__setattr__(self, "kin_every", int(self.kin_every))
        if self.network_integrator not in NETWORK_INTEGRATORS:
            raise ConfigError(
                f"unknown network_integrator {self.network_integrator!r}; use one of {', '.join(NETWORK_INTEGRATORS)}"
            )

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return asdict(self)


def integrate_network(
    task: Task,
    settings: SchemeSettings,
    gamma: float,
    perturbation: Perturbation | None,
    integration: NetworkIntegration,
    T: float,
    record_dt: float,
    progress: Callable[[float, float], None] | None = None,
    collision: Collision | None = None,
) -> dict[str, np.ndarray]:
    """Run the robot and the network (61) — (62) with ``perturbation`` — over [0, T] [s].

    The network starts at rest, u(0) = 0. ``collision`` (avoiding) adds its barrier rows to the
    network's QP at every step, one slot per pair (:mod:`ndso.network.rows`): u = [x; η; μ]
    with P = number of pairs, and ``perturbation`` must then be sized N + M + P. Returns the
    recorded series (``SimulationResult``'s names) plus ``_certified`` (instants certified
    feasible), for the implicit integrators ``_stats`` (linear solves, unsettled and refined
    steps) and with rows ``_rows`` (the slots, the most active at once). Raises
    :class:`IntegrationError` when the state stops being finite, and :class:`ConfigError` (a
    refused setting, not a divergence) when explicit Euler's step is too long for the network's
    fastest rate: before the first step at the initial state (:func:`check_euler_step`), or at the
    kinematics update where the bound first exceeds 2 / network_dt.
    """
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    n_steps, rec_every, n_rec, dt = time_grid(T, integration.network_dt, record_dt)
    node_dt = integration.path_node_dt
    n_nodes = int(np.ceil(T / node_dt)) + 2
    if sys.has_orientation and integration.kin_every != 1:
        raise ConfigError(
            f"kin_every = {integration.kin_every} holds the kinematics between evaluations, which pose tasks "
            "(orientation rows) do not support; use kin_every 1"
        )
    path = path_table(task, node_dt, n_nodes)
    scheme = scheme_params(settings, task.stacked_limits, task.q0)
    pert = perturbation_table(perturbation)
    q, dq = task.q0.copy(), task.dq0.copy()
    held = held_kinematics_buffers(q, m)
    series = new_series(n_rec, n, m)
    certified = np.zeros(n_rec, dtype=np.bool_)
    rec = Recorder(rec_every, series["t"], series["q"], series["dq"], series["ddq"], series["rd"], series["r"],
                   series["lower"], series["upper"], series["residual"], series["solver_error"], series["crossed"],
                   certified)  # fmt: skip
    W = settings.weight_matrix(n)
    sp = structure(W, held.J, sys.starts, sys.rows)
    implicit = integration.network_integrator != "euler"
    rows = None if collision is None or not collision.avoid else network_rows(collision)
    p = 0 if rows is None else rows.ineq.b.shape[0]
    if perturbation is not None and perturbation.S_amp.shape[0] != n + m + p:
        raise ShapeError(f"the perturbation is sized {perturbation.S_amp.shape[0]}, the network state {n + m + p} "
                         f"(N + M + P = {n} + {m} + {p})")  # fmt: skip
    if implicit:
        L = n + m + p
        state = ImplicitState(q, dq, np.zeros(L), np.full(L, np.nan), np.full(n, np.nan), np.zeros(L, np.int64),
                              np.array([dt]))  # fmt: skip
        x = state.u[:n]
        counts = np.zeros(3, np.int64)
        blocks = network_blocks(sys.rows.gstarts, W, perturbation is not None, sys.rows.gtstarts)
        if rows is not None:
            blocks = row_blocks(blocks, n, m, collision)  # type: ignore[arg-type]  # rows imply collision
        opts = ImplicitOptions(float(gamma), MAX_ACTIVE_SETS, integration.network_integrator == "bdf2", REFINE,
                               REFINE_ERROR)  # fmt: skip
    else:
        check_euler_step(task, settings, gamma, integration)
        euler = EulerState(q, dq, np.zeros(n), np.zeros(m))
        x = euler.x
        eta_max = settings.varpi if rows is None else min(settings.varpi, rows.eta_max)
        net = NetworkParams(W, float(gamma), eta_max, settings.varpi)
        stiffness = np.zeros(1)
    chunk = max(rec_every, (int(0.05 / dt) // rec_every) * rec_every)
    ri = 0
    for i0 in range(0, n_steps, chunk):
        i1 = min(i0 + chunk, n_steps)
        steps = StepRange(i0, i1, i1 == n_steps, dt, integration.kin_every)
        if implicit and rows is None:
            ri = network_run_implicit(sys.chains, sp, state, held, steps, path, scheme, W, blocks, opts, pert, rec,
                                      counts, ri)  # fmt: skip
        elif implicit:
            ri = network_run_implicit(sys.chains, sp, state, held, steps, path, scheme, W, blocks, opts, pert, rec,
                                      counts, ri, rows)  # fmt: skip
        elif rows is None:
            ri = network_run(sys.chains, sp, euler, held, steps, path, scheme, net, pert, rec, stiffness, ri)
        else:
            ri = network_run(sys.chains, sp, euler, held, steps, path, scheme, net, pert, rec, stiffness, ri, rows)
        if not implicit and dt * stiffness[0] >= 2.0:  # refused before it could diverge: a setting, not a failure
            raise _euler_step_error(dt, stiffness[0], i1 * dt)
        mu = None if rows is None else (state.u[n + m :] if implicit else rows.ineq.mu)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(x)) and (mu is None or np.all(np.isfinite(mu)))):
            raise IntegrationError(f"the network diverged at t = {i1 * dt:.4f} s; reduce network_dt")
        if progress is not None:
            progress(i1 / n_steps, i1 * dt)
    if ri != n_rec:
        raise AssertionError(f"internal: recorded {ri} of {n_rec} samples")
    series["iterations"][1:] = rec_every
    if implicit:
        series["_stats"] = {  # type: ignore[assignment]  # a dict of counts beside the arrays, popped by simulate
            "linear_solves": int(counts[0]),
            "unsettled_steps": int(counts[1]),
            "refined_steps": int(counts[2]),
        }
    if rows is not None:  # the row slots and the most of them active at once
        series["_rows"] = {"slots": p, "max_active": int(rows.max_active[0])}  # type: ignore[assignment]
    if rows is not None:
        certified[:] = False  # the certificate checks the task and the box only, not the rows
    series["_certified"] = certified
    return series


def euler_rate_at_start(task: Task, settings: SchemeSettings, gamma: float) -> float:
    """γ(2 + ‖J_k(θ(0))‖_F²) [1/s], the largest over the arms' blocks k of J at the initial state.

    The bound of the network's fastest rate that explicit Euler checks at every kinematics update
    (:func:`ndso.network.coupled.raise_stiffness`), at t = 0; avoidance rows, which add γ‖A‖_F²
    where they are active, are left to that check.
    """
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    f, J, Jd = np.empty(m), np.empty((m, n)), np.empty((m, n))
    sp = structure(settings.weight_matrix(n), J, sys.starts, sys.rows)
    task_kinematics(sys.chains, sp, task.q0.copy(), task.dq0.copy(), task.sample_orientations(np.zeros(1))[0], f, J, Jd)
    rate = np.zeros(1)
    raise_stiffness(J, sys.starts, sp, float(gamma), rate)
    return float(rate[0])


def check_euler_step(task: Task, settings: SchemeSettings, gamma: float, integration: NetworkIntegration) -> None:
    """Refuse explicit Euler whose network_dt [s] is unstable at the initial state: dt · rate ≥ 2.

    ``rate`` = :func:`euler_rate_at_start`. Raises :class:`ConfigError` naming the safe step
    (< 2 / rate) before anything is integrated; the other integrators are A-stable and never refused.
    """
    if integration.network_integrator != "euler":
        return
    rate = euler_rate_at_start(task, settings, gamma)
    if integration.network_dt * rate >= 2.0:
        raise _euler_step_error(integration.network_dt, rate, 0.0)


def _euler_step_error(dt: float, rate: float, t: float) -> ConfigError:
    return ConfigError(
        f"network_dt = {dt:g} s is too long for explicit Euler at t = {t:.4f} s: the network's fastest rate may "
        f"reach {rate:.3g} 1/s there (stable only while network_dt · rate < 2); use network_dt < {2.0 / rate:.2g} s "
        "or network_integrator 'bdf2'"
    )


#: the path tables sampled so far, per task object (a sweep's batch runs one task with many seeds)
_PATH_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def path_table(task: Task, node_dt: float, n_nodes: int) -> PathTable:
    """``task``'s paths sampled at the nodes k·node_dt [s], k < n_nodes, as the kernels read them.

    Kept per task object, its path objects and the nodes, and handed out again to later runs
    of the same task (the kernels only read it; paths do not change once built), so the runs of
    a sweep's batch that share one experiment sample its paths once.
    """
    key = (node_dt, n_nodes, tuple(map(id, task.paths)), tuple(map(id, task.orientations)))
    kept = _PATH_TABLES.setdefault(task, {})
    if key not in kept:
        nodes = np.arange(n_nodes) * node_dt
        kept.clear()  # one table per task: a new duration or node spacing replaces it
        kept[key] = PathTable(node_dt, *task.sample_paths(nodes), np.ascontiguousarray(task.sample_orientations(nodes)))
    return kept[key]


def network_blocks(
    starts: np.ndarray, W: np.ndarray, perturbed: bool, task_starts: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """Blocks of u = [x; η] that the implicit step may solve apart: one per arm, unless coupled.

    Block k (an arm, or an arm with its partner in a relative task) owns joints
    starts[k]:starts[k+1] and task rows task_starts[k]:task_starts[k+1] (None: 3 per block).

    The arms' networks are coupled by a perturbation ΔD (dense) or by entries of W between arms.
    Returns (bidx, bstart, wlo, whi): block b is u[bidx[bstart[b]:bstart[b + 1]]]; row i of W is
    read in columns wlo[i]:whi[i] (its arm's, or all of them when W couples the arms).
    """
    n = int(starts[-1])
    K = len(starts) - 1
    ts = 3 * np.arange(K + 1) if task_starts is None else np.asarray(task_starts, np.int64)
    m = int(ts[-1])
    mask = np.zeros_like(W, dtype=bool)
    for k in range(K):
        mask[starts[k] : starts[k + 1], starts[k] : starts[k + 1]] = True
    w_coupled = bool(np.any(W[~mask] != 0.0))
    arm_of = np.repeat(np.arange(K), np.diff(starts))
    wlo = np.zeros(n, np.int64) if w_coupled else starts[arm_of].astype(np.int64)
    whi = np.full(n, n, np.int64) if w_coupled else starts[arm_of + 1].astype(np.int64)
    if perturbed or w_coupled:
        return np.arange(n + m, dtype=np.int64), np.array([0, n + m], np.int64), wlo, whi
    idx = [np.r_[np.arange(starts[k], starts[k + 1]), n + np.arange(ts[k], ts[k + 1])] for k in range(K)]
    bidx = np.concatenate(idx).astype(np.int64)
    return bidx, np.cumsum([0] + [len(i) for i in idx]).astype(np.int64), wlo, whi
