"""The unscented Kalman filter on the joint state and parameters (paper section III, Table I), and
the paper's own formulation of it.

The model is the EKF's (:mod:`~huntcrossley.estimators.ekf`): ``x = [d, dd, K, B, n]``, the
constant-rate transition, ``h(x) = [d^n (K + B dd), d, (dd)]`` (eq. (1)). Instead of linearising,
Merwe's scaled sigma points (``2 * 5 + 1``; ``lambda = alpha^2 (5 + kappa) - 5``, weights as
filterpy's ``MerweScaledSigmaPoints``) carry the mean and covariance:

    predict   points of ``(x, P)`` through the transition: ``xp``, ``Pp = sum wc (X - xp)(.)^T + Q``;
    measure   points redrawn from ``(xp, Pp)`` (process noise included, as filterpy does) through
              ``h``: ``zp``, ``S = sum wc (Z - zp)(.)^T + R``, ``C = sum wc (X - xp)(Z - zp)^T``;
    update    ``G = C S^-1``, ``x = xp + G (z - zp)``, ``P = Pp - G C^T``
              (:func:`~huntcrossley.estimators.kalman_common.measurement_update`).
"""

from __future__ import annotations

import numpy as np

from huntcrossley._compile import helper
from huntcrossley._validate import InputError, finite, positive
from huntcrossley.estimators import kalman_common as joint
from huntcrossley.estimators._base import Variant, register
from huntcrossley.estimators.kalman_common import NS, NX
from huntcrossley.estimators.kalman_restart import after_update
from huntcrossley.estimators.loops import kalman_kernels
from huntcrossley.estimators.policy import REJECTED
from huntcrossley.linalg import cholesky
from huntcrossley.model.law import hc_force

__all__ = ["PaperUKF", "UKF"]


@helper
def measure(x, log_params, ln_c, m, out):
    """``h(x) = [F(x), d, (dd)]`` into ``out[:m]``."""
    K, B, n = joint.state_params(x, log_params, ln_c)
    out[0] = hc_force(x[0], x[1], K, B, n)
    out[1] = x[0]
    if m == 3:
        out[2] = x[1]



@helper
def _sigma_points(s, mean, cov, spread):
    """Merwe's points ``mean``, ``mean +- columns of chol(spread cov)`` into ``s.sig``; False if
    ``cov`` is not positive definite."""
    for i in range(NX):
        for j in range(NX):
            s.A[i, j] = spread * cov[i, j]
    if not cholesky(s.A, s.Lx):
        return False
    for j in range(NX):
        s.sig[0, j] = mean[j]
        for i in range(NX):
            s.sig[1 + i, j] = mean[j] + s.Lx[j, i]
            s.sig[1 + NX + i, j] = mean[j] - s.Lx[j, i]
    return True


@helper
def _weighted_mean(wm, points, size, mean):
    """``mean = sum_k wm[k] points[k]`` over the sigma points, the first ``size`` entries."""
    for j in range(size):
        mean[j] = 0.0
    for k in range(NS):
        for j in range(size):
            mean[j] += wm[k] * points[k, j]


@helper
def _weighted_covariance(wc, points, mean, size, noise, dev, cov):
    """``cov = diag(noise) + sum_k wc[k] (points[k] - mean) (points[k] - mean)^T`` over the sigma
    points, the first ``size`` entries (``dev`` scratch)."""
    for i in range(size):
        for j in range(size):
            cov[i, j] = noise[i] if i == j else 0.0
    for k in range(NS):
        for j in range(size):
            dev[j] = points[k, j] - mean[j]
        for i in range(size):
            for j in range(size):
                cov[i, j] += wc[k] * dev[i] * dev[j]


