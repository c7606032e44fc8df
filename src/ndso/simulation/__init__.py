"""Run the scheme over [0, T].

Continuous-time solvers integrate themselves with the robot; the others answer one QP per
control period in a sampled-data loop.
"""

from __future__ import annotations

import time

import numpy as np

from .. import __version__
from ..collision.monitor import Collision, CollisionRecord, measure_record
from ..disturbance import Disturbances
from ..estimation import FilterSettings
from ..exceptions import ConfigError
from ..result import SimulationResult
from ..robot import MultiArm
from ..scheme import SchemeSettings
from ..solvers import ContinuousSolver, Solver, get_solver
from ..solvers.exact import SUSPECT_RESIDUAL
from ..solvers.registry import refuse_disturbed_continuous
from ..task import Task
from .options import MAX_RECORD_DT, SimulationOptions, check_record_dt
from .sampled import Progress, flag_infeasible, record_every, run_sampled

__all__ = ["simulate", "SimulationOptions", "Progress", "MAX_RECORD_DT"]


def simulate(
    task: Task,
    settings: SchemeSettings | None = None,
    solver: str | Solver = "lvi-pdnn",
    options: SimulationOptions | None = None,
    progress: Progress | None = None,
    disturbances: Disturbances | None = None,
    plant: MultiArm | None = None,
    estimator: FilterSettings | None = None,
    collision: Collision | None = None,
    **solver_options: object,
) -> SimulationResult:
    """Simulate the arms of ``task`` under the NDSO scheme solved by ``solver``.

    ``solver``: a name (see :func:`ndso.solvers.get_solver`) with its ``solver_options`` (e.g.
    ``network_integrator="euler", network_dt=1e-6`` for the networks' fine reference), or a
    :class:`ndso.solvers.Solver`. ``progress(fraction, t)`` is called as the run advances.
    ``disturbances`` (:class:`ndso.disturbance.Disturbances`) and ``plant`` (the real robot, a
    :class:`ndso.robot.MultiArm` like ``task.system``, e.g. from
    :func:`ndso.disturbance.plant_with_errors`) make the sampled-data loop a realistic one; the
    recorded positions, and so the errors, are then the real robot's. They need a solver that
    answers one QP per control period (not the continuous-time networks). ``estimator``
    (:class:`ndso.estimation.FilterSettings`) puts a measurement filter between the sensors and
    the QP (docs/real-loops.md); the same solvers only. ``collision``
    (:class:`ndso.collision.monitor.Collision`) adds the barrier rows of docs/collision.md to
    every QP of the sampled-data loop (a solver that honours rows: exact), or to the network's
    QP at every integration step (``lvi-pdnn``, ``lvi-pdnn-perturbed``: one multiplier per pair,
    docs/equations.md, "Avoidance rows in the network"), and records the smallest distance over
    all pairs at each recorded instant; with ``avoid=False`` it only
    measures the recorded states (any solver). The result's ``config["collision"]`` holds the
    set-up and the summary (smallest distance, its pair and time, instants whose rows were
    given up), ``result.collision`` the per-instant :class:`ndso.collision.monitor.CollisionRecord`.
    Returns a :class:`SimulationResult` with the recorded series, the settings and metrics,
    all judged on the recorded samples: ``options.record_dt`` must be at most
    :data:`MAX_RECORD_DT` and the run's duration (else :class:`ndso.ConfigError`).
    Raises :class:`ndso.IntegrationError` when the run diverges.
    """
    settings = SchemeSettings() if settings is None else settings
    options = SimulationOptions() if options is None else options
    if not isinstance(task, Task):
        raise ConfigError(f"task must be a Task, got {type(task).__name__}")
    if not isinstance(settings, SchemeSettings):
        raise ConfigError(f"settings must be SchemeSettings, got {type(settings).__name__}")
    if not isinstance(options, SimulationOptions):
        raise ConfigError(f"options must be SimulationOptions, got {type(options).__name__}")
    slv = get_solver(solver, **solver_options)
    settings.weight_matrix(task.system.n_joints)  # checks the weight size
    T = task.duration if options.duration is None else options.duration
    check_record_dt(options.record_dt, T)  # the task's T when options.duration is None
    wall0 = time.perf_counter()
    if (disturbances is not None and disturbances.active) or plant is not None or estimator is not None:
        refuse_disturbed_continuous(slv.name)
        if task.system.has_orientation:
            raise ConfigError("disturbances and a plant model support position tasks only; this task has orientation "
                              "rows (task: pose)")  # fmt: skip
    jerk = task.stacked_limits.jerk is not None and settings.limits
    if jerk and isinstance(slv, ContinuousSolver):
        raise ConfigError(
            f"jerk bounds act on the sampled-data loop (one QP per control period); solver {slv.name!r} is a "
            "continuous-time network: use dual-newton or exact, or remove the jerk limits"
        )
    if collision is not None:
        _check_collision(collision, task, slv)
    avoiding = collision is not None and collision.avoid
    if isinstance(slv, ContinuousSolver) and avoiding:  # the rows join the network (docs/collision.md)
        series = slv.integrate(task, settings, T, options.record_dt, progress, collision=collision)
    elif isinstance(slv, ContinuousSolver):
        series = slv.integrate(task, settings, T, options.record_dt, progress)
    else:
        # a diverging run overflows before its θ̈ turns non-finite, which the loop reports as an
        # IntegrationError: NumPy's overflow warnings on the way would only add lines to that one
        with np.errstate(over="ignore", invalid="ignore"):
            series = run_sampled(task, settings, slv, options, T, progress, disturbances, plant, estimator,
                                 collision if avoiding else None)  # fmt: skip
    record: CollisionRecord | None = series.pop("_collision", None)  # type: ignore[assignment]
    if collision is not None and record is None:  # measuring only: the distances of the recorded states
        record = measure_record(collision, series["t"], series["q"])
    if avoiding and isinstance(slv, ContinuousSolver):
        _flag_infeasible_with_rows(task, settings, series, collision)  # type: ignore[arg-type]
    elif isinstance(slv, ContinuousSolver):  # the suspect instants decided in compiled code where it can
        from ..network.feasibility import decide_instants

        decide_instants(task, settings, series)
    flag_infeasible(task, settings, series)  # what is left: in Python
    stats = series.pop("_stats", None)
    rows_stats = series.pop("_rows", None)
    conflicts = series.pop("_jerk_conflicts", None)
    wall = time.perf_counter() - wall0
    opts: dict = {**options.to_dict(), "duration": T}
    if not isinstance(slv, ContinuousSolver):  # the spacing the records really have
        opts["record_dt_used"] = record_every(options) * options.control_dt
    config: dict = {
        "ndso_version": __version__,
        "settings": settings.to_dict(),
        "solver": {"name": slv.name, **slv.options()},
        "options": opts,
        "system": _system_dict(task),
        "paths_duration_s": task.duration,  # a shorter run is partial (ndso.outcome.classify says so)
    }
    if stats is not None:
        config["network_integration"] = stats
    if rows_stats is not None:  # the network's avoidance row slots (one per pair) and the most active at once
        config["network_rows"] = rows_stats
    if conflicts is not None:  # recorded instants at which the box overrode the jerk bound on some joint
        config["jerk_conflicts"] = int(np.count_nonzero(conflicts))
    if disturbances is not None:
        config["disturbances"] = disturbances.to_dict()
    if estimator is not None:
        config["filter"] = estimator.to_dict()
    if plant is not None:
        config["plant"] = _system_dict(task, plant)["arms"]
    if collision is not None:
        config["collision"] = {**collision.to_dict(), **record.summary()}  # type: ignore[union-attr]
    result = SimulationResult(
        series=series,
        arm_names=task.system.names,
        starts=task.system.starts.tolist(),
        limits=task.limits,
        config=config,
        wall_time_s=wall,
        task_axes=task.system.task_axes,
    )
    result.collision = record  # type: ignore[attr-defined]  # the per-instant distances (None without collision)
    return result


