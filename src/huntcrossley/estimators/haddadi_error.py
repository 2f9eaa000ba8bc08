"""Haddadi's intervals (beyond the paper: docs/estimators.md, "Uncertainty"), its error followed
through each update of :mod:`~huntcrossley.estimators.haddadi`.

The update's ``P`` assumes one noise variance in ``ln F``, but a force's constant noise makes that
of its log vary as ``1 / F^2``, and the linearisation leaves ``ln(1 + z) - z`` out of every
sample: ``P`` scaled by the residual variance is far too narrow on both counts. So the
regression's error ``theta - theta_true`` is followed through each update it makes, ``T = I - k
phi^T`` with the update's gain ``k``: its covariance from the noise, ``C = T C T^T + k k^T e^2``
with each sample's own residual ``e`` (White's heteroscedasticity-consistent sandwich,
recursively, and with whatever weights the forgetting gave: without forgetting it is the batch
least squares' sandwich); the prior's part, transported alike and scaled by the residual variance
as ``P`` is; and the bias, ``beta = T beta + k m`` with ``m`` the sample's misfit, the
linearisation's (at the current B/K, from sums of ``dd^j`` over the series of ``ln(1 + z) - z``
to ``z^5``: :func:`linearisation_bias`) and the log's own, ``-(sigma / F)^2 / 2`` (sigma the
force noise Haddadi estimates). Each parameter's variance carries its bias squared (its mean
squared error), a predicted force's the force's own bias squared. Noise-free, that bias is the
method's error (tests/test_intervals.py).
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, occasional
from huntcrossley.estimators.regression import MISFIT_ORDER

__all__ = ["ERROR_FLOOR2", "linearisation_bias", "linearisation_misfit", "misfit_coefficient",
           "track_error", "transport_error"]

#: the smallest error variance of ln F the innovation test and the tracked error assume (a part
#: per million of the force): on noise-free data the error's covariance would otherwise collapse
#: onto the one direction the data determine least, and read as a confounding
ERROR_FLOOR2 = 1e-12


@helper
def misfit_coefficient(j):
    """``c_j = (-1)^(j+1) / j``, the coefficient of ``z^j`` in ``ln(1 + z) - z`` (``j >= 2``)."""
    return (1.0 if j % 2 else -1.0) / j


def linearisation_bias(log_sums, rate_sums, ratio):
    """theta's bias (module docstring): the log's own, ``log_sums`` (``L``), and the
    linearisation's at the B/K ``ratio``, ``sum_j c_j ratio^j G_j`` over the ``rate_sums``
    ``G_j`` (rows for ``j = 2 .. MISFIT_ORDER``, :func:`misfit_coefficient`)."""
    out = np.array(log_sums, dtype=float)
    for row, j in enumerate(range(2, MISFIT_ORDER + 1)):  # the Python function: nothing to compile
        out += misfit_coefficient.py_func(j) * ratio**j * rate_sums[row]
    return out


@helper
def linearisation_misfit(z):
    """What the linearisation leaves out of ``ln F`` at ``z = (B/K) dd``: ``ln(1 + z) - z``
    by its series to ``z^MISFIT_ORDER`` (:func:`linearisation_bias` sums the bias so)."""
    acc = 0.0
    power = z
    for j in range(2, MISFIT_ORDER + 1):
        power *= z
        acc += misfit_coefficient(j) * power
    return acc


@helper
def track_error(s, g, phi, err, ratio, dd, log_bias, changed, p):
    """The regression's error ``theta - theta_true`` followed through the update just made
    (module docstring), for Haddadi's state ``s`` and settings ``g``. With the gain ``k = w /
    s``, ``s = r + phi^T w`` (``w = P- phi``, left in ``s.work[0]`` by the update), ``T = I - k
    phi^T``: the noise's part of its covariance, ``C = T C T^T + k k^T e^2`` (``e = err r / s -
    m`` the sample's residual after the update, ``err`` its error before, less ``m``, what the
    regression leaves out of ``ln F`` here at the estimate's B/K, ``ratio``, the rate clipped to
    the validity range there); the prior's, in the units of ``r`` as ``P`` is, ``R = T R- T^T``
    (``R-`` reopened and drifted as ``P`` was); and the sums the bias is formed from at the
    current B/K (:func:`linearisation_bias`): ``G_j = T G_j + k dd^j`` and the log's own bias,
    ``L = T L + k log_bias``."""
    w = s.work[0]
    denom = g.r
    for i in range(p):
        denom += phi[i] * w[i]
    # the rate within the validity range at this B/K, where the series holds (the partial
    # start's regression beside is not gated by it)
    if abs(ratio * dd) > g.z_max:
        dd = math.copysign(g.z_max / abs(ratio), dd)
    # the sample's noise as its residual after the update (before it, the error holds the
    # estimate's own, which the prior's part carries already)
    e = err * g.r / denom - linearisation_misfit(ratio * dd) - log_bias
    transport_error(s.err_cov, s.err_prior, s.err_bias, s.err_moments, s.tmp[0], s.P0, changed,
                    phi, w, denom, max(e * e, ERROR_FLOOR2), log_bias, dd, s.work[1], p)


@occasional
def transport_error(C, R, L, G, drift, P0, changed, phi, w, denom, noise, log_bias, dd, a, p):
    """:func:`track_error`'s transports, ``T = I - k phi^T``, ``k = w / denom``: ``R`` reopened
    (``P0`` where ``changed``) and drifted (``drift``) as ``P`` was, then ``T R T^T``; ``C = T C
    T^T + k k^T noise``; ``L = T L + k log_bias``; ``G_j = T G_j + k dd^j`` (``a`` scratch).
    Called, not inlined: it is most of the method's compiled code; its arrays, not the state,
    passed (the state's many fields made each call cost more than the update)."""
    for i in range(p):
        R[i, i] += drift[i] + (P0[i] if changed else 0.0)
    _transport_covariance(C, phi, w, denom, noise, a, p)
    _transport_covariance(R, phi, w, denom, 0.0, a, p)
    _transport(L, phi, w, denom, log_bias, p)
    power = dd
    for j in range(MISFIT_ORDER - 1):
        power *= dd
        _transport(G[j], phi, w, denom, power, p)


@helper
def _transport_covariance(M, phi, w, denom, noise, a, p):
    """``M = (I - k phi^T) M (I - k phi^T)^T + k k^T noise``, ``k = w / denom``, in place (``a``
    scratch for ``M phi``); written to both triangles, so M stays exactly symmetric."""
    c = 0.0
    for i in range(p):
        acc = 0.0
        for j in range(p):
            acc += M[i, j] * phi[j]
        a[i] = acc
        c += phi[i] * acc
    for i in range(p):
        ki = w[i] / denom
        for j in range(i, p):
            kj = w[j] / denom
            value = M[i, j] - ki * a[j] - a[i] * kj + ki * kj * (c + noise)
            M[i, j] = value
            M[j, i] = value


@helper
def _transport(v, phi, w, denom, drive, p):
    """``v = (I - k phi^T) v + k drive``, ``k = w / denom``, in place."""
    proj = 0.0
    for i in range(p):
        proj += phi[i] * v[i]
    for i in range(p):
        v[i] += w[i] / denom * (drive - proj)
