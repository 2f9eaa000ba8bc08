"""The point estimate ``bayes`` keeps as it learns: the posterior median of n about its most
likely node (over the two grid steps each side, where nearly all of its mass lies once the data
have narrowed it), read from the same density between the grid's nodes as its intervals are
(:mod:`~huntcrossley.estimators.posterior`), compiled into its step.

The nodes' quantities are the state's (``node``: a row per node, columns ``muk, mub, b, L00, L01,
L11, ln|Lambda|``; ``prior``: column 5 the log prior of n plus half the prior precision's
log-determinant) on the even grid ``lo + i step`` of ``G`` nodes; between them each is the cubic
through the four nodes about the point
(:func:`~huntcrossley.estimators.posterior_kernels.even_weights`), as the intervals read them.
The median, not the mode: where the noise is far below the noise prior's guess the interpolated
``b`` can dip to its floor ``b0`` in a sliver between two nodes, a spike of the density carrying
little of its mass, which a mode would pick and the equal-tailed intervals leave out.
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper
from huntcrossley.estimators.posterior_kernels import even_weights, log_density_of

__all__ = ["FINE_POINTS", "ZOOMS", "between_nodes", "density_at", "median_n"]

#: points of the fine grid the median is read from, and how often it zooms in on the density's mass
FINE_POINTS, ZOOMS = 33, 3
#: a point counts towards the mass where its density exceeds 1e-14 of the peak
_LOG_KEPT = math.log(1e-14)


@helper
def between_nodes(node, column, lo, step, G, m):
    """Column ``column`` of the nodes' quantities at ``m``, between the nodes."""
    k, w0, w1, w2, w3 = even_weights(lo, step, G, m)
    out = w0 * node[k - 1, column] + w1 * node[k, column] + w2 * node[k + 1, column]
    return out + w3 * node[k + 2, column] if G >= 4 else out


@helper
def density_at(node, prior, lo, step, G, a, b0, m):
    """The log posterior density of n at ``m`` less a constant
    (:func:`~huntcrossley.estimators.posterior_kernels.log_density_of`), each part interpolated
    between the nodes."""
    return log_density_of(between_nodes(prior, 5, lo, step, G, m), between_nodes(node, 6, lo, step, G, m),
                          between_nodes(node, 2, lo, step, G, m), a, b0)


@helper
def median_n(node, prior, lo, step, G, a, b0, best, fine):
    """The posterior median of n, on :data:`FINE_POINTS` even points over the two grid steps each
    side of the most likely node ``best`` (clipped to the grid), zoomed in up to :data:`ZOOMS`
    times onto where the density exceeds 1e-14 of its peak while that spans under a quarter of
    them; ``fine`` a (2, FINE_POINTS) scratch. The node itself where the density is nowhere finite."""
    left = lo + max(best - 2, 0) * step
    right = lo + min(best + 2, G - 1) * step
    P = fine.shape[1]
    spacing = (right - left) / (P - 1)
    peak = -math.inf
    for zoom in range(ZOOMS):
        spacing = (right - left) / (P - 1)
        peak = -math.inf
        for i in range(P):
            fine[0, i] = left + i * spacing
            fine[1, i] = density_at(node, prior, lo, step, G, a, b0, fine[0, i])
            if math.isfinite(fine[1, i]) and fine[1, i] > peak:
                peak = fine[1, i]
        if peak == -math.inf:
            return lo + best * step
        first, last = -1, -1
        for i in range(P):
            if math.isfinite(fine[1, i]) and fine[1, i] - peak > _LOG_KEPT:
                last = i
                if first < 0:
                    first = i
        if last - first >= P // 4 or zoom == ZOOMS - 1 or right - left < 1e-12:
            break
        left, right = fine[0, max(first - 1, 0)], fine[0, min(last + 1, P - 1)]
    total = 0.0  # the cumulative mass, by the trapezoid rule, into fine[1]
    previous = math.exp(fine[1, 0] - peak) if math.isfinite(fine[1, 0]) else 0.0
    fine[1, 0] = 0.0
    for i in range(1, P):
        here = math.exp(fine[1, i] - peak) if math.isfinite(fine[1, i]) else 0.0
        total += 0.5 * (previous + here) * spacing
        fine[1, i] = total
        previous = here
    if not total > 0.0:
        return lo + best * step
    half = 0.5 * total
    for i in range(1, P):
        if fine[1, i] >= half:
            gain = fine[1, i] - fine[1, i - 1]
            share = (half - fine[1, i - 1]) / gain if gain > 0.0 else 0.5
            return fine[0, i - 1] + share * (fine[0, i] - fine[0, i - 1])
    return fine[0, P - 1]
