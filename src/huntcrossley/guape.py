"""GuAPE: adaptive backstepping with swapping filters and data accumulation (paper section IV).

Follows SPEC.md section 4, which derives the signs the paper prints wrongly. For the plant
``x1' = x2``, ``x2' = -a1 x1 - a2 x2 + b (u - F_e)``, ``F_e = theta^T phi(x)`` (section II, zero out
of contact), i.e. ``x' = A x + B_u u + G theta`` with ``G = [0; -b phi^T]``:

reference model
    ``xr' = A_r xr + B_r r``; ``y_r = xr1``, ``y_r' = xr2``, ``y_r'' = (A_r xr + B_r r)_2``.
backstepping
    ``z1 = x1 - y_r``, ``alpha1 = -c1 z1 + y_r'``, ``z2 = x2 - alpha1``,
    ``u = (1/b)(-z1 - c2 z2 + a1 x1 + a2 x2 + b theta_hat^T phi - c1 x2 + c1 y_r' + y_r'')``.
swapping filter
    ``xhat' = A x + B_u (u - phi^T theta_hat) - Lambda_x (x - xhat) + K_x^-1 W theta_hat'``,
    ``W' = Lambda_x W + K_x G``, ``eps' = Lambda_x eps``; ``varsigma = K_x (e - eps) = W theta_err``.
data accumulation
    ``Q' = gamma_r (Q_r - Q) W^T R_x W``, ``psi' = gamma_r (Q_r - Q) W^T R_x (varsigma + W theta_hat)``
    (``gamma_r = -Lambda_r``, SPEC.md 4), so that ``psi = Q theta``.
update
    ``mu = W^T Gamma_x varsigma + Q^T Gamma_psi (psi - Q theta_hat) = M theta_err``,
    ``theta_hat' = Gamma_theta (-z2 b phi + mu)``; ``V2' = -c1 z1^2 - c2 z2^2 - theta_err^T M theta_err``.

Integration at the control rate (explicit Euler, 1 kHz by default), with two choices that matter:

- ``theta_hat`` is integrated implicitly in ``M`` (SPEC.md 4: with the paper's gains M reaches about
  1e5, and the explicit step diverges at once): ``(Gamma_theta^-1 + dt M) theta_hat_{k+1} =
  Gamma_theta^-1 theta_hat_k + dt (-z2 b phi + W^T Gamma_x y_W + Q^T Gamma_psi psi)``, where
  ``y_W = varsigma + W theta_hat_k`` is the measured ``W theta``. ``implicit=False`` takes the naive
  explicit step, kept so that a test can show it diverging.
- the swapping filter's ``K_x^-1 W theta_hat'`` term uses ``W_{k+1}``: with it the discrete filter
  keeps ``varsigma = W theta_err`` exactly (to round-off) when the plant is integrated by the same
  Euler step, instead of to O(dt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from huntcrossley._compile import helper
from huntcrossley._validate import InputError, nonnegative, positive
from huntcrossley.chebyshev import ChebyshevBasis, fill_regressor
from huntcrossley.estimators._linalg import cholesky, cholesky_solve, smallest_eigenvalue

__all__ = ["GuAPE", "GuapeGains", "guape_step", "guape_workspace", "reference_model"]


def reference_model(omega=20.0, zeta=1.0):
    """``A_r, B_r`` of a unit-gain second-order reference ``y_r'' = w^2 (r - y_r) - 2 zeta w y_r'``."""
    omega = positive("omega", omega)
    zeta = positive("zeta", zeta)
    A_r = np.array([[0.0, 1.0], [-omega**2, -2 * zeta * omega]])
    B_r = np.array([0.0, omega**2])
    return A_r, B_r


