"""Chebyshev approximation of the Hunt-Crossley law (paper section II, eq. (1)).

``F ~ sum_i alpha_i T_i(xb) + sum_i beta_i T_i(xb) dd`` with ``xb = N_d d - 1`` and
``N_d = 2 / L_d``, so that depths in ``[0, L_d]`` map onto ``[-1, 1]``; ``T_i`` are Chebyshev
polynomials of the first kind, ``i = 0 .. m-1`` for ``m`` terms. In regression form
``F = theta^T phi`` with ``theta = [alpha, beta]`` and ``phi = [T(xb), T(xb) dd]``; ``phi`` is zero
out of contact (``d <= 0``), since the polynomials do not vanish at ``xb = -1``.
Beyond ``L_d`` the polynomials extrapolate: choose ``L_d`` at or above the deepest expected contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln, gammasgn

from huntcrossley import paper
from huntcrossley._compile import helper
from huntcrossley._validate import InputError, finite_array, positive, positive_int
from huntcrossley.model.contact import HuntCrossley, samples

__all__ = [
    "MAX_TERMS",
    "ChebyshevBasis",
    "chebyshev_force",
    "chebyshev_moments",
    "chebyshev_t",
    "fill_regressor",
    "next_chebyshev",
    "project",
]


#: the most Chebyshev terms a basis may have. Far beyond any use (the approximation of d^n
#: converges algebraically, and each term adds two parameters to estimate); the compiled kernels
#: carry the 2 m parameters as a tuple's length, which numba keeps below 1000.
MAX_TERMS = 499


def _terms(value):
    terms = positive_int("terms", value)
    if terms > MAX_TERMS:
        raise InputError(f"terms must be at most {MAX_TERMS}, got {terms}")
    return terms


def _log_moments(n, terms):
    """``(sign, ln |I_i|)`` of the moments of :func:`chebyshev_moments`; sign 0 where I_i = 0."""
    n = positive("n", n)
    terms = _terms(terms)
    i = np.arange(terms, dtype=float)
    b = n - i + 1.0
    pole = (b <= 0) & (b == np.floor(b))  # 1/Gamma vanishes at the poles
    b_safe = np.where(pole, 0.5, b)
    log_mag = (
        math.log(math.pi) - n * math.log(2.0) + gammaln(2 * n + 1) - gammaln(n + i + 1)
        - gammaln(b_safe)
    )
    return np.where(pole, 0.0, gammasgn(b_safe)), log_mag


def _exp_checked(sign, log_mag, what):
    """``sign e^log_mag``, refusing a value beyond the float range (an underflow is 0)."""
    with np.errstate(over="ignore", under="ignore"):
        out = np.where(sign == 0, 0.0, sign * np.exp(log_mag))
    if not np.all(np.isfinite(out)):
        raise InputError(f"{what} overflow a float (|value| up to e^{np.max(log_mag):.4g})")
    return out


def chebyshev_moments(n, terms):
    """Weighted moments ``I_i = integral_{-1}^{1} (1 + x)^n T_i(x) / sqrt(1 - x^2) dx``.

    With ``x = cos t`` the integral is ``2^n integral_0^pi cos^(2n)(t/2) cos(i t) dt``, which has the
    closed form (Gradshteyn & Ryzhik 3.631.9)
    ``I_i = pi 2^-n Gamma(2n + 1) / (Gamma(n + i + 1) Gamma(n - i + 1))``.
    It is exact where Gauss-Chebyshev quadrature converges only algebraically for non-integer
    ``n`` (the integrand has a branch point at ``x = -1``). For integer ``n < i`` the moment is 0.

    Parameters
    ----------
    n : float
        Exponent, > 0.
    terms : int
        Number of moments, i = 0 .. terms-1 (1 to :data:`MAX_TERMS`).

    Returns
    -------
    ndarray, shape (terms,)

    Raises
    ------
    InputError
        If a moment exceeds the float range (about ``n > 1020``: ``I_0 ~ 2^n``).
    """
    sign, log_mag = _log_moments(n, terms)
    return _exp_checked(sign, log_mag, f"the Chebyshev moments for n = {n:g}")


def project(K, B, n, *, terms=3, L_delta=None, n_delta=None):
    """Chebyshev projection coefficients of a Hunt-Crossley law (paper section II).

    ``alpha_i = N_pi K integral_{-1}^{1} d(xb)^n T_i(xb) / sqrt(1 - xb^2) dxb`` with
    ``d(xb) = (xb + 1) / N_d``, ``N_pi = 1/pi`` for i = 0 and ``2/pi`` otherwise; ``beta_i`` the same
    with ``B``. (The paper prints the integrals with ``dxb`` over ``[0, L_d]``, mixing the variable of
    integration with the limits; docs/paper-notes.md.)

    Parameters
    ----------
    K, B, n : float
        Hunt-Crossley parameters.
    terms : int
        Number of Chebyshev terms ``m`` (T_0 .. T_{m-1}), 1 to :data:`MAX_TERMS`.
    L_delta, n_delta : float
        Penetration limit ``L_d`` in metres, or its scaling ``N_d = 2 / L_d``; give one.

    Returns
    -------
    alpha, beta : ndarray, shape (terms,)

    Raises
    ------
    InputError
        If a coefficient exceeds the float range (for instance ``N_d^-n`` beyond 1e308: a
        penetration limit far outside any contact). The product is formed in logarithms, so
        coefficients that are representable are returned even where a factor is not (a large
        ``n`` gives moments beyond the float range and coefficients that underflow to 0).
    """
    model = HuntCrossley(K, B, n)
    basis = ChebyshevBasis(terms=terms, L_delta=L_delta, n_delta=n_delta)
    sign, log_mag = _log_moments(model.n, basis.terms)
    n_pi = np.full(basis.terms, math.log(2.0 / math.pi))
    n_pi[0] = math.log(1.0 / math.pi)
    log_shape = n_pi + log_mag - model.n * math.log(basis.n_delta)
    out = []
    for name, scale in (("alpha", model.K), ("beta", model.B)):
        if scale == 0:
            out.append(np.zeros(basis.terms))
            continue
        out.append(_exp_checked(sign, log_shape + math.log(scale), f"the coefficients {name} "
                                f"for N_d = {basis.n_delta:g}, n = {model.n:g}"))
    return out[0], out[1]


@helper
def next_chebyshev(x, t_prev, t):
    """``T_{j+1}(x) = 2 x T_j(x) - T_{j-1}(x)``, the recurrence of the Chebyshev polynomials of the
    first kind (``T_0 = 1``, ``T_1 = x``), written once for every compiled kernel. Compiled kernel."""
    return 2.0 * x * t - t_prev


@helper
def chebyshev_t(j, x):
    """``T_j(x)`` by :func:`next_chebyshev` (any x: outside [-1, 1] the polynomial extrapolates).
    Compiled kernel."""
    if j == 0:
        return 1.0
    t_prev, t = 1.0, x
    for _ in range(1, j):
        t_prev, t = t, next_chebyshev(x, t_prev, t)
    return t


@helper
def fill_regressor(out, d, dd, n_delta, terms):
    """Write ``phi(d, dd)`` into ``out`` (length ``2 terms``); zero out of contact. Compiled kernel."""
    if not d > 0.0:
        for j in range(2 * terms):
            out[j] = 0.0
        return
    xb = n_delta * d - 1.0
    out[0] = 1.0
    out[terms] = dd
    if terms > 1:
        out[1] = xb
        out[terms + 1] = xb * dd
    t_prev = 1.0
    t = xb
    for j in range(2, terms):
        t_prev, t = t, next_chebyshev(xb, t_prev, t)
        out[j] = t
        out[terms + j] = t * dd


@helper
def chebyshev_force(theta, offset, d, dd, n_delta, terms):
    """``theta^T phi(d, dd)`` with ``theta = theta[offset:offset + 2 terms]``, summed along the same
    recurrence as :func:`fill_regressor` without a regressor array; 0 out of contact."""
    if not d > 0.0:
        return 0.0
    xb = n_delta * d - 1.0
    f = theta[offset] + theta[offset + terms] * dd
    t_prev = 1.0
    t = xb
    for j in range(1, terms):
        f += (theta[offset + j] + theta[offset + terms + j] * dd) * t
        t_prev, t = t, next_chebyshev(xb, t_prev, t)
    return f


@dataclass(frozen=True)
class ChebyshevBasis:
    """The section II regressor ``phi(d, dd) = [T_0..T_{m-1}(xb), T_0..T_{m-1}(xb) dd]``.

    Parameters
    ----------
    terms : int
        Number of Chebyshev terms ``m`` (1 to :data:`MAX_TERMS`); theta has ``2 m`` entries.
    L_delta : float, optional
        Penetration limit in metres (> 0).
    n_delta : float, optional
        ``N_d = 2 / L_d`` (> 0). Give at most one of ``L_delta`` and ``n_delta``; with neither,
        the paper's ``N_d = 20`` (section VI).
    """

    terms: int = paper.TERMS
    L_delta: float | None = None
    n_delta: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "terms", _terms(self.terms))
        if (self.L_delta is None) == (self.n_delta is None):
            if self.L_delta is None:
                object.__setattr__(self, "n_delta", paper.N_DELTA)
            else:
                raise InputError("give L_delta or n_delta, not both")
        if self.n_delta is None:
            object.__setattr__(self, "L_delta", positive("L_delta", self.L_delta))
            object.__setattr__(self, "n_delta", 2.0 / self.L_delta)
        else:
            object.__setattr__(self, "n_delta", positive("n_delta", self.n_delta))
            object.__setattr__(self, "L_delta", 2.0 / self.n_delta)

    @property
    def size(self) -> int:
        """Length of theta and phi, ``2 m``."""
        return 2 * self.terms

    def normalise(self, d):
        """``xb = N_d d - 1``."""
        return self.n_delta * np.asarray(d, dtype=float) - 1.0

    def polynomials(self, d):
        """``T_0(xb) .. T_{m-1}(xb)`` as an array of shape ``d.shape + (m,)`` (zero out of contact)."""
        d = np.asarray(d, dtype=float)
        t = np.polynomial.chebyshev.chebvander(self.normalise(d).ravel(), self.terms - 1)
        t = t.reshape(d.shape + (self.terms,))
        return np.where((d > 0)[..., None], t, 0.0)

    def regressor(self, d, dd):
        """``phi(d, dd)``, shape ``broadcast(d, dd).shape + (2 m,)``; zero where ``d <= 0``."""
        d, dd = np.broadcast_arrays(*map(np.asarray, samples(d, dd)))
        t = self.polynomials(d)
        return np.concatenate([t, t * dd[..., None]], axis=-1)

    def force(self, theta, d, dd):
        """``theta^T phi(d, dd)``, the approximated contact force (NaN where ``d`` or ``dd`` is:
        not a depth out of contact)."""
        theta = finite_array("theta", theta)
        if theta.shape != (self.size,):
            raise InputError(f"theta must have {self.size} entries for {self.terms} terms")
        force = self.regressor(d, dd) @ theta  # (the regressor checks the samples)
        unknown = np.isnan(np.asarray(d, dtype=float)) | np.isnan(np.asarray(dd, dtype=float))
        return np.where(unknown, np.nan, force)[()] if np.any(unknown) else force

    def project(self, model: HuntCrossley):
        """``theta = [alpha, beta]`` for a Hunt-Crossley ``model`` (see :func:`project`)."""
        if not isinstance(model, HuntCrossley):
            raise InputError(f"project takes a HuntCrossley material, got {type(model).__name__}")
        alpha, beta = project(model.K, model.B, model.n, terms=self.terms, n_delta=self.n_delta)
        return np.concatenate([alpha, beta])

