"""Explicit-Euler integration of the coupled robot + LVI-PDNN network (61)/(62): the fine reference.

State: θ, θ̇ (N,) and the network state u = [x; η] (N + M,). Each micro-step of length dt:

    terms of the QP at (θ, θ̇, t)            (ndso.scheme.terms.qp_terms)
    u̇ from (61), plus γΔD e + ΔS for (62)   (ndso.network.field / ndso.network.perturbation)
    θ̈ = P_[ζ⁻, ζ⁺](x)                        (the network's x, kept inside the box)
    θ ← θ + dt θ̇ + dt²/2 θ̈,  θ̇ ← θ̇ + dt θ̈,  u ← u + dt u̇

i.e. explicit Euler for the network and exact integration of the robot over the micro-step
with θ̈ held. ``kin_every`` > 1 re-evaluates f, J, J̇ only every ``kin_every`` micro-steps
(:func:`ndso.network.coupled.held_kinematics`). The path is sampled at uniform nodes and
interpolated linearly between them. Explicit Euler is stable only while dt·γ(2 + ‖J‖_F²) < 2.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..robot.kernels import pose_scratch
from ..scheme.terms import Reference, qp_terms, qp_terms_buffers
from .coupled import held_kinematics, path_at, raise_stiffness, record_sample, record_scratch
from .field import field_work, network_field
from .perturbation import N_WAVES, perturbation_field
from .rows import fill_rows

__all__ = ["EulerState", "network_run"]


class EulerState(NamedTuple):
    """The state of the explicit integration, updated in place: q, dq (N,), x (N,), eta (M,)."""

    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    eta: np.ndarray


@njit(cache=True)
def network_run(chains, sp, state, held, steps, path, scheme, net, pert, rec, stiffness, rec_idx, rows=None):
    """Advance ``steps`` (:class:`ndso.network.coupled.StepRange`); record every ``rec.every`` steps.

    ``chains``: the arms; ``sp``: :class:`ndso.scheme.terms.Sparsity`; ``state``:
    :class:`EulerState`; ``held``: :class:`ndso.network.coupled.HeldKinematics` (J arrays zero
    outside their diagonal blocks); ``path``: :class:`ndso.network.coupled.PathTable`;
    ``scheme``: :class:`ndso.scheme.terms.SchemeParams`; ``net``:
    :class:`ndso.network.field.NetworkParams`; ``pert``:
    :class:`ndso.network.perturbation.PerturbationTable`; ``rec``:
    :class:`ndso.network.coupled.Recorder`. Returns the next free record index; on the last
    chunk the state at i1 is recorded too. ``stiffness[0]`` is raised to the largest
    γ(2 + ‖J_k‖_F²) seen, an upper bound of the network's fastest rate.

    ``rows`` (optional :class:`ndso.network.rows.NetworkRows`): avoidance rows, filled at
    (θ, θ̇) where the kinematics are evaluated exactly (every ``kin_every`` steps) and held
    between; their multipliers ``rows.ineq.mu`` join the state (u = [x; η; μ]) and γ‖A‖_F²
    joins the stiffness bound. Omitted, the branches are compiled out.
    """
    q, dq, x, eta = state
    n = q.shape[0]
    m = path.R.shape[1]
    dt = steps.dt
    ref = Reference(np.empty(m), np.empty(m), np.empty(m))
    terms = qp_terms_buffers(n, m)
    work = field_work(n, m)
    acc = np.empty(n)
    waves = np.empty(N_WAVES)
    kin = pose_scratch(n, path.Q.shape[1])
    quat = np.empty((path.Q.shape[1], 4))
    rscratch = record_scratch(n, m, path.Q.shape[1])
    i1 = steps.i1
    end = i1 + 1 if steps.last_chunk else i1
    for i in range(steps.i0, end):
        t = i * dt
        exact = i % steps.kin_every == 0
        path_at(t, path, ref, quat)
        held_kinematics(chains, q, dq, t, exact, held, sp, quat, kin)
        if exact:
            raise_stiffness(held.J_k, chains.starts, sp, net.gamma, stiffness)
        crossed = qp_terms(q, dq, held.f, held.J, held.Jd, ref, scheme, sp, terms)
        if rows is None:
            err = network_field(x, eta, held.J, net, sp, terms, work)
            if pert.perturbed:
                perturbation_field(t, net.gamma, work, pert, waves)
        else:
            if exact:  # the rows on the kinematics' schedule (every step with kin_every = 1), held between
                fill_rows(chains, rows, q, dq)
                stiffness[0] = max(stiffness[0], rows_stiffness(held.J_k, sp, rows.ineq.A, net.gamma))
            err = network_field(x, eta, held.J, net, sp, terms, work, rows.ineq)
            if pert.perturbed:
                perturbation_field(t, net.gamma, work, pert, waves, rows.ineq)
        for j in range(n):
            acc[j] = min(max(x[j], terms.lower[j]), terms.upper[j])
        if i % rec.every == 0:
            record_sample(rec, rec_idx, t, q, dq, acc, ref, held.J, terms, err, crossed, chains, sp, quat, rscratch)
            rec_idx += 1
        if i == i1:
            break
        half_dt2 = 0.5 * dt * dt
        for j in range(n):
            q[j] += dt * dq[j] + half_dt2 * acc[j]
            dq[j] += dt * acc[j]
            x[j] += dt * work.dx[j]
        for r in range(m):
            eta[r] += dt * work.deta[r]
        if rows is not None:
            mu, dmu = rows.ineq.mu, rows.ineq.dmu
            for k in range(mu.shape[0]):
                mu[k] += dt * dmu[k]
    return rec_idx


@njit(cache=True)
def rows_stiffness(J, sp, A, gamma):
    """γ(2 + ‖J‖_F² + ‖A‖_F²): a bound of the fastest rate of the network with rows A (the arms coupled)."""
    fro = 0.0
    for r in range(J.shape[0]):
        for j in range(sp.rlo[r], sp.rhi[r]):
            fro += J[r, j] * J[r, j]
    for k in range(A.shape[0]):
        for j in range(A.shape[1]):
            fro += A[k, j] * A[k, j]
    return gamma * (2.0 + fro)
