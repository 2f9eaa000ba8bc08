"""Output-error optimisation of the nonlinear law over theta = [K, B, n] (paper section III).

The model force is ``F = K d^n + B d^n dd = d^n (K + B dd)``, with
``dF/dK = d^n``, ``dF/dB = d^n dd``, ``dF/dn = F ln d`` and second derivatives
``d2F/dK dn = d^n ln d``, ``d2F/dB dn = d^n dd ln d``, ``d2F/dn2 = F (ln d)^2`` (others zero).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from huntcrossley._validate import finite_array, nonnegative, positive, positive_int
from huntcrossley.estimators._base import (
    REJECTED,
    USED,
    Estimator,
    project_hc,
    screen,
    skipped_prediction,
)
from huntcrossley.estimators._linalg import cholesky, cholesky_solve

__all__ = ["GradientDescent", "LM_FTOL", "LM_TAU", "MiniBatchLM", "gd_descend", "lm_solve"]

#: Levenberg-Marquardt: initial damping factor (Nielsen's tau) and relative-reduction tolerance;
#: explicit arguments of lm_solve, since defaulted arguments make compiled calls from Python slow
LM_TAU, LM_FTOL = 1e-3, 1e-12


def _theta0(values):
    theta = finite_array("theta0", values)
    if theta.shape != (3,):
        raise ValueError("theta0 must be [K, B, n]")
    return theta.copy()


@njit(cache=True, nogil=True)
def _hc(theta, d, dd):
    if not d > 0.0:
        return 0.0
    return d ** theta[2] * (theta[0] + theta[1] * dd)


@njit(cache=True, nogil=True)
def _push(window, ring, d, dd, h):
    """Append one sample (stored as ln d, dd, h) to the tapped delay line."""
    head = ring[0]
    window[0, head] = math.log(d)
    window[1, head] = dd
    window[2, head] = h
    ring[0] = (head + 1) % window.shape[1]
    ring[1] = min(ring[1] + 1, window.shape[1])


@njit(cache=True, nogil=True)
def gd_descend(theta, ln_d, dd, h, count, iterations, scale2):
    """Steepest descent on ``r = sum_k (h_k - F_k)^2`` over the first ``count`` samples, in place.

    Each step goes along ``v = S grad r`` (``S = diag(scale^2)``, the magnitude scaling) with the
    length ``alpha = (g^T S g) / (g^T S H S g)``: the paper's ``J^T J / J^T H J`` in scaled
    coordinates (J the gradient, H the Hessian of the cost). Where H is not positive along the step
    (far from the solution ``-2 e d2F`` can win) its Gauss-Newton part ``2 sum grad F grad F^T``
    is used. Stops early only when a step no longer changes theta beyond round-off.
    """
    K, B, n = theta[0], theta[1], theta[2]
    for _ in range(iterations):
        g0 = g1 = g2 = 0.0
        for k in range(count):
            dn = math.exp(n * ln_d[k])
            F = dn * (K + B * dd[k])
            e = h[k] - F
            g0 -= 2.0 * e * dn
            g1 -= 2.0 * e * dn * dd[k]
            g2 -= 2.0 * e * F * ln_d[k]
        vK, vB, vn = scale2[0] * g0, scale2[1] * g1, scale2[2] * g2
        num = g0 * vK + g1 * vB + g2 * vn
        gn_curv = 0.0
        full_curv = 0.0
        for k in range(count):
            dn = math.exp(n * ln_d[k])
            F = dn * (K + B * dd[k])
            e = h[k] - F
            fv = dn * vK + dn * dd[k] * vB + F * ln_d[k] * vn
            second = (2.0 * vK * vn * dn * ln_d[k] + 2.0 * vB * vn * dn * dd[k] * ln_d[k]
                      + vn * vn * F * ln_d[k] * ln_d[k])
            gn_curv += 2.0 * fv * fv
            full_curv += 2.0 * fv * fv - 2.0 * e * second
        den = full_curv if full_curv > 0.0 else gn_curv
        if not (den > 0.0 and num > 0.0):
            break  # at a stationary point
        alpha = num / den
        if (abs(alpha * vK) <= 1e-15 * abs(K) and abs(alpha * vB) <= 1e-15 * abs(B)
                and abs(alpha * vn) <= 1e-15 * abs(n)):
            break  # converged to round-off: further steps change nothing (and turn subnormal)
        K -= alpha * vK
        B -= alpha * vB
        n -= alpha * vn
    theta[0], theta[1], theta[2] = K, B, n


@njit(cache=True, nogil=True)
def _gd_step(theta, window, ring, d, dd, h, iterations, scale2):
    status = screen(d, dd, h)
    if status != USED:
        return status, skipped_prediction(status)
    predicted = _hc(theta, d, dd)
    _push(window, ring, d, dd, h)
    saved0, saved1, saved2 = theta[0], theta[1], theta[2]
    gd_descend(theta, window[0], window[1], window[2], ring[1], iterations, scale2)
    if not project_hc(theta):
        theta[0], theta[1], theta[2] = saved0, saved1, saved2
        return REJECTED, predicted
    return USED, predicted


@njit(cache=True, nogil=True)
def _gd_run(theta, window, ring, d, dd, h, iterations, scale2, theta_hist, predicted, status):
    for k in range(d.shape[0]):
        status[k], predicted[k] = _gd_step(theta, window, ring, d[k], dd[k], h[k], iterations, scale2)
        theta_hist[k, :] = theta


class GradientDescent(Estimator):
    """Gradient descent on ``r = (h - F)^2`` over [K, B, n] (paper III, SPEC.md 3).

    At each sample, ``iterations`` steps of :func:`gd_descend` from the previous estimate, on the
    cost summed over the last ``window`` samples. ``window=1, iterations=1000`` is the paper's
    setting; the default deviates (500 samples, 5 steps) because single-sample descent only
    tracks the curved manifold ``F(theta) = h`` and does not identify K, B, n in 20 s
    (docs/estimators.md); the window is the paper's own fix for LM.

    Parameters
    ----------
    theta0 : sequence of 3 floats
        Initial [K, B, n]; the paper's [100, 100, 1].
    iterations : int
        Descent steps per sample (paper: 1000).
    scale : sequence of 3 floats
        Magnitude scaling of K, B, n: the descent is made in ``theta / scale``. The default
        equilibrates the gradient's components over the section III trajectory
        (``1 / RMS(dF/dtheta_i)``, relative to K).
    window : int
        Samples in the cost (paper: 1).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "gradient_descent"
    parameter_names = ("K", "B", "n")

    def __init__(self, *, theta0=(100.0, 100.0, 1.0), iterations=5, scale=(1.0, 10.0, 0.0015),
                 window=500, strict=False):
        self.theta0 = _theta0(theta0)
        self.iterations = positive_int("iterations", iterations)
        self.window_size = positive_int("window", window)
        scale = finite_array("scale", scale)
        if scale.shape != (3,) or np.any(scale <= 0):
            raise ValueError("scale must be 3 positive numbers")
        self.scale2 = scale**2
        super().__init__(strict=strict)

    def _init_state(self):
        self.theta = self.theta0.copy()
        self.window = np.zeros((3, self.window_size))  # rows: ln d, dd, force
        self.ring = np.zeros(2, dtype=np.int64)  # head, count

    def _step(self, d, dd, force):
        return _gd_step(self.theta, self.window, self.ring, d, dd, force, self.iterations, self.scale2)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        _gd_run(self.theta, self.window, self.ring, d, dd, force, self.iterations, self.scale2,
                theta_hist, predicted, status)

    def predict(self, d, dd):
        """Force (N) predicted by the current [K, B, n] (the raw Hunt-Crossley law)."""
        return _hc(self.theta, float(d), float(dd))


