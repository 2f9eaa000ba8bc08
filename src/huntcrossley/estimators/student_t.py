"""The Student-t CDF, compiled (the ``bayes`` posterior's marginals are mixtures of Student-t's:
:mod:`~huntcrossley.estimators.posterior_kernels`).

With ``nu`` degrees of freedom it is ``1 - I_x(nu / 2, 1 / 2) / 2`` at ``z > 0``, ``x = nu / (nu +
z^2)``, with ``I`` the regularised incomplete beta function, evaluated by its continued fraction
(modified Lentz; the fraction of ``I_{1-x}(b, a)`` where ``x`` lies beyond ``(a + 1) / (a + b +
2)``, where the other converges slowly). Beyond :data:`EXPANDED_DOF` degrees of freedom it is the
first-order expansion about the normal, ``Phi(z) - phi(z) (z^3 + z) / (4 nu)``, within 3e-7 there
at a fraction of the cost. ``tests/test_bayes.py`` checks both against closed forms and scipy's
``stdtr``.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop, occasional

__all__ = ["EXPANDED_DOF", "t_cdf", "t_cdf_at"]

#: from these degrees of freedom on, the Student-t CDF is its expansion about the normal
EXPANDED_DOF = 1000.0
_SQRT2, _SQRT2PI = math.sqrt(2.0), math.sqrt(2.0 * math.pi)
_TINY = 1e-300  # Lentz's guard against a zero denominator
_LOG_SQRT_PI = 0.5 * math.log(math.pi)


@helper
def _beta_fraction(a, b, x):
    """The continued fraction of ``I_x(a, b)`` (``I_x = x^a (1 - x)^b / (a B(a, b))`` times it)."""
    d = 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    c, h = 1.0, d
    for m in range(1, 400):
        m2 = 2.0 * m
        for coefficient in (m * (b - m) * x / ((a - 1.0 + m2) * (a + m2)),
                            -(a + m) * (a + b + m) * x / ((a + m2) * (a + 1.0 + m2))):
            d = 1.0 + coefficient * d
            d = 1.0 / (d if abs(d) > _TINY else _TINY)
            c = 1.0 + coefficient / c
            c = c if abs(c) > _TINY else _TINY
            h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            break
    return h


@helper
def t_cdf_at(nu, z):
    """The Student-t CDF with ``nu`` degrees of freedom at ``z`` (module docstring)."""
    if abs(z) > 1e150:  # 0 or 1 in double precision (and z^2 would overflow)
        return 1.0 if z > 0.0 else 0.0
    if nu >= EXPANDED_DOF:
        if abs(z) > 40.0:  # the normal's tail is below 1e-300 (and phi(z) z^3 would be 0 inf)
            return 1.0 if z > 0.0 else 0.0
        return 0.5 * math.erfc(-z / _SQRT2) - math.exp(-0.5 * z * z) * (z**3 + z) / (4.0 * nu * _SQRT2PI)
    return _t_cdf_by_beta(nu, z)


@occasional
def _t_cdf_by_beta(nu, z):
    """The Student-t CDF from the incomplete beta function (module docstring): called, not
    inlined, as it serves only the first samples (under :data:`EXPANDED_DOF` degrees of freedom),
    and compiling its continued fraction into every caller would cost seconds."""
    z2 = z * z
    if z2 == 0.0:
        return 0.5
    a, b = 0.5 * nu, 0.5
    x, y = nu / (nu + z2), z2 / (nu + z2)  # x and 1 - x, each without cancellation
    # x^a y^b / B(a, b), B(a, 1/2) = Gamma(a) sqrt(pi) / Gamma(a + 1/2); for large a the log of
    # Gamma(a + 1/2) / Gamma(a) from its asymptotic series, where the difference of lgamma's
    # would lose 1e-13 to cancellation
    if a < 20.0:
        log_ratio = math.lgamma(a + 0.5) - math.lgamma(a)
    else:
        log_ratio = (0.5 * math.log(a) - 1.0 / (8.0 * a) + 1.0 / (192.0 * a**3) - 1.0 / (640.0 * a**5)
                     + 17.0 / (14336.0 * a**7))
    front = math.exp(log_ratio - _LOG_SQRT_PI - a * math.log1p(z2 / nu) + b * math.log(y))
    if x < (a + 1.0) / (a + b + 2.0):
        regularised = front * _beta_fraction(a, b, x) / a
    else:
        regularised = 1.0 - front * _beta_fraction(b, a, y) / b
    tail = 0.5 * regularised  # P(T > |z|)
    return 1.0 - tail if z > 0.0 else tail


@loop
def _t_cdf_into(nu, z, out):
    for i in range(len(z)):
        out[i] = t_cdf_at(nu, z[i])


def t_cdf(nu, z):
    """The Student-t CDF (module docstring).

    Parameters
    ----------
    nu : float
        Degrees of freedom (> 0).
    z : float or array_like
        Where.

    Returns
    -------
    float or ndarray
        ``P(T <= z)``, shaped as ``z``; 0 or 1 at infinite ``z``.

    Examples
    --------
    >>> round(t_cdf(1.0, 1.0), 12)  # Cauchy's: 1/2 + atan(1) / pi
    0.75
    """
    z = np.asarray(z, dtype=float)
    flat = np.ascontiguousarray(z.ravel())
    out = np.empty(flat.shape)
    _t_cdf_into(float(nu), flat, out)
    return out.reshape(z.shape) if z.ndim else float(out[0])