@dataclass(frozen=True)
class GuapeGains:
    """Tuning of GuAPE; defaults are the paper's (section VI) and, where it gives none, ours.

    Diagonal matrices are given by their diagonals (a scalar means that times the identity).

    Attributes
    ----------
    gamma_theta, gamma_x, r_x, gamma_psi, q_r, k_x : float or array
        Paper: Gamma_theta = 10, Gamma_x = R_x = 30 I2, Gamma_psi = 250 I6, Q_r = 20 I6, K_x = 2 I2.
    lambda_r : float or array
        Paper: Lambda_r = -10 I6 (negative definite; the accumulation gain is ``-Lambda_r``).
    lambda_x : float or array
        Paper: Lambda_x = -20 I2 (negative definite).
    forgetting : float
        Forgetting rate sigma (1/s) of the data accumulation, an extension (0 is the paper's):
        ``Q' = gamma_r (Q_r - Q) W^T R_x W - sigma Q`` and likewise ``psi``, which keeps
        ``psi = Q theta``. Without it Q saturates at Q_r within the first second of contact and
        theta_hat freezes on that data.
    c1, c2 : float
        Backstepping gains (not in the paper; chosen 20, 20).
    omega, zeta : float
        Reference model natural frequency (rad/s) and damping ratio (not in the paper; 20, 1).
    """

    gamma_theta: float | tuple = 10.0
    gamma_x: float | tuple = 30.0
    r_x: float | tuple = 30.0
    gamma_psi: float | tuple = 250.0
    q_r: float | tuple = 20.0
    k_x: float | tuple = 2.0
    lambda_r: float | tuple = -10.0
    lambda_x: float | tuple = -20.0
    forgetting: float = 0.0
    c1: float = 20.0
    c2: float = 20.0
    omega: float = 20.0
    zeta: float = 1.0

    def diagonals(self, p):
        """The gains as the kernel takes them: (gamma_theta[p], gamma_x[2], r_x[2], gamma_psi[p],
        q_r[p], gamma_r[p], k_x[2], lambda_x[2], forgetting)."""

        def diag(name, value, size, sign):
            v = np.broadcast_to(np.asarray(value, dtype=float), (size,)).copy()
            if not np.all(np.isfinite(v)) or np.any(sign * v <= 0):
                kind = "positive" if sign > 0 else "negative"
                raise InputError(f"{name} must be {kind} definite, got {value}")
            return v

        return (
            diag("gamma_theta", self.gamma_theta, p, 1),
            diag("gamma_x", self.gamma_x, 2, 1),
            diag("r_x", self.r_x, 2, 1),
            diag("gamma_psi", self.gamma_psi, p, 1),
            diag("q_r", self.q_r, p, 1),
            -diag("lambda_r", self.lambda_r, p, -1),
            diag("k_x", self.k_x, 2, 1),
            diag("lambda_x", self.lambda_x, 2, -1),
            nonnegative("forgetting", self.forgetting),
        )


def guape_workspace(p):
    """Scratch arrays for :func:`guape_step`, allocated once per controller (not per step)."""
    return (np.zeros(p), np.zeros((p, p)), np.zeros(p), np.zeros(p), np.zeros((p, p)),
            np.zeros((p, p)), np.zeros(p), np.zeros((2, p)), np.zeros((p, 2)), np.zeros((p, p)),
            np.zeros(p), np.zeros((p, p)))


