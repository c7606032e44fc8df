"""The measurement filter: its error covariance against the Riccati equation, and what it does in the loop."""

import numpy as np
import pytest

import ndso
from ndso.disturbance import Disturbances
from ndso.estimation import FilterSettings, KalmanFilter

TASK = ndso.tasks.paper_pentagram()
NOISY = dict(noise_q=1e-4, noise_dq=1e-3)  # [rad], [rad/s]
#: the real-loop recommendation of docs/real-loops.md: these gains behind this filter
FILTERED_GAINS = ndso.SchemeSettings(rho_p=2500.0, rho_v=200.0)
FILTER = FilterSettings(noise_q=1e-4, noise_dq=1e-3, accel_noise=3e-4, warmup=2.0)


def _error(res):
    """max over arms of ‖r_d − f(θ)‖ on the real robot, over time [m]."""
    e = res.series["rd"] - res.series["r"]
    return np.max(np.linalg.norm(e.reshape(len(e), -1, 3), axis=2), axis=1)


def _posterior(dt, sq, sdq, sa):
    """The steady-state covariance of the estimate, by iterating the Kalman recursion itself to its
    fixed point (independent of the DARE solver the filter uses)."""
    A = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([[dt * dt / 2], [dt]])
    H = np.eye(2) if sdq is not None else np.array([[1.0, 0.0]])
    R = np.diag([sq**2, sdq**2]) if sdq is not None else np.array([[sq**2]])
    P = np.diag([sq**2, 1.0])
    for _ in range(200_000):
        prior = A @ P @ A.T + sa**2 * G @ G.T
        K = prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R)
        new = (np.eye(2) - K @ H) @ prior
        if np.allclose(new, P, rtol=1e-13, atol=0.0):
            return new
        P = new
    raise AssertionError("the Kalman recursion did not settle")


@pytest.mark.parametrize("noise_dq", [1e-3, None], ids=["theta-and-velocity", "theta-only"])
def test_the_estimate_error_has_the_riccati_covariance(noise_dq):
    """On a double integrator driven by the command plus white acceleration noise of σ_a, the
    empirical covariance of θ̂ − θ, θ̂̇ − θ̇ over a long seeded run is the DARE's within 10 %
    (about 4000 independent samples: the sampling error of a variance is about 2 %)."""
    n, dt, sq, sa, steps = 20, 1e-3, 1e-4, 1.0, 25_000
    rng = np.random.default_rng(7)
    kf = KalmanFilter(n, dt, sq, noise_dq, sa)
    q, dq = np.zeros(n), np.zeros(n)
    u = np.zeros(n)
    errs = []
    for k in range(steps):
        qm = q + rng.normal(0, sq, n)
        dqm = dq + rng.normal(0, noise_dq, n) if noise_dq is not None else None
        q_hat, dq_hat = kf.update(qm, dqm, u)
        if k > 2000:  # past the transient of the first estimate
            errs.append(np.stack([q_hat - q, dq_hat - dq]))
        u = np.sin(0.01 * k) * np.ones(n)  # the next command: the filter must use it, not zero
        a = u + rng.normal(0, sa, n)  # what the robot really does
        q, dq = q + dt * dq + 0.5 * dt * dt * a, dq + dt * a
    e = np.array(errs)  # (k, 2, n)
    emp = np.einsum("kin,kjn->ij", e, e) / (e.shape[0] * n)
    P = _posterior(dt, sq, noise_dq, sa)
    np.testing.assert_allclose(np.diag(emp), np.diag(P), rtol=0.10)
    np.testing.assert_allclose(kf.covariance, P, rtol=1e-8)
    assert np.sqrt(emp[0, 0]) * 2 < sq  # the filter beats the sensor it reads


def test_the_filter_uses_the_command():
    """Without noise the estimate of a commanded motion is exact; a filter told θ̈ = 0 lags."""
    n, dt = 3, 1e-3
    kf, blind = KalmanFilter(n, dt, 1e-4, 1e-3, 1e-3), KalmanFilter(n, dt, 1e-4, 1e-3, 1e-3)
    q, dq, u = np.zeros(n), np.zeros(n), np.array([1.0, -2.0, 0.5])
    for _ in range(200):
        a, b = kf.update(q, dq, u if kf.q is not None else np.zeros(n)), blind.update(q, dq, np.zeros(n))
        q, dq = q + dt * dq + 0.5 * dt * dt * u, dq + dt * u
    assert np.max(np.abs(a[1] - (dq - dt * u))) < 1e-12
    assert np.max(np.abs(b[1] - (dq - dt * u))) > 1e-2


def test_bad_filter_settings_are_refused():
    with pytest.raises(ndso.ConfigError, match="noise_q"):
        FilterSettings(noise_q=0.0, noise_dq=1e-3, accel_noise=1.0)
    with pytest.raises(ndso.ConfigError, match="warmup"):
        FilterSettings(noise_q=1e-4, noise_dq=1e-3, accel_noise=1.0, warmup=-1.0)
    kf = KalmanFilter(2, 1e-3, 1e-4, 1e-3, 1.0)
    with pytest.raises(ndso.ShapeError):
        kf.update(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ndso.ConfigError, match="sampled-data loop"):
        ndso.simulate(TASK, None, "lvi-pdnn", ndso.SimulationOptions(duration=0.05), estimator=FILTER)


