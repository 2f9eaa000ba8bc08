"""GuAPE: adaptive backstepping with swapping filters and data accumulation (paper section IV).

Section IV term by term, with the data accumulation's sign made consistent (the paper writes
``Q' = Lambda_r (Q_r - Q) W^T R_x W`` with ``Lambda_r`` negative definite, which drives Q negative
from Q(0) = 0; here the gain is ``gamma_r = -Lambda_r``; docs/paper-notes.md). For the plant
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
    (``gamma_r = -Lambda_r``), so that ``psi = Q theta``.
update
    ``mu = W^T Gamma_x varsigma + Q^T Gamma_psi (psi - Q theta_hat) = M theta_err``,
    ``theta_hat' = Gamma_theta (-z2 b phi + mu)``; ``V2' = -c1 z1^2 - c2 z2^2 - theta_err^T M theta_err``.

Integration at the control rate (explicit Euler, 1 kHz by default), with two choices that matter:

- ``theta_hat`` is integrated implicitly in ``M`` (with the paper's gains M reaches about 1e5, and
  the explicit step diverges at once): ``(Gamma_theta^-1 + dt M) theta_hat_{k+1} =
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

from huntcrossley import paper
from huntcrossley._compile import helper, loop, static_size
from huntcrossley._state import Layout, StateField
from huntcrossley._validate import InputError, finite, finite_array, flag, nonnegative, positive
from huntcrossley.linalg import cholesky, cholesky_solve, smallest_eigenvalue
from huntcrossley.model.chebyshev import ChebyshevBasis, fill_regressor

__all__ = ["GUAPE_STATE", "MAX_TERMS", "GuAPE", "GuapeGains", "check_terms", "guape_buffer_step",
           "guape_step", "reference_model"]

#: the most Chebyshev terms GuAPE takes: each period it factors and inverts p x p matrices
#: (p = 2 terms), a cost that grows as terms^3, so that 499 terms (the basis's most) would turn a
#: 10 s run into hours with nothing to show for it; 100 terms is 33 times the paper's 3
MAX_TERMS = 100


def check_terms(terms):
    """Refuse more Chebyshev terms than GuAPE takes (:data:`MAX_TERMS`) with an :class:`InputError`."""
    if terms > MAX_TERMS:
        raise InputError(f"GuAPE takes at most {MAX_TERMS} Chebyshev terms (its period's cost grows as "
                         f"terms^3), got {terms}")

#: GuAPE's state: reference model, swapping filter (xhat, W, eps), data accumulation (Q, psi),
#: the estimate; its gains (diagonals) and reference model; the last step's outputs
#: ``out = [u, z1, z2, y_r, lambda_min(M) (NaN unless monitored), phi^T theta_hat]``; then the
#: scratch of one step
GUAPE_STATE = Layout(
    "GuapeState", __name__,
    xr=(2,), xhat=(2,), W=(2, "p"), eps=(2,), Q=("p", "p"), psi=("p",), theta=("p",), out=(6,),
    gamma_theta=("p",), gamma_x=(2,), r_x=(2,), gamma_psi=("p",), q_r=("p",), gamma_r=("p",),
    k_x=(2,), lambda_x=(2,), A_r=(2, 2), B_r=(2,),
    phi=("p",), M=("p", "p"), rhs=("p",), theta_new=("p",), A=("p", "p"), L=("p", "p"), bvec=("p",),
    W_new=(2, "p"), T=("p", 2), Q_new=("p", "p"), psi_new=("p",), eig_work=("p", "p"),
    scratch=("phi", "M", "rhs", "theta_new", "A", "L", "bvec", "W_new", "T", "Q_new", "psi_new",
             "eig_work"),
    settings=("a1", "a2", "b", "c1", "c2", "x_e", "dt", "n_delta", "terms", "forgetting", "implicit"),
)
unpack_guape = GUAPE_STATE.unpack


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

    gamma_theta: float | tuple = paper.GAINS["gamma_theta"]
    gamma_x: float | tuple = paper.GAINS["gamma_x"]
    r_x: float | tuple = paper.GAINS["r_x"]
    gamma_psi: float | tuple = paper.GAINS["gamma_psi"]
    q_r: float | tuple = paper.GAINS["q_r"]
    k_x: float | tuple = paper.GAINS["k_x"]
    lambda_r: float | tuple = paper.GAINS["lambda_r"]
    lambda_x: float | tuple = paper.GAINS["lambda_x"]
    forgetting: float = 0.0
    c1: float = 20.0
    c2: float = 20.0
    omega: float = 20.0
    zeta: float = 1.0

    def diagonals(self, p):
        """The gains as the kernel's state holds them: a dict of diagonals (``gamma_r = -lambda_r``),
        checked for their signs."""

        def diag(name, value, size, sign):
            v = np.broadcast_to(np.asarray(value, dtype=float), (size,)).copy()
            if not np.all(np.isfinite(v)) or np.any(sign * v <= 0):
                kind = "positive" if sign > 0 else "negative"
                raise InputError(f"{name} must be {kind} definite, got {value}")
            return v

        nonnegative("forgetting", self.forgetting)
        return {"gamma_theta": diag("gamma_theta", self.gamma_theta, p, 1),
                "gamma_x": diag("gamma_x", self.gamma_x, 2, 1),
                "r_x": diag("r_x", self.r_x, 2, 1),
                "gamma_psi": diag("gamma_psi", self.gamma_psi, p, 1),
                "q_r": diag("q_r", self.q_r, p, 1),
                "gamma_r": -diag("lambda_r", self.lambda_r, p, -1),
                "k_x": diag("k_x", self.k_x, 2, 1),
                "lambda_x": diag("lambda_x", self.lambda_x, 2, -1)}


@helper
def guape_step(s, g, x0, x1, r, monitor, p):
    """One control period of GuAPE (module docstring), on the views ``s`` and settings ``g`` of a
    :data:`GUAPE_STATE`. ``(x0, x1)`` is the measured device state, ``r`` the reference command,
    ``p`` the length of theta. Writes ``s.out``; returns False (state untouched) if the step
    would produce a non-finite state.
    """
    fill_regressor(s.phi, x0 - g.x_e, x1, g.n_delta, int(g.terms))
    # reference model and backstepping control (section IV)
    yr, yr_d = s.xr[0], s.xr[1]
    yr_dd = s.A_r[1, 0] * s.xr[0] + s.A_r[1, 1] * s.xr[1] + s.B_r[1] * r
    z1 = x0 - yr
    alpha1 = -g.c1 * z1 + yr_d
    z2 = x1 - alpha1
    f_hat = 0.0
    wth0 = 0.0
    wth1 = 0.0
    for i in range(p):
        f_hat += s.phi[i] * s.theta[i]
        wth0 += s.W[0, i] * s.theta[i]
        wth1 += s.W[1, i] * s.theta[i]
    u = (-z1 - g.c2 * z2 + g.a1 * x0 + g.a2 * x1 + g.b * f_hat - g.c1 * x1 + g.c1 * yr_d + yr_dd) / g.b
    # swapping-filter signals: varsigma = K_x (e - eps) = W theta_err
    e0 = x0 - s.xhat[0]
    e1 = x1 - s.xhat[1]
    yw0 = s.k_x[0] * (e0 - s.eps[0]) + wth0  # varsigma + W theta_hat: the measured W theta
    yw1 = s.k_x[1] * (e1 - s.eps[1]) + wth1
    # M = W^T Gamma_x W + Q^T Gamma_psi Q (symmetric), and the known part of theta_hat'
    for i in range(p):
        for j in range(i, p):
            v = s.gamma_x[0] * s.W[0, i] * s.W[0, j] + s.gamma_x[1] * s.W[1, i] * s.W[1, j]
            for k in range(p):
                v += s.Q[k, i] * s.gamma_psi[k] * s.Q[k, j]
            s.M[i, j] = v
            s.M[j, i] = v
    for i in range(p):
        v = -z2 * g.b * s.phi[i] + s.W[0, i] * s.gamma_x[0] * yw0 + s.W[1, i] * s.gamma_x[1] * yw1
        for k in range(p):
            v += s.Q[k, i] * s.gamma_psi[k] * s.psi[k]
        s.rhs[i] = v
    dt = g.dt
    if g.implicit != 0.0:
        # (Gamma_theta^-1 + dt M) theta_{k+1} = Gamma_theta^-1 theta_k + dt rhs
        for i in range(p):
            for j in range(p):
                s.A[i, j] = dt * s.M[i, j]
            s.A[i, i] += 1.0 / s.gamma_theta[i]
            s.bvec[i] = s.theta[i] / s.gamma_theta[i] + dt * s.rhs[i]
        if not cholesky(s.A, s.L):
            return False
        cholesky_solve(s.L, s.bvec, s.theta_new)
    else:
        # naive explicit Euler: theta_{k+1} = theta_k + dt Gamma_theta (rhs - M theta_k)
        for i in range(p):
            mth = 0.0
            for j in range(p):
                mth += s.M[i, j] * s.theta[j]
            s.theta_new[i] = s.theta[i] + dt * s.gamma_theta[i] * (s.rhs[i] - mth)
    # G = [0; -b phi^T]; W_{k+1} = W + dt (Lambda_x W + K_x G)
    dth0 = 0.0
    dth1 = 0.0
    for i in range(p):
        s.W_new[0, i] = s.W[0, i] + dt * s.lambda_x[0] * s.W[0, i]
        s.W_new[1, i] = s.W[1, i] + dt * (s.lambda_x[1] * s.W[1, i] - s.k_x[1] * g.b * s.phi[i])
        dth0 += s.W_new[0, i] * (s.theta_new[i] - s.theta[i])
        dth1 += s.W_new[1, i] * (s.theta_new[i] - s.theta[i])
    # xhat_{k+1}: A x + B_u (u - phi^T theta_hat) - Lambda_x e, plus K_x^-1 W_{k+1} (theta_{k+1} - theta_k)
    xh0 = s.xhat[0] + dt * (x1 - s.lambda_x[0] * e0) + dth0 / s.k_x[0]
    xh1 = (s.xhat[1] + dt * (-g.a1 * x0 - g.a2 * x1 + g.b * (u - f_hat) - s.lambda_x[1] * e1)
           + dth1 / s.k_x[1])
    # data accumulation with W_k, theta_k: dQ = dt gamma_r (Q_r - Q) W^T R_x W, computed as
    # T = (Q_r - Q) W^T (p x 2) times R_x W, since W^T R_x W has rank 2
    for i in range(p):
        for c in range(2):
            v = s.q_r[i] * s.W[c, i]
            for k in range(p):
                v -= s.Q[i, k] * s.W[c, k]
            s.T[i, c] = v * s.r_x[c]
    sigma = g.forgetting
    total = 0.0
    for i in range(p):
        for j in range(p):
            v = s.Q[i, j] + dt * (s.gamma_r[i] * (s.T[i, 0] * s.W[0, j] + s.T[i, 1] * s.W[1, j])
                                  - sigma * s.Q[i, j])
            s.Q_new[i, j] = v
            total += v
        v = s.psi[i] + dt * (s.gamma_r[i] * (s.T[i, 0] * yw0 + s.T[i, 1] * yw1) - sigma * s.psi[i])
        s.psi_new[i] = v
        total += v + s.theta_new[i]
    if not (math.isfinite(total) and math.isfinite(xh0) and math.isfinite(xh1) and math.isfinite(u)):
        return False
    s.out[0] = u
    s.out[1] = z1
    s.out[2] = z2
    s.out[3] = yr
    s.out[4] = smallest_eigenvalue(s.M, s.eig_work) if monitor else math.nan
    s.out[5] = f_hat
    # commit
    for i in range(p):
        s.theta[i] = s.theta_new[i]
        s.psi[i] = s.psi_new[i]
        s.W[0, i] = s.W_new[0, i]
        s.W[1, i] = s.W_new[1, i]
        for j in range(p):
            s.Q[i, j] = s.Q_new[i, j]
    s.xhat[0] = xh0
    s.xhat[1] = xh1
    s.eps[0] += dt * s.lambda_x[0] * s.eps[0]
    s.eps[1] += dt * s.lambda_x[1] * s.eps[1]
    s.xr[0] += dt * yr_d
    s.xr[1] += dt * yr_dd
    return True


@loop(release_gil=False)  # GuAPE.step calls it once per period from Python
def guape_buffer_step(buf, size, x0, x1, r, monitor):
    """One control period of GuAPE (:func:`guape_step`) on its state buffer ``buf`` (a
    :data:`GUAPE_STATE`), with ``size = static_size(p)``: the compiled step :class:`GuAPE` and the
    teleoperator's follower both call. Returns False (the state untouched) if the step would not
    be finite; the outputs are in the buffer's ``out``."""
    p = len(size)
    s, g = unpack_guape(buf, p)
    return guape_step(s, g, x0, x1, r, monitor, p)


