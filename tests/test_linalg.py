"""The compiled small linear algebra against numpy/LAPACK."""

import numpy as np
import pytest

from huntcrossley.linalg import cholesky, cholesky_solve, smallest_eigenvalue, symmetric_eigen


def _symmetric(rng, n, eigenvalues):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    a = (q * eigenvalues) @ q.T
    return 0.5 * (a + a.T)


@pytest.mark.parametrize("n", [2, 3, 5, 6])
def test_smallest_eigenvalue_matches_lapack_over_eleven_decades(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        ev = 10.0 ** rng.uniform(-6, 5, size=n) * rng.choice([-1.0, 1.0, 1.0], size=n)
        a = _symmetric(rng, n, ev)
        work = np.empty((n, n))
        got = smallest_eigenvalue(a, work)
        assert got == pytest.approx(np.linalg.eigvalsh(a)[0], abs=1e-13 * np.abs(ev).max())


def test_smallest_eigenvalue_of_a_diagonal_and_a_repeated_spectrum():
    assert smallest_eigenvalue(np.diag([3.0, -2.0, 7.0]), np.empty((3, 3))) == -2.0
    rng = np.random.default_rng(1)
    a = _symmetric(rng, 6, np.array([2.0, 2.0, 2.0, 5.0, 5.0, 9.0]))
    assert smallest_eigenvalue(a, np.empty((6, 6))) == pytest.approx(2.0, rel=1e-13)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_symmetric_eigen_matches_lapack_over_eleven_decades(n):
    """Eigenvalues ascending as ``numpy.linalg.eigh``'s; the vectors orthonormal and
    reconstructing the matrix (a vector's sign is arbitrary, so they are compared through those)."""
    rng = np.random.default_rng(10 + n)
    for _ in range(50):
        ev = 10.0 ** rng.uniform(-6, 5, size=n) * rng.choice([-1.0, 1.0, 1.0], size=n)
        a = _symmetric(rng, n, ev)
        w, V, work = np.empty(n), np.empty((n, n)), np.empty((n, n))
        symmetric_eigen(a, w, V, work)
        np.testing.assert_allclose(w, np.linalg.eigvalsh(a), rtol=0, atol=1e-13 * np.abs(ev).max())
        np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-13)
        np.testing.assert_allclose((V * w) @ V.T, a, atol=1e-13 * np.abs(ev).max())
        for k in range(n):  # each vector is LAPACK's, up to its sign, where the values are apart
            gaps = np.abs(np.delete(w, k) - w[k])
            if gaps.size == 0 or gaps.min() > 1e-3 * np.abs(ev).max():
                lapack = np.linalg.eigh(a)[1][:, k]
                assert abs(abs(V[:, k] @ lapack) - 1.0) < 1e-9


def test_symmetric_eigen_of_a_diagonal_and_a_repeated_spectrum():
    w, V, work = np.empty(3), np.empty((3, 3)), np.empty((3, 3))
    symmetric_eigen(np.diag([3.0, -2.0, 7.0]), w, V, work)
    assert list(w) == [-2.0, 3.0, 7.0]
    np.testing.assert_array_equal(np.abs(V), [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(3)
    a = _symmetric(rng, 6, np.array([2.0, 2.0, 2.0, 5.0, 5.0, 9.0]))
    w, V, work = np.empty(6), np.empty((6, 6)), np.empty((6, 6))
    symmetric_eigen(a, w, V, work)
    np.testing.assert_allclose(w, [2.0, 2.0, 2.0, 5.0, 5.0, 9.0], rtol=1e-13)
    np.testing.assert_allclose((V * w) @ V.T, a, atol=1e-13 * 9.0)
    np.testing.assert_allclose(V.T @ V, np.eye(6), atol=1e-13)


def test_cholesky_solve_matches_numpy_and_refuses_an_indefinite_matrix():
    rng = np.random.default_rng(2)
    a = _symmetric(rng, 6, 10.0 ** rng.uniform(-3, 3, size=6))
    b = rng.normal(size=6)
    L = np.empty((6, 6))
    x = np.empty(6)
    assert cholesky(a, L)
    np.testing.assert_allclose(L, np.linalg.cholesky(a), rtol=1e-10, atol=1e-12)
    cholesky_solve(L, b, x)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-9)
    assert not cholesky(np.diag([1.0, -1.0, 2.0]), np.empty((3, 3)))


def test_refresh_cache_drops_kernels_compiled_from_other_sources(tmp_path):
    from huntcrossley._compile import STAMP, cache_directories, refresh_cache

    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("from huntcrossley._compile import helper\nx = 1\n")
    (pkg / "sub" / "b.py").write_text("from huntcrossley._compile import loop\ny = 2\n")
    (pkg / "c.py").write_text("z = 0  # no compiled code here\n")
    # wherever numba keeps them (next to the sources, or under NUMBA_CACHE_DIR): pkg's, then sub's
    top, sub = cache_directories(pkg)
    sub.mkdir(parents=True, exist_ok=True)
    kernel = sub / "b.f-1.py311.nbi"
    kernel.write_text("cached")
    assert refresh_cache(pkg)  # no stamp yet: whatever is cached is of unknown sources
    assert not kernel.exists() and (top / STAMP).exists()
    kernel.write_text("cached")
    assert not refresh_cache(pkg) and kernel.exists()  # sources unchanged: the cache stays
    (pkg / "c.py").write_text("z = 1\n")  # a file without compiled code: nothing to recompile
    assert not refresh_cache(pkg) and kernel.exists()
    (pkg / "a.py").write_text("from huntcrossley._compile import helper\nx = 3\n")  # a helper changed
    assert refresh_cache(pkg) and not kernel.exists()
