"""Hunt-Crossley parameters from elastic constants and geometry (Hertz, Sneddon), and back.

Two elastic bodies of Young's moduli ``E1, E2`` and Poisson ratios ``nu1, nu2`` combine into the
contact modulus ``1 / E* = (1 - nu1^2) / E1 + (1 - nu2^2) / E2`` (a rigid body: ``E = inf``).

``"sphere"``
    Two spheres of radii ``R1, R2`` (a plane: ``R = inf``), ``1 / R* = 1 / R1 + 1 / R2``, pressed
    together by a depth d carry ``F = (4/3) E* sqrt(R*) d^(3/2)``: ``K = (4/3) E* sqrt(R*)``,
    ``n = 3/2``. H. Hertz (1882), "Ueber die Beruehrung fester elastischer Koerper", Journal fuer
    die reine und angewandte Mathematik 92, 156-171.
``"flat-punch"``
    A rigid flat-ended cylindrical punch of radius a pressed into a half-space: ``F = 2 E* a d``,
    ``K = 2 E* a``, ``n = 1``. I. N. Sneddon (1965), "The relation between load and penetration in
    the axisymmetric Boussinesq problem for a punch of arbitrary profile", International Journal
    of Engineering Science 3, 47-57.

B comes from a coefficient of restitution at an impact speed by the exact relation of
:mod:`huntcrossley.model.restitution`, or is 0. :func:`equivalent_modulus` inverts the stiffness
for a stated geometry, so that a fitted K can be compared with a materials database.

:func:`hertz_law` and :func:`flat_punch_law` give ``(K, B, n)``;
:meth:`HuntCrossley.from_hertz <huntcrossley.model.contact.HuntCrossley.from_hertz>` and
:meth:`~huntcrossley.model.contact.HuntCrossley.from_flat_punch` build the material from them.

Examples
--------
>>> K, B, n = hertz_law(1e6, 0.5, 0.01)  # a rubber-like sphere on a rigid plane
>>> round(K, 3), B, n  # (4/3) (1e6 / 0.75) sqrt(0.01)
(177777.778, 0.0, 1.5)
"""

from __future__ import annotations

import math

from huntcrossley._validate import InputError, finite, in_float_range, positive

__all__ = ["GEOMETRIES", "contact_modulus", "effective_radius", "equivalent_modulus", "flat_punch_law",
           "hertz_law", "stiffness"]

#: geometry -> the law's exponent n
GEOMETRIES = {"sphere": 1.5, "flat-punch": 1.0}


def _positive_or_inf(name, value, infinite):
    """A positive number, or infinite (``infinite`` says what that stands for)."""
    try:
        if isinstance(value, bool | str | bytes) or type(value).__name__ in ("bool", "bool_"):
            raise TypeError  # True is no modulus nor radius
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    except OverflowError:  # an int beyond the float range: as large as a modulus or radius can be
        v = math.inf
    if math.isnan(v) or v <= 0:
        raise InputError(f"{name} must be positive (inf for {infinite}), got {v:g}")
    return v


def _modulus(name, value):
    """A Young's modulus: positive, or infinite (a rigid body)."""
    return _positive_or_inf(name, value, "a rigid body")


def _log_add(x, y):
    """``log(exp(x) + exp(y))`` without leaving the float range; ``-inf`` stands for a zero term."""
    if x < y:
        x, y = y, x
    return x if y == -math.inf else x + math.log1p(math.exp(y - x))


def _log_inverse_sum(a, b):
    """``log(1 / (1 / A + 1 / B))`` from ``a = log A``, ``b = log B`` (``inf``: an infinite one)."""
    return -_log_add(-a, -b)


def _poisson(name, value):
    v = finite(name, value)
    if not -1.0 < v <= 0.5:
        raise InputError(f"{name} must be in (-1, 0.5], got {v!r}")
    return v


def _radius(name, value):
    """A radius: positive, or infinite (a plane)."""
    return _positive_or_inf(name, value, "a plane")