@helper
def guape_step(xr, xhat, W, eps, Q, psi, theta, x, r, dt, a1, a2, b, c1, c2, A_r, B_r, x_e, n_delta,
               terms, gains, implicit, monitor, out, ws):
    """One control period of GuAPE (module docstring). Updates the state arrays in place.

    ``x`` is the measured device state; ``r`` the reference command; ``gains`` the tuple of
    :meth:`GuapeGains.diagonals`; ``ws`` a :func:`guape_workspace`. Writes
    ``out = [u, z1, z2, y_r, lambda_min(M) (NaN unless monitor), phi^T theta_hat]``.
    Returns False (state untouched) if the step would produce a non-finite state.
    """
    g_theta, g_x, r_x, g_psi, q_r, g_r, k_x, l_x, sigma = gains
    phi, M, rhs, theta_new, A, L, bvec, W_new, T, Q_new, psi_new, eig_work = ws
    p = theta.shape[0]
    fill_regressor(phi, x[0] - x_e, x[1], n_delta, terms)
    # reference model and backstepping control
    yr, yr_d = xr[0], xr[1]
    yr_dd = A_r[1, 0] * xr[0] + A_r[1, 1] * xr[1] + B_r[1] * r
    z1 = x[0] - yr
    alpha1 = -c1 * z1 + yr_d
    z2 = x[1] - alpha1
    f_hat = 0.0
    wth0 = 0.0
    wth1 = 0.0
    for i in range(p):
        f_hat += phi[i] * theta[i]
        wth0 += W[0, i] * theta[i]
        wth1 += W[1, i] * theta[i]
    u = (-z1 - c2 * z2 + a1 * x[0] + a2 * x[1] + b * f_hat - c1 * x[1] + c1 * yr_d + yr_dd) / b
    # swapping-filter signals: varsigma = K_x (e - eps) = W theta_err
    e0 = x[0] - xhat[0]
    e1 = x[1] - xhat[1]
    yw0 = k_x[0] * (e0 - eps[0]) + wth0  # varsigma + W theta_hat: the measured W theta
    yw1 = k_x[1] * (e1 - eps[1]) + wth1
    # M = W^T Gamma_x W + Q^T Gamma_psi Q (symmetric), and the known part of theta_hat'
    for i in range(p):
        for j in range(i, p):
            s = g_x[0] * W[0, i] * W[0, j] + g_x[1] * W[1, i] * W[1, j]
            for k in range(p):
                s += Q[k, i] * g_psi[k] * Q[k, j]
            M[i, j] = s
            M[j, i] = s
    for i in range(p):
        s = -z2 * b * phi[i] + W[0, i] * g_x[0] * yw0 + W[1, i] * g_x[1] * yw1
        for k in range(p):
            s += Q[k, i] * g_psi[k] * psi[k]
        rhs[i] = s
    if implicit:
        # (Gamma_theta^-1 + dt M) theta_{k+1} = Gamma_theta^-1 theta_k + dt rhs
        for i in range(p):
            for j in range(p):
                A[i, j] = dt * M[i, j]
            A[i, i] += 1.0 / g_theta[i]
            bvec[i] = theta[i] / g_theta[i] + dt * rhs[i]
        if not cholesky(A, L):
            return False
        cholesky_solve(L, bvec, theta_new)
    else:
        # naive explicit Euler: theta_{k+1} = theta_k + dt Gamma_theta (rhs - M theta_k)
        for i in range(p):
            mth = 0.0
            for j in range(p):
                mth += M[i, j] * theta[j]
            theta_new[i] = theta[i] + dt * g_theta[i] * (rhs[i] - mth)
    # G = [0; -b phi^T]; W_{k+1} = W + dt (Lambda_x W + K_x G)
    dth0 = 0.0
    dth1 = 0.0
    for i in range(p):
        W_new[0, i] = W[0, i] + dt * l_x[0] * W[0, i]
        W_new[1, i] = W[1, i] + dt * (l_x[1] * W[1, i] - k_x[1] * b * phi[i])
        dth0 += W_new[0, i] * (theta_new[i] - theta[i])
        dth1 += W_new[1, i] * (theta_new[i] - theta[i])
    # xhat_{k+1}: A x + B_u (u - phi^T theta_hat) - Lambda_x e, plus K_x^-1 W_{k+1} (theta_{k+1} - theta_k)
    xh0 = xhat[0] + dt * (x[1] - l_x[0] * e0) + dth0 / k_x[0]
    xh1 = xhat[1] + dt * (-a1 * x[0] - a2 * x[1] + b * (u - f_hat) - l_x[1] * e1) + dth1 / k_x[1]
    # data accumulation with W_k, theta_k: dQ = dt gamma_r (Q_r - Q) W^T R_x W, computed as
    # T = (Q_r - Q) W^T (p x 2) times R_x W, since W^T R_x W has rank 2
    for i in range(p):
        for c in range(2):
            s = q_r[i] * W[c, i]
            for k in range(p):
                s -= Q[i, k] * W[c, k]
            T[i, c] = s * r_x[c]
    total = 0.0
    for i in range(p):
        for j in range(p):
            v = Q[i, j] + dt * (g_r[i] * (T[i, 0] * W[0, j] + T[i, 1] * W[1, j]) - sigma * Q[i, j])
            Q_new[i, j] = v
            total += v
        v = psi[i] + dt * (g_r[i] * (T[i, 0] * yw0 + T[i, 1] * yw1) - sigma * psi[i])
        psi_new[i] = v
        total += v + theta_new[i]
    if not (math.isfinite(total) and math.isfinite(xh0) and math.isfinite(xh1) and math.isfinite(u)):
        return False
    out[0] = u
    out[1] = z1
    out[2] = z2
    out[3] = yr
    out[4] = smallest_eigenvalue(M, eig_work) if monitor else math.nan
    out[5] = f_hat
    # commit
    for i in range(p):
        theta[i] = theta_new[i]
        psi[i] = psi_new[i]
        W[0, i] = W_new[0, i]
        W[1, i] = W_new[1, i]
        for j in range(p):
            Q[i, j] = Q_new[i, j]
    xhat[0] = xh0
    xhat[1] = xh1
    eps[0] += dt * l_x[0] * eps[0]
    eps[1] += dt * l_x[1] * eps[1]
    xr[0] += dt * yr_d
    xr[1] += dt * yr_dd
    return True


