"""Joint state and parameter estimation by EKF and UKF (paper section III, SPEC.md 3).

Augmented state ``x = [d, dd, K, B, n]``; transition ``d_k = d_{k-1} + dd_{k-1} dt``, the rest
constant, plus process noise ``q``; measurement ``z = [F, d]`` with ``F = d^n (K + B dd)``, plus noise
``r``. (The paper writes the observation with the previous state; predicting first and measuring the
predicted state is the same filter with the usual indexing.)

Beyond the paper (which found no convergence with K, B, n all unknown), two options:

``log_params``
    the state holds ``ln K`` and ``ln B`` instead of K and B, so the three parameters have similar
    magnitudes and the stiffness and damping stay positive;
``use_rate``
    the measured rate ``dd`` is a third measurement (the paper measures only F and d).

The covariances are given per entry in the units of the state, so scaling them to the parameters'
magnitudes is the caller's choice; the defaults are documented in ``docs/estimators.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from huntcrossley._validate import finite_array, positive
from huntcrossley.estimators._base import (
    D_MAX,
    RATE_MAX,
    REJECTED,
    USED,
    Estimator,
    plausible_hc,
    screen,
    skipped_prediction,
)
from huntcrossley.estimators._linalg import cholesky, cholesky_solve

__all__ = ["EKF", "UKF"]


@njit(cache=True, nogil=True)
def _params(x, log_params):
    if log_params:
        return math.exp(x[2]), math.exp(x[3]), x[4]
    return x[2], x[3], x[4]


@njit(cache=True, nogil=True)
def _measure(x, log_params, m, out):
    """``h(x) = [F(x), d, (dd)]`` into ``out[:m]``."""
    K, B, n = _params(x, log_params)
    d = x[0]
    out[0] = d**n * (K + B * x[1]) if d > 0.0 else 0.0
    out[1] = d
    if m == 3:
        out[2] = x[1]


@njit(cache=True, nogil=True)
def _jacobian(x, log_params, m, H):
    """``dh/dx`` (m x 5)."""
    K, B, n = _params(x, log_params)
    d, dd = x[0], x[1]
    H[:, :] = 0.0
    if d > 0.0:
        dn = d**n
        F = dn * (K + B * dd)
        H[0, 0] = n * F / d
        H[0, 1] = B * dn
        H[0, 2] = dn * (K if log_params else 1.0)  # dF/d(ln K) = K d^n
        H[0, 3] = dn * dd * (B if log_params else 1.0)
        H[0, 4] = F * math.log(d)
    H[1, 0] = 1.0
    if m == 3:
        H[2, 1] = 1.0


@njit(cache=True, nogil=True)
def _prediction(x, log_params, d, dd):
    K, B, n = _params(x, log_params)
    return d**n * (K + B * dd)


@njit(cache=True, nogil=True)
def _commit(x, P, x_new, P_new, log_params):
    if not (np.all(np.isfinite(x_new)) and np.all(np.isfinite(P_new))):
        return REJECTED
    if log_params and (abs(x_new[2]) > 30.0 or abs(x_new[3]) > 30.0):
        return REJECTED  # keep e^(ln K), e^(ln B) within the plausibility box
    K, B, n = _params(x_new, log_params)
    if not plausible_hc(K, B, n) or not abs(x_new[0]) <= D_MAX or not abs(x_new[1]) <= RATE_MAX:
        return REJECTED
    x[:] = x_new
    P[:, :] = 0.5 * (P_new + P_new.T)
    return USED


@njit(cache=True, nogil=True)
def _gain(S, C):
    """Kalman gain ``C S^-1`` by Cholesky; ``(False, _)`` if S is not positive definite."""
    m = S.shape[0]
    L = np.empty((m, m))
    Kg = np.empty(C.shape)
    if not cholesky(S, L):
        return False, Kg
    col = np.empty(m)
    for i in range(C.shape[0]):
        cholesky_solve(L, C[i], col)
        Kg[i] = col
    return True, Kg


@njit(cache=True, nogil=True)
def _begin(x, started, d, dd, force, log_params):
    """Screen a sample and predict its force; the first good one sets the state's d, dd.

    Returns ``(status, predicted, proceed)``; the filter step runs only when ``proceed``.
    """
    status = screen(d, dd, force)
    if status != USED:
        return status, skipped_prediction(status), False
    predicted = _prediction(x, log_params, d, dd)
    if not started[0]:
        x[0] = d
        x[1] = dd
        started[0] = True
        return USED, predicted, False
    return USED, predicted, True


@njit(cache=True, nogil=True)
def _ekf_step(x, P, started, d, dd, force, dt, q, r, log_params, m):
    status, predicted, proceed = _begin(x, started, d, dd, force, log_params)
    if not proceed:
        return status, predicted
    # predict: F = [[1, dt], [0, 1]] on (d, dd), identity on the parameters
    Fm = np.eye(5)
    Fm[0, 1] = dt
    xp = x.copy()
    xp[0] += dt * x[1]
    Pp = Fm @ P @ Fm.T + np.diag(q)
    # update with z = [F, d, (dd)]
    z = np.empty(m)
    z[0] = force
    z[1] = d
    if m == 3:
        z[2] = dd
    hx = np.empty(m)
    _measure(xp, log_params, m, hx)
    H = np.empty((m, 5))
    _jacobian(xp, log_params, m, H)
    S = H @ Pp @ H.T + np.diag(r[:m])
    if not np.all(np.isfinite(S)):
        return REJECTED, predicted
    PHt = Pp @ H.T
    ok, Kg = _gain(S, PHt)
    if not ok:
        return REJECTED, predicted
    x_new = xp + Kg @ (z - hx)
    IKH = np.eye(5) - Kg @ H
    P_new = IKH @ Pp @ IKH.T + Kg @ np.diag(r[:m]) @ Kg.T  # Joseph form
    return _commit(x, P, x_new, P_new, log_params), predicted


@njit(cache=True, nogil=True)
def _ekf_run(x, P, started, d, dd, force, dt, q, r, log_params, m, theta_hist, predicted, status):
    for k in range(d.shape[0]):
        status[k], predicted[k] = _ekf_step(x, P, started, d[k], dd[k], force[k], dt, q, r,
                                            log_params, m)
        theta_hist[k, 0], theta_hist[k, 1], theta_hist[k, 2] = _params(x, log_params)


@njit(cache=True, nogil=True)
def _ukf_step(x, P, started, d, dd, force, dt, q, r, log_params, m, wm, wc, spread):
    status, predicted, proceed = _begin(x, started, d, dd, force, log_params)
    if not proceed:
        return status, predicted
    nx = 5
    L = np.empty((nx, nx))
    if not cholesky(spread * P, L):
        return REJECTED, predicted
    # Merwe sigma points, propagated through the transition
    sig = np.empty((2 * nx + 1, nx))
    sig[0] = x
    for i in range(nx):
        sig[1 + i] = x + L[:, i]
        sig[1 + nx + i] = x - L[:, i]
    for s in range(2 * nx + 1):
        sig[s, 0] += dt * sig[s, 1]
    xp = wm @ sig
    Pp = np.diag(q).copy()
    for s in range(2 * nx + 1):
        dx = sig[s] - xp
        Pp += wc[s] * np.outer(dx, dx)
    # the propagated points through the measurement
    Z = np.empty((2 * nx + 1, m))
    for s in range(2 * nx + 1):
        _measure(sig[s], log_params, m, Z[s])
    zp = wm @ Z
    S = np.diag(r[:m]).copy()
    Pxz = np.zeros((nx, m))
    for s in range(2 * nx + 1):
        dz = Z[s] - zp
        S += wc[s] * np.outer(dz, dz)
        Pxz += wc[s] * np.outer(sig[s] - xp, dz)
    z = np.empty(m)
    z[0] = force
    z[1] = d
    if m == 3:
        z[2] = dd
    if not (np.all(np.isfinite(S)) and np.all(np.isfinite(Pxz))):
        return REJECTED, predicted
    ok, Kg = _gain(S, Pxz)
    if not ok:
        return REJECTED, predicted
    x_new = xp + Kg @ (z - zp)
    P_new = Pp - Kg @ S @ Kg.T
    return _commit(x, P, x_new, P_new, log_params), predicted


@njit(cache=True, nogil=True)
def _ukf_run(x, P, started, d, dd, force, dt, q, r, log_params, m, wm, wc, spread, theta_hist,
             predicted, status):
    for k in range(d.shape[0]):
        status[k], predicted[k] = _ukf_step(x, P, started, d[k], dd[k], force[k], dt, q, r,
                                            log_params, m, wm, wc, spread)
        theta_hist[k, 0], theta_hist[k, 1], theta_hist[k, 2] = _params(x, log_params)


def _diag(name, values, size):
    v = finite_array(name, values)
    if v.shape != (size,) or np.any(v < 0):
        raise ValueError(f"{name} must be {size} non-negative numbers")
    return v.copy()


class _JointKalman(Estimator):
    parameter_names = ("K", "B", "n")

    def __init__(self, *, theta0, dt, p0, q, r, log_params, use_rate, strict):
        self.theta0 = _diag("theta0", theta0, 3)
        self.dt = positive("dt", dt)
        self.log_params = bool(log_params)
        self.use_rate = bool(use_rate)
        self.p0 = _diag("p0", p0, 5)
        self.q = _diag("q", q, 5)
        self.r = _diag("r", r, 3)
        if np.any(self.r[: self._m] <= 0):
            raise ValueError("r must be positive for every measurement used")
        if self.log_params and np.any(self.theta0[:2] <= 0):
            raise ValueError("theta0 K and B must be positive with log_params")
        super().__init__(strict=strict)

    @property
    def _m(self):
        return 3 if self.use_rate else 2

    def _init_state(self):
        K, B, n = self.theta0
        self.x = np.array([0.0, 0.0, math.log(K) if self.log_params else K,
                           math.log(B) if self.log_params else B, n])
        self.P = np.diag(self.p0)
        self.started = np.zeros(1, dtype=np.bool_)

    @property
    def theta(self):
        """Current [K, B, n]."""
        return np.array(_params(self.x, self.log_params))

    def predict(self, d, dd):
        """Force (N) predicted by the current [K, B, n] at (d, dd)."""
        d = float(d)
        return float(_prediction(self.x, self.log_params, d, float(dd))) if d > 0 else 0.0


class EKF(_JointKalman):
    """Extended Kalman filter on ``x = [d, dd, K, B, n]`` (paper III, SPEC.md 3; module docstring).

    Parameters
    ----------
    theta0 : sequence of 3 floats
        Initial [K, B, n].
    dt : float
        Sample period (s).
    p0, q : sequence of 5 floats
        Initial covariance and process noise variances, diagonal, in the state's units
        (``ln K``, ``ln B`` with ``log_params``).
    r : sequence of 3 floats
        Measurement variances of force (N^2), depth (m^2) and rate ((m/s)^2).
    log_params, use_rate : bool
        Formulation options (module docstring). ``False, False`` is the paper's formulation.
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "ekf"

    def __init__(self, *, theta0=(100.0, 100.0, 1.0), dt=1e-3, p0=(1e-6, 1e-2, 4.0, 4.0, 0.25),
                 q=(1e-12, 1e-6, 1e-9, 1e-8, 1e-12), r=(1e-4, 1e-10, 1e-6), log_params=True,
                 use_rate=True, strict=False):
        super().__init__(theta0=theta0, dt=dt, p0=p0, q=q, r=r, log_params=log_params,
                         use_rate=use_rate, strict=strict)

    def _step(self, d, dd, force):
        return _ekf_step(self.x, self.P, self.started, d, dd, force, self.dt, self.q, self.r,
                         self.log_params, self._m)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        _ekf_run(self.x, self.P, self.started, d, dd, force, self.dt, self.q, self.r, self.log_params,
                 self._m, theta_hist, predicted, status)