def _check_collision(collision: Collision, task: Task, slv: Solver) -> None:
    """Refuse a collision set-up for another system, or avoidance with a solver that cannot honour rows."""
    if not isinstance(collision, Collision):
        raise ConfigError(f"collision must be ndso.collision.Collision, got {type(collision).__name__}")
    if collision.model.system is not task.system:
        raise ConfigError("the collision model was built for another system; build it with CollisionModel(task.system)")
    if not collision.avoid:
        return
    if not slv.supports_inequalities:
        raise ConfigError(f"collision avoidance needs a solver that honours inequality rows; {slv.name!r} ignores "
                          "them: use solver exact or lvi-pdnn")  # fmt: skip


def _flag_infeasible_with_rows(task: Task, settings: SchemeSettings, series: dict, collision: Collision) -> None:
    """Mark recorded instants of a network run whose QP with the barrier rows has no feasible point.

    Checked where the task residual is large, at the recorded state, with the rows of that state
    (built as the sampled loop builds them); ``flag_infeasible`` then sees them as flagged (the
    network's certificate ignores rows).
    """
    from ..collision.monitor import CollisionLoop
    from ..network.feasibility import recorded_instants
    from ..robot.kernels import task_kinematics
    from ..scheme import QP
    from ..scheme.terms import Reference, qp_terms, qp_terms_buffers
    from ..solvers import is_infeasible

    check = [i for i in np.flatnonzero(series["residual"] > SUSPECT_RESIDUAL) if not series["infeasible"][i]]
    if not check:
        return
    sys = task.system
    n, m = sys.n_joints, sys.n_task
    inst, sp, scheme = recorded_instants(task, settings, series, np.asarray(check))
    W = settings.weight_matrix(n)
    f, J, Jd = np.empty(m), np.empty((m, n)), np.empty((m, n))
    blocks, task_blocks = sys.blocks
    terms = qp_terms_buffers(n, m)
    guard = CollisionLoop(collision, 0)
    for k, i in enumerate(check):
        q, dq = inst.q[k], inst.dq[k]
        task_kinematics(sys.chains, sp, q, dq, inst.Q[k], f, J, Jd)
        crossed = qp_terms(q, dq, f, J, Jd, Reference(inst.R[k], inst.dR[k], inst.ddR[k]), scheme, sp, terms)
        A, b, labels = guard.rows(q, dq)
        d, h, lo, hi = terms
        qp = QP(W, d, J, h, lo, hi, int(crossed), blocks, task_blocks, *((A, b, labels) if labels else ()))
        series["infeasible"][i] = is_infeasible(qp)
        if "_certified" in series:  # feasible with the rows, so without them: flag_infeasible need not look again
            series["_certified"][i] = not series["infeasible"][i]


def _system_dict(task: Task, arms: MultiArm | None = None) -> dict:
    return {
        "arms": [
            {
                "name": a.name,
                "dh": a.dh.rows().tolist(),
                "dh_source": a.dh.source,
                "transform_base_to_world": a.transform_base_to_world.tolist(),
            }
            for a in (task.system if arms is None else arms).arms
        ],
        "limits": {lim.name: lim.to_dict() for lim in task.limits},
        "q0": task.q0.tolist(),
    }
