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

from huntcrossley._compile import loop
from huntcrossley._validate import finite_array, positive
from huntcrossley.estimators._base import (
    D_MAX,
    N_MAX,
    N_MIN,
    PARAM_MAX,
    RATE_MAX,
    REJECTED,
    USED,
    Estimator,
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
def _prediction(x, log_params, d, dd):
    K, B, n = _params(x, log_params)
    return d**n * (K + B * dd)


NX = 5  # state size
NS = 2 * NX + 1  # sigma points
# the state packed in one buffer (one array keeps a compiled call from Python cheap):
# x (5) | P (5 x 5) | q (5) | r (3) | wm (11) | wc (11) | settings: dt, log_params, m, spread, started
O_X, O_P, O_Q, O_R, O_WM, O_WC, O_CFG = 0, 5, 30, 35, 38, 49, 60
BUFFER_SIZE = 65


@njit(cache=True, nogil=True)
def state_views(buf):
    """x, P, q, r, wm, wc and the settings vector, as views of ``buf``."""
    return (buf[O_X:O_P], buf[O_P:O_Q].reshape((NX, NX)), buf[O_Q:O_R], buf[O_R:O_WM],
            buf[O_WM:O_WC], buf[O_WC:O_CFG], buf[O_CFG:BUFFER_SIZE])


@njit(cache=True, nogil=True)
def _commit(x, P, x_new, P_new, log_params):
    """Accept the update unless it is non-finite or leaves the plausibility box."""
    for i in range(NX):
        if not math.isfinite(x_new[i]):
            return REJECTED
        for j in range(NX):
            if not math.isfinite(P_new[i, j]):
                return REJECTED
    if not (abs(x_new[0]) <= D_MAX and abs(x_new[1]) <= RATE_MAX):
        return REJECTED
    # a step out of the plausibility box is refused (projecting onto the box instead lets the
    # covariance update carry on from a clipped state, which derails the filter)
    bound = 30.0 if log_params else PARAM_MAX  # e^30 = 1e13: e^(ln K) stays inside the box
    if not (abs(x_new[2]) <= bound and abs(x_new[3]) <= bound and N_MIN <= x_new[4] <= N_MAX):
        return REJECTED
    for i in range(NX):
        x[i] = x_new[i]
        for j in range(NX):
            P[i, j] = 0.5 * (P_new[i, j] + P_new[j, i])
    return USED


@njit(cache=True, nogil=True)
def _update(xp, Pp, zp, S, C, z, m, x, P, log_params):
    """Shared measurement update: gain ``C S^-1``, ``x = xp + K (z - zp)``, ``P = Pp - K S K^T``."""
    L = np.empty((m, m))
    if not cholesky(S, L):
        return REJECTED
    Kg = np.empty((NX, m))
    col = np.empty(m)
    for i in range(NX):
        cholesky_solve(L, C[i], col)
        for a in range(m):
            Kg[i, a] = col[a]
    x_new = np.empty(NX)
    P_new = np.empty((NX, NX))
    for i in range(NX):
        acc = xp[i]
        for a in range(m):
            acc += Kg[i, a] * (z[a] - zp[a])
        x_new[i] = acc
        for j in range(NX):
            # K S K^T = K C^T (since K = C S^-1 and S is symmetric)
            acc = Pp[i, j]
            for a in range(m):
                acc -= Kg[i, a] * C[j, a]
            P_new[i, j] = acc
    return _commit(x, P, x_new, P_new, log_params)


@njit(cache=True, nogil=True)
def _begin(x, cfg, d, dd, force, log_params):
    """Screen a sample and predict its force; the first good one sets the state's d, dd.

    Returns ``(status, predicted, proceed)``; the filter step runs only when ``proceed``.
    """
    status = screen(d, dd, force)
    if status != USED:
        return status, skipped_prediction(status), False
    predicted = _prediction(x, log_params, d, dd)
    if cfg[4] == 0.0:
        x[0] = d
        x[1] = dd
        cfg[4] = 1.0
        return USED, predicted, False
    return USED, predicted, True


@njit(cache=True, nogil=True)
def _measurement(d, dd, force, m):
    z = np.empty(m)
    z[0] = force
    z[1] = d
    if m == 3:
        z[2] = dd
    return z


@njit(cache=True, nogil=True)
def _sigma_points(mean, cov, spread, A, L, sig):
    """Merwe's points ``mean``, ``mean +- columns of chol(spread cov)`` into ``sig``; False if
    ``cov`` is not positive definite. ``A`` and ``L`` are scratch."""
    for i in range(NX):
        for j in range(NX):
            A[i, j] = spread * cov[i, j]
    if not cholesky(A, L):
        return False
    for j in range(NX):
        sig[0, j] = mean[j]
        for i in range(NX):
            sig[1 + i, j] = mean[j] + L[j, i]
            sig[1 + NX + i, j] = mean[j] - L[j, i]
    return True


@njit(cache=True, nogil=True)
def _ukf_update(x, P, q, r, wm, wc, cfg, d, dd, force):
    dt, log_params, m, spread = cfg[0], cfg[1] != 0.0, int(cfg[2]), cfg[3]
    status, predicted, proceed = _begin(x, cfg, d, dd, force, log_params)
    if not proceed:
        return status, predicted
    # Merwe sigma points of (x, P), propagated through the transition
    A = np.empty((NX, NX))
    L = np.empty((NX, NX))
    sig = np.empty((NS, NX))
    if not _sigma_points(x, P, spread, A, L, sig):
        return REJECTED, predicted
    xp = np.zeros(NX)
    for s in range(NS):
        sig[s, 0] += dt * sig[s, 1]
        for j in range(NX):
            xp[j] += wm[s] * sig[s, j]
    Pp = np.zeros((NX, NX))
    for i in range(NX):
        Pp[i, i] = q[i]
    dx = np.empty(NX)
    for s in range(NS):
        for j in range(NX):
            dx[j] = sig[s, j] - xp[j]
        for i in range(NX):
            for j in range(NX):
                Pp[i, j] += wc[s] * dx[i] * dx[j]
    # sigma points redrawn from the prior (xp, Pp), so the process noise reaches the update
    if not _sigma_points(xp, Pp, spread, A, L, sig):
        return REJECTED, predicted
    # and through the measurement
    Z = np.empty((NS, m))
    zp = np.zeros(m)
    for s in range(NS):
        _measure(sig[s], log_params, m, Z[s])
        for a in range(m):
            zp[a] += wm[s] * Z[s, a]
    S = np.zeros((m, m))
    for a in range(m):
        S[a, a] = r[a]
    C = np.zeros((NX, m))  # cross covariance Pxz
    dz = np.empty(m)
    for s in range(NS):
        for a in range(m):
            dz[a] = Z[s, a] - zp[a]
        for a in range(m):
            for b in range(m):
                S[a, b] += wc[s] * dz[a] * dz[b]
        for i in range(NX):
            for a in range(m):
                C[i, a] += wc[s] * (sig[s, i] - xp[i]) * dz[a]
    z = _measurement(d, dd, force, m)
    return _update(xp, Pp, zp, S, C, z, m, x, P, log_params), predicted


# The EKF's state in one 2-D buffer of five columns, every matrix a block of rows, so the kernel
# indexes it directly: no array views or allocations per step, which would cost more than the
# filter's arithmetic. Rows:
E_X, E_P, E_Q, E_R, E_CFG = 0, 1, 6, 7, 8  # x | P (5) | q | r (3 used) | dt, log_params, m, started
E_XP, E_PP, E_H, E_C, E_S, E_L, E_K, E_PN, E_XN = 9, 10, 15, 18, 23, 26, 29, 34, 39  # scratch
EKF_ROWS = 40


@loop
def _ekf_kernel(b, d, dd, force):
    """One EKF step on the 2-D buffer ``b`` (layout above); the same filter as the UKF's model:
    predict with ``F = I + dt e_0 e_1^T``, then the linearised measurement update
    ``K = Pp H^T S^-1``, ``x = xp + K (z - h(xp))``, ``P = Pp - K S K^T``."""
    status = screen(d, dd, force)
    if status != USED:
        return status, skipped_prediction(status)
    dt = b[E_CFG, 0]
    log_params = b[E_CFG, 1] != 0.0
    m = int(b[E_CFG, 2])
    if log_params:
        K, B = math.exp(b[E_X, 2]), math.exp(b[E_X, 3])
    else:
        K, B = b[E_X, 2], b[E_X, 3]
    predicted = d ** b[E_X, 4] * (K + B * dd)
    if b[E_CFG, 3] == 0.0:  # the first good sample sets d, dd
        b[E_X, 0] = d
        b[E_X, 1] = dd
        b[E_CFG, 3] = 1.0
        return USED, predicted
    # predict: xp = F x, Pp = F P F^T + Q (row 0 += dt row 1, then column 0 likewise)
    for j in range(NX):
        b[E_XP, j] = b[E_X, j]
        for i in range(NX):
            b[E_PP + i, j] = b[E_P + i, j]
    b[E_XP, 0] += dt * b[E_X, 1]
    for j in range(NX):
        b[E_PP, j] += dt * b[E_P + 1, j]
    for i in range(NX):
        b[E_PP + i, 0] += dt * b[E_PP + i, 1]
        b[E_PP + i, i] += b[E_Q, i]
    # h(xp) and its Jacobian H (m x 5)
    xd, xv, n = b[E_XP, 0], b[E_XP, 1], b[E_XP, 4]
    if log_params:
        K, B = math.exp(b[E_XP, 2]), math.exp(b[E_XP, 3])
    else:
        K, B = b[E_XP, 2], b[E_XP, 3]
    for a in range(m):
        for j in range(NX):
            b[E_H + a, j] = 0.0
    f_model = 0.0
    if xd > 0.0:
        dn = xd**n
        f_model = dn * (K + B * xv)
        b[E_H, 0] = n * f_model / xd
        b[E_H, 1] = B * dn
        b[E_H, 2] = dn * (K if log_params else 1.0)  # dF/d(ln K) = K d^n
        b[E_H, 3] = dn * xv * (B if log_params else 1.0)
        b[E_H, 4] = f_model * math.log(xd)
    b[E_H + 1, 0] = 1.0
    if m == 3:
        b[E_H + 2, 1] = 1.0
    innovation0 = force - f_model
    innovation1 = d - xd
    innovation2 = dd - xv
    # C = Pp H^T (5 x m), S = H C + R (m x m)
    for i in range(NX):
        for a in range(m):
            acc = 0.0
            for k in range(NX):
                acc += b[E_PP + i, k] * b[E_H + a, k]
            b[E_C + i, a] = acc
    for a in range(m):
        for c in range(m):
            acc = b[E_R, a] if a == c else 0.0
            for k in range(NX):
                acc += b[E_H + a, k] * b[E_C + k, c]
            b[E_S + a, c] = acc
    # Cholesky S = L L^T (m <= 3)
    for a in range(m):
        for c in range(a + 1):
            acc = b[E_S + a, c]
            for k in range(c):
                acc -= b[E_L + a, k] * b[E_L + c, k]
            if a == c:
                if not acc > 0.0:
                    return REJECTED, predicted
                b[E_L + a, a] = math.sqrt(acc)
            else:
                b[E_L + a, c] = acc / b[E_L + c, c]
    # gain rows: S k_i = C_i (S symmetric), by forward then back substitution
    for i in range(NX):
        for a in range(m):
            acc = b[E_C + i, a]
            for k in range(a):
                acc -= b[E_L + a, k] * b[E_K + i, k]
            b[E_K + i, a] = acc / b[E_L + a, a]
        for a in range(m - 1, -1, -1):
            acc = b[E_K + i, a]
            for k in range(a + 1, m):
                acc -= b[E_L + k, a] * b[E_K + i, k]
            b[E_K + i, a] = acc / b[E_L + a, a]
    # x_new = xp + K (z - h), P_new = Pp - K C^T (= Pp - K S K^T)
    total = 0.0
    for i in range(NX):
        v = b[E_XP, i] + b[E_K + i, 0] * innovation0 + b[E_K + i, 1] * innovation1
        if m == 3:
            v += b[E_K + i, 2] * innovation2
        b[E_XN, i] = v
        total += v
        for j in range(NX):
            acc = b[E_PP + i, j]
            for a in range(m):
                acc -= b[E_K + i, a] * b[E_C + j, a]
            b[E_PN + i, j] = acc
            total += acc
    if not math.isfinite(total):
        return REJECTED, predicted
    if not (abs(b[E_XN, 0]) <= D_MAX and abs(b[E_XN, 1]) <= RATE_MAX):
        return REJECTED, predicted
    bound = 30.0 if log_params else PARAM_MAX  # e^30 = 1e13: e^(ln K) stays inside the box
    if not (abs(b[E_XN, 2]) <= bound and abs(b[E_XN, 3]) <= bound and N_MIN <= b[E_XN, 4] <= N_MAX):
        return REJECTED, predicted
    for i in range(NX):
        b[E_X, i] = b[E_XN, i]
        for j in range(NX):
            b[E_P + i, j] = 0.5 * (b[E_PN + i, j] + b[E_PN + j, i])
    return USED, predicted


@loop
def _ekf_run(b, d, dd, force, theta_hist, predicted, status):
    for k in range(d.shape[0]):
        status[k], predicted[k] = _ekf_kernel(b, d[k], dd[k], force[k])
        log_params = b[E_CFG, 1] != 0.0
        theta_hist[k, 0] = math.exp(b[E_X, 2]) if log_params else b[E_X, 2]
        theta_hist[k, 1] = math.exp(b[E_X, 3]) if log_params else b[E_X, 3]
        theta_hist[k, 2] = b[E_X, 4]


@njit(cache=True, nogil=True)
def _ukf_step(buf, d, dd, force):
    """One UKF sample, from Python: the state arrives as one buffer (see :func:`state_views`)."""
    x, P, q, r, wm, wc, cfg = state_views(buf)
    return _ukf_update(x, P, q, r, wm, wc, cfg, d, dd, force)


@njit(cache=True, nogil=True)
def _ukf_run(buf, d, dd, force, theta_hist, predicted, status):
    x, P, q, r, wm, wc, cfg = state_views(buf)
    log_params = cfg[1] != 0.0
    for k in range(d.shape[0]):
        status[k], predicted[k] = _ukf_update(x, P, q, r, wm, wc, cfg, d[k], dd[k], force[k])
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

    def _x0(self):
        """Initial state: d, dd set by the first sample; the parameters from theta0."""
        K, B, n = self.theta0
        return [0.0, 0.0, math.log(K) if self.log_params else K, math.log(B) if self.log_params else B,
                n]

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

    def _init_state(self):
        self._buf = np.zeros((EKF_ROWS, NX))
        self.x = self._buf[E_X]
        self.P = self._buf[E_P:E_P + NX]
        self.x[:] = self._x0()
        self.P[:, :] = np.diag(self.p0)
        self._buf[E_Q] = self.q
        self._buf[E_R, :3] = self.r
        self._buf[E_CFG, :4] = [self.dt, float(self.log_params), self._m, 0.0]  # last: started

    def _step(self, d, dd, force):
        return _ekf_kernel(self._buf, d, dd, force)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        _ekf_run(self._buf, d, dd, force, theta_hist, predicted, status)

    def __init__(self, *, theta0=(100.0, 100.0, 1.0), dt=1e-3, p0=(1e-6, 1e-2, 4.0, 4.0, 0.25),
                 q=(1e-12, 1e-6, 1e-9, 1e-8, 1e-12), r=(1e-4, 1e-10, 1e-6), log_params=True,
                 use_rate=True, strict=False):
        super().__init__(theta0=theta0, dt=dt, p0=p0, q=q, r=r, log_params=log_params,
                         use_rate=use_rate, strict=strict)


class UKF(_JointKalman):
    """Unscented Kalman filter on ``x = [d, dd, K, B, n]`` with Merwe's scaled sigma points.

    The sigma points for the measurement update are redrawn from the predicted mean and covariance
    (process noise included), as filterpy does.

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

    def _init_state(self):
        self._buf = np.zeros(BUFFER_SIZE)
        self.x, self.P, q, r, wm, wc, cfg = state_views(self._buf)
        self.x[:] = self._x0()
        self.P[:, :] = np.diag(self.p0)
        q[:] = self.q
        r[:] = self.r
        wm[:], wc[:] = self.wm, self.wc
        cfg[:] = [self.dt, float(self.log_params), self._m, self.spread, 0.0]  # last: started

    def _step(self, d, dd, force):
        return _ukf_step(self._buf, d, dd, force)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        _ukf_run(self._buf, d, dd, force, theta_hist, predicted, status)
