"""Quad Poly: the Hunt-Crossley law with ``d^n`` replaced by a quadratic, by RLS (paper section III,
Table I; after Schindeler & Hashtrudi-Zaad 2018).

The law, eq. (1), ``F = d^n (K + B dd)``, with ``d^n ~ c1 d + c2 d^2`` (no constant term, since
``d^n`` vanishes at 0):

    ``F ~ a1 d + a2 d^2 + (b1 d + b2 d^2) dd = phi^T theta``,
    ``phi = [d, d^2, d dd, d^2 dd]``,   ``theta = [a1, a2, b1, b2]``   (``a = K c``, ``b = B c``).

theta is learned by the engine's recursive update (:mod:`~huntcrossley.estimators.regression`:
directional forgetting, measurement variance ``r`` relative to the squared RMS force); the prior is
``p0`` times the square of each entry's natural scale (the RMS force over the centre depth to the
power of the entry's degree in d, over the RMS rate for the damping entries). The prediction is
``phi^T theta``.

K, B, n (:func:`quadpoly_to_hc`) come from fitting ``K d^n`` to the stiffness polynomial and
``B d^n`` to the damping polynomial in log space over the depth range used so far (16 log-spaced
depths; the range trimmed of strays, :func:`~huntcrossley.estimators.regression.robust_depth_range`):
``ln(a1 d + a2 d^2) = ln K + n ln d``. The exported model is that Hunt-Crossley law.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop
from huntcrossley.estimators._base import register
from huntcrossley.estimators.loops import linear_kernels
from huntcrossley.estimators.regression import (
    QUADPOLY,
    LinearRegression,
    correct_force,
    learn_scales,
    linear_prediction,
    robust_depth_range,
    start_prior,
    unpack_linear,
)
from huntcrossley.model.vector import export_hc

__all__ = ["QuadPoly", "quadpoly_regressor", "quadpoly_to_hc"]


@helper
def quadpoly_regressor(phi, d, dd, force):
    """Fill ``phi = [d, d^2, d dd, d^2 dd]``; return ``y = F``."""
    phi[0] = d
    phi[1] = d * d
    phi[2] = d * dd
    phi[3] = d * d * dd
    return force


@helper
def quadpoly_to_hc(a1, a2, b1, b2, lo, hi):
    """K, B, n of Quad Poly's ``theta = [a1, a2, b1, b2]``: ``ln(a1 d + a2 d^2) = ln K + n ln d``
    by least squares over the 16 log-spaced depths of ``[lo, hi]`` where the polynomial is
    positive, then ``ln B = mean(ln(b1 d + b2 d^2) - n ln d)`` over those where the damping one is.
    Never NaN: with fewer than two positive points K = 0, n = 1 (and B = 0 likewise)."""
    points = 16
    if not (hi > 0.0 and lo <= hi):
        return 0.0, 0.0, 1.0
    lo = min(lo, hi / 1.5)  # a usable spread even when the depth barely varied
    step = math.log(hi / lo) / (points - 1)
    count = s_d = s_dd = s_k = s_kd = 0.0
    for j in range(points):
        ln_d = math.log(lo) + j * step
        depth = math.exp(ln_d)
        stiff = a1 * depth + a2 * depth * depth
        if stiff > 0.0:
            ln_k = math.log(stiff)
            count += 1.0
            s_d += ln_d
            s_dd += ln_d * ln_d
            s_k += ln_k
            s_kd += ln_k * ln_d
    if count < 2.0:
        return 0.0, 0.0, 1.0
    mean_d = s_d / count
    n = (s_kd - s_k * mean_d) / (s_dd - s_d * mean_d)
    K = math.exp(s_k / count - n * mean_d)
    count_b = s_b = 0.0
    for j in range(points):
        ln_d = math.log(lo) + j * step
        depth = math.exp(ln_d)
        damp = b1 * depth + b2 * depth * depth
        if damp > 0.0:
            count_b += 1.0
            s_b += math.log(damp) - n * ln_d
    B = math.exp(s_b / count_b) if count_b >= 2.0 else 0.0
    return K, B, n


@loop
def _quadpoly_hc(theta_rows, ranges, K, B, n):
    """:func:`quadpoly_to_hc` per row, each with its own depth range."""
    for k in range(theta_rows.shape[0]):
        K[k], B[k], n[k] = quadpoly_to_hc(theta_rows[k, 0], theta_rows[k, 1], theta_rows[k, 2],
                                          theta_rows[k, 3], ranges[k, 0], ranges[k, 1])


@helper
def _initialise(s, g, p):
    """From the held samples: the record's scales and the prior (module docstring)."""
    force, centre, deepest, rate = learn_scales(s)
    for i in range(p):
        scale = force / centre ** (1 + i % 2) / (rate if i >= 2 else 1.0)
        s.P0[i] = g.p0 * scale * scale
    start_prior(s, p)


