"""The Hunt-Crossley contact law (paper eq. (1), left-hand side) and other engines' parameters.

``F = K d**n + B d**n dd`` for penetration ``d > 0`` and ``F = 0`` otherwise, with ``d = x - x_e``
and ``dd`` its rate. During fast withdrawal the law goes negative (the surface would pull); by
default that tensile force is clipped to zero, because a free surface cannot pull. Pass
``clip_tensile=False`` for the raw law, which is what the estimators' regression models assume.

Conversions map other simulators' parameters onto (K, B, n). The compiled kernels of the law
(:mod:`huntcrossley._model`) are the one implementation; this module is their Python face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._model import hc_force, hc_force_array, hc_jacobian_array
from huntcrossley._validate import nonnegative, positive

__all__ = [
    "HuntCrossley",
    "hunt_crossley_force",
    "hunt_crossley_jacobian",
    "from_simbody",
    "from_drake",
    "from_rigidbodydynamics",
]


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
    if np.ndim(d) == 0 and np.ndim(dd) == 0:
        f = hc_force(float(d), float(dd), K, B, n)
        return max(f, 0.0) if clip_tensile and not math.isnan(f) else f
    d, dd = np.broadcast_arrays(np.asarray(d, dtype=float), np.asarray(dd, dtype=float))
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
    d, dd = np.broadcast_arrays(np.asarray(d, dtype=float), np.asarray(dd, dtype=float))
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


def from_simbody(k, c):
    """Map Simbody / OpenSim ``HuntCrossleyForce`` parameters onto (K, B, n).

    Simbody's law is ``f = k x^(3/2) (1 + 3/2 c v)``, so ``n = 3/2``, ``K = k``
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

    Drake's law is ``f = k x (1 + d v)``, so ``n = 1``, ``K = k``, ``B = k d``.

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

