"""Time grids of a simulation run, and the coarsest record spacing a run may be judged on."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .._validate import positive
from ..exceptions import ConfigError

__all__ = ["SimulationOptions", "MAX_RECORD_DT", "record_dt_bound", "check_record_dt"]

#: Coarsest record spacing [s] of any run. Outcomes (:mod:`ndso.outcome`) and metrics are judged
#: on the recorded samples only (so a saved CSV reproduces them): a collision, a limit excess or an
#: infeasible QP between two records goes unseen. The shipped runs record every 1 ms; 10 ms is
#: 50 steps of the network at its default network_dt = 2e-4 s, and the fastest shipped path (the
#: pentagram, 0.87 m/s along one axis) moves its hand under 1 cm in it.
MAX_RECORD_DT = 0.01


def record_dt_bound(duration: float | None = None, control_dt: float | None = None) -> tuple[float, str]:
    """(bound [s], what sets it): the coarsest record_dt a run of ``duration`` [s] may have.

    The bound is min(MAX_RECORD_DT, duration, control_dt), each term only where given:
    ``control_dt`` [s] where every control period must be recorded (``ndso run`` with a
    sampled-data solver), ``duration`` T [s] because a record_dt longer than the run records
    t = 0 and T only.
    """
    bounds = [(MAX_RECORD_DT, f"ndso.simulation.MAX_RECORD_DT = {MAX_RECORD_DT:g} s")]
    if control_dt is not None:
        bounds.append((float(control_dt), f"the control period control_dt = {float(control_dt):g} s"))
    if duration is not None:
        bounds.append((float(duration), f"the run's duration {float(duration):g} s"))
    return min(bounds, key=lambda b: b[0])  # the first of equal bounds names it


def check_record_dt(record_dt: float, duration: float | None = None, control_dt: float | None = None,
                    name: str = "record_dt") -> None:  # fmt: skip
    """Refuse a record spacing [s] above :func:`record_dt_bound` with a :class:`ConfigError`."""
    bound, why = record_dt_bound(duration, control_dt)
    if record_dt > bound * (1.0 + 1e-9):
        raise ConfigError(
            f"{name} = {record_dt:g} s is coarser than {why}: outcomes are judged on the recorded samples only, "
            f"so a collision, a limit excess or an infeasible QP between two records would go unseen; set {name} "
            f"to at most {bound:g} s"
        )


@dataclass(frozen=True)
class SimulationOptions:
    """Time grids of a run, whatever the solver.

    duration [s]: simulated horizon (None: the task's T). record_dt [s]: spacing of the
    recorded time series, on which the run is judged: at most :data:`MAX_RECORD_DT` and at most
    the duration (:func:`check_record_dt`; ``ndso run`` also asks for at most control_dt with a
    sampled-data solver). control_dt [s]: control period of the sampled-data loop (exact,
    dual-newton and pinv solvers; θ̈ held over each period). How a continuous-time solver (the
    networks) is integrated is the solver's own option: ``LVIPDNNSolver(network_integrator=...,
    network_dt=..., kin_every=...)``, or the same names passed to :func:`ndso.simulation.simulate`.
    """

    duration: float | None = None
    record_dt: float = 1e-3
    control_dt: float = 1e-3

    def __post_init__(self) -> None:
        if self.duration is not None:
            object.__setattr__(self, "duration", positive("duration T [s]", self.duration))
        for name in ("record_dt", "control_dt"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        check_record_dt(self.record_dt, self.duration)

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return asdict(self)
