"""The sampled-data loop under noise, delay, bias and model error; grids of any duration; the
controller's output owned by the caller."""

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ndso
from ndso.disturbance import Disturbances, plant_with_errors
from ndso.solvers import DualNewtonSolver
from ndso.timegrid import time_grid

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = ndso.tasks.paper_pentagram()
SHORT = ndso.SimulationOptions(duration=0.6)
#: the gains this project recommends for real loops (docs/real-loops.md)
RECOMMENDED = ndso.SchemeSettings(rho_p=625.0, rho_v=50.0)


def _error(res):
    """‖r_d − f(θ)‖ of the left arm over time [m] (on the real robot when there is a plant)."""
    return np.linalg.norm(res.series["rd"][:, :3] - res.series["r"][:, :3], axis=1)


def test_switched_off_disturbances_change_nothing():
    plain = ndso.simulate(TASK, None, "dual-newton", SHORT)
    off = ndso.simulate(TASK, None, "dual-newton", SHORT, disturbances=Disturbances())
    for key in plain.series:
        assert np.array_equal(plain.series[key], off.series[key]), key


def test_a_seeded_noisy_run_repeats_and_another_seed_differs():
    noisy = Disturbances(noise_q=1e-4, noise_dq=1e-3, seed=3)
    a = ndso.simulate(TASK, None, "dual-newton", SHORT, disturbances=noisy)
    b = ndso.simulate(TASK, None, "dual-newton", SHORT, disturbances=noisy)
    c = ndso.simulate(TASK, None, "dual-newton", SHORT, disturbances=Disturbances(noise_q=1e-4, noise_dq=1e-3, seed=4))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.ddq, b.ddq)
    assert not np.array_equal(a.q, c.q)
    assert a.config["disturbances"]["seed"] == 3


class _OneBuffer(DualNewtonSolver):
    """A solver that answers every QP in the same array, as a compiled controller would; it keeps
    a copy of each answer so the test knows what was computed when."""

    def __init__(self):
        super().__init__()
        self.buffer = np.zeros(14)
        self.computed = []

    def solve(self, qp, warm_start=None):
        sol = super().solve(qp, warm_start)
        self.buffer[:] = sol.x
        self.computed.append(sol.x.copy())
        return type(sol)(self.buffer, sol.eta, sol.iterations, sol.infeasible, sol.kkt, sol.status)


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_applies_the_command_computed_periods_before(delay):
    slv = _OneBuffer()
    res = ndso.simulate(TASK, None, slv, ndso.SimulationOptions(duration=0.05), disturbances=Disturbances(delay=delay))
    computed = np.array(slv.computed)
    assert np.all(res.ddq[:delay] == 0.0)  # nothing has arrived yet
    np.testing.assert_array_equal(res.ddq[delay:], computed[: len(computed) - delay])


def test_dropout_holds_the_last_command():
    slv = _OneBuffer()
    res = ndso.simulate(TASK, None, slv, ndso.SimulationOptions(duration=0.2), disturbances=Disturbances(dropout=0.3))
    computed = np.array(slv.computed)
    held = np.all(res.ddq[1:] == res.ddq[:-1], axis=1)
    fresh = np.all(res.ddq == computed, axis=1)
    assert 0.15 < held.mean() < 0.45  # about 30 % of the commands were lost
    assert np.all(held[~fresh[1:]])  # a command that is not this period's is the one held


def test_velocity_bias_moves_the_error_as_the_linearised_loop_predicts():
    """ë + ρ_v ė + ρ_p e = (ρ_v J + J̇) b for a bias b of the measured θ̇: the error follows it within 10 %."""
    b = np.zeros(14)
    b[0] = 1e-3
    res = ndso.simulate(TASK, None, "dual-newton", disturbances=Disturbances(bias_dq=tuple(b)))
    s = ndso.SchemeSettings()
    e_pred = np.zeros(3)
    de_pred = np.zeros(3)
    pred = [0.0]
    t = res.t
    for k in range(len(t) - 1):
        _, J, Jd = TASK.system.kinematics(res.q[k], res.dq[k])
        forcing = (s.rho_v * J + Jd)[:3] @ b
        dt = t[k + 1] - t[k]
        dde = forcing - s.rho_v * de_pred - s.rho_p * e_pred
        de_pred = de_pred + dt * dde
        e_pred = e_pred + dt * de_pred
        pred.append(float(np.linalg.norm(e_pred)))
    sim, pred = _error(res), np.array(pred)
    assert pred[-1] > 1e-4  # the bias matters: 0.5 mm of error at T
    assert np.max(np.abs(sim - pred)) <= 0.1 * pred.max()


def test_model_error_is_the_difference_of_the_two_robots():
    """Joint feedback makes the model's f track r_d, so the real error is f_model − f_plant (to the tracking error)."""
    plant = plant_with_errors(TASK.system, {2: 1.01, 4: 1.01})
    res = ndso.simulate(TASK, None, "dual-newton", plant=plant)
    difference = np.array([np.linalg.norm((TASK.system.positions(q) - plant.positions(q))[:3]) for q in res.q])
    assert difference.max() > 5e-3
    assert np.max(np.abs(_error(res) - difference)) < 2e-5
    assert res.config["plant"][0]["dh"] != res.config["system"]["arms"][0]["dh"]


