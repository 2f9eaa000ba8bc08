"""The Hunt-Crossley contact law (paper eq. (1), left-hand side; SPEC.md section 1).

``F = K d**n + B d**n dd`` for penetration ``d > 0`` and ``F = 0`` otherwise, with ``d = x - x_e``
and ``dd`` its rate. During fast withdrawal the law goes negative (the surface would pull); by
default that tensile force is clipped to zero, because a free surface cannot pull. Pass
``clip_tensile=False`` for the raw law, which is what the estimators' regression models assume.

Conversions map other simulators' parameters onto (K, B, n).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._validate import nonnegative, positive

__all__ = [
    "HuntCrossley",
    "hunt_crossley_force",
    "from_simbody",
    "from_drake",
    "from_rigidbodydynamics",
]


def hunt_crossley_force(d, dd, K, B, n, *, clip_tensile=True):
    """Hunt-Crossley contact force (paper eq. (1), SPEC.md section 1).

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
        The force in newtons; a float for scalar inputs.
    """
    if np.ndim(d) == 0 and np.ndim(dd) == 0:
        # the 1 kHz loop calls this per sample: stay in plain floats
        d = float(d)
        if not d > 0.0:
            return 0.0
        dn = math.pow(d, n)
        f = K * dn + B * dn * float(dd)
        return max(f, 0.0) if clip_tensile else f
    d = np.asarray(d, dtype=float)
    dd = np.asarray(dd, dtype=float)
    contact = d > 0
    dn = np.where(contact, np.abs(d), 0.0) ** n
    f = np.where(contact, K * dn + B * dn * dd, 0.0)
    if clip_tensile:
        f = np.maximum(f, 0.0)
    return f


@dataclass(frozen=True)
class HuntCrossley:
    """A Hunt-Crossley material ``F = K d^n + B d^n dd`` (SPEC.md section 1).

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


def from_simbody(k, c):
    """Map Simbody / OpenSim ``HuntCrossleyForce`` parameters onto (K, B, n).

    Simbody's law is ``f = k x^(3/2) (1 + 3/2 c v)`` (SPEC.md section 1), so ``n = 3/2``, ``K = k``
    and ``B = 1.5 c k``.

    Parameters
    ----------
    k : float
        Simbody stiffness (>= 0).
    c : float
        Simbody dissipation, s/m (>= 0).

    Returns
    -------
    HuntCrossley
    """
    k = nonnegative("k", k)
    c = nonnegative("c", c)
    return HuntCrossley(K=k, B=1.5 * c * k, n=1.5)


def from_drake(k, d):
    """Map Drake point-contact parameters (stiffness ``k``, Hunt-Crossley dissipation ``d``).

    Drake's law is ``f = k x (1 + d v)`` (SPEC.md section 1), so ``n = 1``, ``K = k``, ``B = k d``.

    Returns
    -------
    HuntCrossley
    """
    k = nonnegative("k", k)
    d = nonnegative("d", d)
    return HuntCrossley(K=k, B=k * d, n=1.0)


def from_rigidbodydynamics(k, lam, n):
    """Map RigidBodyDynamics.jl ``HuntCrossleyModel(k, lambda, n)``: the same law with ``B = lambda``.

    Returns
    -------
    HuntCrossley
    """
    return HuntCrossley(K=k, B=lam, n=n)