def contact_modulus(youngs_modulus, poisson_ratio, other_youngs_modulus=math.inf, other_poisson_ratio=0.0):
    """``E*`` with ``1 / E* = (1 - nu1^2) / E1 + (1 - nu2^2) / E2`` (Pa).

    Parameters
    ----------
    youngs_modulus, poisson_ratio : float
        E1 (Pa, ``inf``: rigid) and nu1 (in (-1, 0.5]).
    other_youngs_modulus, other_poisson_ratio : float, optional
        E2 and nu2; by default a rigid body.

    Returns
    -------
    float
        ``E*``, Pa; one beyond the float range (two moduli of 1e-320 Pa, say) raises
        :class:`InputError`.

    Examples
    --------
    >>> round(contact_modulus(2e5, 0.0, 2e5, 0.0), 6)  # two equal bodies: half of each
    100000.0
    """
    E1 = _modulus("youngs_modulus", youngs_modulus)
    E2 = _modulus("other_youngs_modulus", other_youngs_modulus)
    nu1 = _poisson("poisson_ratio", poisson_ratio)
    nu2 = _poisson("other_poisson_ratio", other_poisson_ratio)
    if math.isinf(E1) and math.isinf(E2):
        raise InputError("both bodies are rigid (infinite moduli): no elastic contact")
    c1, c2 = 1.0 - nu1 * nu1, 1.0 - nu2 * nu2  # in (0, 1]: nu in (-1, 0.5]
    compliance = c1 / E1 + c2 / E2
    return in_float_range("the contact modulus E*", _log_inverse_sum(math.log(E1) - math.log(c1),
                                                                    math.log(E2) - math.log(c2)),
                          compliance, 1.0 / compliance if compliance else None, unit="Pa",
                          detail=", ".join(f"{who}E = {E:g} Pa, nu = {nu:g}" for who, E, nu in
                                           (("", E1, nu1), ("other ", E2, nu2)) if math.isfinite(E)))


def effective_radius(radius, other_radius=math.inf):
    """``R*`` with ``1 / R* = 1 / R1 + 1 / R2`` (m); a plane has ``R = inf``.

    Parameters
    ----------
    radius, other_radius : float
        R1 and R2, m (``inf``: a plane, the default for R2).

    Returns
    -------
    float
        ``R*``, m; one beyond the float range raises :class:`InputError`.

    Examples
    --------
    >>> effective_radius(0.02, 0.02)
    0.01
    """
    R1 = _radius("radius", radius)
    R2 = _radius("other_radius", other_radius)
    if math.isinf(R1) and math.isinf(R2):
        raise InputError("both radii are infinite (two planes): a sphere contact needs a finite radius")
    curvature = 1.0 / R1 + 1.0 / R2
    return in_float_range("the effective radius R*", _log_inverse_sum(math.log(R1), math.log(R2)),
                          curvature, 1.0 / curvature if curvature else None, unit="m",
                          detail=", ".join(f"{who}radius {R:g} m" for who, R in (("", R1), ("other ", R2))
                                           if math.isfinite(R)))


def _check_geometry(geometry):
    if not isinstance(geometry, str) or geometry not in GEOMETRIES:
        raise InputError(f"unknown geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")
    return geometry


def _factor(R, geometry):
    """The geometry's factor ``c = c0 g(R)`` of ``K = c E*`` as ``(c0, g, log c)``: ``(4/3) sqrt(R)``
    for a sphere, ``2 R`` for a flat punch (``log c`` for where a product leaves the float range)."""
    if geometry == "sphere":
        return 4.0 / 3.0, math.sqrt(R), math.log(4.0 / 3.0) + 0.5 * math.log(R)
    return 2.0, R, math.log(2.0) + math.log(R)


def stiffness(modulus, radius, geometry="sphere"):
    """K of ``geometry`` for a contact modulus and a radius.

    Parameters
    ----------
    modulus : float
        ``E*``, Pa.
    radius : float
        m: R* for a sphere, the punch's a for a flat punch.
    geometry : str
        ``"sphere"`` (``K = (4/3) E* sqrt(R*)``) or ``"flat-punch"`` (``K = 2 E* a``).

    Returns
    -------
    float
        K, N/m^n; beyond the float range (1e300 Pa on 1e300 m, say) it raises :class:`InputError`.
    """
    E = positive("contact modulus", modulus)
    R = positive("radius", radius)
    c0, g, log_c = _factor(R, _check_geometry(geometry))
    scaled = c0 * E
    return in_float_range("K", math.log(E) + log_c, scaled, scaled * g,
                          unit=f"N/m^{GEOMETRIES[geometry]:g}",
                          detail=f"E* = {E:g} Pa, {'R*' if geometry == 'sphere' else 'a'} = {R:g} m")


def _damping(K, restitution, impact_speed):
    """B from ``restitution`` at ``impact_speed`` by the exact relation, or 0 when neither is given."""
    if (restitution is None) != (impact_speed is None):
        raise InputError("give the restitution and the impact speed together (B depends on both), "
                         "or neither (B = 0)")
    B = 0.0
    if restitution is not None:
        from huntcrossley.model.restitution import damping

        B = damping(K, restitution, impact_speed)
    return B