def test_a_filtered_noisy_loop_tracks_better_than_an_unfiltered_one():
    noisy = Disturbances(**NOISY, seed=1)
    raw = ndso.simulate(TASK, FILTERED_GAINS, "dual-newton", disturbances=noisy)
    filtered = ndso.simulate(TASK, FILTERED_GAINS, "dual-newton", disturbances=noisy, estimator=FILTER)
    assert _error(filtered).max() * 2 < _error(raw).max()
    assert filtered.metrics.infeasible_steps < raw.metrics.infeasible_steps
    assert filtered.config["filter"]["accel_noise"] == FILTER.accel_noise


def test_the_filtered_recommendation_meets_the_target():
    """Noise: ≥ 5× less max error than the paper's gains without a filter (seed 1 here; six
    seeds in docs/real-loops.md); bias: bounded; every limit kept."""
    noisy = Disturbances(**NOISY, seed=1)
    paper = ndso.simulate(TASK, None, "dual-newton", disturbances=noisy)
    ours = ndso.simulate(TASK, FILTERED_GAINS, "dual-newton", disturbances=noisy, estimator=FILTER)
    assert _error(ours).max() * 5 <= _error(paper).max()
    bias = Disturbances(bias_dq=(1e-3,) + (0.0,) * 13)
    ours_bias = ndso.simulate(TASK, FILTERED_GAINS, "dual-newton", disturbances=bias, estimator=FILTER)
    e = _error(ours_bias)
    n = len(e)
    assert e[n // 2 :].max() < 1.3 * e[n // 4 : n // 2].max()  # bounded, not growing
    for res in (ours, ours_bias):
        assert res.metrics.max_limit_excess.max() <= 1e-9 and res.metrics.infeasible_steps == 0


def test_the_filter_in_an_undisturbed_loop_changes_almost_nothing():
    """With exact sensors the filter's estimate is the state (to round-off): the same run to 1e-9."""
    opt = ndso.SimulationOptions(duration=0.5)
    plain = ndso.simulate(TASK, None, "dual-newton", opt)
    filt = ndso.simulate(TASK, None, "dual-newton", opt, estimator=FILTER)
    assert np.max(np.abs(plain.q - filt.q)) < 1e-9


def test_an_experiment_file_declares_the_filter(tmp_path):
    from ndso.cli import main
    from ndso.config import load_experiment

    text = """
id: filtered
robot: pa10
initial_state: s4.1
limits: table1
paths:
  L: {shape: pentagram, radius: 0.182, duration: 4.0, u_axis: [1, 0, 0], v_axis: [0, 0, 1]}
  R: {mirror_of: L}
scheme: {rho_p: 2500, rho_v: 200}
solver: {name: dual-newton}
disturbances: {noise_q: 1.0e-4, noise_dq: 1.0e-3, seed: 1}
filter: {noise_q: 1.0e-4, noise_dq: 1.0e-3, accel_noise: 3.0e-4, warmup: 2.0}
"""
    path = tmp_path / "f.yaml"
    path.write_text(text, encoding="utf-8")
    assert load_experiment(str(path)).estimator == FILTER
    path.write_text(text.replace("accel_noise: 3.0e-4, ", ""), encoding="utf-8")
    with pytest.raises(ndso.ConfigError, match="accel_noise"):
        load_experiment(str(path))
    path.write_text(text.replace("name: dual-newton", "name: lvi-pdnn"), encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2


def test_the_warm_up_leaves_the_run_its_own_noise(monkeypatch):
    """The warm-up's measurements come from another random stream: the run itself sees the noise
    it would see without the filter (so filtered and unfiltered runs of a seed are compared on the
    same noise)."""
    import ndso.simulation.sampled as sampled

    seen: dict[int, list] = {}

    class Spy(sampled.Measurement):
        def __init__(self, d, n, stream=0):
            super().__init__(d, n, stream)
            self.log = seen.setdefault(stream, [])

        def measure(self, q, dq):
            qm, dqm = super().measure(q, dq)
            self.log.append(np.concatenate([qm - q, dqm - dq]))
            return qm, dqm

    monkeypatch.setattr(sampled, "Measurement", Spy)
    noisy = Disturbances(**NOISY, seed=5)
    opt = ndso.SimulationOptions(duration=0.05)
    ndso.simulate(TASK, FILTERED_GAINS, "dual-newton", opt, disturbances=noisy)
    raw, seen[0] = np.array(seen[0]), []
    ndso.simulate(TASK, FILTERED_GAINS, "dual-newton", opt, disturbances=noisy, estimator=FILTER)
    np.testing.assert_allclose(np.array(seen[0]), raw, rtol=0, atol=1e-15)  # (θ + v) − θ: round-off of θ ~ 1
    assert len(seen[1]) == 2000  # 2 s of warm-up at 1 ms
    assert not np.allclose(np.array(seen[1][: len(raw)]), raw)