def _growth(err):
    """max error over the second half of the run over its max over the second quarter."""
    n = len(err)
    return err[n // 2 :].max() / err[n // 4 : n // 2].max()


def test_recommended_gains_correct_noise_and_bias():
    noisy = Disturbances(noise_q=1e-4, noise_dq=1e-3, seed=1)
    paper_noise = ndso.simulate(TASK, None, "dual-newton", disturbances=noisy)
    ours_noise = ndso.simulate(TASK, RECOMMENDED, "dual-newton", disturbances=noisy)
    assert _error(ours_noise).max() * 3 < _error(paper_noise).max()
    bias = Disturbances(bias_dq=(1e-3,) + (0.0,) * 13)
    paper_bias = ndso.simulate(TASK, None, "dual-newton", disturbances=bias)
    ours_bias = ndso.simulate(TASK, RECOMMENDED, "dual-newton", disturbances=bias)
    assert _growth(_error(paper_bias)) > 1.6  # grows about linearly
    assert _growth(_error(ours_bias)) < 1.3  # bounded
    for res in (ours_noise, ours_bias):
        assert res.metrics.max_limit_excess.max() <= 1e-9


def test_networks_refuse_disturbances():
    with pytest.raises(ndso.ConfigError, match="sampled-data loop"):
        ndso.simulate(TASK, None, "lvi-pdnn", SHORT, disturbances=Disturbances(delay=1))


def test_bad_disturbances_are_refused():
    with pytest.raises(ndso.ConfigError, match="dropout"):
        Disturbances(dropout=1.0)
    with pytest.raises(ndso.ConfigError, match="delay"):
        Disturbances(delay=-1)
    with pytest.raises(ndso.ShapeError, match="one entry per joint"):
        ndso.simulate(TASK, None, "dual-newton", SHORT, disturbances=Disturbances(bias_q=(1e-3, 0.0)))


@settings(max_examples=300, deadline=None)
@given(T=st.floats(1e-3, 60.0), dt=st.sampled_from([1e-6, 2e-4, 1e-3]), record_dt=st.floats(1e-4, 1.0))
def test_any_duration_and_record_spacing_make_a_grid_that_ends_at_T(T, dt, record_dt):
    grid = time_grid(T, dt, record_dt)
    assert grid.n_steps * grid.dt == pytest.approx(T, rel=1e-12)
    assert grid.dt <= dt * (1 + 1e-12)
    assert grid.record_dt <= max(record_dt, dt) * (1 + 1e-9)
    assert grid.n_steps % grid.rec_every == 0 and grid.n_rec == grid.n_steps // grid.rec_every + 1


@pytest.mark.parametrize("T, record_dt", [(0.0537, 1e-3), (0.05, 3.3e-3)])
def test_odd_durations_run_and_match_the_fine_reference(T, record_dt):
    opt = ndso.SimulationOptions(duration=T, record_dt=record_dt)
    fast = ndso.simulate(TASK, None, "lvi-pdnn", opt)
    fine = ndso.simulate(TASK, None, "lvi-pdnn", opt, network_integrator="euler", network_dt=1e-6)
    assert fast.t[-1] == pytest.approx(T) and fine.t[-1] == pytest.approx(T)
    np.testing.assert_allclose(fast.t, fine.t, rtol=0, atol=1e-12)
    assert np.max(np.abs(fast.q - fine.q)) < 1e-8
    sampled = ndso.simulate(TASK, None, "dual-newton", opt)
    assert sampled.t[-1] == pytest.approx(T)


def test_controller_output_belongs_to_the_caller():
    ctl = ndso.Controller(TASK)
    q, dq = TASK.q0.copy(), np.zeros(14)
    first = ctl.step(0.0, q, dq)
    kept = first.copy()
    second = ctl.step(0.5, q + 0.01, dq + 0.1)
    assert np.array_equal(first, kept) and not np.array_equal(first, second)
    buf = np.empty(14)
    assert ctl.step(0.5, q + 0.01, dq + 0.1, out=buf) is buf
    np.testing.assert_array_equal(buf, second)
    with pytest.raises(ndso.ShapeError, match="out must have shape"):
        ctl.step(0.5, q, dq, out=np.empty(3))


def test_an_experiment_file_declares_the_real_loop(tmp_path):
    from ndso.cli import main
    from ndso.config import load_experiment

    path = os.path.join(ROOT, "examples", "noisy_pentagram.yaml")
    exp = load_experiment(path)
    assert exp.disturbances == Disturbances(noise_q=1e-4, noise_dq=1e-3, delay=1, seed=1)
    assert exp.plant is not None and exp.plant.arms[0].dh.d[2] == pytest.approx(0.45 * 1.01)
    no_plant = tmp_path / "no_plant.yaml"
    text = open(path, encoding="utf-8").read()
    no_plant.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("plant:")), encoding="utf-8")
    assert main(["run", str(no_plant), "--out", str(tmp_path / "a"), "--quiet"]) == 0  # noise and delay: tracked
    with_lvi = text.replace("name: dual-newton", "name: lvi-pdnn")
    (tmp_path / "lvi.yaml").write_text(with_lvi, encoding="utf-8")
    assert main(["run", str(tmp_path / "lvi.yaml"), "--out", str(tmp_path / "b"), "--quiet"]) == 2



def test_the_sampled_loop_reports_the_record_spacing_it_used():
    """record_dt = 2.6 ms on a 1 ms control period: every 3rd period is recorded, and the config says 3 ms."""
    res = ndso.simulate(TASK, None, "dual-newton", ndso.SimulationOptions(duration=0.05, record_dt=2.6e-3))
    assert res.config["options"]["record_dt"] == 2.6e-3
    assert res.config["options"]["record_dt_used"] == pytest.approx(3e-3)
    np.testing.assert_allclose(np.diff(res.t)[:-1], 3e-3, rtol=1e-9)
    assert res.t[-1] == pytest.approx(0.05)