@dataclass
class GuAPE:
    """The GuAPE controller-estimator of a second-order device in contact (module docstring).

    Parameters
    ----------
    a1, a2, b : float
        Device model ``x2' = -a1 x1 - a2 x2 + b (u - F_e)``.
    basis : ChebyshevBasis
        The section II regressor (default 3 terms, N_d = 20, as in section VI).
    x_e : float
        Environment surface position (m); depth ``d = x1 - x_e``.
    theta0 : array_like
        Initial estimate theta_hat(0).
    gains : GuapeGains
    dt : float
        Control period (s).
    implicit : bool
        Integrate theta_hat implicitly (default; see the module docstring).
    x0 : array_like
        Device state at the start: the reference model and the filter start there.
    """

    a1: float
    a2: float
    b: float
    basis: ChebyshevBasis = field(default_factory=lambda: ChebyshevBasis(terms=3, n_delta=20.0))
    x_e: float = 0.0
    theta0: np.ndarray | None = None
    gains: GuapeGains = field(default_factory=GuapeGains)
    dt: float = 1e-3
    implicit: bool = True
    x0: tuple = (0.0, 0.0)

    def __post_init__(self):
        positive("b", self.b)
        positive("dt", self.dt)
        p = self.basis.size
        self.theta0 = np.zeros(p) if self.theta0 is None else np.array(self.theta0, dtype=float)
        if self.theta0.shape != (p,):
            raise InputError(f"theta0 must have {p} entries for {self.basis.terms} terms")
        self._gains = self.gains.diagonals(p)
        self.A_r, self.B_r = reference_model(self.gains.omega, self.gains.zeta)
        self.out = np.zeros(6)
        self._ws = guape_workspace(p)
        self.reset()

    def reset(self, x0=None):
        """Start over: theta_hat = theta0, W = Q = psi = 0, reference and filter at ``x0``."""
        x0 = np.array(self.x0 if x0 is None else x0, dtype=float)
        p = self.basis.size
        self.xr = x0.copy()
        self.xhat = x0.copy()
        self.eps = np.zeros(2)  # eps(0) = x(0) - xhat(0) = 0
        self.W = np.zeros((2, p))
        self.Q = np.zeros((p, p))
        self.psi = np.zeros(p)
        self.theta = self.theta0.copy()

    def step(self, x, r, *, monitor=False):
        """One control period: measured device state ``x`` and reference ``r`` in, control ``u`` out.

        Raises
        ------
        FloatingPointError
            If the step would make the state non-finite (state left as it was).
        """
        x = np.asarray(x, dtype=float)
        g = self._gains
        ok = guape_step(self.xr, self.xhat, self.W, self.eps, self.Q, self.psi, self.theta, x,
                        float(r), self.dt, self.a1, self.a2, self.b, self.gains.c1, self.gains.c2,
                        self.A_r, self.B_r, self.x_e, self.basis.n_delta, self.basis.terms, g,
                        self.implicit, monitor, self.out, self._ws)
        if not ok:
            raise FloatingPointError("GuAPE step diverged (non-finite state)")
        return float(self.out[0])

    # --- quantities of the analysis (for monitors and tests) ----------------------------------
    def varsigma(self, x):
        """``K_x (e - eps)``, which equals ``W theta_err``."""
        k_x = self._gains[6]
        return k_x * (np.asarray(x, dtype=float) - self.xhat - self.eps)

    def M(self):
        """``W^T Gamma_x W + Q^T Gamma_psi Q``."""
        g_x, g_psi = self._gains[1], self._gains[3]
        return self.W.T @ (g_x[:, None] * self.W) + self.Q.T @ (g_psi[:, None] * self.Q)

    def errors(self, x):
        """Backstepping errors ``(z1, z2)`` at the current reference state."""
        x = np.asarray(x, dtype=float)
        yr, yr_d = self.xr
        z1 = x[0] - yr
        z2 = x[1] - (-self.gains.c1 * z1 + yr_d)
        return z1, z2

    def theta_rate(self, x):
        """``theta_hat' = Gamma_theta (-z2 b phi + mu)`` at the current state (the update law)."""
        x = np.asarray(x, dtype=float)
        phi = self.basis.regressor(x[0] - self.x_e, x[1])
        _, z2 = self.errors(x)
        g_theta, g_x, g_psi = self._gains[0], self._gains[1], self._gains[3]
        mu = self.W.T @ (g_x * self.varsigma(x)) + self.Q.T @ (g_psi * (self.psi - self.Q @ self.theta))
        return g_theta * (-z2 * self.b * phi + mu)
