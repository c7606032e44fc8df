"""The controller's unrolled dual Newton kernels (3- and 6-row blocks) against the general one and the exact solver."""

import numpy as np
import pytest

from ndso.scheme import QP
from ndso.solvers import ExactQPSolver
from ndso.solvers.dual_newton import dual_newton_solve, dual_newton_solve6, dual_newton_solve_rows


def feasible_qp(rng: np.random.Generator, mk: int, K: int = 2, nk: int = 7) -> QP:
    """A separable QP with K blocks of mk rows, h reached by a point inside the box (a feasible QP)."""
    n = K * nk
    C = np.zeros((mk * K, n))
    for k in range(K):
        C[mk * k : mk * (k + 1), k * nk : (k + 1) * nk] = rng.normal(size=(mk, nk))
    lo, hi = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    h = C @ rng.uniform(0.8 * lo, 0.8 * hi)
    return QP(np.diag(rng.uniform(0.5, 2.0, n)), rng.normal(size=n), C, h, lo, hi, blocks=tuple(range(0, n + 1, nk)),
              task_blocks=tuple(range(0, mk * K + 1, mk)))  # fmt: skip


@pytest.mark.parametrize(("mk", "kernel"), [(3, dual_newton_solve), (6, dual_newton_solve6)])
def test_unrolled_kernels_are_the_general_kernel_bit_for_bit(mk, kernel):
    rng = np.random.default_rng(6 + mk)
    exact = ExactQPSolver()
    for trial in range(40):
        qp = feasible_qp(rng, mk)
        w, starts = np.diag(qp.W).copy(), np.asarray(qp.blocks, dtype=np.int64)
        eta0 = rng.normal(size=qp.n_eq) * (0.0, 1.0, 10.0)[trial % 3]  # cold and warm starts
        x1, e1, x2, e2 = np.empty(qp.n_vars), eta0.copy(), np.empty(qp.n_vars), eta0.copy()
        it1 = kernel(w, qp.d, qp.C, qp.h, qp.lower, qp.upper, starts, x1, e1, 1e-12, 60)
        it2 = dual_newton_solve_rows(w, qp.d, qp.C, qp.h, qp.lower, qp.upper, starts,
                                     np.asarray(qp.task_blocks, dtype=np.int64), x2, e2, 1e-12, 60)  # fmt: skip
        assert it1 == it2 >= 1
        assert np.array_equal(x1, x2) and np.array_equal(e1, e2)
        assert qp.kkt_residual(x1, e1) < 1e-9
        np.testing.assert_allclose(x1, exact.solve(qp).x, rtol=0, atol=1e-8)


def test_an_infeasible_block_is_reported():
    rng = np.random.default_rng(3)
    qp = feasible_qp(rng, 6)
    h = qp.h.copy()
    h[6:] += 1e3  # the second block far out of reach
    w, starts = np.diag(qp.W).copy(), np.asarray(qp.blocks, dtype=np.int64)
    x, eta = np.empty(qp.n_vars), np.zeros(qp.n_eq)
    assert dual_newton_solve6(w, qp.d, qp.C, h, qp.lower, qp.upper, starts, x, eta, 1e-12, 60) == -1
