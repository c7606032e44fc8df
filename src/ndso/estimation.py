"""A measurement filter for the real loop: a steady-state Kalman filter per joint.

Each joint is modelled as a double integrator driven by the acceleration the controller
commanded (the controller knows its own command), with the command held over a period Δt:

    θ_{k+1} = θ_k + Δt θ̇_k + ½ Δt² (u_k + w_k),    θ̇_{k+1} = θ̇_k + Δt (u_k + w_k),

x = (θ [rad], θ̇ [rad/s]), u_k [rad/s²] the commanded θ̈, w_k ~ N(0, σ_a²) the acceleration the
robot did not follow (process noise Q = σ_a² G Gᵀ, G = (½Δt², Δt)). The sensors measure
y_k = x_k + v_k with v_k ~ N(0, diag(σ_q², σ_q̇²)) (or θ alone when σ_q̇ is None). The gain is
the steady-state Kalman gain K = P⁻Hᵀ(H P⁻ Hᵀ + R)⁻¹, P⁻ from the discrete algebraic Riccati
equation (``scipy.linalg.solve_discrete_are``); the estimate after each measurement has the
error covariance P = (I − K H) P⁻ (:attr:`KalmanFilter.covariance`).

Tuning contract: σ_q, σ_q̇ are the sensors' noise (their data sheet, or the spread of a
recording at rest); σ_a is how far, in one period, the real θ̈ may differ from the command
[rad/s²]. A small σ_a trusts the model and averages the noise over many periods (a smaller
error, a slower response to anything the model does not know: a bias, a lost command); a large
σ_a follows the sensors: with σ_a → ∞ the estimated θ̇ is the measured one, and θ̂ the measured
θ̇ integrated, corrected by the measured θ (weighing σ_q̇Δt against σ_q).

Use it between the sensors and :meth:`ndso.Controller.step`::

    kf = KalmanFilter(n_joints, dt, noise_q=1e-4, noise_dq=1e-3, accel_noise=0.3)
    command = np.zeros(n_joints)
    while running:
        q_hat, dq_hat = kf.update(q_meas, dq_meas, command)   # command applied since the last update
        command = controller.step(t, q_hat, dq_hat)

or in the simulator: ``ndso.simulate(..., estimator=FilterSettings(...))`` (experiment file:
``filter:``, docs/real-loops.md).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ._validate import finite_array, non_negative, positive
from .exceptions import ConfigError, ShapeError

__all__ = ["FilterSettings", "KalmanFilter", "steady_state"]


def steady_state(
    dt: float, noise_q: float, noise_dq: float | None, accel_noise: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K, P⁻, P) of one joint: the steady-state gain (2, m) and the error covariances (2, 2).

    m = 2 when θ and θ̇ are measured, 1 when only θ is (``noise_dq`` None). P⁻ [rad², rad²/s,
    rad²/s²] is the covariance of the prediction, P that of the estimate after the measurement.
    """
    A = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([[0.5 * dt * dt], [dt]])
    Q = accel_noise**2 * (G @ G.T)
    if noise_dq is None:
        H, R = np.array([[1.0, 0.0]]), np.array([[noise_q**2]])
    else:
        H, R = np.eye(2), np.diag([noise_q**2, noise_dq**2])
    from scipy.linalg import solve_discrete_are  # SciPy on first use: a run without a filter never loads it

    prior = solve_discrete_are(A.T, H.T, Q, R)
    prior = 0.5 * (prior + prior.T)
    K = prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R)
    post = (np.eye(2) - K @ H) @ prior
    return K, prior, 0.5 * (post + post.T)


@dataclass(frozen=True)
class FilterSettings:
    """The tuning of a :class:`KalmanFilter` (see the module's docstring for the model).

    noise_q [rad], noise_dq [rad/s] (None: θ̇ is not measured): the sensors' standard
    deviations; accel_noise [rad/s²]: the standard deviation of the acceleration the robot does
    not follow. The simulator builds one filter per run with :meth:`build`; warmup [s]: how
    long it feeds the filter with measurements of the robot at rest at θ(0) before t = 0 (a
    robot that waits before it moves; 0: the first estimate is the first measurement).
    """

    noise_q: float
    noise_dq: float | None
    accel_noise: float
    warmup: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_q", positive("filter noise_q [rad]", self.noise_q))
        if self.noise_dq is not None:
            object.__setattr__(self, "noise_dq", positive("filter noise_dq [rad/s]", self.noise_dq))
        object.__setattr__(self, "accel_noise", positive("filter accel_noise [rad/s²]", self.accel_noise))
        object.__setattr__(self, "warmup", non_negative("filter warmup [s]", self.warmup))

    def build(self, n_joints: int, dt: float) -> KalmanFilter:
        """A fresh filter for ``n_joints`` joints and a period ``dt`` [s]."""
        return KalmanFilter(n_joints, dt, self.noise_q, self.noise_dq, self.accel_noise)

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return asdict(self)


