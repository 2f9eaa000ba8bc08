"""The compiled arithmetic of the ``bayes`` posterior's summaries (:mod:`~huntcrossley.estimators.posterior`):
each node's Normal-Inverse-Gamma posterior (:func:`nodes`), the cubic between the nodes of n
(:func:`interpolate`), the posterior of n between them (:func:`log_density`) and on its fine grid
(:func:`fine_grid`), the table of the
grid's cells (:func:`cells`), the marginals of K, B and the force as mixtures of Student-t's over
them with their masses below 0 (:func:`marginal`), and such a mixture's quantiles, each cell
truncated at 0 (:func:`exact_quantiles`, on :mod:`~huntcrossley.estimators.student_t`). Called
from Python when a summary is asked for (health after a sample, an interval), never in the 1 kHz
loop; compiled because NumPy spent most of such a call on its own overhead over the two thousand
cells of n's fine grid.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtri

from huntcrossley._compile import helper, loop
from huntcrossley.estimators.student_t import t_cdf_at

__all__ = ["CELL_NODES", "CELL_ROWS", "DENSITY_NODES", "MARGINALS", "NODE_ROWS", "cells", "exact_quantiles",
           "even_weights", "fine_grid", "interpolate", "log_density", "log_density_of", "marginal",
           "node_posterior", "nodes"]

_LOG_KEPT = math.log(1e-14) - 1e-6  # below it exp() is below 1e-14 whatever its rounding
_NEAR_ZERO_MERGE = 0.1  # the merging spans, where a truncation at 0 counts (exact_quantiles)


#: the quantities :func:`nodes` gives at each node of the grid of n, in this order
NODE_ROWS = ("muk", "mub", "L00", "L01", "L11", "logdet", "bn", "lp", "l0", "lk", "lb", "mk", "mb", "A00",
             "gram", "A22")


@helper
def node_posterior(prior, stats, j, worth, C, b0, det0):
    """Node ``j``'s Normal-Inverse-Gamma posterior (:mod:`~huntcrossley.estimators.bayes`, "The
    NIG update per node"): ``Lambda = Lambda0 + A``, its determinant term by term (each >= 0:
    ``det0 = |Lambda0|``, the cross terms, the data's Gram determinant, which at a constant rate
    is exactly 0 where ``L00 L11 - L01^2`` would cancel), ``mu = Lambda^-1 (Lambda0 mu0 + r)`` and
    ``b`` (less ``b0`` at least 0). ``stats`` and ``C`` scaled by ``worth`` (forgetting). Returns
    ``(L00, L01, L11, det, gram, muk, mub, b)``."""
    mk, mb, l00, l01, l11 = prior[j, 0], prior[j, 1], prior[j, 2], prior[j, 3], prior[j, 4]
    A00, A01, A11 = worth * stats[j, 0], worth * stats[j, 1], worth * stats[j, 2]
    L00, L01, L11 = l00 + A00, l01 + A01, l11 + A11
    gram = max(A00 * A11 - A01 * A01, 0.0)
    det = det0 + (l00 * A11 + l11 * A00 - 2.0 * l01 * A01) + gram
    r0 = l00 * mk + l01 * mb + worth * stats[j, 3]
    r1 = l01 * mk + l11 * mb + worth * stats[j, 4]
    muk = (L11 * r0 - L01 * r1) / det
    mub = (L00 * r1 - L01 * r0) / det
    b = max(b0 + 0.5 * (C + prior[j, 6] - (muk * r0 + mub * r1)), b0)
    return L00, L01, L11, det, gram, muk, mub, b


@loop
def _nodes_into(stats, prior, log_prior, worth, C, b0, u, out):
    for j in range(out.shape[1]):
        mk, mb, l00 = prior[j, 0], prior[j, 1], prior[j, 2]
        A00, A01, A11 = worth * stats[j, 0], worth * stats[j, 1], worth * stats[j, 2]
        det0 = math.exp(2.0 * (prior[j, 5] - log_prior[j]))  # stored exactly: l00 l11 - l01^2 cancels
        L00, L01, L11, det, gram, muk, mub, bn = node_posterior(prior, stats, j, worth, C, b0, det0)
        out[0, j], out[1, j], out[2, j], out[3, j], out[4, j] = muk, mub, L00, L01, L11
        out[5, j] = math.log(det)
        out[6, j] = bn
        out[7, j], out[8, j], out[9, j], out[10, j] = log_prior[j], 0.5 * math.log(det0), l00, det0 / l00
        out[11, j], out[12, j], out[13, j], out[14, j] = mk - u * mb, mb, A00, gram
        out[15, j] = A11 + 2.0 * u * A01 + u * u * A00


def nodes(stats, prior, log_prior, worth, C, b0, ubar):
    """Each node's posterior of ``[K'', B']`` given n (:mod:`~huntcrossley.estimators.bayes`),
    the Normal-Inverse-Gamma update of :func:`node_posterior`, and what identification reads.

    Parameters
    ----------
    stats : ndarray, shape (G, 5)
        The data's sums per node (the state's ``stats``).
    prior : ndarray, shape (G, 7)
        The prior per node (the state's: mean and precision of ``[K'', B']``, the log prior of n
        plus half the precision's log-determinant, the quadratic form of the mean).
    log_prior : ndarray, shape (G,)
        The log prior of n at the nodes.
    worth : float
        The count the forgotten samples are worth, over their weights' sum (``M / M2``).
    C : float
        The sum of squared (scaled) forces, times ``worth``.
    b0, ubar : float
        The noise prior's scale; the centre of the rate (the statistics' shear).

    Returns
    -------
    ndarray, shape (len(NODE_ROWS), G)
        Rows :data:`NODE_ROWS`, a column per node.
    """
    out = np.empty((len(NODE_ROWS), len(log_prior)))
    _nodes_into(np.ascontiguousarray(stats, dtype=float), np.ascontiguousarray(prior, dtype=float),
                np.ascontiguousarray(log_prior, dtype=float), float(worth), float(C), float(b0), float(ubar),
                out)
    return out


@helper
def even_weights(lo, step, G, m):
    """On the grid ``lo + i step`` of ``G`` nodes: the nodes ``k-1 .. k+2`` about ``m`` and the
    cubic's weights on them (``t`` = -1, 0, 1, 2); on a grid of three, the quadratic's on
    ``k-1 .. k+1`` (the fourth weight 0)."""
    if G < 4:
        k = min(max(int(np.rint((m - lo) / step)), 1), G - 2)
        t = (m - lo) / step - k
        return k, 0.5 * t * (t - 1.0), 1.0 - t * t, 0.5 * t * (t + 1.0), 0.0
    k = min(max(int(math.floor((m - lo) / step)), 1), G - 3)
    t = (m - lo) / step - k
    return (k, -t * (t - 1.0) * (t - 2.0) / 6.0, (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
            -(t + 1.0) * t * (t - 2.0) / 2.0, (t + 1.0) * t * (t - 1.0) / 6.0)


@helper
def _node_weights(grid, step, m):
    """The nodes about ``m`` and the weights between them (:func:`even_weights`)."""
    return even_weights(grid[0], step, len(grid), m)


@helper
def _between(y, r, k, w0, w1, w2, w3):
    """Row ``r`` of ``y`` at the point whose nodes and weights :func:`_node_weights` gave."""
    out = w0 * y[r, k - 1] + w1 * y[r, k] + w2 * y[r, k + 1]
    return out + w3 * y[r, k + 2] if y.shape[1] >= 4 else out


@loop
def _interpolate_into(y, grid, step, n, out):
    for i in range(len(n)):
        k, w0, w1, w2, w3 = _node_weights(grid, step, n[i])
        for r in range(y.shape[0]):
            out[r, i] = _between(y, r, k, w0, w1, w2, w3)


def interpolate(y, grid, n):
    """Quantities known at the nodes of n, between them: the cubic through the four nodes about
    each point (the quadratic through three on a grid of three).

    Parameters
    ----------
    y : ndarray, shape (rows, G)
        The quantities at the nodes.
    grid : ndarray, shape (G,)
        The nodes, evenly spaced (G >= 3).
    n : array_like, shape (m,)
        Where.

    Returns
    -------
    ndarray, shape (rows, m)
    """
    n, grid = np.ascontiguousarray(n, dtype=float), np.ascontiguousarray(grid, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    if y.ndim != 2 or y.shape[1] != len(grid) or len(grid) < 3:
        raise ValueError(f"y needs a column per node of a grid of 3 or more: {y.shape}, {len(grid)} nodes")
    out = np.empty((y.shape[0], len(n)))
    _interpolate_into(y, grid, float(grid[1] - grid[0]), n, out)
    return out


#: the node quantities the log density of n reads (:func:`log_density`, :func:`fine_grid`)
DENSITY_NODES = ("lp", "l0", "logdet", "bn")


@helper
def log_density_of(prior, logdet, bn, a, b0):
    """The posterior log density of n, unnormalised, from its parts at one n: the log prior with
    half the prior precision's log-determinant (``lp + l0``), less half the posterior's
    log-determinant, less ``a ln max(bn, b0)``."""
    return prior - 0.5 * logdet - a * math.log(max(bn, b0))


@helper
def _log_density_at(rows, grid, step, a, b0, m):
    """The posterior log density of n at ``m`` (:func:`log_density_of`) of the rows
    :data:`DENSITY_NODES` between the nodes."""
    k, w0, w1, w2, w3 = _node_weights(grid, step, m)
    return log_density_of(_between(rows, 0, k, w0, w1, w2, w3) + _between(rows, 1, k, w0, w1, w2, w3),
                          _between(rows, 2, k, w0, w1, w2, w3), _between(rows, 3, k, w0, w1, w2, w3), a, b0)


@loop
def _log_density_into(rows, grid, step, a, b0, n, out):
    for i in range(len(n)):
        out[i] = _log_density_at(rows, grid, step, a, b0, n[i])


def log_density(rows, grid, a, b0, n):
    """The posterior log density of n, unnormalised.

    Parameters
    ----------
    rows : ndarray, shape (4, G)
        The node quantities :data:`DENSITY_NODES` (:func:`nodes`).
    grid : ndarray, shape (G,)
        The nodes of n.
    a, b0 : float
        The noise posterior's shape; the noise prior's scale.
    n : array_like, shape (m,)
        Where.

    Returns
    -------
    ndarray, shape (m,)
    """
    grid, n = np.ascontiguousarray(grid, dtype=float), np.ascontiguousarray(n, dtype=float)
    out = np.empty(len(n))
    _log_density_into(np.ascontiguousarray(rows, dtype=float), grid, float(grid[1] - grid[0]), float(a),
                      float(b0), n, out)
    return out


@loop
def _fine_into(rows, grid, step, a, b0, lo, hi, n, w, e, near):
    FINE = len(n)
    for zoom in range(8):
        spacing = (hi - lo) / (FINE - 1)
        for i in range(FINE):  # as np.linspace
            n[i] = lo + i * spacing
        n[FINE - 1] = hi
        peak = -math.inf
        for i in range(FINE):
            w[i] = _log_density_at(rows, grid, step, a, b0, n[i])
            if math.isfinite(w[i]) and w[i] > peak:
                peak = w[i]
        if peak == -math.inf:
            return False
        # the points whose weight exp(L - peak) exceeds 1e-14: only those within a margin of
        # ln 1e-14 can (the exponentials of a pass that is zoomed past are not needed)
        first_kept, last_kept = -1, -1
        for i in range(FINE):
            near[i] = math.isfinite(w[i]) and w[i] - peak > _LOG_KEPT
            if near[i]:
                e[i] = math.exp(w[i] - peak)
                if e[i] > 1e-14:
                    last_kept = i
                    if first_kept < 0:
                        first_kept = i
        final = last_kept - first_kept >= 200 or hi - lo < 1e-12 * max(abs(hi), 1.0)
        if final or zoom == 7:
            for i in range(FINE):
                w[i] = e[i] if near[i] else (math.exp(w[i] - peak) if math.isfinite(w[i]) else 0.0)
            return True
        lo, hi = n[max(first_kept - 1, 0)], n[min(last_kept + 1, FINE - 1)]
    return True


def fine_grid(rows, grid, a, b0, size):
    """The posterior of n on ``size`` evenly spaced points, zoomed in (up to 7 times) until the
    points where its density exceeds 1e-14 of its peak span at least 200 of them.

    Parameters
    ----------
    rows : ndarray, shape (4, G)
        The node quantities :data:`DENSITY_NODES` of the log density (:func:`log_density`).
    grid : ndarray, shape (G,)
        The nodes of n.
    a, b0 : float
        The noise posterior's shape; the noise prior's scale.
    size : int
        Points of the fine grid.

    Returns
    -------
    (n, weights) or None
        The points and the density there (unnormalised, peak 1); None where the log density is
        finite nowhere.
    """
    n, w = np.empty(size), np.empty(size)
    grid = np.ascontiguousarray(grid, dtype=float)
    found = _fine_into(np.ascontiguousarray(rows, dtype=float), grid, float(grid[1] - grid[0]), float(a),
                       float(b0), float(grid[0]), float(grid[-1]), n, w, np.empty(size),
                       np.empty(size, np.bool_))
    return (n, w) if found else None


#: the node quantities :func:`cells` reads, in this order
CELL_NODES = ("muk", "mub", "L00", "L01", "L11", "bn", "logdet", "mb")
#: the rows of the table of cells :func:`cells` writes: each cell's mass (summing to 1), the
#: node quantities at its middle (``v = max(bn, b0) / a``, the Student-t's squared scale per unit
#: of the adjugate, and ``det = exp(logdet)``), its middle ``n`` and ``scale = f_s exp(-n ln_c)``
CELL_ROWS = ("c", "muk", "mub", "L00", "L01", "L11", "v", "det", "mb", "n", "scale")
#: the marginals :func:`marginal` gives
MARGINALS = {"K": 0, "K|B0": 1, "B": 2, "F": 3}


@loop
def _cells_into(rows, grid, step, fine_n, fine_w, tail, b0, a, f_s, ln_c, ends, table):
    total = 0.0
    for j in range(len(fine_n) - 1):
        total += 0.5 * (fine_w[j] + fine_w[j + 1])
    count, mass, half, last = 0, 0.0, 0.5 * (fine_n[1] - fine_n[0]), -2
    for j in range(len(fine_n) - 1):
        c = 0.5 * (fine_w[j] + fine_w[j + 1])
        if not c > tail * total:
            continue
        # the rows at the cell's two ends (its left the last cell's right, where that was kept)
        if last != j - 1:
            k, x0, x1, x2, x3 = _node_weights(grid, step, fine_n[j])
            for r in range(len(CELL_NODES)):
                ends[r, 1] = _between(rows, r, k, x0, x1, x2, x3)
        k, x0, x1, x2, x3 = _node_weights(grid, step, fine_n[j + 1])
        for r in range(len(CELL_NODES)):  # into rows 1 to 8: bn and logdet into v's and det's
            ends[r, 0], ends[r, 1] = ends[r, 1], _between(rows, r, k, x0, x1, x2, x3)
            table[r + 1, count] = 0.5 * (ends[r, 0] + ends[r, 1])
        last = j
        table[6, count] = max(table[6, count], b0) / a
        table[7, count] = math.exp(table[7, count])
        table[0, count] = c
        table[9, count] = fine_n[j] + half
        table[10, count] = f_s * math.exp(-table[9, count] * ln_c)
        mass += c
        count += 1
    for j in range(count):
        table[0, j] /= mass
    return count


def cells(rows, grid, fine_n, fine_w, tail, b0, a, f_s, ln_c):
    """The table of the cells of the fine grid of n (between its points ``j`` and ``j + 1``)
    that hold more than ``tail`` of its mass (together less than the grid's size times it).

    Parameters
    ----------
    rows : ndarray, shape (len(CELL_NODES), G)
        The node quantities :data:`CELL_NODES`.
    grid : ndarray, shape (G,)
        The nodes of n.
    fine_n, fine_w : ndarray
        The fine grid and its weights (:func:`fine_grid`).
    tail : float
        The smallest share of the mass a cell kept holds.
    b0, a, f_s, ln_c : float
        The noise prior's scale, the noise posterior's shape, the force scale and the log of the
        depth's centre.

    Returns
    -------
    ndarray, shape (len(CELL_ROWS), cells)
        Rows :data:`CELL_ROWS`, a column per cell: the node quantities at its middle, the mean of
        their values at its two ends (the draws are uniform in n within a cell, the quantities
        linear).
    """
    grid = np.ascontiguousarray(grid, dtype=float)
    table = np.empty((len(CELL_ROWS), len(fine_n) - 1))
    count = _cells_into(np.ascontiguousarray(rows, dtype=float), grid, float(grid[1] - grid[0]),
                        np.ascontiguousarray(fine_n, dtype=float), np.ascontiguousarray(fine_w, dtype=float),
                        float(tail), float(b0), float(a), float(f_s), float(ln_c),
                        np.empty((len(CELL_NODES), 2)), table)
    return np.ascontiguousarray(table[:, :count])


@loop
def _marginal_into(mode, table, u, v_s, w, depth, positive, nu, z_tail, c, loc, sd, own, other):
    for j in range(table.shape[1]):
        muk, mub, L00, L01, L11 = table[1, j], table[2, j], table[3, j], table[4, j], table[5, j]
        v, det, mb, scale = table[6, j], table[7, j], table[8, j], table[10, j]
        var = v / det  # times the adjugate of Lambda: the covariance
        loc_k, sd_k = muk - u * mub, math.sqrt(var * max(L11 + 2.0 * u * L01 + u * u * L00, 0.0))
        loc_b, sd_b = mub, math.sqrt(var * L00)
        below_k = _below_zero_of(loc_k, sd_k, nu, z_tail) if positive and mode != 1 else 0.0
        below_b = _below_zero_of(loc_b, sd_b, nu, z_tail) if positive and mode != 1 else 0.0
        if mode == 1:  # K' given B' at its prior mean mb
            at, spread = muk - L01 / L00 * (mb - mub) - u * mb, math.sqrt(v / L00)
            own[j], other[j] = _below_zero_of(at, spread, nu, z_tail) if positive else 0.0, 0.0
        elif mode == 0:
            at, spread, own[j], other[j] = loc_k, sd_k, below_k, below_b
        elif mode == 2:
            at, spread, own[j], other[j] = loc_b, sd_b, below_b, below_k
            scale = scale / v_s
        else:  # d^n scale(n) (K'' + w B'), w = dd / v - ubar; the force itself is not truncated
            at, spread = muk + w * mub, math.sqrt(var * max(L11 - 2.0 * w * L01 + w * w * L00, 0.0))
            own[j], other[j], scale = 0.0, below_k + below_b, scale * depth ** table[9, j]
        c[j], loc[j], sd[j] = table[0, j], scale * at, scale * spread


def marginal(name, table, *, ubar, v_s, positive, nu, z_tail, rate=0.0, depth=1.0):
    """A marginal of the posterior as a mixture of Student-t's over the cells of n's fine grid.
    As the draws: ``[K'', B'] | n ~ t(mu, (b / a) Lambda^-1)``, ``K' = K'' - ubar B'``
    (:mod:`~huntcrossley.estimators.bayes`).

    Parameters
    ----------
    name : str
        A key of :data:`MARGINALS`: ``"K"``, ``"K|B0"`` (K given B at its prior mean), ``"B"``,
        or ``"F"``, the force ``d^n (K + B dd)`` at ``depth`` d and ``rate`` dd.
    table : ndarray
        The cells (:func:`cells`).
    ubar, v_s : float
        The rate's centre and scale (the statistics' coordinates).
    positive : bool
        Whether K and B are truncated at 0.
    nu, z_tail : float
        Degrees of freedom; the scales beyond which a Student-t's tail counts as nothing.
    rate, depth : float
        The force's (``"F"`` only).

    Returns
    -------
    (c, loc, sd, own, other) : tuple of ndarray
        Per cell its mass, its Student-t's location and scale in physical units, and where
        ``positive`` the mass below 0 of the quantity itself (K, B; 0 for the force) and of the
        other coefficients.
    """
    out = [np.empty(table.shape[1]) for _ in range(5)]
    _marginal_into(MARGINALS[name], table, float(ubar), float(v_s), float(rate) / float(v_s) - float(ubar),
                   float(depth), bool(positive), float(nu), float(z_tail), *out)
    return tuple(out)


@helper
def _merge(c, loc, sd, span, scale, run, mass, centre, spread):
    """Runs of neighbouring Student-t's merged into one where their locations lie within ``span``
    of their scale and their scales within ``scale`` of each other: one of the run's mass, mean
    and variance (about the run's first location, without cancellation, no narrower than its
    narrowest), into ``mass, centre, spread``; the number of runs, or -1 (nothing written) where
    more than 0.8 of the cells would remain."""
    N, runs, total = len(c), 1, 0.0
    if N < 2:
        return -1
    run[0] = 0.0
    for j in range(1, N):
        total += (abs(loc[j] - loc[j - 1]) / sd[j - 1] / span
                  + abs(math.log(sd[j]) - math.log(sd[j - 1])) / scale)
        run[j] = math.floor(total)
        if run[j] != run[j - 1]:
            runs += 1
    if runs > 0.8 * N:
        return -1
    k, ref, m, s1, s2, smallest = -1, 0.0, 0.0, 0.0, 0.0, 0.0
    for j in range(N + 1):
        if j == N or j == 0 or run[j] != run[j - 1]:
            if k >= 0:
                shift = s1 / m
                mass[k], centre[k] = m, ref + shift
                spread[k] = math.sqrt(max(s2 / m - shift * shift, smallest * smallest))
            if j == N:
                break
            k, ref, m, s1, s2, smallest = k + 1, loc[j], 0.0, 0.0, 0.0, sd[j]
        m += c[j]
        s1 += c[j] * (loc[j] - ref)
        s2 += c[j] * (sd[j] ** 2 + (loc[j] - ref) ** 2)
        smallest = min(smallest, sd[j])
    return runs


@helper
def _below_zero_of(loc, sd, nu, z_tail):
    """A Student-t's mass below 0, taken as 0 or 1 where 0 lies ``z_tail`` scales or more beyond
    its location."""
    z = -loc / sd if sd > 0.0 else (math.inf if loc < 0.0 else -math.inf)
    return 1.0 if z >= z_tail else (t_cdf_at(nu, z) if abs(z) < z_tail else 0.0)


@helper
def _quantile(prob, x, lo, hi, spread, c, loc, sd, own, kept, heavy, N, nu, z_tail, log_norm):
    """The ``prob`` quantile of the mixture's first ``N`` cells by safeguarded Newton from ``x``
    within ``[lo, hi]`` (:func:`exact_quantiles`)."""
    tol = 1e-10 * min(prob, 1.0 - prob)
    for _ in range(200):
        F, f = 0.0, 0.0
        for j in range(N):
            z = (x - loc[j]) / sd[j]
            if z >= z_tail:  # the cell wholly below x
                F += c[j]
            elif abs(z) < z_tail:  # its CDF at x is neither 0 nor 1
                # above its truncation: T(z) - T(z0), or where it is heavy T(-z0) - T(-z), both
                # of its mass above 0
                part = kept[j] - t_cdf_at(nu, -z) if heavy[j] else t_cdf_at(nu, z) - own[j]
                F += c[j] / kept[j] * max(part, 0.0)
                f += c[j] / (sd[j] * kept[j]) * math.exp(log_norm - 0.5 * (nu + 1.0) * math.log1p(z * z / nu))
        if F < prob:
            lo = x
        else:
            hi = x
        if abs(F - prob) <= tol or hi - lo <= 1e-12 * max(abs(x), spread):
            break
        step = x - (F - prob) / f if f > 0.0 else math.nan
        x = step if lo < step < hi else 0.5 * (lo + hi)
    return x


@loop
def _exact_into(c, loc, sd, own, other, truncated, nu, z_tail, log_norm, negligible, span, scale,
                probs, z_start, run, mc, mloc, msd, mown, kept, heavy, out):
    N = len(c)
    if N == 0:
        return False
    neglected = 0.0
    for j in range(N):
        if not (math.isfinite(loc[j]) and math.isfinite(sd[j]) and sd[j] > 0.0
                and 1.0 - own[j] - other[j] > 0.0):
            return False
        neglected += c[j] * (other[j] / (1.0 - own[j] - other[j]))
    if neglected > negligible:  # what neglecting the others' truncation moves the CDF by
        return False
    # where a truncation counts, runs merge within a tenth of the spans: a run truncated as one
    # Student-t misses its cells' masses below 0 (in tests/test_posterior_kernels.py's case by
    # 2.5e-3 of the half-width at the full spans, 3e-5 at a tenth)
    near_zero = False
    for j in range(N):
        near_zero = near_zero or (truncated and own[j] > negligible)
    narrow = _NEAR_ZERO_MERGE if near_zero else 1.0
    runs = _merge(c, loc, sd, span * narrow, scale * narrow, run, mc, mloc, msd)
    if runs < 0:
        runs = N
        for j in range(N):
            mc[j], mloc[j], msd[j], mown[j] = c[j], loc[j], sd[j], own[j]
    else:  # cells merged: their mass below 0 (negligible) is the merged Student-t's
        for j in range(runs):
            mown[j] = _below_zero_of(mloc[j], msd[j], nu, z_tail) if truncated else 0.0
    lo, hi, mean = math.inf, -math.inf, 0.0
    for j in range(runs):
        # each cell's mass above 0 from its own tail where it is the smaller (no cancellation
        # where nearly all of a cell lies below 0)
        heavy[j] = mown[j] > 0.5
        kept[j] = t_cdf_at(nu, mloc[j] / msd[j]) if heavy[j] else 1.0 - mown[j]
        if not kept[j] > 0.0:
            return False
        lo, hi = min(lo, mloc[j] - z_tail * msd[j]), max(hi, mloc[j] + z_tail * msd[j])
        mean += mc[j] * mloc[j]
    if truncated:
        lo = max(lo, 0.0)
    spread = 0.0
    for j in range(runs):
        spread += mc[j] * (msd[j] ** 2 + (mloc[j] - mean) ** 2)
    spread = math.sqrt(max(spread, 0.0))
    for p in range(len(probs)):
        start = min(max(mean + spread * z_start[p], lo), hi)  # the normal's
        out[p] = _quantile(probs[p], start, lo, hi, spread, mc, mloc, msd, mown, kept, heavy, runs, nu,
                           z_tail, log_norm)
    return True


def exact_quantiles(probs, c, loc, sd, own, other, *, truncated, nu, z_tail, negligible, span, scale):
    """The quantiles of a mixture of Student-t's, each truncated below 0 where asked, solved from
    the mixture's CDF by safeguarded Newton from the normal's quantiles: to 1e-10 of ``min(p, 1 -
    p)`` in probability, or a bracket of 1e-12 of the larger of ``|x|`` and the mixture's spread.
    Runs of nearly equal cells are merged first (:func:`_merge`; within a tenth of the spans
    where a truncation counts).

    Parameters
    ----------
    probs : array_like
        The probabilities.
    c, loc, sd : ndarray
        The cells' masses (summing to 1), locations and scales.
    own : ndarray
        Each cell's mass below 0 (where ``truncated``).
    other : ndarray
        Each cell's mass lost to a truncation of other coefficients, which this neglects.
    truncated : bool
        Whether each cell is truncated below 0.
    nu, z_tail : float
        Degrees of freedom; the scales beyond which a cell's CDF is 0 or 1.
    negligible : float
        The most that neglecting ``other`` may move the CDF by.
    span, scale : float
        Merge cells whose locations lie within ``span`` of their scale and whose scales lie
        within ``scale`` of each other.

    Returns
    -------
    ndarray or None
        The quantiles; None where neglecting ``other`` would move the CDF by more than
        ``negligible``, a cell is not finite, or there is none.
    """
    probs = np.ascontiguousarray(probs, dtype=float)
    log_norm = math.lgamma(0.5 * (nu + 1.0)) - math.lgamma(0.5 * nu) - 0.5 * math.log(nu * math.pi)
    N = len(c)
    scratch = [np.empty(N) for _ in range(6)]
    out = np.empty(len(probs))
    arrays = (np.ascontiguousarray(a, dtype=float) for a in (c, loc, sd, own, other))
    found = _exact_into(*arrays, bool(truncated), float(nu), float(z_tail), log_norm, float(negligible),
                        float(span), float(scale), probs, np.ascontiguousarray(ndtri(probs)), *scratch,
                        np.empty(N, dtype=np.bool_), out)
    return out if found else None
