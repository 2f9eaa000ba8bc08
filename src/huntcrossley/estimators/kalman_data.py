"""The data's own information about the joint Kalman filters' parameters, gathered as they run:
the source of their intervals (:meth:`~huntcrossley.estimators.kalman_common.JointKalman.interval`;
docs/estimators.md, "Uncertainty").

Each accepted sample adds the gradient ``J`` of the law in the centred parameters
``theta = (K c^n, B c^n, n)`` at the measured depth and rate and the prior estimate, and its
Gauss-Newton working response ``z = force - F + J theta``, to exponentially forgetting sums over
the last ``FIT_MEMORY`` samples (weights ``w = lambda^age``; when the filter starts, the samples
its start was fitted to come first, each linearised at the start): ``M = sum w J J^T``,
``M2 = sum w^2 J J^T`` and ``u = sum w J z``. From them, on demand, one Gauss-Newton step from the
filter's estimate and the step's sandwich covariance
(:func:`~huntcrossley.estimators.uncertainty.data_step`). About 30 multiply-adds a sample.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper
from huntcrossley.estimators import uncertainty
from huntcrossley.model.law import hc_gradient_ln

__all__ = ["FIT_MEMORY", "fit_accumulate", "fit_reset", "fit_sample", "hc_information"]

#: the memory (samples) of the data's information: at least the filters' own under their default
#: drift, which remember tens of seconds. Longer is the safe side: where the window is longer the
#: step's outer product makes up the filter's lesser precision on average; where shorter, the
#: window's variance is that of fewer data than the filter's and the step adds its own noise on
#: top (2000 samples made the intervals of a 20 s record twice too wide, z's sd 0.4,
#: ``benchmarks/calibration.py --duration``)
FIT_MEMORY = 20000.0


@helper
def fit_reset(s):
    """Forget the data's information (a start, a change of material)."""
    for i in range(3):
        s.fit_u[i] = 0.0
        for j in range(3):
            s.fit_M[i, j] = 0.0
            s.fit_M2[i, j] = 0.0


@helper
def fit_sample(s, x, dd, force, Kc, Bc, n):
    """A sample's gradient of the law in ``(K c^n, B c^n, n)`` at the centred log depth
    ``x = ln(d / c)``, the rate ``dd`` and the prior estimate, and its working response
    ``force - F + J theta`` (``= force + J_n n``: the law is linear in K c^n and B c^n), into
    ``s.fit_j``; :func:`fit_accumulate` adds them in once the update is accepted."""
    _, j0, j1, j2 = hc_gradient_ln(x, dd, Kc, Bc, n)
    s.fit_j[0], s.fit_j[1], s.fit_j[2] = j0, j1, j2
    s.fit_j[3] = force + j2 * n


@helper
def fit_accumulate(s):
    """Add the sample held in ``s.fit_j`` to ``M``, ``M2`` and ``u`` (module docstring)."""
    lam = 1.0 - 1.0 / FIT_MEMORY
    lam2 = lam * lam
    for i in range(3):
        ji = s.fit_j[i]
        s.fit_u[i] = lam * s.fit_u[i] + ji * s.fit_j[3]
        for j in range(3):
            jj = ji * s.fit_j[j]
            s.fit_M[i, j] = lam * s.fit_M[i, j] + jj
            s.fit_M2[i, j] = lam2 * s.fit_M2[i, j] + jj


def hc_information(v, log_params):
    """(K, B, n) of a filter's estimate and the information about them in the data it used: one
    Gauss-Newton step from the estimate in K, B, n over the sums
    (:func:`~huntcrossley.estimators.uncertainty.data_step`), its sandwich covariance (``sigma^2``
    the running mean squared prediction error) plus the step's outer product (the estimate's lag
    behind the data), inverted; the same with B held (K and n judged given B where B is not
    identified), None where that step does not exist; and the data's ``sum J J^T`` (whether the
    rate varies, which the lag's correlation of K and B hides). None where the data give no step.

    ``v`` is the filter's state (``x``, ``ln_c``, the sums ``fit_M``, ``fit_M2``, ``fit_u``,
    ``resid_var``); ``log_params`` whether ``x`` holds ``ln(K c^n)``, ``ln(B c^n)``.
    """
    x, ln_c = v.x, v.ln_c[0]
    n = x[4]
    Kc, Bc = (math.exp(x[2]), math.exp(x[3])) if log_params else (x[2], x[3])
    shift = math.exp(-n * ln_c)
    values = np.array([Kc * shift, Bc * shift, n])
    # the data's sums are in (K c^n, B c^n, n); T = their derivatives in (K, B, n)
    T = np.array([[1.0 / shift, 0.0, Kc * ln_c], [0.0, 1.0 / shift, Bc * ln_c], [0.0, 0.0, 1.0]])
    M, M2 = T.T @ v.fit_M @ T, T.T @ v.fit_M2 @ T
    score = T.T @ (v.fit_u - v.fit_M @ np.array([Kc, Bc, n]))
    got = uncertainty.data_step(M, M2, score, v.resid_var[0])
    if got is None:
        return None
    step, cov = got
    info = uncertainty.information_of(cov + np.outer(step, step))

    def given_b():  # needed only where B is not identified
        if abs(step[1]) > uncertainty.quantile(0.999) * math.sqrt(max(cov[1, 1], 0.0)):
            # the data rule the filter's B out (after a change it did not see, say): K and n
            # given that B would be judged where the data are not; so their marginals, B decoupled
            return _b_decoupled(cov + np.outer(step, step), M)
        held = uncertainty.data_step(M, M2, score, v.resid_var[0], keep=(0, 2))
        return None if held is None else uncertainty.information_of(cov + np.outer(held[0], held[0]))

    return values, info, given_b, M


def _b_decoupled(cov, M):
    """The information of ``cov`` (in K, B, n) with B made independent of ``K + v B`` and n, ``v``
    the rate the data ``M`` weigh (:func:`~huntcrossley.estimators.uncertainty.identify`'s): its
    K and n given B are then their marginals."""
    rate = uncertainty.absorbing_rate(M)
    A, A_inv = uncertainty.from_absorbed(rate), uncertainty.from_absorbed(-rate)
    cov_u = A_inv @ cov @ A_inv.T
    cov_u[0, 1] = cov_u[1, 0] = cov_u[1, 2] = cov_u[2, 1] = 0.0
    return uncertainty.information_of(A @ cov_u @ A.T)
