"""What a real control loop adds to the scheme.

Noisy, late, biased measurements, lost commands, and a robot that differs from its model.

:class:`Disturbances` acts on the sampled-data loop of :func:`ndso.simulate` (solvers that
answer one QP per control period: ``dual-newton``, ``exact``, ``pinv``); the ``plant`` argument
of the same function is the real robot, whose end-effector the errors are measured on. With
neither, a run is bit-for-bit the undisturbed one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ._validate import finite_array, non_negative
from .exceptions import ConfigError, ShapeError
from .robot import DHTable, MultiArm, SerialChain

__all__ = ["Disturbances", "Measurement", "plant_with_errors"]


@dataclass(frozen=True)
class Disturbances:
    """Disturbances of the sampled-data loop (all zero: none).

    noise_q [rad], noise_dq [rad/s]: standard deviations of Gaussian measurement noise, drawn
    independently per joint and control period from ``numpy.random.default_rng(seed)``.
    bias_q [rad], bias_dq [rad/s]: constant offsets of the measured θ, θ̇ (a number for every
    joint, or one per stacked joint). delay: control periods between a measurement and the
    application of the command computed from it (0: at once); until the first command arrives
    the robot is commanded θ̈ = 0. dropout: the probability that a period's command is lost, in
    which case the last applied command is held.
    """

    noise_q: float = 0.0
    noise_dq: float = 0.0
    bias_q: float | tuple[float, ...] = 0.0
    bias_dq: float | tuple[float, ...] = 0.0
    delay: int = 0
    dropout: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("noise_q", "noise_dq"):
            object.__setattr__(self, name, non_negative(name, getattr(self, name)))
        for name in ("bias_q", "bias_dq"):
            v = finite_array(name, getattr(self, name))
            if v.ndim > 1:
                raise ShapeError(f"{name} must be a number or a vector, got shape {v.shape}")
            object.__setattr__(self, name, float(v) if v.ndim == 0 else tuple(float(x) for x in v))
        for name in ("delay", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise ConfigError(f"{name} must be a non-negative integer, got {value!r}")
        if not (0.0 <= float(self.dropout) < 1.0):
            raise ConfigError(f"dropout must be a probability in [0, 1), got {self.dropout!r}")

    @property
    def active(self) -> bool:
        """True when any disturbance is switched on."""
        return bool(self.noise_q or self.noise_dq or np.any(self.bias_q) or np.any(self.bias_dq) or self.delay
                    or self.dropout)  # fmt: skip

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return asdict(self)


class Measurement:
    """The loop's view of the robot under :class:`Disturbances`, one call per control period.

    ``stream`` > 0 draws the noise from another random stream of the same seed (the simulator's
    filter warm-up uses stream 1, so the run itself sees the noise it would without the filter).
    """

    def __init__(self, disturbances: Disturbances, n_joints: int, stream: int = 0):
        self.d = disturbances
        self.rng = np.random.default_rng(disturbances.seed if stream == 0 else [disturbances.seed, stream])
        self.bias_q = self._vector("bias_q", disturbances.bias_q, n_joints)
        self.bias_dq = self._vector("bias_dq", disturbances.bias_dq, n_joints)
        self.n = n_joints
        self._queue: list[np.ndarray] = []
        self.applied = np.zeros(n_joints)

    @staticmethod
    def _vector(name: str, value: float | tuple[float, ...], n: int) -> np.ndarray:
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else np.asarray(value)
        if v.shape != (n,):
            raise ShapeError(f"{name} must have one entry per joint ({n}), got {len(v)}")
        return np.array(v, dtype=float)

    def measure(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured (θ [rad], θ̇ [rad/s]) of the true state (q, dq)."""
        qm, dqm = q + self.bias_q, dq + self.bias_dq
        if self.d.noise_q:
            qm = qm + self.rng.normal(0.0, self.d.noise_q, self.n)
        if self.d.noise_dq:
            dqm = dqm + self.rng.normal(0.0, self.d.noise_dq, self.n)
        return qm, dqm

    def apply(self, command: np.ndarray) -> np.ndarray:
        """The θ̈ [rad/s²] the robot receives this period, given the command computed now (copied)."""
        self._queue.append(np.array(command, dtype=float))
        if len(self._queue) <= self.d.delay:
            return self.applied
        arrived = self._queue.pop(0)
        if not (self.d.dropout and self.rng.random() < self.d.dropout):
            self.applied = arrived
        return self.applied


def plant_with_errors(
    arms: MultiArm,
    length_scale: dict[int, float] | None = None,
    joint_offset: Sequence[float] | None = None,
    base_shift: Sequence[float] | None = None,
) -> MultiArm:
    """A "real robot" that differs from the model ``arms`` (for the ``plant`` of :func:`ndso.simulate`).

    length_scale: {joint index i (0-based, per arm): factor} multiplying DH a_i and d_i of every
    arm (e.g. ``{2: 1.01, 4: 1.01}``: d3 and d5 1 % long; DH arms only); joint_offset [rad] (N,): added to
    every joint's DH offset, i.e. the real joint sits δ away from where its encoder says;
    base_shift [m] (3,): every base displaced by the same vector.
    """
    arms_out = []
    offsets = np.zeros(arms.n_joints) if joint_offset is None else finite_array("joint_offset", joint_offset,
                                                                                (arms.n_joints,))  # fmt: skip
    shift = np.zeros(3) if base_shift is None else finite_array("base_shift", base_shift, (3,))
    for k, arm in enumerate(arms.arms):
        if not isinstance(arm.dh, DHTable):
            raise ConfigError(f"plant_with_errors scales DH link lengths; arm {arm.name!r} is not a DH chain")
        a, d = arm.dh.a.copy(), arm.dh.d.copy()
        for i, factor in (length_scale or {}).items():
            if not 0 <= int(i) < arm.n_joints:
                raise ConfigError(f"length_scale names joint {i}; arm {arm.name!r} has joints 0..{arm.n_joints - 1}")
            a[int(i)] *= float(factor)
            d[int(i)] *= float(factor)
        dh = DHTable(a, arm.dh.alpha.copy(), d, arm.dh.offset + offsets[arms.arm_slice(k)], arm.dh.source)
        base = arm.transform_base_to_world.copy()
        base[:3, 3] += shift
        arms_out.append(SerialChain(dh, base, arm.name))
    return MultiArm(arms_out)