@njit(cache=True, nogil=True)
def _lm_normal(theta, ln_d, dd, h, count, A, g):
    """Cost ``sum r^2`` of ``r = F - h`` over the window, with ``A = J^T J`` and ``g = J^T r``."""
    for i in range(3):
        g[i] = 0.0
        for j in range(3):
            A[i, j] = 0.0
    cost = 0.0
    K, B, n = theta[0], theta[1], theta[2]
    for k in range(count):
        dn = math.exp(n * ln_d[k])
        F = dn * (K + B * dd[k])
        r = F - h[k]
        j0, j1, j2 = dn, dn * dd[k], F * ln_d[k]
        cost += r * r
        g[0] += j0 * r
        g[1] += j1 * r
        g[2] += j2 * r
        A[0, 0] += j0 * j0
        A[0, 1] += j0 * j1
        A[0, 2] += j0 * j2
        A[1, 1] += j1 * j1
        A[1, 2] += j1 * j2
        A[2, 2] += j2 * j2
    A[1, 0] = A[0, 1]
    A[2, 0] = A[0, 2]
    A[2, 1] = A[1, 2]
    return cost


@njit(cache=True, nogil=True)
def _raise_damping(mu, nu, A, tau):
    if mu == 0.0:
        return tau * max(A[0, 0], A[1, 1], A[2, 2]), 2.0
    return mu * nu, nu * 2.0