class UKF(_JointKalman):
    """Unscented Kalman filter on ``x = [d, dd, K, B, n]`` with Merwe's scaled sigma points.

    Same model and options as :class:`EKF`; ``alpha``, ``beta``, ``kappa`` set the sigma points
    (``lambda = alpha^2 (5 + kappa) - 5``), as in filterpy's ``MerweScaledSigmaPoints``.
    """

    name = "ukf"

    def __init__(self, *, theta0=(100.0, 100.0, 1.0), dt=1e-3, p0=(1e-6, 1e-2, 4.0, 4.0, 0.25),
                 q=(1e-12, 1e-6, 1e-9, 1e-8, 1e-12), r=(1e-4, 1e-10, 1e-6), log_params=True,
                 use_rate=True, alpha=0.5, beta=2.0, kappa=0.0, strict=False):
        nx = 5
        self.alpha = positive("alpha", alpha)
        lam = self.alpha**2 * (nx + kappa) - nx
        self.spread = nx + lam
        if self.spread <= 0:
            raise ValueError("alpha and kappa give a non-positive sigma-point spread")
        self.wm = np.full(2 * nx + 1, 0.5 / self.spread)
        self.wc = self.wm.copy()
        self.wm[0] = lam / self.spread
        self.wc[0] = lam / self.spread + (1 - self.alpha**2 + beta)
        super().__init__(theta0=theta0, dt=dt, p0=p0, q=q, r=r, log_params=log_params,
                         use_rate=use_rate, strict=strict)

    def _step(self, d, dd, force):
        return _ukf_step(self.x, self.P, self.started, d, dd, force, self.dt, self.q, self.r,
                         self.log_params, self._m, self.wm, self.wc, self.spread)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        _ukf_run(self.x, self.P, self.started, d, dd, force, self.dt, self.q, self.r, self.log_params,
                 self._m, self.wm, self.wc, self.spread, theta_hist, predicted, status)
