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

from huntcrossley._validate import InputError, finite, positive

__all__ = ["GEOMETRIES", "contact_modulus", "effective_radius", "equivalent_modulus", "flat_punch_law",
           "hertz_law", "stiffness"]

#: geometry -> the law's exponent n
GEOMETRIES = {"sphere": 1.5, "flat-punch": 1.0}


def _positive_or_inf(name, value, infinite):
    """A positive number, or infinite (``infinite`` says what that stands for)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v) or v <= 0:
        raise InputError(f"{name} must be positive (inf for {infinite}), got {v:g}")
    return v


def _modulus(name, value):
    """A Young's modulus: positive, or infinite (a rigid body)."""
    return _positive_or_inf(name, value, "a rigid body")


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

    Examples
    --------
    >>> round(contact_modulus(2e5, 0.0, 2e5, 0.0), 6)  # two equal bodies: half of each
    100000.0
    """
    E1 = _modulus("youngs_modulus", youngs_modulus)
    E2 = _modulus("other_youngs_modulus", other_youngs_modulus)
    nu1 = _poisson("poisson_ratio", poisson_ratio)
    nu2 = _poisson("other_poisson_ratio", other_poisson_ratio)
    compliance = (1.0 - nu1 * nu1) / E1 + (1.0 - nu2 * nu2) / E2
    if compliance == 0.0:
        raise InputError("both bodies are rigid (infinite moduli or a Poisson ratio of 1): no "
                         "elastic contact")
    return 1.0 / compliance


def effective_radius(radius, other_radius=math.inf):
    """``R*`` with ``1 / R* = 1 / R1 + 1 / R2`` (m); a plane has ``R = inf``.

    Examples
    --------
    >>> effective_radius(0.02, 0.02)
    0.01
    """
    R1 = _radius("radius", radius)
    R2 = _radius("other_radius", other_radius)
    if math.isinf(R1) and math.isinf(R2):
        raise InputError("both radii are infinite (two planes): a sphere contact needs a finite radius")
    return 1.0 / (1.0 / R1 + 1.0 / R2)


def stiffness(modulus, radius, geometry="sphere"):
    """K of ``geometry`` for a contact modulus ``E*`` (Pa) and radius (m): ``(4/3) E* sqrt(R*)``
    for a sphere (``radius`` = R*), ``2 E* a`` for a flat punch (``radius`` = a)."""
    E = positive("contact modulus", modulus)
    R = positive("radius", radius)
    if geometry == "sphere":
        return 4.0 / 3.0 * E * math.sqrt(R)
    if geometry == "flat-punch":
        return 2.0 * E * R
    raise InputError(f"unknown geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")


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

    Examples
    --------
    >>> round(equivalent_modulus(177777.7777777778, 1.5, radius=0.01, poisson_ratio=0.5), 3)
    1000000.0
    """
    if geometry not in GEOMETRIES:
        raise InputError(f"unknown geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")
    K = positive("K", K)
    n = positive("n", n)
    c = stiffness(1.0, radius, geometry)
    n_geo = GEOMETRIES[geometry]
    if abs(n - n_geo) <= 1e-9 * n_geo:
        E = K / c
    else:
        if depth is None:
            raise InputError(f"n = {n:g} is not the {geometry}'s {n_geo:g}: give a reference depth for "
                             "the modulus that carries the same force there")
        d = positive("depth", depth)
        E = K * d ** (n - n_geo) / c
    if poisson_ratio is not None:
        nu = _poisson("poisson_ratio", poisson_ratio)
        E *= 1.0 - nu * nu
    if not math.isfinite(E):
        raise InputError(f"the equivalent modulus is beyond the float range (K = {K:g}, n = {n:g})")
    return E