@helper
def _learn(s, g, d, dd, force, p):
    """One screened sample: the regressor, the prediction ``phi^T theta``, then the engine's
    correction with the measurement variance ``r`` times the squared RMS force."""
    y = quadpoly_regressor(s.phi, d, dd, force)
    s.psi[0] = d * d * d  # the next terms, for the model error's interval
    s.psi[1] = d * d * d * dd
    predicted = linear_prediction(s.phi, s.theta, p)
    return correct_force(s, g, y, d, dd, force, p), predicted


@helper
def _force(s, d, dd, p):
    """The force of the current estimate, ``phi(d, dd)^T theta``."""
    quadpoly_regressor(s.work[1], d, dd, 0.0)
    return linear_prediction(s.work[1], s.theta, p)


@loop
def _export(buf, size, model):
    """The model vector of the current estimate: the Hunt-Crossley law its polynomials imply."""
    s, _ = unpack_linear(buf, len(size))
    t = s.theta
    lo, hi = robust_depth_range(s.depth_stats)
    K, B, n = quadpoly_to_hc(t[0], t[1], t[2], t[3], lo, hi)
    export_hc(model, K, B, n)


_KERNELS = linear_kernels(_initialise, _learn, _force, _export, module=__name__,
                          name="QuadPoly")


@register
class QuadPoly(LinearRegression):
    """Quadratic-polynomial linearisation by RLS (after Schindeler & Hashtrudi-Zaad 2018; paper
    III, Table I).

    The method's idea: replace the nonlinear depth term ``d^n`` by a quadratic polynomial in the
    penetration, here ``d^n ~ c1 d + c2 d^2`` (no constant term, since ``d^n`` vanishes at 0), so
    ``F ~ a1 d + a2 d^2 + (b1 d + b2 d^2) dd`` is linear in ``theta = [a1, a2, b1, b2]``
    (``a = K c``, ``b = B c``). K, B, n are recovered by fitting ``K d^n`` to the stiffness
    polynomial and ``B d^n`` to the damping polynomial in log space over the depth range used so
    far (16 log-spaced depths; the range trimmed of strays): ``ln(a1 d + a2 d^2) = ln K + n ln d``.

    Parameters
    ----------
    forgetting, p0, r, strict
        As for :class:`ChebyshevRLS`.
    """

    name = "quadpoly"
    description = "HC law with d^n replaced by a quadratic c1 d + c2 d^2, by RLS with forgetting"
    paper_row = "Quad Poly"
    figure = 3
    study_note = ("regressor derived here (d^n ~ c1 d + c2 d^2), forgetting 0.998 (the paper gives "
                  "none); its fixed-fit floor is {floor:.2e}")
    #: the forgetting factor of the section III study: the paper gives none, and Table I's force
    #: MSE lies between this regressor's with the default and with this shorter memory, the
    #: largest factor of ``benchmarks/quadpoly_forgetting.py``'s at or below it
    study_forgetting = 0.998
    parameter_names = ("a1", "a2", "b1", "b2")
    #: judged in the battery by its force error against its regressor's optimum, not by K, B, n
    judged_on = "force"
    _kind = QUADPOLY
    _kernels = _KERNELS

    def __init__(self, *, forgetting=0.999, p0=1e8, r=1.0, strict=False):
        super().__init__(theta0=np.zeros(4), p0=p0, forgetting=forgetting, r=r, strict=strict)

    _records_ranges = True

    @classmethod
    def study_settings(cls, setup):
        """The section III study's forgetting factor, :attr:`study_forgetting`."""
        return {"forgetting": cls.study_forgetting}

    def _hc_from_theta(self, theta_rows):
        return self._hc_fit(theta_rows, np.broadcast_to(self.depth_range, (len(theta_rows), 2)))

    def _hc_from_record(self, theta_rows, ranges):
        # each row with the depth range used up to its sample, as update() would have reported
        return self._hc_fit(theta_rows, ranges)

    @staticmethod
    def _hc_fit(theta_rows, ranges):
        K, B, n = (np.empty(len(theta_rows)) for _ in range(3))
        _quadpoly_hc(np.ascontiguousarray(theta_rows), np.ascontiguousarray(ranges), K, B, n)
        return K, B, n

    def _design(self, d, dd, force):
        return np.stack([d, d * d, d * dd, d * d * dd], axis=1), force

    def _next_terms(self, d, dd):
        return np.array([d**3, d**3 * dd])

    def regressor_family(self, d, dd):
        """A design matrix spanning this method's regressor family ``[d, d^2, d dd, d^2 dd]`` over
        samples ``d``, ``dd``, each column scaled to order one (for a well-conditioned fixed fit)."""
        d, dd = np.asarray(d, dtype=float), np.asarray(dd, dtype=float)
        v = float(np.sqrt(np.mean(dd**2))) or 1.0
        s = d / float(d.max())
        return np.stack([s, s * s, s * dd / v, s * s * dd / v], axis=1)

    def _not_identified(self):
        return ("Quad Poly's K, B, n are those of the quadratic fitted over the depths visited (their "
                "error follows how far d^n is from a quadratic), not estimates with a sampling "
                "uncertainty")

    def _excitation(self):
        unexcited, why = super()._excitation()
        if not unexcited and self.K == 0.0:
            return True, "the stiffness polynomial is not positive over the depth range"
        return unexcited, why

