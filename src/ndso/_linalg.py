"""Small dense linear algebra for the compiled kernels: allocation-free, for systems of a few rows."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["spd_solve_inplace"]


@njit(cache=True)
def spd_solve_inplace(G, b, m):
    """Solve G[:m, :m] y = b[:m] for a symmetric positive definite G by Cholesky, in place (y in b).

    G's lower triangle is overwritten by the factor. Returns False if G is not numerically
    positive definite (a pivot ≤ 1e-14 times the largest diagonal entry).
    """
    big = 0.0
    for i in range(m):
        big = max(big, G[i, i])
    for j in range(m):
        s = G[j, j]
        for k in range(j):
            s -= G[j, k] * G[j, k]
        if s <= 1e-14 * big or s <= 0.0:
            return False
        d = np.sqrt(s)
        G[j, j] = d
        for i in range(j + 1, m):
            s = G[i, j]
            for k in range(j):
                s -= G[i, k] * G[j, k]
            G[i, j] = s / d
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= G[i, k] * b[k]
        b[i] = s / G[i, i]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, m):
            s -= G[k, i] * b[k]
        b[i] = s / G[i, i]
    return True
