"""Time grids of a simulation run."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .._validate import positive

__all__ = ["SimulationOptions"]


@dataclass(frozen=True)
class SimulationOptions:
    """Time grids of a run, whatever the solver.

    duration [s]: simulated horizon (None: the task's T). record_dt [s]: spacing of the
    recorded time series. control_dt [s]: control period of the sampled-data loop (exact,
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

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return asdict(self)
