"""Small dense linear algebra for the compiled kernels (3x3 to 6x6).

Hand-written because LAPACK's call overhead through numba dominates at these sizes.
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper


@helper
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


@helper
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


@helper
def jacobi_diagonalise(work, V, vectors):
    """Diagonalise symmetric ``work`` in place by cyclic Jacobi rotations (Golub and Van Loan,
    Matrix Computations, section 8.5): its diagonal then holds the eigenvalues; with ``vectors``,
    ``V`` (n x n) their eigenvectors as columns (``V`` untouched without). Allocates nothing;
    Jacobi is accurate to ``eps ||A||`` or better. A matrix with a NaN is left as it is (the
    rotations stop at once): its callers check finiteness first."""
    n = work.shape[0]
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale += work[i, j] * work[i, j]
    if vectors:
        for i in range(n):
            for j in range(n):
                V[i, j] = 1.0 if i == j else 0.0
    for _ in range(60):  # converges quadratically: a 6 x 6 takes 5-8 sweeps
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += work[i, j] * work[i, j]
        if not off > 1e-32 * scale:  # also ends on NaN
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = work[p, q]
                if apq == 0.0:
                    continue
                tau = (work[q, q] - work[p, p]) / (2.0 * apq)
                t = (1.0 if tau >= 0.0 else -1.0) / (abs(tau) + math.sqrt(1.0 + tau * tau))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = t * c
                for k in range(n):  # work <- work J, then J^T work, with J the (p, q) rotation
                    akp = work[k, p]
                    akq = work[k, q]
                    work[k, p] = c * akp - s * akq
                    work[k, q] = s * akp + c * akq
                for k in range(n):
                    apk = work[p, k]
                    aqk = work[q, k]
                    work[p, k] = c * apk - s * aqk
                    work[q, k] = s * apk + c * aqk
                if vectors:  # V <- V J: A = V diag(work) V^T
                    for k in range(n):
                        vkp = V[k, p]
                        vkq = V[k, q]
                        V[k, p] = c * vkp - s * vkq
                        V[k, q] = s * vkp + c * vkq


@helper
def smallest_eigenvalue(A, work):
    """Smallest eigenvalue of symmetric ``A`` (:func:`jacobi_diagonalise`); ``work`` is n x n
    scratch. Allocates nothing, so the compiled loops can monitor it."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = A[i, j]
    jacobi_diagonalise(work, work, False)
    smallest = work[0, 0]
    for i in range(1, n):
        smallest = min(smallest, work[i, i])
    return smallest


@helper
def symmetric_eigen(A, w, V, work):
    """Eigenvalues of symmetric ``A`` in ascending order into ``w`` and their unit eigenvectors as
    the columns of ``V`` (:func:`jacobi_diagonalise`; ``work`` n x n scratch), as
    ``numpy.linalg.eigh`` gives them up to each vector's sign. Allocates nothing."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = A[i, j]
    jacobi_diagonalise(work, V, True)
    for i in range(n):
        w[i] = work[i, i]
    for i in range(n - 1):  # selection sort, the vectors with their values (n is small)
        low = i
        for j in range(i + 1, n):
            if w[j] < w[low]:
                low = j
        if low != i:
            w[i], w[low] = w[low], w[i]
            for k in range(n):
                V[k, i], V[k, low] = V[k, low], V[k, i]
