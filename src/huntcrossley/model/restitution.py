"""The coefficient of restitution of the Hunt-Crossley law, exactly and by the approximations in use.

A mass m meeting the surface at speed ``v0`` under ``m x'' = -(K x^n + B x^n x')`` (the law of
paper eq. (1), left-hand side) leaves it at ``e v0``. With ``lambda = B / K`` the motion obeys
``m v dv / (1 + lambda v) = -K x^n dx``; integrated from entry (``x = 0``, ``v = v0``) to exit
(``x = 0``, ``v = -e v0``) it gives, with ``a = lambda v0``, the exact relation

``(1 + a) / (1 - a e) = exp(a (1 + e))``,

so e depends on ``a`` alone, not on m, K or n. Its solution in closed form is

``e = [1 + W0(-(1 + a) exp(-(1 + a)))] / a``

(``W0`` the principal branch of Lambert's W; the other real solution, on ``W_-1``, is the trivial
``e = -1``). The factor ``1 + lambda v`` stays positive throughout a free impact, so the law never
pulls and clipping a tensile force changes nothing. The inverse, ``a`` from ``e``, has no closed
form; it is found by a bracketed root search (:func:`exact_damping_factor`).

The approximate relations in common use, each ``a = (B / K) v0`` as a function of the target e:

``"hunt-crossley"``
    ``a = 3 (1 - e) / 2``: K. H. Hunt and F. R. E. Crossley (1975), "Coefficient of restitution
    interpreted as damping in vibroimpact", Journal of Applied Mechanics 42(2), 440-445.
``"lankarani-nikravesh"``
    ``a = 3 (1 - e^2) / 4``: H. M. Lankarani and P. E. Nikravesh (1990), "A contact force model
    with hysteresis damping for impact analysis of multibody systems", Journal of Mechanical
    Design 112(3), 369-376.
``"flores"``
    ``a = 8 (1 - e) / (5 e)``: P. Flores, M. Machado, M. T. Silva and J. M. Martins (2011), "On the
    continuous contact force models for soft materials in multibody dynamics", Multibody System
    Dynamics 25, 357-375.
``"gonthier"``
    ``a = (1 - e^2) / e``: Y. Gonthier, J. McPhee, C. Lange and J.-C. Piedboeuf (2004), "A
    regularized contact model with asymmetric damping and dwell-time dependent friction",
    Multibody System Dynamics 11, 209-233.

Each is an approximation of the exact relation (the first two for e near 1); what each delivers,
:func:`delivered_restitution`, is the exact e of its ``a``.

Examples
--------
>>> round(exact_restitution(0.1), 6), round(exact_restitution(1.0), 6)
(0.937476, 0.593624)
>>> round(delivered_restitution(0.5, "hunt-crossley"), 3)
0.663
"""

from __future__ import annotations

import math

from huntcrossley._validate import InputError, finite, in_float_range, in_unit_interval, nonnegative, positive

__all__ = ["RELATIONS", "damping", "damping_factor", "damping_ratio", "delivered_restitution",
           "exact_damping_factor", "exact_restitution", "restitution", "restitution_table"]

#: the relations :func:`damping_factor` knows, the exact one first
RELATIONS = ("exact", "hunt-crossley", "lankarani-nikravesh", "flores", "gonthier")

#: ``a`` below which the closed form loses digits near the branch point of W (``1 + W0`` is the
#: difference of two numbers near -1): there the series start is polished by Newton's method
_SMALL_A = 1e-3


def _h(x):
    """``x - ln(1 + x)`` for ``x > -1``, accurate to round-off also for small ``|x|`` (its series)."""
    if abs(x) < 0.05:
        total, term, k = 0.0, x, 1
        while True:
            k += 1
            term *= -x
            step = -term / k  # (-1)^k x^k / k
            total += step
            if abs(step) <= 1e-18 * abs(total):
                return total
    return x - math.log1p(x)


def _check_relation(relation):
    if relation not in RELATIONS:
        raise InputError(f"unknown restitution relation {relation!r}; choose one of {', '.join(RELATIONS)}")
    return relation


