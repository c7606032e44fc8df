"""Outcome classes of a run: was the task done, inside the limits, with a feasible QP throughout.

The one place where a run is judged. :func:`classify` looks at a :class:`SimulationResult`
(its metrics), :func:`from_exception` at a run that raised. A run may show several problems at
once; :attr:`Outcome.flags` holds all of them and :attr:`Outcome.name` the first one in
:data:`PRECEDENCE` (worst first).

Classes (``ndso run`` exit code in brackets):

* ``tracked`` [0] — max position error ≤ :data:`POSITION_TOL_M`, every limit excess ≤
  :data:`EXCESS_TOL`, no infeasible instant, and θ̈ never on a bound of the box.
* ``tracked-limits-active`` [0] — the same, but θ̈ was on a bound of the box at some instant
  (the limits shaped the motion; see :data:`ndso.metrics.ACTIVE_TOL`).
* ``infeasible`` [3] — the QP had no feasible point at some recorded instant (the limits won
  over the task there), even if the error stayed small.
* ``not-tracked`` [3] — max position error above :data:`POSITION_TOL_M` (or, for a pose task,
  max orientation error above :data:`ORIENTATION_TOL_RAD`).
* ``limit-broken`` [3] — some angle, velocity or acceleration went beyond its limit by more
  than :data:`EXCESS_TOL` (round-off).
* ``collision`` [3] — with collision checking (docs/collision.md): some recorded distance
  between two bodies fell below the floor by more than :data:`DISTANCE_TOL_M` — the margin
  d_safe when avoiding, 0 (contact) when only measuring. An instant whose avoidance rows the
  solver gave up is also ``infeasible``.
* ``diverged`` [4] — the integration diverged (:class:`ndso.IntegrationError`) or a recorded
  sample is NaN/inf.
* ``error`` [1] — any other exception.

A *partial* run (the Python API's ``simulate`` with a ``duration`` shorter than the paths'; ``ndso
run`` refuses one) is classed on what it simulated, and its message says that it is partial: its
paths did not close, so its drift θ(T) − θ(0) measures nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .exceptions import IntegrationError

__all__ = [
    "Outcome", "classify", "classify_values", "from_exception", "wilson_interval", "COLLISION", "DISTANCE_TOL_M",
    "TRACKED", "TRACKED_LIMITS_ACTIVE", "INFEASIBLE", "NOT_TRACKED", "LIMIT_BROKEN", "DIVERGED", "ERROR",
    "PRECEDENCE", "SUCCESS", "POSITION_TOL_M", "ORIENTATION_TOL_RAD", "EXCESS_TOL", "EXIT_CODES",
    "EXIT_OK", "EXIT_ERROR", "EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_DIVERGED", "EXIT_INTERRUPTED",
    "EXIT_TERMINATED", "partial_run_note",
]  # fmt: skip

TRACKED = "tracked"
TRACKED_LIMITS_ACTIVE = "tracked-limits-active"
INFEASIBLE = "infeasible"
NOT_TRACKED = "not-tracked"
LIMIT_BROKEN = "limit-broken"
COLLISION = "collision"
DIVERGED = "diverged"
ERROR = "error"

#: Worst first: a run's class is the first of these among its flags. A run that could not be
#: computed (error, diverged) has no metrics; breaking a physical limit is a safety problem and
#: outranks missing the path; missing the path outranks an infeasible QP that the run survived
#: (the infeasible instants are usually the cause of the error, so both flags are kept). Bodies
#: closer than allowed is a safety problem like a broken limit.
PRECEDENCE = (ERROR, DIVERGED, LIMIT_BROKEN, COLLISION, NOT_TRACKED, INFEASIBLE, TRACKED_LIMITS_ACTIVE, TRACKED)
#: The classes in which the task was done inside the limits.
SUCCESS = (TRACKED, TRACKED_LIMITS_ACTIVE)

#: Largest max position-error norm [m] of a tracked run. The paper's figures stay below 6e-4 m
#: (§4.1, §4.3) and 1e-3 m (§4.5, perturbed network); the shipped runs reach 1e-5 m at most.
#: 1 mm is the paper's own ceiling for the perturbed network and 70× the worst shipped run,
#: so only a run that visibly left its path is "not-tracked".
POSITION_TOL_M = 1e-3
#: Largest max orientation error |e_R| [rad] of a tracked pose task: 1 mrad, the angle that moves
#: a point 0.1 m from the tool centre by 0.1 mm (a tenth of :data:`POSITION_TOL_M`).
ORIENTATION_TOL_RAD = 1e-3
#: Largest limit excess still counted as inside (floating-point round-off of θ, θ̇ integrated
#: over 4000 steps stays below 1e-12; the QP answers lie in the box to round-off).
EXCESS_TOL = 1e-9
#: How far [m] a recorded distance may fall below its floor and still count as holding it
#: (:data:`ndso.collision.monitor.DISTANCE_TOL`: the barrier holds at the sampling instants).
DISTANCE_TOL_M = 1e-6

EXIT_OK = 0
#: any other exception (a bug or an unexpected environment problem)
EXIT_ERROR = 1
#: bad input: a file, a setting, a path out of reach (refused before simulating)
EXIT_BAD_INPUT = 2
#: the run finished but the task was not done inside the limits (not-tracked, limit-broken, infeasible)
EXIT_FAILED = 3
#: the integration diverged
EXIT_DIVERGED = 4
#: Ctrl-C
EXIT_INTERRUPTED = 130
#: SIGTERM (``kill``, ``timeout``): 128 + 15, as a shell reports a command the signal ended
EXIT_TERMINATED = 143
EXIT_CODES = {
    TRACKED: EXIT_OK, TRACKED_LIMITS_ACTIVE: EXIT_OK, INFEASIBLE: EXIT_FAILED, NOT_TRACKED: EXIT_FAILED,
    LIMIT_BROKEN: EXIT_FAILED, COLLISION: EXIT_FAILED, DIVERGED: EXIT_DIVERGED, ERROR: EXIT_ERROR,
}  # fmt: skip


@dataclass(frozen=True)
class Outcome:
    """The class of a run, every flag it raised and the numbers they were decided on.

    ``infeasible_steps`` and ``limits_active_steps`` are None where they do not apply (no box:
    the pseudo-inverse) or are unknown (the run did not finish). ``worst_limit_excess`` is None
    when no limit was exceeded (or the run did not finish: ``error``, ``diverged``).
    """

    name: str
    flags: tuple[str, ...]
    max_position_error_m: float | None = None
    worst_limit_excess: tuple[str, str, float] | None = None  # (level, arm, value); None: nothing exceeded
    infeasible_steps: int | None = None
    limits_active_steps: int | None = None
    message: str = ""
    tolerances: dict = field(default_factory=lambda: {"position_m": POSITION_TOL_M, "excess": EXCESS_TOL})
    max_orientation_error_rad: float | None = None
    max_relative_pose_error: tuple[float, float] | None = None  # ([m], [rad]) of a relative task
    min_distance: tuple[float, float, str] | None = None  # ([m], floor [m], pair) with collision checking

    @property
    def ok(self) -> bool:
        """True when the task was done inside the limits."""
        return self.name in SUCCESS

    @property
    def exit_code(self) -> int:
        """The exit status of ``ndso run`` for this outcome."""
        return EXIT_CODES[self.name]

    def describe(self) -> str:
        """One line: the class, then what decided it."""
        if self.name in (ERROR, DIVERGED):
            return f"{self.name}: {self.message}" if self.message else self.name
        parts = [self.name]
        if self.max_position_error_m is not None:
            parts.append(f"max error {self.max_position_error_m:.3e} m")
        if self.max_orientation_error_rad is not None:
            parts.append(f"max orientation error {self.max_orientation_error_rad:.3e} rad")
        if self.max_relative_pose_error is not None:
            p, r = self.max_relative_pose_error
            parts.append(f"max relative-pose error {p:.3e} m, {r:.3e} rad")
        if self.worst_limit_excess is not None and self.worst_limit_excess[2] > 0:
            lv, arm, v = self.worst_limit_excess
            parts.append(f"worst limit excess {v:.3e} ({lv}, arm {arm})")
        else:  # no excess anywhere has no worst level or arm to name
            parts.append("no limit exceeded")
        if self.min_distance is not None:
            d, floor, pair = self.min_distance
            parts.append(f"min distance {d:.4g} m ({pair}; floor {floor:g} m)")
        parts.append(f"infeasible instants {'n/a' if self.infeasible_steps is None else self.infeasible_steps}")
        text = ", ".join(parts)
        return f"{text}; {self.message}" if self.message else text

    def to_dict(self) -> dict:
        """The outcome as written into summary.json."""
        d: dict = {"class": self.name, "flags": list(self.flags), "ok": self.ok}
        d["max_position_error_m"] = self.max_position_error_m
        if self.max_orientation_error_rad is not None:
            d["max_orientation_error_rad"] = self.max_orientation_error_rad
        if self.max_relative_pose_error is not None:
            d["max_relative_position_error_m"], d["max_relative_orientation_error_rad"] = self.max_relative_pose_error
        if self.worst_limit_excess is not None:
            lv, arm, v = self.worst_limit_excess
            d["worst_limit_excess"] = {"level": lv, "arm": arm, "value": v}
        else:
            d["worst_limit_excess"] = None
        if self.min_distance is not None:
            d["min_distance_m"], d["distance_floor_m"], d["closest_pair"] = self.min_distance
        d["infeasible_steps"] = self.infeasible_steps
        d["limits_active_steps"] = self.limits_active_steps
        if self.message:
            d["message"] = self.message
        d["tolerances"] = dict(self.tolerances)
        return d


def _first(flags: set[str]) -> str:
    return next(c for c in PRECEDENCE if c in flags)


def classify_values(
    max_error_m: float,
    worst_excess: float,
    infeasible_steps: int | None,
    limits_active_steps: int | None,
    finite: bool = True,
    position_tol: float = POSITION_TOL_M,
    excess_tol: float = EXCESS_TOL,
    max_orientation_error_rad: float | None = None,
    min_distance_m: float | None = None,
    distance_floor_m: float = 0.0,
) -> tuple[str, tuple[str, ...]]:
    """(class, flags) from the numbers alone (so stored sweep rows can be classified again).

    ``min_distance_m`` (runs with collision checking): the smallest recorded distance [m];
    below ``distance_floor_m`` − :data:`DISTANCE_TOL_M` it raises ``collision``.
    """
    flags: set[str] = set()
    if max_orientation_error_rad is not None and not math.isfinite(max_orientation_error_rad):
        finite = False
    if not finite or not (math.isfinite(max_error_m) and math.isfinite(worst_excess)):
        flags.add(DIVERGED)
    else:
        if worst_excess > excess_tol:
            flags.add(LIMIT_BROKEN)
        if max_error_m > position_tol or (
            max_orientation_error_rad is not None and max_orientation_error_rad > ORIENTATION_TOL_RAD
        ):
            flags.add(NOT_TRACKED)
        if infeasible_steps:
            flags.add(INFEASIBLE)
        if min_distance_m is not None and not min_distance_m >= distance_floor_m - DISTANCE_TOL_M:
            flags.add(COLLISION)
        if not flags:
            flags.add(TRACKED_LIMITS_ACTIVE if limits_active_steps else TRACKED)
    return _first(flags), tuple(c for c in PRECEDENCE if c in flags)


def classify(result, position_tol: float = POSITION_TOL_M, excess_tol: float = EXCESS_TOL) -> Outcome:
    """The outcome of a finished run (a :class:`ndso.result.SimulationResult`)."""
    m = result.metrics
    worst = m.worst_limit_excess()
    rot = None if not m.max_orientation_error_rad else max(m.max_orientation_error_rad.values())
    relative = None
    if m.max_relative_position_error_m:
        relative = (max(m.max_relative_position_error_m.values()),
                    max((m.max_relative_orientation_error_rad or {"": 0.0}).values()))  # fmt: skip
    # a relative task is judged with the same tolerances as the absolute one
    err = m.max_error_m if relative is None else max(m.max_error_m, relative[0])
    rot_all = rot if relative is None else max(rot or 0.0, relative[1])
    clear = m.collision
    dist = None if clear is None or clear.min_distance_m is None else clear.min_distance_m
    excess = 0.0 if worst is None else worst[2]  # None: nothing exceeded
    name, flags = classify_values(
        err, excess, m.infeasible_steps, m.limits_active_steps, m.finite, position_tol, excess_tol, rot_all, dist,
        0.0 if clear is None else clear.floor_m,
    )  # fmt: skip
    tolerances = {"position_m": position_tol, "excess": excess_tol}
    if rot_all is not None:
        tolerances["orientation_rad"] = ORIENTATION_TOL_RAD
    closest = None
    if clear is not None and dist is not None:
        tolerances["distance_m"] = DISTANCE_TOL_M
        closest = (dist, clear.floor_m, str(clear.pair))
    message = "" if m.finite else "non-finite samples in the recorded series"
    if m.finite:
        simulated = result.config.get("options", {}).get("duration", m.duration_s)
        message = partial_run_note(simulated, result.config.get("paths_duration_s"))
    return Outcome(
        name, flags, m.max_error_m, worst, m.infeasible_steps, m.limits_active_steps, message, tolerances, rot,
        relative, closest,
    )  # fmt: skip


def partial_run_note(duration_s: float, paths_duration_s: float | None) -> str:
    """What a run shorter than its paths [s] leaves unjudged ("" for a whole run, or where the paths'
    duration is not known: a result saved by an older ndso)."""
    if paths_duration_s is None or duration_s >= paths_duration_s - 1e-9:
        return ""
    return (f"partial run: {duration_s:g} s of the paths' {paths_duration_s:g} s, so the paths did not close and "
            "the drift θ(T) − θ(0) measures nothing")  # fmt: skip


def from_exception(exc: BaseException) -> Outcome:
    """The outcome of a run that raised: ``diverged`` for :class:`IntegrationError`, else ``error``."""
    name = DIVERGED if isinstance(exc, IntegrationError) else ERROR
    text = str(exc).splitlines()[0] if str(exc) else ""
    return Outcome(name, (name,), message=f"{type(exc).__name__}: {text}"[:500] if text else type(exc).__name__)


def wilson_interval(failures: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The 95 % Wilson score interval of a proportion failures/n (``(nan, nan)`` for n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    p = failures / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)