@dataclass
class GuAPE:
    """The GuAPE controller-estimator of a second-order device in contact (module docstring).

    Its state (``xr``, ``xhat``, ``W``, ``eps``, ``Q``, ``psi``, ``theta``) is a set of attributes;
    assigning to one writes the state the next :meth:`step` reads.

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
    basis: ChebyshevBasis = field(default_factory=ChebyshevBasis)
    x_e: float = 0.0
    theta0: np.ndarray | None = None
    gains: GuapeGains = field(default_factory=GuapeGains)
    dt: float = 1e-3
    implicit: bool = True
    x0: tuple = (0.0, 0.0)

    xr = StateField("Reference model state [y_r, y_r'].")
    xhat = StateField("Swapping filter's state estimate.")
    W = StateField("Swapping filter's W (2 x p).")
    eps = StateField("Swapping filter's eps.")
    Q = StateField("Data accumulation Q (p x p).")
    psi = StateField("Data accumulation psi = Q theta.")
    theta = StateField("The estimate theta_hat.")

    def __post_init__(self):
        from huntcrossley.model.vector import PARAM_MAX

        positive("b", self.b)
        positive("dt", self.dt)
        finite("x_e", self.x_e)
        self.implicit = flag("implicit", self.implicit)
        if not isinstance(self.gains, GuapeGains):
            raise InputError(f"gains must be a GuapeGains, got {type(self.gains).__name__}")
        A_r, _ = reference_model(self.gains.omega, self.gains.zeta)
        if not np.max(np.abs(1.0 + self.dt * np.linalg.eigvals(A_r))) < 1.0:  # explicit Euler's step
            raise InputError(f"dt = {self.dt:g} s steps the reference model (omega {self.gains.omega:g} "
                             f"rad/s, zeta {self.gains.zeta:g}) unstably by explicit Euler: its "
                             "eigenvalues need |1 + dt lambda| < 1 (dt < 2 / omega at zeta = 1)")
        check_terms(self.basis.terms)
        p = self.basis.size
        self.theta0 = np.zeros(p) if self.theta0 is None else finite_array("theta0", self.theta0)
        if self.theta0.shape != (p,):
            raise InputError(f"theta0 must have {p} entries for {self.basis.terms} terms")
        if np.max(np.abs(self.theta0)) > PARAM_MAX:
            raise InputError(f"theta0 has a coefficient of {np.max(np.abs(self.theta0)):.3g}, beyond "
                             f"{PARAM_MAX:g}")
        self._diagonals = self.gains.diagonals(p)
        self._size = static_size(p)
        self._state = GUAPE_STATE.allocate(p=p)
        self.reset()

    @property
    def out(self):
        """The last step's ``[u, z1, z2, y_r, lambda_min(M), phi^T theta_hat]``."""
        return self._state.views.out

    @property
    def buffer(self):
        """The whole state in one array, as the compiled loops take it."""
        return self._state.buffer

    def reset(self, x0=None):
        """Start over: theta_hat = theta0, W = Q = psi = 0, reference and filter at ``x0``."""
        x0 = np.array(self.x0 if x0 is None else x0, dtype=float)
        self._state.buffer[:] = 0.0
        s = self._state.views
        for name, value in self._diagonals.items():
            getattr(s, name)[:] = value
        s.A_r[:], s.B_r[:] = reference_model(self.gains.omega, self.gains.zeta)
        s.xr[:] = x0
        s.xhat[:] = x0  # eps(0) = x(0) - xhat(0) = 0
        s.theta[:] = self.theta0
        self._state.configure(a1=self.a1, a2=self.a2, b=self.b, c1=self.gains.c1, c2=self.gains.c2,
                              x_e=self.x_e, dt=self.dt, n_delta=self.basis.n_delta,
                              terms=self.basis.terms, forgetting=self.gains.forgetting,
                              implicit=self.implicit)

    def step(self, x, r, *, monitor=False):
        """One control period: measured device state ``x`` and reference ``r`` in, control ``u`` out.

        Raises
        ------
        FloatingPointError
            If the step would make the state non-finite (state left as it was).
        """
        if not guape_buffer_step(self._state.buffer, self._size, float(x[0]), float(x[1]), float(r),
                                 monitor):
            raise FloatingPointError("GuAPE step diverged (non-finite state)")
        return float(self.out[0])

    # --- quantities of the analysis (for monitors and tests) ----------------------------------
    def varsigma(self, x):
        """``K_x (e - eps)``, which equals ``W theta_err``."""
        k_x = self._diagonals["k_x"]
        return k_x * (np.asarray(x, dtype=float) - self.xhat - self.eps)

    def M(self):
        """``W^T Gamma_x W + Q^T Gamma_psi Q``."""
        g_x, g_psi = self._diagonals["gamma_x"], self._diagonals["gamma_psi"]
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
        g = self._diagonals
        mu = (self.W.T @ (g["gamma_x"] * self.varsigma(x))
              + self.Q.T @ (g["gamma_psi"] * (self.psi - self.Q @ self.theta)))
        return g["gamma_theta"] * (-z2 * self.b * phi + mu)