def _check_restitution(value, name="restitution"):
    return in_unit_interval(name, value)  # "restitution must be in (0, 1], got 1.2"


def exact_restitution(a):
    """The exact coefficient of restitution of the Hunt-Crossley law for ``a = (B / K) v0``.

    ``e = [1 + W0(-(1 + a) exp(-(1 + a)))] / a`` (module docstring), polished for small ``a`` by
    Newton's method on ``h(-a e) = h(a)``, ``h(x) = x - ln(1 + x)``, which keeps full precision
    near ``e = 1``.

    Parameters
    ----------
    a : float
        ``B v0 / K`` (>= 0, dimensionless).

    Returns
    -------
    float
        e in (0, 1]; 1 for ``a = 0``.

    Examples
    --------
    >>> round(exact_restitution(1.0), 6)
    0.593624
    >>> exact_restitution(0.0)
    1.0
    """
    a = nonnegative("a = B v0 / K", a)
    if a == 0.0:
        return 1.0
    if a < _SMALL_A:
        b = a * (1.0 - 2.0 * a / 3.0 + 4.0 * a * a / 9.0)  # the series of a e in a
    else:
        from scipy.special import lambertw

        z = -(1.0 + a) * math.exp(-(1.0 + a))
        b = 1.0 + float(lambertw(z, 0).real)  # b = a e
    if a < 1.0:
        target = _h(a)
        for _ in range(8):  # h(-b) = h(a): Newton's method, h'(-b) d(-b)/db = b / (1 - b)
            step = (_h(-b) - target) * (1.0 - b) / b
            b -= step
            if abs(step) <= 1e-16 * b:
                break
    return min(b / a, 1.0)


def exact_damping_factor(restitution):
    """``a = (B / K) v0`` for which the Hunt-Crossley law bounces at ``restitution`` exactly.

    The root of ``exact_restitution(a) = e`` (which falls from 1 to 0 as ``a`` grows) by Brent's
    method, bracketed by ``3 (1 - e) / 2``, below it, and ``1 / e``, above it.

    Parameters
    ----------
    restitution : float
        e in (0, 1].

    Returns
    -------
    float
        ``a`` (0 for ``e = 1``).

    Examples
    --------
    >>> round(exact_damping_factor(0.593624), 4)
    1.0
    """
    e = _check_restitution(restitution)
    if e == 1.0:
        return 0.0
    from scipy.optimize import brentq

    # a e -> 1 as e -> 0: an a beyond the float range when 1 / e is
    lo, hi = 1.5 * (1.0 - e), in_float_range("a = B v0 / K", -math.log(e), 1.0 / e,
                                             detail=f"restitution {e:g}")
    while exact_restitution(lo) <= e:  # not expected (Hunt and Crossley's a falls short)
        lo *= 0.5
    return float(brentq(lambda a: exact_restitution(a) - e, lo, hi, xtol=1e-300, rtol=8.9e-16,
                        maxiter=500))


def damping_factor(restitution, relation="exact"):
    """``a = (B / K) v0`` that ``relation`` gives for a target ``restitution`` (module docstring).

    Parameters
    ----------
    restitution : float
        The target e in (0, 1].
    relation : str
        One of :data:`RELATIONS`.

    Returns
    -------
    float
        ``a``; for a restitution so small that ``a`` is beyond the float range (below about
        5.6e-309 for the exact relation) :class:`InputError`.

    Examples
    --------
    >>> damping_factor(0.5, "hunt-crossley"), damping_factor(0.5, "gonthier")
    (0.75, 1.5)
    """
    relation = _check_relation(relation)
    e = _check_restitution(restitution)
    if relation == "exact":
        return exact_damping_factor(e)
    if relation == "hunt-crossley":
        return 1.5 * (1.0 - e)
    if relation == "lankarani-nikravesh":
        return 0.75 * (1.0 - e * e)
    if e == 1.0:
        return 0.0  # every relation: no damping
    detail = f"restitution {e:g}, {relation}"
    if relation == "flores":
        return in_float_range("a = B v0 / K", math.log(1.6) + math.log1p(-e) - math.log(e),
                              5.0 * e, 8.0 * (1.0 - e) / (5.0 * e), detail=detail)
    return in_float_range("a = B v0 / K", math.log1p(-e * e) - math.log(e), e, (1.0 - e * e) / e,
                          detail=detail)  # gonthier