class KalmanFilter:
    """The Kalman filter of every joint (the same gain for each), one update per period.

    n_joints; dt [s]: the control period the gain is computed for; noise_q [rad], noise_dq
    [rad/s] or None, accel_noise [rad/s²]: as in :class:`FilterSettings`. :attr:`gain` (2, m),
    :attr:`covariance` P (2, 2) and :attr:`prior` P⁻ are the steady-state values of one joint.
    The first update takes the measurement as the estimate, with the sensors' covariance R (θ̇ = 0
    with variance (σ_q/dt)² when it is not measured); the gain then follows the Riccati
    recursion from there until it equals the steady-state gain to 1e-12, and stays at it.
    """

    def __init__(self, n_joints: int, dt: float, noise_q: float, noise_dq: float | None, accel_noise: float):
        self.settings = FilterSettings(noise_q, noise_dq, accel_noise)
        if isinstance(n_joints, bool) or not isinstance(n_joints, int | np.integer) or n_joints < 1:
            raise ConfigError(f"n_joints must be a positive integer, got {n_joints!r}")
        self.n = int(n_joints)
        self.dt = positive("filter dt [s]", dt)
        s = self.settings
        self.gain, self.prior, self.covariance = steady_state(self.dt, s.noise_q, s.noise_dq, s.accel_noise)
        self._A = np.array([[1.0, self.dt], [0.0, 1.0]])
        G = np.array([[0.5 * self.dt**2], [self.dt]])
        self._Q = s.accel_noise**2 * (G @ G.T)
        self._H = np.array([[1.0, 0.0]]) if s.noise_dq is None else np.eye(2)
        self._R = np.diag([s.noise_q**2] if s.noise_dq is None else [s.noise_q**2, s.noise_dq**2])
        self.reset()

    def reset(self) -> None:
        """Forget the estimate: the next update starts from its measurement."""
        self.q: np.ndarray | None = None
        self.dq: np.ndarray | None = None
        s = self.settings
        self._P = np.diag([s.noise_q**2, (s.noise_q / self.dt) ** 2 if s.noise_dq is None else s.noise_dq**2])
        self._K: np.ndarray | None = None  # None: still following the recursion

    def _next_gain(self) -> np.ndarray:
        """The gain of this update: the Riccati recursion's until it reaches the steady state."""
        if self._K is not None:
            return self._K
        prior = self._A @ self._P @ self._A.T + self._Q
        K = prior @ self._H.T @ np.linalg.inv(self._H @ prior @ self._H.T + self._R)
        self._P = (np.eye(2) - K @ self._H) @ prior
        if np.max(np.abs(K - self.gain)) <= 1e-12 * max(1.0, float(np.max(np.abs(self.gain)))):
            self._K = self.gain
        return K

    def update(
        self, q_meas: object, dq_meas: object | None, ddq_applied: object, dt: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The estimate (θ̂ [rad], θ̂̇ [rad/s]) after this period's measurement (arrays the caller owns).

        q_meas [rad], dq_meas [rad/s] (N,): this period's measurement (``dq_meas`` is ignored
        when the filter has no velocity sensor); ddq_applied [rad/s²] (N,): the θ̈ held since
        the last update (the previous command; with a transport delay of d periods, the one
        sent d periods before it); dt [s]: the time since the last update (default: the
        filter's period; the gain is the one computed for that period).
        """
        n = self.n
        qm = finite_array("q_meas", q_meas, (n,))
        dqm = None if self.settings.noise_dq is None else finite_array("dq_meas", dq_meas, (n,))
        if self.q is None or self.dq is None:
            self.q = qm.copy()
            self.dq = np.zeros(n) if dqm is None else dqm.copy()
            return self.q.copy(), self.dq.copy()
        u = np.asarray(ddq_applied, dtype=float)
        if u.shape != (n,):
            raise ShapeError(f"ddq_applied must have shape ({n},), got {u.shape}")
        h = self.dt if dt is None else float(dt)
        qp = self.q + h * self.dq + 0.5 * h * h * u
        dqp = self.dq + h * u
        K = self._next_gain()
        eq = qm - qp
        if dqm is None:
            self.q = qp + K[0, 0] * eq
            self.dq = dqp + K[1, 0] * eq
        else:
            edq = dqm - dqp
            self.q = qp + K[0, 0] * eq + K[0, 1] * edq
            self.dq = dqp + K[1, 0] * eq + K[1, 1] * edq
        return self.q.copy(), self.dq.copy()
