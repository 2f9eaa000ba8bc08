"""Gradient descent on the Hunt-Crossley law's squared force error over a tapped delay line (paper
section III, Table I).

The cost over the window's samples, ``r = sum_k (h_k - F_k)^2`` with ``F = d^n (K + B dd)`` (eq.
(1)); at each sample ``iterations`` steepest-descent steps (:func:`gd_descend`) from the previous
estimate, along the gradient scaled by the magnitude scaling ``S``, with the paper's step length
``J^T J / J^T H J`` (section III) in scaled coordinates. The window, its data-driven start and the
scaling (the descent runs in the centred coordinates ``[K c^n, B c^n, n]``, each scaled by the
inverse RMS of its derivative) are :mod:`~huntcrossley.estimators.window`'s. ``window=1,
iterations=1000, theta0=(100, 100, 1)`` is the paper's setting (docs/estimators.md: why the
default deviates).
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper
from huntcrossley._validate import positive_int
from huntcrossley.estimators._base import register
from huntcrossley.estimators.loops import window_kernels
from huntcrossley.estimators.window import (
    GRADIENT,
    WindowEstimator,
    scale2_of,
    start_of,
)
from huntcrossley.model.law import hc_curvature, hc_gradient_ln

__all__ = ["GradientDescent", "gd_descend"]


@helper
def gd_descend(theta, ln_d, dd, h, count, iterations, scale2_K, scale2_B, scale2_n, ln_c):
    """Steepest descent on ``r = sum_k (h_k - F_k)^2`` over the first ``count`` samples, in place.

    Each step goes along ``v = S grad r`` (``S = diag(scale^2)``, the magnitude scaling) with the
    length ``alpha = (g^T S g) / (g^T S H S g)``: the paper's ``J^T J / J^T H J`` (section III) in
    scaled coordinates (J the gradient, H the Hessian of the cost). Where H is not positive along
    the step (far from the solution ``-2 e d2F`` can win) its Gauss-Newton part
    ``2 sum grad F grad F^T`` is used. Stops early only when a step no longer changes theta beyond
    round-off. The coordinates are ``[K c^n, B c^n, n]`` with ``ln c = ln_c`` (0: plain
    ``[K, B, n]``); the law is the same, ``F = (d / c)^n (K c^n + B c^n dd)``.
    """
    centre_n = math.exp(theta[2] * ln_c)
    K, B, n = theta[0] * centre_n, theta[1] * centre_n, theta[2]
    for _ in range(iterations):
        g0 = g1 = g2 = 0.0
        for k in range(count):
            F, jK, jB, jn = hc_gradient_ln(ln_d[k] - ln_c, dd[k], K, B, n)
            e = h[k] - F
            g0 -= 2.0 * e * jK
            g1 -= 2.0 * e * jB
            g2 -= 2.0 * e * jn
        vK, vB, vn = scale2_K * g0, scale2_B * g1, scale2_n * g2
        num = g0 * vK + g1 * vB + g2 * vn
        gn_curv = 0.0
        full_curv = 0.0
        for k in range(count):
            F, jK, jB, jn = hc_gradient_ln(ln_d[k] - ln_c, dd[k], K, B, n)
            e = h[k] - F
            fv = jK * vK + jB * vB + jn * vn
            gn_curv += 2.0 * fv * fv
            full_curv += 2.0 * fv * fv - 2.0 * e * hc_curvature(ln_d[k] - ln_c, dd[k], jK, F, vK, vB,
                                                                 vn)
        den = full_curv if full_curv > 0.0 else gn_curv
        if not (den > 0.0 and num > 0.0):
            break  # at a stationary point
        alpha = num / den
        if (abs(alpha * vK) <= 1e-15 * abs(K) and abs(alpha * vB) <= 1e-15 * abs(B)
                and abs(alpha * vn) <= 1e-15 * abs(n)):
            break  # converged to round-off: further steps change nothing (and turn subnormal)
        K -= alpha * vK
        B -= alpha * vB
        n -= alpha * vn
    centre_n = math.exp(n * ln_c)
    theta[0], theta[1], theta[2] = K / centre_n, B / centre_n, n


@helper
def _solve(s, g, count):
    """``iterations`` steps of gradient descent (:func:`gd_descend`) over the window's first ``count``
    samples, from the current estimate."""
    gd_descend(s.theta, s.window[0], s.window[1], s.window[2], count, int(g.iterations),
               s.descent[0], s.descent[1], s.descent[2], s.descent[3])


_KERNELS = window_kernels(_solve, module=__name__, name="GradientDescent")


@register
class GradientDescent(WindowEstimator):
    """Gradient descent on ``r = (h - F)^2`` over [K, B, n] (paper III, Table I).

    At each sample, ``iterations`` steps of :func:`gd_descend` from the previous estimate, on the
    cost summed over the last ``window`` samples. ``window=1, iterations=1000,
    theta0=(100, 100, 1)`` is the paper's setting; the default deviates (500 samples, 5 steps, a
    data-driven start and scaling, module docstring) because single-sample descent only tracks
    the curved manifold ``F(theta) = h`` and does not identify K, B, n in 20 s
    (docs/estimators.md); the window is the paper's own fix for LM.

    Parameters
    ----------
    theta0 : sequence of 3 floats, optional
        Initial [K, B, n]; by default from the first samples (the paper's: [100, 100, 1]).
    iterations : int
        Descent steps per sample (paper: 1000).
    scale : sequence of 3 floats, optional
        Magnitude scaling of K, B, n: the descent is made in ``theta / scale``. By default from
        the first samples, in centred coordinates (module docstring).
    window : int
        Samples in the cost (paper: 1).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "gradient_descent"
    description = "steepest descent on the squared force error, step J^T J / J^T H J, over a window"
    paper_row = "Gradient Descent"
    study_note = ("500-sample window, 5 steps (the paper's single sample does not identify "
                  "K, B, n in 20 s; docs/estimators.md)")
    _kernels = _KERNELS

    def __init__(self, *, theta0=None, iterations=5, scale=None, window=500, strict=False):
        self.theta0 = start_of(theta0)
        self.iterations = positive_int("iterations", iterations)
        self.window_size = positive_int("window", window)
        self._scale2 = scale2_of(scale)
        self._settings = {"method": GRADIENT, "iterations": self.iterations}
        super().__init__(strict=strict)
