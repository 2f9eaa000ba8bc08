"""The section II Chebyshev regression by RLS and by a Kalman filter (paper sections II and III,
Table I): one regressor, one engine, two tunings.

The model, section II: ``F = theta^T phi(d, dd)`` with ``phi = [T_0(x) .. T_{m-1}(x), dd T_0(x) ..
dd T_{m-1}(x)]``, ``x = N_d d - 1`` (:func:`huntcrossley.model.chebyshev.fill_regressor`; ``N_d =
2 / L_d``), so ``theta = [alpha_0 .. alpha_{m-1}, beta_0 .. beta_{m-1}]``, linear in the
parameters. Learned by the engine's recursive update (:mod:`~huntcrossley.estimators.regression`):

``chebyshev_rls``
    RLS with (directional) forgetting ``lambda``, no drift;
``chebyshev_kf``
    a Kalman filter with a random-walk parameter model, ``theta_k = theta_{k-1} + w``,
    ``w ~ N(0, diag(q))``, ``F_k = theta_k^T phi_k + v``, ``v ~ N(0, r)`` (``lambda = 1``).

The measurement variance ``r`` is relative to the squared RMS force; the prior is ``p0`` times the
square of each entry's natural scale (the RMS force for alpha, the RMS force over the RMS rate for
beta). The prediction is ``phi^T theta``; the exported model is theta with its basis.

The basis range. Unless ``L_delta`` or ``n_delta`` is given, the range is chosen from the held
samples, ``WIDEN`` times the deepest depth, and a deeper sample the update used widens it to
``WIDEN`` times its depth (:func:`widen_range`, theta and P carried over exactly); one the update
refused (a spike) leaves it as it was.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop, occasional
from huntcrossley.estimators._base import register
from huntcrossley.estimators.loops import linear_kernels
from huntcrossley.estimators.model_error import reset_misfit
from huntcrossley.estimators.policy import USED
from huntcrossley.estimators.regression import (
    CHEBYSHEV,
    LinearRegression,
    correct_force,
    learn_scales,
    linear_prediction,
    start_prior,
    unpack_linear,
)
from huntcrossley.model.chebyshev import ChebyshevBasis, chebyshev_t, fill_regressor, next_chebyshev
from huntcrossley.model.vector import MODEL_CHEBYSHEV, MODEL_HEADER

#: a deeper sample widens the Chebyshev basis range to this many times its depth
WIDEN = 1.5

__all__ = ["ChebyshevKF", "ChebyshevRLS", "WIDEN", "widen_range"]


@occasional
def widen_range(s, n_delta_new, p):
    """Change the Chebyshev basis to ``N_d' = n_delta_new`` (a wider range) and carry theta, P and
    the checkpoint over exactly: ``sum c_i T_i(N_d d - 1) = sum c'_j T_j(N_d' d - 1)`` for every d,
    the new coefficients found by interpolation at the m Chebyshev nodes of the new range (exact,
    the model being a polynomial of degree m - 1 in d). The model error's sums start afresh."""
    m = p // 2
    ratio = s.n_delta[0] / n_delta_new  # x = ratio (x' + 1) - 1
    for j in range(m):
        for i in range(m):
            acc = 0.0
            for k in range(m):
                xk = math.cos(math.pi * (k + 0.5) / m)
                acc += chebyshev_t(j, xk) * chebyshev_t(i, ratio * (xk + 1.0) - 1.0)
            value = acc * (1.0 if j == 0 else 2.0) / m
            for b in range(2):  # the same map for the alpha and the beta block
                for c in range(2):
                    s.A[b * m + j, c * m + i] = value if b == c else 0.0
    # theta' = A theta, ref' = A ref, P' = A P A^T
    for i in range(p):
        s.work[0, i] = 0.0
        s.work[1, i] = 0.0
        for k in range(p):
            s.work[0, i] += s.A[i, k] * s.theta[k]
            s.work[1, i] += s.A[i, k] * s.ref[k]
    for i in range(p):
        s.theta[i] = s.work[0, i]
        s.ref[i] = s.work[1, i]
        for j in range(p):
            acc = 0.0
            for k in range(p):
                acc += s.A[i, k] * s.P[k, j]
            s.tmp[i, j] = acc
    for i in range(p):
        for j in range(i, p):
            acc = 0.0
            for k in range(p):
                acc += s.tmp[i, k] * s.A[j, k]
            s.P[i, j] = acc
            s.P[j, i] = acc
    s.n_delta[0] = n_delta_new
    reset_misfit(s, p)  # its sums are in the old basis