@njit(cache=True, nogil=True)
def lm_solve(theta, ln_d, dd, h, count, max_iter, xtol, gtol, tau, ftol):
    """Levenberg-Marquardt (Marquardt's diagonal scaling, Nielsen's damping update) in place.

    The damping starts at zero (the Gauss-Newton step, right for a warm start) and is raised to
    ``tau max diag(J^T J)`` at the first step that fails to reduce the cost. An undamped step whose
    predicted reduction is below ``ftol`` times the cost is taken and ends the solve.

    Minimises ``sum_k (d_k^n (K + B dd_k) - h_k)^2`` over the first ``count`` samples, from
    ``theta``. Stops when the step is below ``xtol (|theta| + xtol)``, ``|g|_inf < gtol`` or the
    predicted reduction below ``ftol`` (relative).
    Returns the number of iterations; ``theta`` is left unchanged if no step reduced the cost.
    """
    A = np.empty((3, 3))
    A_trial = np.empty((3, 3))
    g_trial = np.empty(3)
    M = np.empty((3, 3))
    L = np.empty((3, 3))
    g = np.empty(3)
    rhs = np.empty(3)
    step = np.empty(3)
    trial = np.empty(3)
    mu = 0.0  # warm-started: try the Gauss-Newton step first (Moré's LM allows a zero parameter)
    nu = 2.0
    cost = _lm_normal(theta, ln_d, dd, h, count, A, g)
    it = 0
    while it < max_iter:
        it += 1
        gmax = max(abs(g[0]), abs(g[1]), abs(g[2]))
        if not gmax > gtol:
            break
        for i in range(3):
            for j in range(3):
                M[i, j] = A[i, j]
            M[i, i] += mu * max(A[i, i], 1e-300)
            rhs[i] = -g[i]
        if not cholesky(M, L):
            mu, nu = _raise_damping(mu, nu, A, tau)
            continue
        cholesky_solve(L, rhs, step)
        small = True
        for i in range(3):
            trial[i] = theta[i] + step[i]
            if abs(step[i]) > xtol * (abs(theta[i]) + xtol):
                small = False
        # reduction the linear model predicts (cost = sum r^2, so no 1/2)
        predicted_red = 0.0
        for i in range(3):
            predicted_red += step[i] * (mu * max(A[i, i], 1e-300) * step[i] - g[i])
        if mu == 0.0 and 0.0 <= predicted_red <= ftol * cost:
            # a Gauss-Newton step that promises no relative reduction above ftol: converged; take
            # it without paying for another pass over the window
            for i in range(3):
                theta[i] = trial[i]
            break
        # the normal equations at the trial come in the same pass as its cost, ready if accepted
        new_cost = _lm_normal(trial, ln_d, dd, h, count, A_trial, g_trial)
        if new_cost < cost and predicted_red > 0.0:
            rho = (cost - new_cost) / predicted_red
            cost = new_cost
            for i in range(3):
                theta[i] = trial[i]
                g[i] = g_trial[i]
                for j in range(3):
                    A[i, j] = A_trial[i, j]
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
        else:
            mu, nu = _raise_damping(mu, nu, A, tau)
        if small or not math.isfinite(mu) or mu > 1e300:
            break  # the step is below round-off of theta: converged (accepted or not)
    return it