def hertz_law(youngs_modulus, poisson_ratio, radius, *, other_youngs_modulus=math.inf,
               other_poisson_ratio=0.0, other_radius=math.inf, restitution=None, impact_speed=None):
    """The Hunt-Crossley law of two elastic spheres (Hertz; a plane by default): ``n = 3/2``,
    ``K = (4/3) E* sqrt(R*)``, B from ``restitution`` at ``impact_speed`` by the exact relation, or
    0 (module docstring).

    Parameters
    ----------
    youngs_modulus, poisson_ratio, radius : float
        The first body's E (Pa), nu and radius (m).
    other_youngs_modulus, other_poisson_ratio, other_radius : float, optional
        The other body's; by default a rigid plane (``inf``, 0, ``inf``).
    restitution, impact_speed : float, optional
        A coefficient of restitution in (0, 1] and the impact speed (m/s) it holds at.

    Returns
    -------
    K, B, n : float
    """
    E = contact_modulus(youngs_modulus, poisson_ratio, other_youngs_modulus, other_poisson_ratio)
    K = stiffness(E, effective_radius(radius, other_radius), "sphere")
    return K, _damping(K, restitution, impact_speed), GEOMETRIES["sphere"]


def flat_punch_law(youngs_modulus, poisson_ratio, radius, *, other_youngs_modulus=math.inf,
                    other_poisson_ratio=0.0, restitution=None, impact_speed=None):
    """The Hunt-Crossley law of a flat-ended cylindrical punch of radius ``radius`` (m) on a
    half-space (Sneddon): ``n = 1``, ``K = 2 E* a``; the "other" body is the punch (rigid by
    default). B as in :func:`hertz_law`. Returns ``(K, B, n)``.

    Examples
    --------
    >>> flat_punch_law(3e4, 0.5, 0.002)[0]  # 2 (3e4 / 0.75) 0.002
    160.0
    """
    E = contact_modulus(youngs_modulus, poisson_ratio, other_youngs_modulus, other_poisson_ratio)
    K = stiffness(E, _radius("radius", radius), "flat-punch")
    return K, _damping(K, restitution, impact_speed), GEOMETRIES["flat-punch"]


def equivalent_modulus(K, n, *, geometry="sphere", radius, depth=None, poisson_ratio=None):
    """The contact modulus ``E*`` (Pa) that gives ``geometry`` of ``radius`` the stiffness K.

    When n is the geometry's exponent (3/2 for a sphere, 1 for a flat punch) this inverts
    :func:`stiffness` exactly. Otherwise the law ``K d^n`` is not the geometry's, and ``depth`` is
    needed: ``E*`` is then the modulus whose geometry law carries the same force at that depth
    (``K depth^n = c E* depth^n_geo``), a secant modulus.

    Parameters
    ----------
    K, n : float
        A fitted stiffness (N/m^n) and exponent.
    geometry : str
        ``"sphere"`` (radius: R*) or ``"flat-punch"`` (radius: the punch's a).
    radius : float
        m.
    depth : float, optional
        The reference depth (m), needed when n is not the geometry's exponent.
    poisson_ratio : float, optional
        Given, the result is the sample's Young's modulus ``E = E* (1 - nu^2)`` against a rigid
        indenter instead of ``E*``.

    Returns
    -------
    float
        Pa. A modulus beyond the float range (above about 1.8e308 or below 2.2e-308, where it would
        print as inf or 0) raises :class:`InputError`; it is computed in logarithms where the
        direct formula would overflow on the way (``depth ** (n - n_geo)`` for a large n, say).

    Examples
    --------
    >>> round(equivalent_modulus(177777.7777777778, 1.5, radius=0.01, poisson_ratio=0.5), 3)
    1000000.0
    """
    _check_geometry(geometry)
    K = positive("K", K)
    n = positive("n", n)
    R = positive("radius", radius)
    c0, g, log_c = _factor(R, geometry)
    c = c0 * g
    n_geo = GEOMETRIES[geometry]
    # E* = K d^(n - n_geo) / c, with d^(n - n_geo) = 1 at the geometry's n
    steps, log_E, detail = [c], math.log(K) - log_c, f"K = {K:g}, n = {n:g}, radius {R:g} m"
    if abs(n - n_geo) > 1e-9 * n_geo:
        if depth is None:
            raise InputError(f"n = {n:g} is not the {geometry}'s {n_geo:g}: give a reference depth for "
                             "the modulus that carries the same force there")
        d = positive("depth", depth)
        log_E += (n - n_geo) * math.log(d)
        detail += f", depth {d:g} m"
        try:
            power = d ** (n - n_geo)
        except OverflowError:
            power = None
        steps += [power, None if power is None else K * power]
        steps.append(None if power is None else steps[-1] / c)
    else:
        steps.append(K / c)
    if poisson_ratio is not None:
        nu = _poisson("poisson_ratio", poisson_ratio)
        share = 1.0 - nu * nu
        log_E += math.log(share)
        steps.append(None if steps[-1] is None else steps[-1] * share)
    name = "the equivalent modulus" + (" E" if poisson_ratio is not None else " E*")
    return in_float_range(name, log_E, *steps, unit="Pa", detail=detail)