@helper
def _initialise(s, g, p):
    """From the held samples: the record's scales, the basis range (unless given) and the prior
    (module docstring)."""
    force, centre, deepest, rate = learn_scales(s)
    if g.fixed_range == 0.0:
        s.n_delta[0] = 2.0 / (WIDEN * deepest)
    m = p // 2
    for i in range(p):
        scale = force / (rate if i >= m else 1.0)
        s.P0[i] = g.p0 * scale * scale
    start_prior(s, p)


@helper
def _learn(s, g, d, dd, force, p):
    """One screened sample: the regressor, the prediction ``phi^T theta``, the engine's correction
    with ``r`` times the squared RMS force, then the range widened for a deeper sample used."""
    m = p // 2
    # a deeper sample is judged and learned in the current basis: its polynomials extrapolate there
    # and span the same space as the wider basis's, so the prediction and the gate's decision are
    # the same (the update's forgetting and drift put their variance where this basis's regressor
    # points); only a sample the update used widens the range, so that a spike the gate refuses
    # leaves it, and the resolution over the depths really visited, as they were
    fill_regressor(s.phi, d, dd, s.n_delta[0], m)
    # the next terms T_m, dd T_m (for the model error) one step on from the regressor's last two
    xb = s.n_delta[0] * d - 1.0
    s.psi[0] = xb if m == 1 else next_chebyshev(xb, s.phi[m - 2], s.phi[m - 1])
    s.psi[1] = s.psi[0] * dd
    predicted = linear_prediction(s.phi, s.theta, p)
    status = correct_force(s, g, force, d, dd, force, p)
    if status == USED and g.fixed_range == 0.0 and d * s.n_delta[0] > 2.0:
        widen_range(s, 2.0 / (WIDEN * d), s.theta.shape[0])  # a run-time p: one compile for all
    return status, predicted


