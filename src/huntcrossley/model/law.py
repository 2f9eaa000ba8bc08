"""The Hunt-Crossley law as compiled kernels: the one implementation everything calls.

Paper eq. (1), left-hand side: ``F = K d^n + B d^n dd = d^n (K + B dd)`` for penetration ``d > 0``
and ``F = 0`` otherwise. With ``theta = [K, B, n]`` its derivatives are

``dF/dK = d^n``, ``dF/dB = d^n dd``, ``dF/dn = F ln d``,

``d2F/dK dn = d^n ln d``, ``d2F/dB dn = d^n dd ln d``, ``d2F/dn2 = F (ln d)^2`` (the others zero),

and with respect to the motion ``dF/dd = n F / d``, ``dF/d(dd) = B d^n``. The estimators that keep a
window of samples store ``ln d`` (the law needs only ``d^n = exp(n ln d)``), hence the ``_ln``
forms. :mod:`huntcrossley.model.contact` is the Python face of these kernels.
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper, loop

__all__ = ["hc_curvature", "hc_force", "hc_force_array", "hc_force_ln", "hc_gradient_ln",
           "hc_jacobian_array", "hc_motion_gradient", "haddadi_to_hc"]


@helper
def hc_force(d, dd, K, B, n):
    """Eq. (1): ``d^n (K + B dd)`` for ``d > 0``, else 0. Raw: negative when the surface would pull;
    NaN in, NaN out."""
    if d <= 0.0:
        return 0.0
    return d**n * (K + B * dd)


@helper
def hc_force_ln(ln_d, dd, K, B, n):
    """Eq. (1) at ``d = exp(ln_d)`` (always in contact)."""
    return math.exp(n * ln_d) * (K + B * dd)


@helper
def hc_gradient_ln(ln_d, dd, K, B, n):
    """``(F, dF/dK, dF/dB, dF/dn) = (F, d^n, d^n dd, F ln d)`` at ``d = exp(ln_d)``."""
    dn = math.exp(n * ln_d)
    F = dn * (K + B * dd)
    return F, dn, dn * dd, F * ln_d


@helper
def hc_curvature(ln_d, dd, dn, F, v0, v1, v2):
    """``v^T (d2F/dtheta2) v`` for ``v = [v0, v1, v2]`` along [K, B, n], given ``d^n`` and ``F``:
    ``2 v0 v2 d^n ln d + 2 v1 v2 d^n dd ln d + v2^2 F (ln d)^2``."""
    return (2.0 * v0 * v2 * dn * ln_d + 2.0 * v1 * v2 * dn * dd * ln_d
            + v2 * v2 * F * ln_d * ln_d)


@helper
def hc_motion_gradient(d, dd, B, n, dn, F):
    """``(dF/dd, dF/d(dd)) = (n F / d, B d^n)``, given ``d^n`` and ``F`` at ``d > 0``."""
    return n * F / d, B * dn


@helper
def haddadi_to_hc(ln_k, b_over_k, n):
    """Haddadi's parameters ``[ln K, B/K, n]`` as ``(K, B, n)``."""
    K = math.exp(ln_k)
    return K, b_over_k * K, n


@loop
def hc_force_array(d, dd, K, B, n, clip_tensile, out):
    """:func:`hc_force` over arrays (``dd`` broadcast from length 1), clipped at 0 if asked."""
    one_rate = dd.shape[0] == 1
    for k in range(d.shape[0]):
        f = hc_force(d[k], dd[0] if one_rate else dd[k], K, B, n)
        out[k] = max(f, 0.0) if clip_tensile else f


@loop
def hc_jacobian_array(d, dd, K, B, n, out):
    """``out[k] = [dF/dK, dF/dB, dF/dn]`` at each sample (zero out of contact); returns nothing."""
    for k in range(d.shape[0]):
        if d[k] > 0.0:
            _, out[k, 0], out[k, 1], out[k, 2] = hc_gradient_ln(math.log(d[k]), dd[k], K, B, n)
        else:
            out[k, 0] = out[k, 1] = out[k, 2] = 0.0
