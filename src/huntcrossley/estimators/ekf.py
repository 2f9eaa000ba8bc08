"""The extended Kalman filter on the joint state and parameters (paper section III, Table I), and
the paper's own formulation of it.

Augmented state ``x = [d, dd, K, B, n]`` (``ln K``, ``ln B`` with ``log_params``; centred, with
``scale_free``: :mod:`~huntcrossley.estimators.kalman_common`). The transition is the
constant-rate model, ``d_k = d_{k-1} + dd_{k-1} dt``, the rest constant:

    predict   ``xp = F x``,   ``Pp = F P F^T + Q``,   ``F = I + dt e_0 e_1^T``;
    measure   ``z = [F, d, (dd)]``,  ``h(x) = [d^n (K + B dd), d, (dd)]`` (eq. (1)),
              ``H = dh/dx`` at the prior,  ``C = Pp H^T``,  ``S = H C + R``;
    update    ``G = C S^-1``,  ``x = xp + G (z - h(xp))``,  ``P = Pp - G C^T``

(the update shared with the UKF: :func:`~huntcrossley.estimators.kalman_common.measurement_update`;
the test of each sample before it: ``begin_sample``).
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper
from huntcrossley.estimators._base import Variant, register
from huntcrossley.estimators.kalman_common import (
    NX,
    PAPER_FORM,
    PAPER_FORM_NOTE,
    JointKalman,
    begin_sample,
    centred_params,
    measurement_update,
    record_theta,
    unpack_kalman,
)
from huntcrossley.estimators.kalman_restart import after_update
from huntcrossley.estimators.loops import kalman_kernels
from huntcrossley.model.law import hc_gradient_ln, hc_motion_gradient

__all__ = ["EKF", "PaperEKF"]


@helper
def _ekf_update(s, g, d, dd, force):
    """One EKF step: predict with ``F = I + dt e_0 e_1^T`` (``xp = F x``, ``Pp = F P F^T + Q``),
    then the measurement update linearised at the prior, ``H = dh/dx``, ``C = Pp H^T``,
    ``S = H C + R``."""
    log_params = g.log_params != 0.0
    m = int(g.m)
    status, predicted, proceed, _ = begin_sample(s, g, d, dd, force, log_params)
    if not proceed:
        return status, predicted
    # predict: row 0 of F P gains dt row 1, then column 0 of (F P) F^T likewise
    for i in range(NX):
        s.xp[i] = s.x[i]
        for j in range(NX):
            s.Pp[i, j] = s.P[i, j]
    s.xp[0] += g.dt * s.x[1]
    for j in range(NX):
        s.Pp[0, j] += g.dt * s.P[1, j]
    for i in range(NX):
        s.Pp[i, 0] += g.dt * s.Pp[i, 1]
        s.Pp[i, i] += s.q[i]
    # h(xp) and its Jacobian H (3 x 5; the rate's row is switched off in measurement_update if unused)
    Kc, Bc, n = centred_params(s.xp, log_params)
    ln_c = s.ln_c[0]
    xd, xv = s.xp[0], s.xp[1]
    for a in range(3):
        for j in range(NX):
            s.H[a, j] = 0.0
    F = 0.0
    if xd > 0.0:
        # the law in the centred coordinates: d^n -> (d / c)^n, K -> K c^n, B -> B c^n
        F, dF_dK, dF_dB, dF_dn = hc_gradient_ln(math.log(xd) - ln_c, xv, Kc, Bc, n)
        s.H[0, 0], s.H[0, 1] = hc_motion_gradient(xd, xv, Bc, n, dF_dK, F)
        s.H[0, 2] = dF_dK * (Kc if log_params else 1.0)  # dF/d(ln K c^n) = K d^n
        s.H[0, 3] = dF_dB * (Bc if log_params else 1.0)
        s.H[0, 4] = dF_dn
    s.zp[0], s.zp[1], s.zp[2] = F, xd, xv
    s.H[1, 0] = 1.0
    s.H[2, 1] = 1.0
    # C = Pp H^T (5 x 3), S = H C + R (3 x 3); rows 1 and 2 of H pick d and dd out of the state,
    # so their columns of C are columns 0 and 1 of Pp, and their rows of H C rows 0 and 1 of C
    for i in range(NX):
        acc = 0.0
        for k in range(NX):
            acc += s.Pp[i, k] * s.H[0, k]
        s.C[i, 0] = acc
        s.C[i, 1] = s.Pp[i, 0]
        s.C[i, 2] = s.Pp[i, 1]
    for c in range(3):
        acc = 0.0
        for k in range(NX):
            acc += s.H[0, k] * s.C[k, c]
        s.S_work[0, c] = acc
        s.S_work[1, c] = s.C[0, c]
        s.S_work[2, c] = s.C[1, c]
    for a in range(3):
        s.S_work[a, a] += s.r[a]
    return after_update(s, g, measurement_update(s, m, log_params)), predicted



_KERNELS = kalman_kernels(unpack_kalman, _ekf_update, record_theta, module=__name__,
                          name="EKF")


@register
class EKF(JointKalman):
    """Extended Kalman filter on ``x = [d, dd, K, B, n]`` (paper III, Table I; module docstring).

    Parameters
    ----------
    theta0 : sequence of 3 floats, optional
        Initial [K, B, n] (``scale_free=False`` only; default the paper's [100, 100, 1]).
    dt : float
        Sample period (s).
    p0, q : sequence of floats, optional
        Prior and process noise variances: with ``scale_free=False``, of the whole state, in its
        units (5 each); with ``scale_free``, the old names of ``p0_log`` and ``q_log``.
    r : sequence of 3 floats, optional
        Measurement noise variances of force, depth and rate (N^2, m^2, (m/s)^2) with
        ``scale_free=False``; with ``scale_free``, the old name of ``r_rel``.
    p0_log, q_log : sequence of 3 floats, optional
        With ``scale_free``: the prior and the drift per sample of the parameters ``ln(K c^n)``,
        ``ln(B c^n)``, ``n``, variances in log units (defaults ``P0_RELATIVE``, ``Q_RELATIVE``).
    r_rel : sequence of 3 floats, optional
        With ``scale_free``: the noise of force, depth and rate, standard deviations relative to
        their RMS over the held samples (default ``R_RELATIVE``).
    log_params, use_rate : bool
        Formulation options (module docstring). ``False, False`` is the paper's formulation.
    scale_free : bool
        Learn the start, a centre and the tuning's scales from the first samples (module
        docstring).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "ekf"
    description = "extended Kalman filter on [d, dd, ln K, ln B, n] with the rate measured"
    paper_row = "EKF"
    _kernels = _KERNELS

    def __init__(self, *, theta0=None, dt=1e-3, p0=None, q=None, r=None, p0_log=None, q_log=None,
                 r_rel=None, log_params=True, use_rate=True, scale_free=True, strict=False):
        super().__init__(theta0=theta0, dt=dt, p0=p0, q=q, r=r, p0_log=p0_log, q_log=q_log,
                         r_rel=r_rel, log_params=log_params, use_rate=use_rate,
                         scale_free=scale_free, strict=strict)



@register
class PaperEKF(Variant, EKF):
    """:class:`EKF` in the paper's own formulation (section III): K, B in the state as they are,
    only F and d measured; the default tuning mapped to linear units."""

    name = "ekf_paper"
    description = "the EKF as the paper formulates it: [d, dd, K, B, n], only F and d measured"
    variant_of = "ekf"
    variant_settings = PAPER_FORM
    study_note = PAPER_FORM_NOTE