@helper
def _force(s, d, dd, p):
    """The force of the current estimate, ``phi(d, dd)^T theta``."""
    fill_regressor(s.work[1], d, dd, s.n_delta[0], p // 2)
    return linear_prediction(s.work[1], s.theta, p)


@loop
def _export(buf, size, model):
    """The model vector of the current estimate: theta with its basis."""
    p = len(size)
    s, _ = unpack_linear(buf, p)
    model[0] = MODEL_CHEBYSHEV
    model[1] = s.n_delta[0]
    model[2] = p // 2
    for i in range(p):
        model[MODEL_HEADER + i] = s.theta[i]


_KERNELS = linear_kernels(_initialise, _learn, _force, _export, module=__name__,
                          name="chebyshev")


class _ChebyshevEstimator(LinearRegression):
    estimates_hc = False
    figure = 3
    _kind = CHEBYSHEV
    _kernels = _KERNELS

    def __init__(self, *, terms, L_delta, n_delta, p0, forgetting, q, r, strict):
        self._fixed_range = not (L_delta is None and n_delta is None)
        basis = ChebyshevBasis(terms=terms, L_delta=L_delta, n_delta=n_delta)
        self.terms = basis.terms
        self._n_delta = basis.n_delta
        self.parameter_names = tuple(f"alpha_{i}" for i in range(self.terms)) + tuple(
            f"beta_{i}" for i in range(self.terms)
        )
        super().__init__(theta0=np.zeros(basis.size), p0=p0, forgetting=forgetting, q=q, r=r,
                         strict=strict)

    @property
    def basis(self):
        """The Chebyshev basis the estimate is in now (its range chosen from the data unless it
        was given)."""
        return ChebyshevBasis(terms=self.terms, n_delta=float(self._state.views.n_delta[0]))

    @classmethod
    def study_settings(cls, setup):
        return {"terms": setup.terms, "L_delta": setup.L_delta}

    def _design(self, d, dd, force):
        return self.basis.regressor(d, dd), force

    def _next_terms(self, d, dd):
        m = self.basis.terms
        phi = ChebyshevBasis(terms=m + 1, n_delta=self.basis.n_delta).regressor(d, dd)
        return np.array([phi[m], phi[2 * m + 1]])  # T_m and dd T_m

    def regressor_family(self, d, dd):
        """A design matrix spanning this method's regressor family over samples ``d``, ``dd``: the
        polynomials of degree below ``terms`` in the depth, and the same times the rate (the basis
        ``T_k(N_d d - 1)`` spans them whatever ``N_d``), as Chebyshev polynomials over the depths
        given and the rate over its RMS, for conditioning."""
        from numpy.polynomial import chebyshev

        d, dd = np.asarray(d, dtype=float), np.asarray(dd, dtype=float)
        v = float(np.sqrt(np.mean(dd**2))) or 1.0
        lo, hi = float(d.min()), float(d.max())
        x = 2.0 * (d - lo) / (hi - lo) - 1.0 if hi > lo else np.zeros_like(d)
        T = chebyshev.chebvander(x, self.terms - 1)
        return np.hstack([T, T * (dd / v)[:, None]])


@register
class ChebyshevRLS(_ChebyshevEstimator):
    """Section II Chebyshev regression ``F = theta^T phi`` by RLS with (directional) forgetting
    (paper III, Table I).

    Parameters
    ----------
    terms : int
        Chebyshev terms m (theta has 2 m entries).
    L_delta, n_delta : float, optional
        Penetration limit, or ``N_d = 2 / L_d``; by default chosen from the data (1.5 times the
        deepest depth held, widened once the update uses a deeper sample).
    forgetting : float
        Forgetting factor lambda in (0, 1].
    p0 : float
        Prior covariance relative to the parameters' scales (the RMS force for alpha, the RMS force
        over the RMS rate for beta).
    r : float
        Measurement variance relative to the squared RMS force (1: unit weight, the plain RLS).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "chebyshev_rls"
    description = "section II Chebyshev regression theta^T phi(d, dd), by RLS with forgetting"
    paper_row = "Chebyshev RLS"
    study_note = "{terms} terms here (the paper does not say): floor {floor:.2e}, below Table I"

    def __init__(self, *, terms=3, L_delta=None, n_delta=None, forgetting=0.999, p0=1e8, r=1.0,
                 strict=False):
        super().__init__(terms=terms, L_delta=L_delta, n_delta=n_delta, p0=p0, forgetting=forgetting,
                         q=0.0, r=r, strict=strict)


@register
class ChebyshevKF(_ChebyshevEstimator):
    """Section II Chebyshev regression by a Kalman filter with a random-walk parameter model
    (paper III, Table I).

    ``theta_k = theta_{k-1} + w``, ``w ~ N(0, diag(q))``; ``F_k = theta_k^T phi_k + v``,
    ``v ~ N(0, r)``.

    Parameters
    ----------
    terms, L_delta, n_delta, p0, strict
        As for :class:`ChebyshevRLS`.
    q : float
        Parameter random-walk variance per sample, relative to the prior's.
    r : float
        Force measurement variance relative to the squared RMS force.
    """

    name = "chebyshev_kf"
    description = "section II Chebyshev regression theta^T phi(d, dd), by a random-walk Kalman filter"
    paper_row = "Chebyshev KF"
    study_note = "{terms} terms here (the paper does not say): floor {floor:.2e}, below Table I"

    def __init__(self, *, terms=3, L_delta=None, n_delta=None, q=1e-12, r=1e-5, p0=1e4,
                 strict=False):
        super().__init__(terms=terms, L_delta=L_delta, n_delta=n_delta, p0=p0, forgetting=1.0,
                         q=q, r=r, strict=strict)
