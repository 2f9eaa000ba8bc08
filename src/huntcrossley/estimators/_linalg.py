"""Small dense linear algebra for the compiled kernels (3x3 to 5x5).

Hand-written because LAPACK's call overhead through numba dominates at these sizes.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def cholesky(A, L):
    """Lower Cholesky factor of symmetric ``A`` into ``L``; False if ``A`` is not positive definite."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
        for j in range(i + 1, n):
            L[i, j] = 0.0
    return True


@njit(cache=True, nogil=True)
def cholesky_solve(L, b, x):
    """Solve ``L L^T x = b`` given the lower factor ``L``."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