@helper
def _ukf_update(s, g, d, dd, force):
    """One UKF step: Merwe sigma points of (x, P) through the transition give the prior; points
    redrawn from the prior (process noise included, as filterpy does) through the measurement give
    ``zp``, ``S`` and ``C``."""
    log_params = g.log_params != 0.0
    m = int(g.m)
    status, predicted, proceed, _ = joint.begin_sample(s, g, d, dd, force, log_params)
    if not proceed:
        return status, predicted
    if not _sigma_points(s, s.x, s.P, g.spread):
        return REJECTED, predicted
    for k in range(NS):
        s.sig[k, 0] += g.dt * s.sig[k, 1]
    _weighted_mean(s.wm, s.sig, NX, s.xp)
    _weighted_covariance(s.wc, s.sig, s.xp, NX, s.q, s.dx, s.Pp)
    if not _sigma_points(s, s.xp, s.Pp, g.spread):
        return REJECTED, predicted
    for k in range(NS):
        measure(s.sig[k], log_params, s.ln_c[0], m, s.Z[k])
    _weighted_mean(s.wm, s.Z, m, s.zp)
    _weighted_covariance(s.wc, s.Z, s.zp, m, s.r, s.dz, s.S_work)
    for i in range(NX):
        for a in range(m):
            s.C[i, a] = 0.0
    for k in range(NS):
        for i in range(NX):
            for a in range(m):
                s.C[i, a] += s.wc[k] * (s.sig[k, i] - s.xp[i]) * (s.Z[k, a] - s.zp[a])
    return after_update(s, g, joint.measurement_update(s, m, log_params)), predicted



_KERNELS = kalman_kernels(joint.unpack_kalman, _ukf_update, joint.record_theta, module=__name__,
                          name="UKF")


@register
class UKF(joint.JointKalman):
    """Unscented Kalman filter on ``x = [d, dd, K, B, n]`` with Merwe's scaled sigma points (paper
    III, Table I).

    The sigma points for the measurement update are redrawn from the predicted mean and covariance
    (process noise included), as filterpy does.

    Same model and options as :class:`EKF`; ``alpha``, ``beta``, ``kappa`` set the sigma points
    (``lambda = alpha^2 (5 + kappa) - 5``), as in filterpy's ``MerweScaledSigmaPoints``.
    """

    name = "ukf"
    description = "unscented Kalman filter on [d, dd, ln K, ln B, n] with the rate measured"
    paper_row = "UKF"
    _kernels = _KERNELS

    def __init__(self, *, theta0=None, dt=1e-3, p0=None, q=None, r=None, p0_log=None, q_log=None,
                 r_rel=None, log_params=True, use_rate=True, scale_free=True, alpha=0.5, beta=2.0,
                 kappa=0.0, strict=False):
        self.alpha = positive("alpha", alpha)
        if self.alpha > 1.0:  # the scaled set's range (Van der Merwe): 1 is the unscaled set
            raise InputError(f"alpha must be in (0, 1] (the scaling of the sigma points' spread), "
                             f"got {self.alpha:g}")
        kappa, beta = finite("kappa", kappa), finite("beta", beta)
        lam = self.alpha**2 * (NX + kappa) - NX
        spread = NX + lam
        if spread <= 0:
            raise InputError("alpha and kappa give a non-positive sigma-point spread")
        wm = np.full(NS, 0.5 / spread)
        wc = wm.copy()
        wm[0] = lam / spread
        wc[0] = lam / spread + (1 - self.alpha**2 + beta)
        self.spread, self.wm, self.wc = spread, wm, wc
        super().__init__(theta0=theta0, dt=dt, p0=p0, q=q, r=r, p0_log=p0_log, q_log=q_log,
                         r_rel=r_rel, log_params=log_params, use_rate=use_rate,
                         scale_free=scale_free, strict=strict, spread=spread, wm=wm, wc=wc)



@register
class PaperUKF(Variant, UKF):
    """:class:`UKF` in the paper's own formulation (section III), as :class:`PaperEKF`."""

    name = "ukf_paper"
    description = "the UKF as the paper formulates it: [d, dd, K, B, n], only F and d measured"
    variant_of = "ukf"
    variant_settings = joint.PAPER_FORM
    study_note = joint.PAPER_FORM_NOTE
