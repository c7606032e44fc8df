"""Run the scheme over [0, T]: the network in continuous time, other solvers in a sampled loop."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import __version__
from .._validate import positive
from ..exceptions import ConfigError
from ..network.explicit import network_run
from ..network.implicit import network_run_implicit
from ..result import SimulationResult
from ..robot.kernels import multi_kinematics
from ..scheme import QP, SchemeSettings, build_qp, scheme_args
from ..scheme.terms import qp_terms, structure
from ..solvers import Solver, get_solver, is_infeasible
from ..solvers.lvi_pdnn import perturbation_arrays
from ..task import Task

__all__ = ["simulate", "SimulationOptions", "Progress"]

#: integrators of the network's continuous-time field (SimulationOptions.network_integrator)
NETWORK_INTEGRATORS = ("euler", "backward-euler", "bdf2")

#: progress(fraction_done in [0, 1], simulated time [s])
Progress = Callable[[float, float], None]


@dataclass(frozen=True)
class SimulationOptions:
    """Time grids of a run.

    duration [s]: simulated horizon (None: the task's T). record_dt [s]: spacing of the
    recorded time series. control_dt [s]: control period of the sampled-data loop (exact and
    pinv solvers; θ̈ held over each period). network_dt [s]: step of the network integration
    (continuous solvers). kin_every: steps between kinematics evaluations (1 = every step).
    path_node_dt [s]: spacing of the path samples the network interpolates between.
    network_integrator: how the network's continuous-time field (61)/(62) is integrated —

    * ``"bdf2"`` (default): BDF2 on the field's piecewise-linear form, each step solved exactly
      on the projection's active set (:mod:`ndso.network.implicit`). A-stable, so the step is
      set by accuracy, not by γ: at 2e-4 s the 4 s pentagram stays within 3e-7 rad of the
      1 µs Euler reference all along. A step that starts with the network far from
      equilibrium (‖e‖∞ > 0.05, in practice where the QP is infeasible) is split into 4.
    * ``"backward-euler"``: the same, first order (about 1e-6 rad at 2e-4 s).
    * ``"euler"``: explicit Euler, the fine-step reference at network_dt = 1e-6 s; it is stable
      only while network_dt · γ(2 + ‖J‖_F²) < 2 (about 7 µs at γ = 1e5) and stops with an
      error naming a safe step otherwise.
    """

    duration: float | None = None
    record_dt: float = 1e-3
    control_dt: float = 1e-3
    network_dt: float = 2e-4
    kin_every: int = 1
    path_node_dt: float = 1e-4
    network_integrator: str = "bdf2"

    def __post_init__(self) -> None:
        if self.duration is not None:
            object.__setattr__(self, "duration", positive("duration T [s]", self.duration))
        for name in ("record_dt", "control_dt", "network_dt", "path_node_dt"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if isinstance(self.kin_every, bool) or int(self.kin_every) != self.kin_every or self.kin_every < 1:
            raise ConfigError(f"kin_every must be a positive integer, got {self.kin_every!r}")
        if self.network_integrator not in NETWORK_INTEGRATORS:
            raise ConfigError(
                f"unknown network_integrator {self.network_integrator!r}; use one of {', '.join(NETWORK_INTEGRATORS)}"
            )

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return asdict(self)


def _ratio(name: str, big: float, small: float, small_name: str) -> int:
    k = big / small
    kr = int(round(k))
    if kr < 1 or abs(k - kr) > 1e-6 * k:
        raise ConfigError(f"{name} ({big:g} s) must be a whole multiple of {small_name} ({small:g} s)")
    return kr


def _time_grid(T: float, dt: float, dt_name: str, record_dt: float) -> tuple[int, int, int]:
    """(steps over [0, T], steps between records, records) for a step ``dt`` and ``record_dt``."""
    n_steps = _ratio("duration", T, dt, dt_name)
    rec_every = _ratio("record_dt", record_dt, dt, dt_name)
    if n_steps % rec_every:
        raise ConfigError(f"duration ({T:g} s) must be a whole multiple of record_dt ({record_dt:g} s)")
    return n_steps, rec_every, n_steps // rec_every + 1


def simulate(
    task: Task,
    settings: SchemeSettings | None = None,
    solver: str | Solver = "lvi-pdnn",
    options: SimulationOptions | None = None,
    progress: Progress | None = None,
    **solver_options: object,
) -> SimulationResult:
    """Simulate the arms of ``task`` under the NDSO scheme solved by ``solver``.

    Returns a :class:`SimulationResult` with the recorded series, the settings and metrics.
    """
    settings = SchemeSettings() if settings is None else settings
    options = SimulationOptions() if options is None else options
    if not isinstance(task, Task):
        raise ConfigError(f"task must be a Task, got {type(task).__name__}")
    if not isinstance(settings, SchemeSettings):
        raise ConfigError(f"settings must be SchemeSettings, got {type(settings).__name__}")
    slv = get_solver(solver, **solver_options)
    settings.weight_matrix(task.system.n_joints)  # checks the weight size
    T = task.duration if options.duration is None else options.duration
    wall0 = time.perf_counter()
    if slv.continuous:
        series = _run_network(task, settings, slv, options, T, progress)
    else:
        series = _run_sampled(task, settings, slv, options, T, progress)
    _flag_infeasible(task, settings, series)
    stats = series.pop("_stats", None)
    wall = time.perf_counter() - wall0
    config = {
        "ndso_version": __version__,
        "settings": settings.to_dict(),
        "solver": {"name": slv.name, **slv.options()},
        "options": {**options.to_dict(), "duration": T},
        "system": _system_dict(task),
    }
    if stats is not None:
        config["network_integration"] = stats
    return SimulationResult(
        series=series,
        arm_names=task.system.names,
        starts=task.system.starts.tolist(),
        limits=task.limits,
        config=config,
        wall_time_s=wall,
    )


def _system_dict(task: Task) -> dict:
    return {
        "arms": [
            {
                "name": a.name,
                "dh": a.dh.rows().tolist(),
                "dh_source": a.dh.source,
                "transform_base_to_world": a.transform_base_to_world.tolist(),
            }
            for a in task.system.arms
        ],
        "limits": {lim.name: lim.to_dict() for lim in task.limits},
        "q0": task.q0.tolist(),
    }


def _alloc(k: int, n: int, m: int) -> dict[str, np.ndarray]:
    return {
        "t": np.empty(k),
        "q": np.empty((k, n)),
        "dq": np.empty((k, n)),
        "ddq": np.empty((k, n)),
        "rd": np.empty((k, m)),
        "r": np.empty((k, m)),
        "lower": np.empty((k, n)),
        "upper": np.empty((k, n)),
        "residual": np.empty(k),
        "solver_error": np.empty(k),
        "iterations": np.zeros(k, dtype=np.int64),
        "crossed": np.zeros(k, dtype=np.int64),
        "infeasible": np.zeros(k, dtype=bool),
    }


def _run_network(
    task: Task, settings: SchemeSettings, slv: Solver, opt: SimulationOptions, T: float, progress: Progress | None
) -> dict[str, np.ndarray]:
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    dt = opt.network_dt
    n_steps, rec_every, n_rec = _time_grid(T, dt, "network_dt", opt.record_dt)
    node_dt = opt.path_node_dt
    n_nodes = int(np.ceil(T / node_dt)) + 2
    R, dR, ddR = task.sample_paths(np.arange(n_nodes) * node_dt)
    lim = task.stacked_limits
    pert = slv.perturbation(n + m)  # type: ignore[attr-defined]
    parr = perturbation_arrays(pert)  # (perturbed, ΔD and ΔS tables)
    q, dq = task.q0.copy(), task.dq0.copy()
    x, eta = np.zeros(n), np.zeros(m)
    # held kinematics: f_k, J_k, J̇ at (q_kin, t_kin), and the current J
    held = (np.empty(m), np.zeros((m, n)), np.zeros((m, n)), q.copy(), np.zeros(1), np.zeros((m, n)))
    rec = _alloc(n_rec, n, m)
    W = settings.weight_matrix(n)
    struct = structure(W, held[-1], sys.starts)
    certified = np.zeros(n_rec, dtype=np.bool_)
    stiffness = np.zeros(1)
    recs = (
        rec["t"], rec["q"], rec["dq"], rec["ddq"], rec["rd"], rec["r"], rec["lower"], rec["upper"],
        rec["residual"], rec["solver_error"], rec["crossed"], certified,
    )  # fmt: skip
    implicit = opt.network_integrator != "euler"
    if implicit:
        u = np.zeros(n + m)
        u_prev = np.full(n + m, np.nan)
        acc_prev = np.full(n, np.nan)
        act = np.zeros(n + m, np.int64)
        h_last = np.array([dt])
        counts = np.zeros(3, np.int64)
        bidx, bstart = _network_blocks(sys.starts, W, pert is not None)
    chunk = max(rec_every, (int(0.05 / dt) // rec_every) * rec_every)
    ri = 0
    for i0 in range(0, n_steps, chunk):
        i1 = min(i0 + chunk, n_steps)
        common = (i0, i1, i1 == n_steps, dt, int(opt.kin_every), node_dt, R, dR, ddR, *scheme_args(settings, lim))
        if implicit:
            ri = network_run_implicit(
                *sys.chains, q, dq, u, u_prev, acc_prev, act, h_last, task.q0, *held, *common, W,
                struct[2], struct[3], bidx, bstart, slv.gamma, _MAX_ACTIVE_SETS, opt.network_integrator == "bdf2",
                _REFINE, _REFINE_ERROR, *parr, rec_every, *recs, counts, ri,
            )  # fmt: skip
            x = u[:n]
        else:
            ri = network_run(
                *sys.chains, q, dq, x, eta, task.q0, *held, *common, W, *struct, slv.gamma,  # type: ignore[attr-defined]
                *parr, rec_every, *recs, stiffness, ri,
            )  # fmt: skip
            if dt * stiffness[0] >= 2.0:
                raise ConfigError(
                    f"network_dt = {dt:g} s is too long for explicit Euler at t = {i1 * dt:.4f} s: the network's "
                    f"fastest rate may reach {stiffness[0]:.3g} 1/s here; use network_dt < {2.0 / stiffness[0]:.2g} s"
                    " or network_integrator 'bdf2'"
                )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(x))):
            raise ConfigError(f"the network diverged at t = {i1 * dt:.4f} s; reduce network_dt")
        if progress is not None:
            progress(i1 / n_steps, i1 * dt)
    if ri != n_rec:
        raise AssertionError(f"internal: recorded {ri} of {n_rec} samples")
    rec["iterations"][1:] = rec_every
    if implicit:
        rec["_stats"] = {
            "linear_solves": int(counts[0]),
            "unsettled_steps": int(counts[1]),
            "refined_steps": int(counts[2]),
        }
    rec["_certified"] = certified
    return rec


#: Linear solves per implicit step before the active-set search gives up (keeps the last solve).
_MAX_ACTIVE_SETS = 8
#: An implicit step that starts with the network's error ‖e‖∞ above _REFINE_ERROR is split into
#: _REFINE substeps. Tracking a feasible QP keeps ‖e‖∞ near 1e-3 (at most 0.03 on the pentagram);
#: where the QP is infeasible η runs away, ‖e‖∞ reaches 0.1–30, and the trajectory depends on
#: the step far more (200 µs steps were 7e-2 rad off a 2 µs run there, 50 µs ones 1e-3).
_REFINE = 4
_REFINE_ERROR = 0.05


def _network_blocks(starts: np.ndarray, W: np.ndarray, perturbed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Blocks of u = [x; η] that the implicit step may solve apart: one per arm, unless coupled.

    The arms' networks are coupled by a perturbation ΔD (dense) or by entries of W between arms.
    Returns (bidx, bstart): block b is u[bidx[bstart[b]:bstart[b + 1]]].
    """
    n = int(starts[-1])
    K = len(starts) - 1
    mask = np.zeros_like(W, dtype=bool)
    for k in range(K):
        mask[starts[k] : starts[k + 1], starts[k] : starts[k + 1]] = True
    if perturbed or np.any(W[~mask] != 0.0):
        return np.arange(n + 3 * K, dtype=np.int64), np.array([0, n + 3 * K], np.int64)
    idx = [np.r_[np.arange(starts[k], starts[k + 1]), n + 3 * k + np.arange(3)] for k in range(K)]
    return np.concatenate(idx).astype(np.int64), np.cumsum([0] + [len(i) for i in idx]).astype(np.int64)


def _run_sampled(
    task: Task, settings: SchemeSettings, slv: Solver, opt: SimulationOptions, T: float, progress: Progress | None
) -> dict[str, np.ndarray]:
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    dt = opt.control_dt
    n_steps, rec_every, n_rec = _time_grid(T, dt, "control_dt", opt.record_dt)
    R, dR, ddR = task.sample_paths(np.arange(n_steps + 1) * dt)
    lim = task.stacked_limits
    W = settings.weight_matrix(n)
    q, dq = task.q0.copy(), task.dq0.copy()
    f, J, Jd = np.empty(m), np.empty((m, n)), np.empty((m, n))
    d, h, lo, hi = np.empty(n), np.empty(m), np.empty(n), np.empty(n)
    _, _, rlo, rhi, _, _ = structure(W, J, sys.starts)
    blocks = tuple(sys.starts.tolist())
    rec = _alloc(n_rec, n, m)
    ri = 0
    report_every = max(1, n_steps // 50)
    warm = None
    for k in range(n_steps + 1):
        multi_kinematics(sys.chains, q, dq, f, J, Jd)
        crossed = qp_terms(
            q,
            dq,
            task.q0,
            f,
            J,
            Jd,
            R[k],
            dR[k],
            ddR[k],
            *scheme_args(settings, lim),
            d,
            h,
            lo,
            hi,
            rlo,
            rhi,
        )
        sol = slv.solve(QP(W, d, J, h, lo, hi, int(crossed), blocks), warm)
        acc = sol.x
        warm = acc
        if not np.all(np.isfinite(acc)):
            raise ConfigError(f"solver {slv.name} returned a non-finite θ̈ at t = {k * dt:.4f} s")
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


def _flag_infeasible(task: Task, settings: SchemeSettings, rec: dict[str, np.ndarray]) -> None:
    """Mark recorded instants whose QP has no feasible point (checked where the residual is large)."""
    certified = rec.pop("_certified", np.zeros(len(rec["t"]), dtype=bool))
    if not settings.limits:
        return  # the box is ±ϖ: every QP with full-rank J is feasible
    for i in np.flatnonzero(rec["residual"] > _SUSPECT_RESIDUAL):
        if not (rec["infeasible"][i] or certified[i]):
            qp = build_qp(task, settings, rec["t"][i], rec["q"][i], rec["dq"][i])
            rec["infeasible"][i] = is_infeasible(qp)
