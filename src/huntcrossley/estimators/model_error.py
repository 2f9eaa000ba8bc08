"""The force regressions' model error (Quad Poly, the Chebyshev RLS and KF): how far their regressor,
which only approximates the law, misses the data, measured as they learn (docs/estimators.md,
"Uncertainty"). Beyond the paper, whose regressions carry no uncertainty.

Every sample the update used adds to sums forgotten with memory :data:`MISFIT_MEMORY`
(:func:`learn_misfit`, in the regression's kernel; the fields ``mis_*`` of its state,
:data:`~huntcrossley.estimators.regression.LINEAR_STATE`). From them, at any time:

- :func:`model_error_variance`: the mean square of the part of the residuals at the current
  estimate that the noise does not explain (the residuals' mean square less half that of their
  differences), 0 where it is not significant;
- :func:`next_terms_interval`: the interval of the force by the regression with the method's next
  two regressors (``s.psi``), by weighted least squares over the same samples, at the depths and
  rates they remember (:func:`remembered`).

The sums start afresh (:func:`reset_misfit`) at the start, at a material change the gate took and
at a change of the Chebyshev basis.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper
from huntcrossley.estimators import uncertainty

__all__ = ["MISFIT_MEMORY", "MISFIT_SIGNIFICANCE", "REMEMBERED_SPREAD", "learn_misfit",
           "model_error_variance", "next_terms_interval", "remembered", "reset_misfit"]

#: the memory, in samples used, of the sums that measure the force regressions' model error
#: (:func:`learn_misfit`): that of the regressions' default forgetting, 0.999
MISFIT_MEMORY = 1000
#: a model error counts once it exceeds this many of its standard deviations under white noise
MISFIT_SIGNIFICANCE = 3.0
#: the next terms' interval applies within this many standard deviations of the mean depth and
#: rate the sums remember (beyond, the fit would extrapolate what it no longer remembers)
REMEMBERED_SPREAD = 2.0
#: the scalars of the misfit sums
YY, DYY, W_SUM, W2_SUM, WD_SUM, PREV_Y, HAS_PREV, D_SUM, D2_SUM, V_SUM, V2_SUM = range(11)
SCALARS = 11


@helper
def reset_misfit(s, p):
    """Forget the misfit sums (at the start, a material change, a change of basis)."""
    for k in range(SCALARS):
        s.mis_s[k] = 0.0
    for k in range(5):
        s.mis_q[k] = 0.0
    for i in range(p):
        for j in range(2):
            s.mis_b[j, i] = 0.0
            s.mis_c[j, i] = 0.0
        for j in range(p):
            s.mis_A[i, j] = 0.0
            s.mis_D[i, j] = 0.0


@helper
def learn_misfit(s, y, d, dd, p):
    """Add the sample just used (``s.phi``, ``y``, the method's next two regressors ``s.psi``,
    its depth ``d`` and rate ``dd``) to the exponentially forgotten sums (memory
    :data:`MISFIT_MEMORY`) that give the residuals' mean square at any theta, ``sum w (y - phi^T
    theta)^2 / sum w``, and that of the differences between consecutive samples used, both
    quadratic in theta (:func:`model_error_variance`); the normal equations of the regression on
    ``[phi, psi]`` (:func:`next_terms_interval`); the remembered depths' and rates' means and
    spreads. Upper triangles only."""
    lam = 1.0 - 1.0 / MISFIT_MEMORY
    m = s.mis_s
    m[YY] = lam * m[YY] + y * y
    m[W_SUM] = lam * m[W_SUM] + 1.0
    m[W2_SUM] = lam * lam * m[W2_SUM] + 1.0
    m[D_SUM] = lam * m[D_SUM] + d
    m[D2_SUM] = lam * m[D2_SUM] + d * d
    m[V_SUM] = lam * m[V_SUM] + dd
    m[V2_SUM] = lam * m[V2_SUM] + dd * dd
    q = s.mis_q
    q[0] = lam * q[0] + s.psi[0] * y
    q[1] = lam * q[1] + s.psi[1] * y
    q[2] = lam * q[2] + s.psi[0] * s.psi[0]
    q[3] = lam * q[3] + s.psi[0] * s.psi[1]
    q[4] = lam * q[4] + s.psi[1] * s.psi[1]
    for i in range(p):
        s.mis_b[0, i] = lam * s.mis_b[0, i] + s.phi[i] * y
        s.mis_c[0, i] = lam * s.mis_c[0, i] + s.psi[0] * s.phi[i]
        s.mis_c[1, i] = lam * s.mis_c[1, i] + s.psi[1] * s.phi[i]
        for j in range(i, p):
            s.mis_A[i, j] = lam * s.mis_A[i, j] + s.phi[i] * s.phi[j]
    if m[HAS_PREV] != 0.0:
        dy = y - m[PREV_Y]
        m[DYY] = lam * m[DYY] + dy * dy
        m[WD_SUM] = lam * m[WD_SUM] + 1.0
        for i in range(p):
            dphi = s.phi[i] - s.mis_prev[i]
            s.mis_b[1, i] = lam * s.mis_b[1, i] + dphi * dy
            for j in range(i, p):
                s.mis_D[i, j] = lam * s.mis_D[i, j] + dphi * (s.phi[j] - s.mis_prev[j])
    for i in range(p):
        s.mis_prev[i] = s.phi[i]
    m[PREV_Y] = y
    m[HAS_PREV] = 1.0


def model_error_variance(views):
    """The force regression's model error at its current estimate: the mean square of the part of
    its residuals that the noise does not explain, 0 where that is not significant, None before
    ``2 MISFIT_SIGNIFICANCE^2`` (18) pairs of consecutive samples are in (not measured).

    With residuals ``e_k = y_k - phi_k^T theta`` over the samples used (forgotten with memory
    :data:`MISFIT_MEMORY`) made of white noise of variance ``s^2`` and a misfit ``m_k`` that
    changes little from one sample to the next, ``mean(e^2) = s^2 + mean(m^2)`` and
    ``mean((e_k - e_{k-1})^2) = 2 s^2``: their difference, ``mean(e^2) - mean(de^2) / 2`` (the
    residuals' lag-one autocovariance), is ``mean(m^2)``, with standard deviation ``s^2 /
    sqrt(N_eff)`` where there is no misfit (``N_eff = (sum w)^2 / sum w^2``). It counts above
    :data:`MISFIT_SIGNIFICANCE` of those. A noise positively correlated from sample to sample
    counts as misfit (wider intervals); a negatively correlated one (a differenced or quantised
    sensor) can hide a misfit.

    Parameters
    ----------
    views : the state's views (``LINEAR_STATE``)

    Returns
    -------
    float or None
    """
    m = views.mis_s
    if m[WD_SUM] < 2.0 * MISFIT_SIGNIFICANCE ** 2:
        return None
    a = -views.theta
    mean_e2 = (m[YY] + 2.0 * a @ views.mis_b[0] + a @ _symmetric(views.mis_A) @ a) / m[W_SUM]
    mean_de2 = (m[DYY] + 2.0 * a @ views.mis_b[1] + a @ _symmetric(views.mis_D) @ a) / m[WD_SUM]
    noise = 0.5 * max(mean_de2, 0.0)
    misfit = mean_e2 - noise
    n_eff = m[W_SUM] ** 2 / m[W2_SUM]
    if not math.isfinite(misfit):
        return None
    return float(misfit) if misfit > MISFIT_SIGNIFICANCE * noise / math.sqrt(n_eff) else 0.0


def _symmetric(upper):
    """The symmetric matrix whose upper triangle ``upper`` holds (the sums keep that one only)."""
    return np.triu(upper) + np.triu(upper, 1).T


def remembered(views, d, dd):
    """Whether depth ``d`` and rate ``dd`` lie within :data:`REMEMBERED_SPREAD` standard
    deviations of the mean depth and rate of the samples the sums remember (for a sinusoid that
    spans its whole range; for a ramp, the depths of the last memory's samples)."""
    m = views.mis_s
    if not m[W_SUM] > 0.0:
        return False
    for value, total, square in ((d, m[D_SUM], m[D2_SUM]), (dd, m[V_SUM], m[V2_SUM])):
        mean = total / m[W_SUM]
        spread = math.sqrt(max(square / m[W_SUM] - mean * mean, 0.0))
        if not abs(value - mean) <= REMEMBERED_SPREAD * spread * (1.0 + 1e-9) + 1e-12 * abs(mean):
            return False
    return True


def next_terms_interval(views, phi, psi, z, prediction=False):
    """``(lo, hi)``: the interval ``F_e +- z sd`` of the force at a point whose regressors are
    ``phi`` and ``psi`` by the weighted least squares of ``y`` on ``[phi, psi]`` over the samples
    the misfit sums remember (weights ``w``, memory :data:`MISFIT_MEMORY`), with ``sd^2 = s^2 x^T
    M^+ x (sum w^2 / sum w)`` (the sandwich ``M^-1 (sum w^2 x x^T) M^-1`` of weighted least
    squares where the regressors' spread does not trend over the memory: a periodic motion, not a
    ramp, whose points outside what the sums remember :func:`remembered` leaves out), ``s^2``
    the weighted residual variance on ``N_eff - p - 2`` degrees of freedom and ``M^+`` the
    pseudo-inverse of the normal matrix in unit-diagonal scaling (a direction the samples leave
    undetermined is left out: the estimate's own interval, from its prior, holds it), both by
    :func:`huntcrossley.estimators.uncertainty.data_step` from a zero start. With
    ``prediction``, ``s^2`` added. None before ``N_eff`` reaches ten per coefficient (with
    memory 1000, never for 99 Chebyshev terms or more) or where the numbers are not finite."""
    m, q = views.mis_s, views.mis_q
    p = phi.shape[0]
    k = p + 2
    if m[W_SUM] <= 0.0 or m[W_SUM] ** 2 / m[W2_SUM] < 10.0 * k:
        return None
    n_eff = m[W_SUM] ** 2 / m[W2_SUM]
    M = np.empty((k, k))
    M[:p, :p] = _symmetric(views.mis_A)
    M[p:, :p] = views.mis_c
    M[:p, p:] = views.mis_c.T
    M[p:, p:] = [[q[2], q[3]], [q[3], q[4]]]
    r = np.concatenate([views.mis_b[0], q[:2]])
    got = uncertainty.data_step(M, M * (m[W2_SUM] / m[W_SUM]), r, 1.0)
    if got is None:
        return None
    theta, cov = got
    s2 = max(m[YY] - r @ theta, 0.0) / m[W_SUM] * n_eff / (n_eff - k)
    x = np.concatenate([phi, psi])
    var = s2 * (x @ cov @ x) + (s2 if prediction else 0.0)
    force = float(x @ theta)
    if not (math.isfinite(var) and math.isfinite(force)):
        return None
    half = z * math.sqrt(max(var, 0.0))
    return force - half, force + half
