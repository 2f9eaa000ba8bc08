"""Data-driven starts of the Hunt-Crossley estimators, shared by the window methods and the
filters: a first guess of ``(K, B, n)`` from a few samples, and how well samples determine them.
The two every start calls, :func:`first_guess` and :func:`damping_undetermined`, are compiled
once and called (``huntcrossley._compile.occasional``), not inlined into each start.
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper, occasional
from huntcrossley.linalg import cholesky, cholesky_solve, smallest_eigenvalue
from huntcrossley.model.law import hc_gradient_ln

__all__ = ["START_B_CORRELATION", "START_B_RSE", "damping_undetermined", "determinedness",
           "first_guess", "fit_without_damping"]

#: a start leaves B undetermined when the samples' rate barely varies (their K and B columns of
#: ``J`` correlated beyond START_B_CORRELATION) and B's relative standard error in the start's fit
#: exceeds START_B_RSE (the identification rule's 95 % half-width of 50 %, over 1.96)
START_B_RSE, START_B_CORRELATION = 0.25, 0.5


@occasional
def first_guess(ln_d, dd, h, count):
    """A data-driven start for the Hunt-Crossley estimators from a few samples (``ln d``, ``dd``,
    force): the log-linear fit ``ln h = ln K + n ln d`` (n = 1.5 if the depth barely varies, held
    to [0.5, 4]), then B by least squares on what remains, ``h - K d^n = B d^n dd``, and K again
    with that B. Returns (K, B, n)."""
    cnt = sx = sy = sxx = sxy = 0.0
    for k in range(count):
        if h[k] > 0.0:
            cnt += 1.0
            sx += ln_d[k]
            sy += math.log(h[k])
            sxx += ln_d[k] * ln_d[k]
            sxy += ln_d[k] * math.log(h[k])
    if cnt < 3.0:
        return 1.0, 0.0, 1.5
    var_x = sxx / cnt - (sx / cnt) ** 2
    n = 1.5
    if var_x > 1e-6:
        n = min(max((sxy - sx * sy / cnt) / (sxx - sx * sx / cnt), 0.5), 4.0)
    K = math.exp((sy - n * sx) / cnt)
    num = den = 0.0
    for k in range(count):
        x = math.exp(n * ln_d[k]) * dd[k]
        num += (h[k] - K * math.exp(n * ln_d[k])) * x
        den += x * x
    B = num / den if den > 0.0 else 0.0
    num = den = 0.0
    for k in range(count):
        dn = math.exp(n * ln_d[k])
        num += (h[k] - B * dn * dd[k]) * dn
        den += dn * dn
    if den > 0.0 and num > 0.0:
        K = num / den
    return K, B, n


@helper
def mean_log_depth(ln_d, count):
    """The mean of the first ``count`` log depths: the centre ``ln c`` the start works about."""
    ln_c = 0.0
    for k in range(count):
        ln_c += ln_d[k]
    return ln_c / count


@helper
def centred_normal_matrix(ln_d, dd, h, count, ln_c, kc, bc, n, A):
    """``J^T J`` of the law's derivatives in the centred parameters ``(K c^n, B c^n, n)`` =
    ``(kc, bc, n)`` over ``count`` samples (``ln d`` less ``ln_c``), into the 3 x 3 ``A``;
    returns the squared error of the forces ``h`` there."""
    for i in range(3):
        for j in range(3):
            A[i, j] = 0.0
    ssr = 0.0
    for k in range(count):
        F, j0, j1, j2 = hc_gradient_ln(ln_d[k] - ln_c, dd[k], kc, bc, n)
        ssr += (h[k] - F) ** 2
        A[0, 0] += j0 * j0
        A[0, 1] += j0 * j1
        A[0, 2] += j0 * j2
        A[1, 1] += j1 * j1
        A[1, 2] += j1 * j2
        A[2, 2] += j2 * j2
    A[1, 0], A[2, 0], A[2, 1] = A[0, 1], A[0, 2], A[1, 2]
    return ssr


@helper
def determinedness(ln_d, dd, h, count, K, B, n, A, work):
    """How well ``count`` samples determine K, B and n at ``(K, B, n)``: the smallest eigenvalue of
    the normal matrix of the law's derivatives, centred (``ln d`` less its mean) and normalised to
    unit columns; 1 for orthogonal directions, 0 when one is not excited. ``A``, ``work`` are
    3 x 3 scratch."""
    ln_c = mean_log_depth(ln_d, count)
    shift = math.exp(n * ln_c)
    centred_normal_matrix(ln_d, dd, h, count, ln_c, K * shift, B * shift, n, A)
    for i in range(3):
        if not A[i, i] > 0.0:
            return 0.0
    for i in range(3):
        for j in range(i + 1, 3):
            A[i, j] /= math.sqrt(A[i, i] * A[j, j])
            A[j, i] = A[i, j]
    for i in range(3):
        A[i, i] = 1.0
    return smallest_eigenvalue(A, work)



@helper
def _cost_without_damping(ln_d, h, count, ln_c, a, n):
    """``sum (exp(a + n (ln d - ln c)) - h)^2``: the cost of ``h = K c^n (d / c)^n``, with
    ``a = ln(K c^n)``."""
    cost = 0.0
    for k in range(count):
        cost += (math.exp(a + n * (ln_d[k] - ln_c)) - h[k]) ** 2
    return cost


@helper
def fit_without_damping(ln_d, h, count, K, n):
    """K and n of ``h = K d^n``, the damping dropped (on a constant-speed indentation the damping
    force is a constant multiple of the elastic one, so K absorbs B times the rate), by
    Gauss-Newton from ``(K, n)`` in ``(ln K c^n, n)`` about the samples' mean log depth ``ln c``,
    halving a step that does not lower the cost; n kept in [0.5, 4]. Returns ``(K, n)``."""
    ln_c = mean_log_depth(ln_d, count)
    a = math.log(K) + n * ln_c
    cost = _cost_without_damping(ln_d, h, count, ln_c, a, n)
    for _ in range(50):
        a11 = a12 = a22 = g1 = g2 = 0.0
        for k in range(count):
            x = ln_d[k] - ln_c
            f = math.exp(a + n * x)
            r = f - h[k]
            a11 += f * f
            a12 += f * f * x
            a22 += f * f * x * x
            g1 += f * r
            g2 += f * x * r
        det = a11 * a22 - a12 * a12
        if not det > 1e-14 * a11 * a22:
            break  # the depth barely varies: n is not determined, keep the guess
        da = -(a22 * g1 - a12 * g2) / det
        dn = -(a11 * g2 - a12 * g1) / det
        t = 1.0
        accepted = False
        while t > 1e-4:
            trial_n = min(max(n + t * dn, 0.5), 4.0)
            trial = _cost_without_damping(ln_d, h, count, ln_c, a + t * da, trial_n)
            if trial < cost:
                a, n, cost, accepted = a + t * da, trial_n, trial, True
                break
            t *= 0.5
        if not accepted or (abs(t * da) < 1e-12 and abs(t * dn) < 1e-12):
            break
    return math.exp(a - n * ln_c), n


@occasional
def damping_undetermined(ln_d, dd, h, count, K, B, n, A, L, rhs, col):
    """Whether ``count`` samples leave B undetermined at the fit ``(K, B, n)`` (``START_B_RSE``,
    ``START_B_CORRELATION``): on a constant-speed ramp only the rate's noise tells B from K, and
    the force does not follow that noise. ``A``, ``L`` are 3 x 3 scratch, ``rhs``, ``col`` 3."""
    ln_c = mean_log_depth(ln_d, count)
    shift = math.exp(n * ln_c)
    ssr = centred_normal_matrix(ln_d, dd, h, count, ln_c, K * shift, B * shift, n, A)
    if not A[0, 1] ** 2 > START_B_CORRELATION**2 * A[0, 0] * A[1, 1]:
        return False
    if not cholesky(A, L):
        return True
    rhs[0], rhs[1], rhs[2] = 0.0, 1.0, 0.0
    cholesky_solve(L, rhs, col)  # column B of (J^T J)^-1
    var_b = ssr / max(count - 3, 1) * col[1]
    return not math.sqrt(max(var_b, 0.0)) < START_B_RSE * abs(B * shift)
