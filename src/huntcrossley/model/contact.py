"""The Hunt-Crossley contact law (paper eq. (1), left-hand side) and other engines' parameters.

``F = K d**n + B d**n dd`` for penetration ``d > 0`` and ``F = 0`` otherwise, with ``d = x - x_e``
and ``dd`` its rate. During fast withdrawal the law goes negative (the surface would pull); by
default that tensile force is clipped to zero, because a free surface cannot pull. Pass
``clip_tensile=False`` for the raw law, which is what the estimators' regression models assume.

Conversions map other simulators' parameters onto (K, B, n). The compiled kernels of the law
(:mod:`huntcrossley.model.law`) are the one implementation; this module is their Python face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._validate import InputError, nonnegative, positive, real_sample, sample_array
from huntcrossley.model.law import hc_force, hc_force_array, hc_jacobian_array

__all__ = [
    "HuntCrossley",
    "hunt_crossley_force",
    "hunt_crossley_jacobian",
    "from_drake",
    "from_drake_combined",
    "from_rigidbodydynamics",
    "from_simbody",
    "from_simbody_combined",
    "samples",
]


def samples(d, dd):
    """``(d, dd)`` as floats (both scalars) or as float arrays of one broadcast shape; a string,
    None, a bool or shapes that do not broadcast raise :class:`InputError` (NaN passes: a sample
    the policy skips)."""
    if np.ndim(d) == 0 and np.ndim(dd) == 0:
        return real_sample("d", d), real_sample("dd", dd)
    d, dd = sample_array("d", d), sample_array("dd", dd)
    try:
        return np.broadcast_arrays(d, dd)
    except ValueError:
        raise InputError(f"d and dd do not broadcast together (shapes {d.shape} and {dd.shape})") from None


def hunt_crossley_force(d, dd, K, B, n, *, clip_tensile=True):
    """Hunt-Crossley contact force (paper eq. (1)).

    Parameters
    ----------
    d : float or array_like
        Penetration depth ``x - x_e`` in metres; no force where ``d <= 0``.
    dd : float or array_like
        Penetration rate in m/s.
    K : float
        Stiffness coefficient, N/m**n.
    B : float
        Damping coefficient, N s/m**(n+1).
    n : float
        Exponent (> 0).
    clip_tensile : bool, optional
        Clip negative (pulling) force to zero. Default True.

    Returns
    -------
    float or ndarray
        The force in newtons (NaN where ``d`` or ``dd`` is NaN); a float for scalar inputs.

    Examples
    --------
    >>> hunt_crossley_force(0.04, 0.1, 300.0, 122.0, 1.5)  # 0.04^1.5 (300 + 12.2)
    2.4976
    >>> hunt_crossley_force(0.04, -3.0, 300.0, 122.0, 1.5)  # withdrawing fast: no pull
    0.0
    """
    K, B, n = float(K), float(B), float(n)
    d, dd = samples(d, dd)
    if type(d) is float:
        f = hc_force(d, dd, K, B, n)
        return max(f, 0.0) if clip_tensile and not math.isnan(f) else f
    out = np.empty(d.shape)
    hc_force_array(np.ascontiguousarray(d).ravel(), np.ascontiguousarray(dd).ravel(), K, B, n,
                   bool(clip_tensile), out.reshape(-1))
    return out


def hunt_crossley_jacobian(d, dd, K, B, n):
    """Derivatives of the raw law with respect to ``[K, B, n]``: ``[d^n, d^n dd, F ln d]``.

    Parameters
    ----------
    d, dd : array_like, shape (N,)
        Depth (m) and rate (m/s); rows out of contact (``d <= 0``) are zero.
    K, B, n : float
        Parameters.

    Returns
    -------
    ndarray, shape (N, 3)

    Examples
    --------
    >>> [round(float(v), 4) for v in hunt_crossley_jacobian([0.04], [0.1], 300.0, 122.0, 1.5)[0]]
    [0.008, 0.0008, -8.0395]
    """
    d, dd = np.broadcast_arrays(*map(np.asarray, samples(d, dd)))
    out = np.empty((d.size, 3))
    hc_jacobian_array(np.ascontiguousarray(d).ravel(), np.ascontiguousarray(dd).ravel(), float(K),
                      float(B), float(n), out)
    return out


@dataclass(frozen=True)
class HuntCrossley:
    """A Hunt-Crossley material ``F = K d^n + B d^n dd`` (paper eq. (1)).

    Parameters
    ----------
    K : float
        Stiffness coefficient (>= 0), N/m**n.
    B : float
        Damping coefficient (>= 0), N s/m**(n+1).
    n : float
        Exponent (> 0).
    clip_tensile : bool
        Clip negative force to zero (default True).
    """

    K: float
    B: float
    n: float
    clip_tensile: bool = True

    def __post_init__(self):
        object.__setattr__(self, "K", nonnegative("K", self.K))
        object.__setattr__(self, "B", nonnegative("B", self.B))
        object.__setattr__(self, "n", positive("n", self.n))

    def force(self, d, dd):
        """Contact force at penetration ``d`` and rate ``dd`` (see :func:`hunt_crossley_force`)."""
        return hunt_crossley_force(d, dd, self.K, self.B, self.n, clip_tensile=self.clip_tensile)

    __call__ = force

    @classmethod
    def from_restitution(cls, K, n, restitution, impact_speed, *, relation="exact"):
        """The material of stiffness K and exponent n that bounces at ``restitution`` when met at
        ``impact_speed`` (m/s): ``B = a K / v0`` with ``a`` from ``relation``, one of ``"exact"``
        (the law's own, any mass and n), ``"hunt-crossley"``, ``"lankarani-nikravesh"``,
        ``"flores"``, ``"gonthier"`` (:mod:`huntcrossley.model.restitution`, with references).
        A restitution outside (0, 1] raises :class:`~huntcrossley.InputError` (a ``ValueError``).

        Examples
        --------
        >>> m = HuntCrossley.from_restitution(2e4, 1.5, 0.593624, 0.5)  # a = B v0 / K = 1
        >>> round(m.B, 1), round(m.restitution(0.5), 6)
        (40000.0, 0.593624)
        """
        from huntcrossley.model.restitution import damping

        return cls(K=K, B=damping(K, restitution, impact_speed, relation), n=n)

    def restitution(self, impact_speed):
        """The exact coefficient of restitution of this law met at ``impact_speed`` (m/s), for any
        mass: ``e`` solving ``(1 + a) / (1 - a e) = exp(a (1 + e))``, ``a = (B / K) v0``."""
        from huntcrossley.model.restitution import restitution

        return restitution(self.K, self.B, impact_speed)

    @classmethod
    def from_hertz(cls, youngs_modulus, poisson_ratio, radius, *, other_youngs_modulus=math.inf,
                   other_poisson_ratio=0.0, other_radius=math.inf, restitution=None, impact_speed=None):
        """Two elastic spheres (by default one on a rigid plane): ``K = (4/3) E* sqrt(R*)``,
        ``n = 3/2``, B from ``restitution`` at ``impact_speed`` by the exact relation, else 0
        (:func:`huntcrossley.model.hertz.hertz_law`)."""
        from huntcrossley.model.hertz import hertz_law

        K, B, n = hertz_law(youngs_modulus, poisson_ratio, radius,
                            other_youngs_modulus=other_youngs_modulus,
                            other_poisson_ratio=other_poisson_ratio, other_radius=other_radius,
                            restitution=restitution, impact_speed=impact_speed)
        return cls(K=K, B=B, n=n)

    @classmethod
    def from_flat_punch(cls, youngs_modulus, poisson_ratio, radius, *, other_youngs_modulus=math.inf,
                        other_poisson_ratio=0.0, restitution=None, impact_speed=None):
        """A flat-ended cylindrical punch of radius ``radius`` on a half-space (Sneddon):
        ``K = 2 E* a``, ``n = 1``, B as in :meth:`from_hertz`
        (:func:`huntcrossley.model.hertz.flat_punch_law`)."""
        from huntcrossley.model.hertz import flat_punch_law

        K, B, n = flat_punch_law(youngs_modulus, poisson_ratio, radius,
                                 other_youngs_modulus=other_youngs_modulus,
                                 other_poisson_ratio=other_poisson_ratio, restitution=restitution,
                                 impact_speed=impact_speed)
        return cls(K=K, B=B, n=n)


def _surfaces(stiffness, dissipation, other_stiffness, other_dissipation):
    """Two surfaces' (stiffness, dissipation, other stiffness, other dissipation), each checked
    non-negative; the other surface's default to the first's."""
    k1 = nonnegative("stiffness", stiffness)
    d1 = nonnegative("dissipation", dissipation)
    k2 = k1 if other_stiffness is None else nonnegative("other_stiffness", other_stiffness)
    d2 = d1 if other_dissipation is None else nonnegative("other_dissipation", other_dissipation)
    return k1, d1, k2, d2


def from_simbody(stiffness, dissipation, radius, *, other_stiffness=None, other_dissipation=None):
    """The Hunt-Crossley model of a Simbody / OpenSim ``HuntCrossleyForce`` contact, from the
    parameters as one sets them on the engine.

    Simbody's law (``SimTK::HuntCrossleyForce``, as OpenSim 4.x uses it; ``HuntCrossleyForce.cpp``
    ``calcForce``): each surface has a stiffness E (a plane-strain modulus ``Y / (1 - nu^2)``, Pa)
    and a dissipation c (s/m); with ``p_i = E_i^(2/3)`` and ``s = p2 / (p1 + p2)`` the pair's
    stiffness is ``E = (p1 s)^(3/2)`` and its dissipation ``c = c1 s + c2 (1 - s)``, and the normal
    force at penetration x and rate v is ``(4/3) sqrt(R) E x^(3/2) (1 + (3/2) c v)``, zero where
    that is negative. So ``n = 3/2``, ``K = (4/3) sqrt(R) E`` and ``B = (3/2) c K``.

    Parameters
    ----------
    stiffness, dissipation : float
        One surface's stiffness E (Pa) and dissipation c (s/m), as set on the engine.
    radius : float
        The contact's effective radius R (m): the sphere's for a sphere on a plane (OpenSim's
        ContactSphere on a ContactHalfSpace), ``R1 R2 / (R1 + R2)`` for two spheres.
    other_stiffness, other_dissipation : float, optional
        The other surface's (the plane's); by default the same as the first.

    Returns
    -------
    HuntCrossley

    Examples
    --------
    >>> m = from_simbody(2e6, 3.0, 0.05, other_stiffness=1e7, other_dissipation=1.0)
    >>> round(m.K, 3), round(m.B, 2), m.n  # the OpenSim record in data/engines
    (383554.689, 1432759.89, 1.5)
    """
    E1, c1, E2, c2 = _surfaces(stiffness, dissipation, other_stiffness, other_dissipation)
    p1, p2 = E1 ** (2.0 / 3.0), E2 ** (2.0 / 3.0)
    if p1 + p2 == 0.0:
        raise InputError("a contact needs a positive stiffness on at least one surface")
    share = p2 / (p1 + p2)
    return from_simbody_combined((p1 * share) ** 1.5, c1 * share + c2 * (1.0 - share), radius)


def from_simbody_combined(stiffness, dissipation, radius):
    """The Hunt-Crossley model of a Simbody contact from the pair's *combined* stiffness E (Pa) and
    dissipation c (s/m) (see :func:`from_simbody` for how the engine combines two surfaces):
    ``K = (4/3) sqrt(R) E``, ``B = (3/2) c K``, ``n = 3/2``.

    Returns
    -------
    HuntCrossley
    """
    E = nonnegative("stiffness", stiffness)
    c = nonnegative("dissipation", dissipation)
    R = positive("radius", radius)
    K = 4.0 / 3.0 * math.sqrt(R) * E
    return HuntCrossley(K=K, B=1.5 * c * K, n=1.5)


def from_drake(stiffness, dissipation, *, other_stiffness=None, other_dissipation=None):
    """The Hunt-Crossley model of a Drake point contact, from the parameters as one sets them on
    each geometry (``material/point_contact_stiffness`` k, N/m, and
    ``material/hunt_crossley_dissipation`` d, s/m).

    Drake combines a pair as ``k = k1 k2 / (k1 + k2)``, ``d = (k2 d1 + k1 d2) / (k1 + k2)``
    (``CombinePointContactParameters`` in ``multibody_plant.h``) and applies ``f = k x (1 + d v)``
    with x the penetration and v its rate, zero where that is negative. So ``n = 1``, ``K = k``,
    ``B = k d``.

    Parameters
    ----------
    stiffness, dissipation : float
        One geometry's k (N/m) and d (s/m), as set on the engine.
    other_stiffness, other_dissipation : float, optional
        The other geometry's; by default the same as the first.

    Returns
    -------
    HuntCrossley

    Examples
    --------
    >>> m = from_drake(2e4, 6.0, other_stiffness=5e4, other_dissipation=2.0)
    >>> round(m.K, 4), round(m.B, 3), m.n  # the Drake record in data/engines
    (14285.7143, 69387.755, 1.0)
    """
    k1, d1, k2, d2 = _surfaces(stiffness, dissipation, other_stiffness, other_dissipation)
    if k1 + k2 == 0.0:
        return from_drake_combined(0.0, 0.0)  # as Drake: no stiffness, no force
    # Drake's formulas divided through by the stiffer k: no product of two k's to overflow or underflow
    r = min(k1, k2) / max(k1, k2)
    k = min(k1, k2) / (1.0 + r)
    d = (d1 + r * d2) / (1.0 + r) if k1 <= k2 else (r * d1 + d2) / (1.0 + r)
    return from_drake_combined(k, d)


def from_drake_combined(stiffness, dissipation):
    """The Hunt-Crossley model of a Drake point contact from the pair's *combined* k (N/m) and
    d (s/m) (see :func:`from_drake`): ``K = k``, ``B = k d``, ``n = 1``.

    Returns
    -------
    HuntCrossley
    """
    k = nonnegative("stiffness", stiffness)
    d = nonnegative("dissipation", dissipation)
    return HuntCrossley(K=k, B=k * d, n=1.0)


def from_rigidbodydynamics(k, lam, n):
    """Map RigidBodyDynamics.jl ``HuntCrossleyModel(k, lambda, n)``: the same law with ``B = lambda``.

    Returns
    -------
    HuntCrossley
    """
    return HuntCrossley(K=k, B=lam, n=n)