@njit(cache=True, nogil=True)
def _lm_step(theta, window, ring, d, dd, h, min_samples, max_iter, xtol, gtol):
    """Append one sample to the tapped delay line and re-solve from the previous estimate."""
    status = screen(d, dd, h)
    if status != USED:
        return status, skipped_prediction(status)
    predicted = _hc(theta, d, dd)
    _push(window, ring, d, dd, h)
    if ring[1] < min_samples:
        return USED, predicted
    # the window is used as a set: order does not change the least-squares cost
    saved0, saved1, saved2 = theta[0], theta[1], theta[2]
    lm_solve(theta, window[0], window[1], window[2], ring[1], max_iter, xtol, gtol, LM_TAU, LM_FTOL)
    if not project_hc(theta):
        theta[0], theta[1], theta[2] = saved0, saved1, saved2
        return REJECTED, predicted
    return USED, predicted


@njit(cache=True, nogil=True)
def _lm_run(theta, window, ring, d, dd, h, min_samples, max_iter, xtol, gtol, theta_hist, predicted,
            status):
    for k in range(d.shape[0]):
        status[k], predicted[k] = _lm_step(theta, window, ring, d[k], dd[k], h[k], min_samples,
                                           max_iter, xtol, gtol)
        theta_hist[k, :] = theta


class MiniBatchLM(Estimator):
    """Mini-batch Levenberg-Marquardt over a tapped delay line (paper III, SPEC.md 3).

    Each in-contact sample enters a window of the last ``window`` samples; the nonlinear least
    squares problem ``min sum (K d^n + B d^n dd - h)^2`` over that window is then solved by
    :func:`lm_solve`, warm-started from the previous estimate (the paper used MATLAB's lsqnonlin).

    Parameters
    ----------
    theta0 : sequence of 3 floats
        Initial [K, B, n].
    window : int
        Tapped-delay-line length (paper: 500).
    min_samples : int
        Samples needed before the first solve (at least 3).
    max_iter : int
        LM iterations per solve.
    xtol, gtol : float
        Stopping tolerances (relative step, gradient).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "lm"
    parameter_names = ("K", "B", "n")

    def __init__(self, *, theta0=(100.0, 100.0, 1.0), window=500, min_samples=10, max_iter=50,
                 xtol=1e-10, gtol=1e-14, strict=False):
        self.theta0 = _theta0(theta0)
        self.window_size = positive_int("window", window)
        self.min_samples = max(3, positive_int("min_samples", min_samples))
        self.max_iter = positive_int("max_iter", max_iter)
        self.xtol = positive("xtol", xtol)
        self.gtol = nonnegative("gtol", gtol)
        super().__init__(strict=strict)

    def _init_state(self):
        self.theta = self.theta0.copy()
        self.window = np.zeros((3, self.window_size))  # rows: ln d, dd, force
        self.ring = np.zeros(2, dtype=np.int64)  # head, count

    def _args(self):
        return self.min_samples, self.max_iter, self.xtol, self.gtol

    def _step(self, d, dd, force):
        return _lm_step(self.theta, self.window, self.ring, d, dd, force, *self._args())

    def _run(self, d, dd, force, theta_hist, predicted, status):
        _lm_run(self.theta, self.window, self.ring, d, dd, force, *self._args(), theta_hist, predicted,
                status)

    def predict(self, d, dd):
        """Force (N) predicted by the current [K, B, n] (the raw Hunt-Crossley law)."""
        return _hc(self.theta, float(d), float(dd))