def delivered_restitution(restitution, relation):
    """The restitution the law actually has with the damping ``relation`` gives for a target.

    Examples
    --------
    >>> round(delivered_restitution(0.5, "lankarani-nikravesh"), 3)
    0.725
    """
    return exact_restitution(damping_factor(restitution, relation))


def damping(K, restitution, impact_speed, relation="exact"):
    """The damping B (N s/m^(n+1)) that gives stiffness ``K`` the ``restitution`` at ``impact_speed``.

    ``B = a K / v0`` with ``a`` from :func:`damping_factor`; the exponent n does not enter.

    Parameters
    ----------
    K : float
        Stiffness (> 0), N/m^n.
    restitution : float
        e in (0, 1].
    impact_speed : float
        v0 (> 0), m/s.
    relation : str
        One of :data:`RELATIONS` (default ``"exact"``).

    Returns
    -------
    float
        B; 0 for a restitution of 1. A B beyond the float range (above about 1.8e308, where it
        would be inf, or below 2.2e-308, where it would underflow to 0: K = 1e300 met at 1e-300 m/s,
        say) raises :class:`InputError`.

    Examples
    --------
    >>> round(damping(2e4, 0.593624, 0.5), 1)  # a = 1
    40000.0
    """
    K = positive("K", K)
    v0 = positive("impact speed", impact_speed)
    a = damping_factor(restitution, relation)
    if a == 0.0:
        return 0.0  # no damping, exactly
    detail = (f"K = {K:g}, restitution {float(restitution):g} at {v0:g} m/s, a = {a:.6g} by the "
              f"{relation} relation")
    return in_float_range("B", math.log(a) + math.log(K) - math.log(v0), a * K, a * K / v0,
                          unit="N s/m^(n+1)", detail=detail)


def damping_ratio(K, B, impact_speed):
    """``a = B v0 / K``, the dimensionless damping the restitution depends on alone.

    Parameters
    ----------
    K, B : float
        Stiffness (> 0) and damping (>= 0).
    impact_speed : float
        v0 (> 0), m/s.

    Returns
    -------
    float
        ``a``; 0 for ``B = 0``. An ``a`` beyond the float range (B = 1e300 with K = 1e-300, say,
        whose restitution underflows to 0; or one below 2.2e-308, which would print as 0) raises
        :class:`InputError`.

    Examples
    --------
    >>> damping_ratio(2e4, 4e4, 0.5)
    1.0
    """
    K = positive("K", K)
    B = nonnegative("B", B)
    v0 = positive("impact speed", impact_speed)
    if B == 0.0:
        return 0.0
    return in_float_range("a = B v0 / K", math.log(B) + math.log(v0) - math.log(K), B * v0, B * v0 / K,
                          detail=f"K = {K:g}, B = {B:g}, impact speed {v0:g} m/s")


def restitution(K, B, impact_speed):
    """The exact coefficient of restitution of ``F = K d^n + B d^n dd`` at ``impact_speed`` (any n,
    any mass).

    ``a = B v0 / K`` beyond the float range raises :class:`InputError` (:func:`damping_ratio`).

    Examples
    --------
    >>> round(restitution(2e4, 4e4, 0.5), 6)
    0.593624
    """
    return exact_restitution(damping_ratio(K, B, impact_speed))


def restitution_table(targets=(0.1, 0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.99)):
    """What each relation delivers at each target restitution: rows of
    ``(target, {relation: (a, delivered e)})``."""
    if isinstance(targets, str) or not hasattr(targets, "__iter__"):
        raise InputError(f"targets must be a sequence of restitutions, got {targets!r}")
    rows = []
    for target in targets:
        e = _check_restitution(finite("restitution", target))
        rows.append((e, {r: (damping_factor(e, r), delivered_restitution(e, r)) for r in RELATIONS}))
    return rows
