"""The compiled arithmetic of the bayes posterior's summaries against SciPy: the quantiles of
Student-t mixtures, truncated or not, merged or not, and the cubic between the grid's nodes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import lagrange
from scipy.optimize import brentq
from scipy.special import stdtr, stdtrit

from huntcrossley.estimators import posterior_kernels as kernels
from huntcrossley.estimators.student_t import EXPANDED_DOF

Z_TAIL = 40.0  # wide: the tails neglected are below anything these tests resolve


PROBS = (0.025, 0.5, 0.975)


def _cdf(c, loc, sd, nu, truncated):
    """SciPy's mixture CDF, each cell truncated below 0 where asked."""
    c, loc, sd = (np.asarray(x, dtype=float) for x in (c, loc, sd))
    below = stdtr(nu, -loc / sd) if truncated else np.zeros_like(loc)

    def cdf(x):
        inside = stdtr(nu, (x - loc) / sd)
        return float(c @ ((np.maximum(inside - below, 0.0) if truncated else inside) / (1.0 - below)))

    return cdf


def _quantiles(c, loc, sd, nu, truncated, probs=PROBS):
    """SciPy's: the mixture CDF solved by brentq."""
    cdf = _cdf(c, loc, sd, nu, truncated)
    loc, sd = np.asarray(loc, dtype=float), np.asarray(sd, dtype=float)
    lo, hi = (0.0 if truncated else float(np.min(loc - 60 * sd))), float(np.max(loc + 60 * sd))
    return np.array([brentq(lambda x, p=p: cdf(x) - p, lo, hi, xtol=1e-14, rtol=1e-13) for p in probs])


def _exact(c, loc, sd, nu, truncated, probs=PROBS):
    c, loc, sd = (np.asarray(x, dtype=float) for x in (c, loc, sd))
    own = stdtr(nu, -loc / sd) if truncated else np.zeros_like(loc)
    return kernels.exact_quantiles(probs, c, loc, sd, own, np.zeros_like(loc), truncated=truncated, nu=nu,
                                   z_tail=Z_TAIL, negligible=1e-9, span=0.3, scale=0.02)


def _check(got, c, loc, sd, nu, truncated):
    """Below the expansion's degrees of freedom the quantiles are SciPy's; beyond, the CDF there
    is within the expansion's 3e-7 of the probability."""
    if nu < EXPANDED_DOF:
        assert got == pytest.approx(_quantiles(c, loc, sd, nu, truncated), rel=1e-8)
    else:
        cdf = _cdf(c, loc, sd, nu, truncated)
        assert max(abs(cdf(x) - p) for x, p in zip(got, PROBS, strict=True)) < 3e-7


@pytest.mark.parametrize("nu", [3.0, 30.0, 5000.0])
def test_one_student_t_gives_scipys_quantiles(nu):
    got = _exact([1.0], [2.0], [0.5], nu, truncated=False)
    _check(got, [1.0], [2.0], [0.5], nu, truncated=False)
    if nu < EXPANDED_DOF:
        assert got == pytest.approx(2.0 + 0.5 * stdtrit(nu, PROBS), rel=1e-9)


@pytest.mark.parametrize("nu", [4.0, 2500.0])
def test_a_truncated_mixture_gives_the_brentq_quantiles(nu):
    c, loc, sd = [0.2, 0.5, 0.3], [0.3, 1.0, -0.5], [1.0, 0.4, 0.6]  # the third mostly below 0
    got = _exact(c, loc, sd, nu, truncated=True)
    _check(got, c, loc, sd, nu, truncated=True)
    assert np.all(got > 0.0)


def _runs(c, loc, sd):
    """How many runs the cells merge into (-1: not merged)."""
    scratch = [np.empty(len(c)) for _ in range(4)]
    return kernels._merge(c, loc, sd, 0.3, 0.02, *scratch)


def test_merged_cells_keep_the_mixtures_quantiles():
    """300 cells whose locations drift by a small fraction of their scale: merged into a few
    runs (moment-matched), the quantiles stay within 1e-4 of the half-width of the unmerged
    mixture's."""
    loc = np.linspace(1.0, 1.6, 300)
    sd = np.full(300, 0.5)
    c = np.exp(-0.5 * ((loc - 1.3) / 0.1) ** 2)
    c /= c.sum()
    assert 0 < _runs(c, loc, sd) < 0.8 * len(c)
    got, want = _exact(c, loc, sd, 800.0, truncated=False), _quantiles(c, loc, sd, 800.0, truncated=False)
    assert np.max(np.abs(got - want)) < 1e-4 * (want[2] - want[0]) / 2


def test_cells_a_truncation_counts_for_merge_within_narrower_spans():
    """Cells near 0 and truncated there: merged at the full spans into 3 runs, each truncated as
    one Student-t, their quantiles miss SciPy's by 2.5e-3 of the half-width; merged within a
    tenth of the spans, by under 1e-4."""
    loc = np.linspace(0.05, 0.25, 300)
    sd = np.full(300, 0.3)
    c = np.full(300, 1.0 / 300)
    assert _runs(c, loc, sd) == 3
    want = _quantiles(c, loc, sd, 30.0, truncated=True)
    half = (want[2] - want[0]) / 2
    runs = [np.empty(len(c)) for _ in range(4)]
    merged = kernels._merge(c, loc, sd, 0.3, 0.02, *runs)
    at_full_spans = _exact(*(x[:merged] for x in runs[1:]), 30.0, truncated=True)
    assert np.max(np.abs(at_full_spans - want)) > 2e-3 * half
    got = _exact(c, loc, sd, 30.0, truncated=True)
    assert np.max(np.abs(got - want)) < 1e-4 * half


def test_an_empty_mixture_has_no_quantiles():
    empty = np.zeros(0)
    assert kernels.exact_quantiles([0.5], empty, empty, empty, empty, empty, truncated=False, nu=10.0,
                                   z_tail=Z_TAIL, negligible=1e-9, span=0.3, scale=0.02) is None


def test_a_mass_the_truncation_of_others_would_move_gives_none():
    loc, sd = np.array([1.0, 2.0]), np.array([1.0, 1.0])
    other = np.array([0.0, 1e-6])
    got = kernels.exact_quantiles([0.5], [0.5, 0.5], loc, sd, np.zeros(2), other, truncated=False, nu=10.0,
                                  z_tail=Z_TAIL, negligible=1e-9, span=0.3, scale=0.02)
    assert got is None


@pytest.mark.parametrize("G", [3, 4, 9])
def test_the_cubic_between_nodes_is_lagranges(G):
    """The cubic through the four nodes about each point (the quadratic through three on a
    grid of three), as scipy's Lagrange polynomial through the same nodes."""
    grid = np.linspace(0.5, 2.0, G)
    y = np.vstack([np.sin(3.0 * grid), grid**2])
    n = np.linspace(0.5, 2.0, 37)
    got = kernels.interpolate(y, grid, n)
    h = grid[1] - grid[0]
    for i, m in enumerate(n):
        if G < 4:
            nodes = np.arange(G)
        else:
            k = int(np.clip(np.floor((m - grid[0]) / h), 1, G - 3))
            nodes = np.arange(k - 1, k + 3)
        for r in range(2):
            assert got[r, i] == pytest.approx(lagrange(grid[nodes], y[r, nodes])(m), rel=1e-9, abs=1e-12)
