"""The posterior of the ``bayes`` estimator, read from its state: the nodes' Normal-Inverse-Gamma
posteriors, the density of n between them, draws, exact marginal quantiles, intervals, the mode
and identification.

The equations are in :mod:`huntcrossley.estimators.bayes`. Everything here is NumPy over the grid
(plain Python, called when asked, never in the 1 kHz loop).
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
from scipy.special import gammaln, ndtr, ndtri, stdtr, stdtrit

from huntcrossley._validate import InputError
from huntcrossley.estimators import uncertainty

__all__ = ["Posterior", "VIF_LIMIT_B", "relative_width"]

#: B is not identified where the damping column is this collinear with the elastic one (as ``fit``)
VIF_LIMIT_B = 1000.0
#: points of the fine grid of n, and the draws behind the posterior's summaries
FINE, REFERENCE = 2001, 20000
#: the draws behind the decisions health takes after every sample where the exact quantiles do not
#: hold (:meth:`Posterior.deciding`), and how near a limit of width their interval's width sends
#: the decision to the reference draws
#: (tests/test_bayes.py checks that their width lies within half the margin of the reference's,
#: on the calibration's materials from the first samples on)
ROUGH, ROUGH_MARGIN = 2000, 0.25
#: the probabilities of an equal-tailed 95 % interval, the level identification is judged at
Q95 = (0.025, 0.975)
#: the exact quantiles (:meth:`Posterior.exact_quantiles`) neglect a truncation at 0 whose mass
#: is at most this (what it moves a quantile by, in probability); a component's Student-t CDF is
#: taken as 0 or 1 beyond where its tail is below ``TAIL``
NEGLIGIBLE, TAIL = 1e-9, 1e-17
#: cells whose locations differ by at most this fraction of their scale, and whose scales differ by
#: at most this fraction, are merged (exact quantiles; tests/test_bayes.py checks the result)
MERGE_SPAN, MERGE_SCALE = 0.3, 0.02
#: from these degrees of freedom on, the Student-t CDF is its expansion about the normal (t_cdf)
EXPANDED_DOF = 1000.0


class Posterior:
    """The joint posterior over (K, B, n) held by a ``bayes`` state ``v`` on ``grid``."""

    def __init__(self, v, grid, positive, ratio, prior_sd_n):
        G = len(grid)
        self.grid, self.h, self.positive, self.ratio = grid, grid[1] - grid[0], positive, ratio
        self.prior_sd_n = prior_sd_n
        st, pr = v.stats[:G].copy(), v.prior[:G].copy()
        C, M, M2 = (float(x) for x in v.totals[:3])
        # the data's sums scaled to the count the forgotten samples are worth (bayes module
        # docstring, "Forgetting"): 1 without forgetting
        worth = M / M2 if M2 > 0.0 else 1.0
        st *= worth
        C, M = C * worth, M * worth
        a0, b0 = float(v.noise[0]), float(v.noise[1])
        self.ln_c, self.v_s, self.f_s = (float(x) for x in v.scales[:3])
        self.ubar = float(v.scales[4])  # statistics and prior in [K'' = K' + ubar B', B'] (bayes)
        mk, mb, l00, l01, l11, const, q0 = pr[:, :7].T
        A00, A01, A11 = st[:, 0], st[:, 1], st[:, 2]
        L00, L01, L11 = l00 + A00, l01 + A01, l11 + A11
        det0 = np.exp(2.0 * (pr[:, 5] - v.log_prior[:G]))  # stored exactly: l00 l11 - l01^2 cancels
        gram = np.maximum(A00 * A11 - A01**2, 0.0)
        det = det0 + (l00 * A11 + l11 * A00 - 2.0 * l01 * A01) + gram
        r0, r1 = l00 * mk + l01 * mb + st[:, 3], l01 * mk + l11 * mb + st[:, 4]
        muk = (L11 * r0 - L01 * r1) / det
        mub = (L00 * r1 - L01 * r0) / det
        bn = np.maximum(b0 + 0.5 * (C + q0 - (muk * r0 + mub * r1)), b0)
        self.a, self.b0, self.a0, self.M = a0 + 0.5 * M, b0, a0, M
        u = self.ubar
        self.q = {"muk": muk, "mub": mub, "L00": L00, "L01": L01, "L11": L11, "logdet": np.log(det),
                  "bn": bn, "lp": v.log_prior[:G].copy(), "l0": 0.5 * np.log(det0), "lk": l00,
                  "lb": det0 / l00, "mk": mk - u * mb, "mb": mb, "A00": A00, "gram": gram,
                  "A22": A11 + 2.0 * u * A01 + u * u * A00}
        self._node_L = self.q["lp"] + self.q["l0"] - 0.5 * self.q["logdet"] - self.a * np.log(bn)
        self._fine()
        self._reference = self._conditional_k = self._cells = self._fine_weights = None
        self._tables, self._quantiles, self._why, self._exact = {}, {}, {}, {}
        self._rough, self._tail, self._cell_table, self._force_other = False, None, None, None

    # --- between nodes ------------------------------------------------------------------------
    def at(self, name, n, weights=None):
        """Quantity ``name`` at exponents ``n``, interpolated by the cubic through the four nodes
        about each (the quadratic through three at a grid of three); ``weights``, the
        interpolation's at ``n`` (:meth:`_weights`), where several quantities are read there."""
        k, weights = weights or self._weights(n)
        y = self.q[name]
        out = weights[0] * y[k - 1] + weights[1] * y[k] + weights[2] * y[k + 1]
        return out + weights[3] * y[k + 2] if len(weights) > 3 else out

    def _weights(self, n):
        """The interpolation's nodes and weights at ``n``."""
        m = np.asarray(n, dtype=float)
        G = len(self.grid)
        if G < 4:
            k = np.clip(np.rint((m - self.grid[0]) / self.h).astype(int), 1, G - 2)
            t = (m - self.grid[k]) / self.h
            return k, (0.5 * t * (t - 1.0), 1.0 - t * t, 0.5 * t * (t + 1.0))
        k = np.clip(np.floor((m - self.grid[0]) / self.h).astype(int), 1, G - 3)
        t = (m - self.grid[k]) / self.h  # nodes k-1, k, k+1, k+2 at t = -1, 0, 1, 2
        return k, (-t * (t - 1.0) * (t - 2.0) / 6.0, (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
                   -(t + 1.0) * t * (t - 2.0) / 2.0, (t + 1.0) * t * (t - 1.0) / 6.0)

    def log_density_n(self, n):
        """The posterior log density of n (unnormalised)."""
        w = self._weights(n)
        bn = np.maximum(self.at("bn", n, w), self.b0)
        return self.at("lp", n, w) + self.at("l0", n, w) - 0.5 * self.at("logdet", n, w) - self.a * np.log(bn)

    def _fine(self):
        """The posterior of n on a fine grid, zoomed in until its mass spans many points."""
        lo, hi = float(self.grid[0]), float(self.grid[-1])
        for _ in range(8):
            n = np.linspace(lo, hi, FINE)
            L = self.log_density_n(n)
            if not np.isfinite(L).any():
                raise InputError("the posterior is not finite on the grid of n: a prior far narrower "
                                 "than the data's spread (K_prior, B_prior) leaves it beyond the "
                                 "arithmetic; widen the prior")
            w = np.exp(np.where(np.isfinite(L), L - np.nanmax(np.where(np.isfinite(L), L, np.nan)), -np.inf))
            keep = np.flatnonzero(w > 1e-14)
            i0, i1 = keep[0], keep[-1]
            if i1 - i0 >= 200 or hi - lo < 1e-12 * max(abs(hi), 1.0):
                break
            lo, hi = n[max(i0 - 1, 0)], n[min(i1 + 1, FINE - 1)]
        self.fine_n, self.fine_w, self.step = n, w / w.sum(), n[1] - n[0]
        self.n_mean = float(self.fine_w @ n)
        self.n_sd = math.sqrt(max(float(self.fine_w @ (n - self.n_mean) ** 2), 0.0))

    def _to_physical(self, kp, bp, n):
        scale = self.f_s * np.exp(-n * self.ln_c)
        return kp * scale, bp * scale / self.v_s

    # --- draws ----------------------------------------------------------------------------------
    def draw_n(self, size, rng):
        """Stratified draws of n, one per ``1/size`` of its probability, uniform within a cell of
        the fine grid (cell ``j`` spans nodes ``j, j+1`` and holds their mean weight): ``(n, cell,
        s)``, ``n = fine_n[cell] + s step``, sorted (the callers shuffle their rows). Stratified,
        each draw's marginal is still the posterior's, with less spread between runs."""
        if self._cells is None:
            self._cells = np.cumsum(0.5 * (self.fine_w[:-1] + self.fine_w[1:]))
        c = self._cells
        u = (np.arange(size) + rng.random(size)) * (c[-1] / size)
        cell = np.minimum(np.searchsorted(c, u, side="right"), len(c) - 1)
        s = rng.random(size)
        return self.fine_n[cell] + s * self.step, cell, s

    def _along(self, name, cell, s):
        """Quantity ``name`` at the drawn n: tabulated on the fine grid once (:meth:`at`), then
        linear within each cell (at least 200 cells span the posterior of n, :meth:`_fine`)."""
        y = self._table(name)
        return y[cell] + s * (y[cell + 1] - y[cell])

    def _table(self, name):
        """Quantity ``name`` on the fine grid of n (cached)."""
        if name not in self._tables:
            if self._fine_weights is None:
                self._fine_weights = self._weights(self.fine_n)
            self._tables[name] = self.at(name, self.fine_n, self._fine_weights)
        return self._tables[name]

    def _draw_beta(self, cell, s, rng):
        """[K', B'] | n, data: Student-t (sigma^2 ~ IG(a, b), then Gaussian), positive if asked
        (a draw outside redrawn, up to 100 times, then clipped)."""
        muk, mub = self._along("muk", cell, s), self._along("mub", cell, s)
        L00, L01, L11 = (self._along(k, cell, s) for k in ("L00", "L01", "L11"))
        bn = np.maximum(self._along("bn", cell, s), self.b0)
        det = np.exp(self._along("logdet", cell, s))
        c00 = np.sqrt(np.maximum(L11 / det, 0.0))
        c10 = np.where(c00 > 0, -L01 / det / np.where(c00 > 0, c00, 1.0), 0.0)
        c11 = np.sqrt(np.maximum(L00 / det - c10**2, 0.0))

        def draw(bn, c00, c10, c11, muk, mub):
            sigma = np.sqrt(bn / rng.gamma(self.a, 1.0, len(bn)))
            e0, e1 = rng.standard_normal(len(bn)), rng.standard_normal(len(bn))
            b = mub + sigma * (c10 * e0 + c11 * e1)
            return np.column_stack([muk + sigma * c00 * e0 - self.ubar * b, b])

        return self._redrawn(draw, (bn, c00, c10, c11, muk, mub))

    def _redrawn(self, draw, args):
        """``draw(*args)``, each row with a negative entry drawn again from its own arguments'
        rows, up to 100 times in all, then clipped at 0, where ``positive`` (else as drawn)."""
        out = draw(*args)
        for _ in range(99 if self.positive else 0):
            todo = np.flatnonzero((out < 0).reshape(len(out), -1).any(axis=1))
            if not len(todo):
                break
            out[todo] = draw(*(x[todo] for x in args))
        if self.positive:
            np.maximum(out, 0.0, out=out)
        return out

    def samples(self, size, rng):
        n, cell, s = self.draw_n(size, rng)
        beta = self._draw_beta(cell, s, rng)
        K, B = self._to_physical(beta[:, 0], beta[:, 1], n)
        return np.column_stack([K, B, n])[rng.permutation(size)]

    def reference_samples(self):
        """20,000 draws, seed 0: the summaries' draws (cached)."""
        if self._reference is None:
            self._reference = self.samples(REFERENCE, np.random.default_rng(0))
        return self._reference

    def given_b_prior(self, size, rng):
        """Draws of (K, B, n) with B at its prior mean: K | B, n (where B is not identified)."""
        n, cell, s = self.draw_n(size, rng)
        L00, mb = self._along("L00", cell, s), self._along("mb", cell, s)
        mean = (self._along("muk", cell, s) - self._along("L01", cell, s) / L00
                * (mb - self._along("mub", cell, s)) - self.ubar * mb)
        bn = np.maximum(self._along("bn", cell, s), self.b0)

        def draw(bn, L00, mean):
            return mean + np.sqrt(bn / rng.gamma(self.a, 1.0, len(bn)) / L00) * rng.standard_normal(len(bn))

        kp = self._redrawn(draw, (bn, L00, mean))
        K, B = self._to_physical(kp, mb, n)
        return np.column_stack([K, B, n])[rng.permutation(size)]

    def _k_given_b_prior(self):
        """20,000 draws of K given B at its prior mean, seed 1 (cached)."""
        if self._conditional_k is None:
            self._conditional_k = self.given_b_prior(REFERENCE, np.random.default_rng(1))[:, 0]
        return self._conditional_k

    # --- exact marginals ------------------------------------------------------------------------
    def _middles(self):
        """The quantities at the middle of each cell of n's fine grid that holds more than
        :data:`TAIL` of the mass (together less than the grid's size times it), where the draws
        are uniform in n and the quantities linear: a dict of arrays (cached)."""
        if self._cell_table is None:
            c = 0.5 * (self.fine_w[:-1] + self.fine_w[1:])
            keep = np.flatnonzero(c > TAIL * c.sum())
            t = {k: 0.5 * (self._table(k)[keep] + self._table(k)[keep + 1])
                 for k in ("muk", "mub", "L00", "L01", "L11", "logdet", "bn", "mb")}
            t["c"] = c[keep] / c[keep].sum()
            t["v"] = np.maximum(t.pop("bn"), self.b0) / self.a  # the t's squared scale, per unit
            t["det"] = np.exp(t.pop("logdet"))
            t["n"] = self.fine_n[keep] + 0.5 * self.step
            t["scale"] = self.f_s * np.exp(-t["n"] * self.ln_c)
            self._cell_table = t
        return self._cell_table

    def components(self, name, given_b_prior=False, rate=None, depth=None):
        """The marginal of ``name`` ("K", "B", or "F", the force ``d^n (K + B dd)`` at ``depth``
        d and ``rate`` dd) as a mixture over the cells of n's fine grid (:meth:`_middles`): per cell
        its mass, and its Student-t's location and scale (``2a`` degrees of freedom) in physical
        units; and the mass below 0, where ``positive`` truncates there, of the quantity itself
        (K, B) and of the other coefficients: ``(mass, loc, scale, own, other)``. As the draws:
        ``[K'', B'] | n ~ t(mu, (b / a) Lambda^-1)``, ``K' = K'' - ubar B'``."""
        t = self._middles()
        muk, mub, L00, L01, L11, u = t["muk"], t["mub"], t["L00"], t["L01"], t["L11"], self.ubar
        var = t["v"] / t["det"]  # times the adjugate of Lambda: the covariance
        loc_k, sd_k = muk - u * mub, np.sqrt(var * np.maximum(L11 + 2.0 * u * L01 + u * u * L00, 0.0))
        loc_b, sd_b = mub, np.sqrt(var * L00)
        scale, none = t["scale"], np.zeros_like(muk)
        if name == "K" and given_b_prior:  # K' given B' at its prior mean mb
            mb = t["mb"]
            loc, sd, other = muk - L01 / L00 * (mb - mub) - u * mb, np.sqrt(t["v"] / L00), none
        elif name == "K":
            loc, sd, other = loc_k, sd_k, self._below_zero(loc_b, sd_b)
        elif name == "B":
            loc, sd, other = loc_b, sd_b, self._below_zero(loc_k, sd_k)
            scale = scale / self.v_s
        elif name == "F":  # d^n scale(n) (K'' + w B'), w = dd / v - ubar
            w = rate / self.v_s - u
            loc, sd = muk + w * mub, np.sqrt(var * np.maximum(L11 - 2.0 * w * L01 + w * w * L00, 0.0))
            if self._force_other is None:  # the same at every depth and rate
                self._force_other = self._below_zero(loc_k, sd_k) + self._below_zero(loc_b, sd_b)
            other, scale = self._force_other, scale * depth ** t["n"]
        else:
            raise ValueError(f"no marginal of {name!r}")
        own = self._below_zero(loc, sd) if name != "F" else none
        return t["c"], scale * loc, scale * sd, own, other

    def _below_zero(self, loc, sd):
        """Each cell's Student-t mass below 0 (0 without ``positive``)."""
        out = np.zeros_like(loc)
        if not self.positive:
            return out
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(sd > 0, -loc / sd, np.where(loc < 0, np.inf, -np.inf))
        out[z >= self._z_tail()] = 1.0
        near = np.abs(z) < self._z_tail()
        out[near] = t_cdf(2.0 * self.a, z[near])
        return out

    def _z_tail(self):
        """Where the Student-t's tail mass falls below :data:`TAIL`."""
        if self._tail is None:
            self._tail = -float(stdtrit(2.0 * self.a, TAIL))
        return self._tail

    def exact_quantiles(self, probs, name, given_b_prior=False, rate=None, depth=None):
        """The quantiles ``probs`` of the marginal of ``name`` (:meth:`components`), solved from
        its mixture CDF by safeguarded Newton, each cell truncated at 0 as the draws are (per n);
        or None where a truncation this neglects, that of the other coefficients, holds more than
        :data:`NEGLIGIBLE` (there only the draws give it). Exact up to the fine grid: the draws'
        model without their sampling error."""
        c, loc, sd, own, other = self.components(name, given_b_prior, rate, depth)
        kept = 1.0 - own  # each cell's mass above 0, what its truncation renormalises by
        finite = np.isfinite(loc).all() and np.isfinite(sd).all()
        if not (finite and np.all(sd > 0) and np.all(kept - other > 0)):
            return None
        if float(c @ (other / (kept - other))) > NEGLIGIBLE:  # what neglecting it moves the CDF by
            return None
        merged = _merged(c, loc, sd)
        if merged[0] is not c:  # cells merged: their mass below 0 is the merged Student-t's
            c, loc, sd = merged
            own = self._below_zero(loc, sd) if name != "F" else np.zeros_like(loc)
        truncated = self.positive and name != "F"  # the force itself is not truncated
        nu, z_tail = 2.0 * self.a, self._z_tail()
        # each cell's mass above 0 from its own tail where it is the smaller (no cancellation
        # where nearly all of a cell lies below 0)
        heavy = own > 0.5
        kept, any_heavy = 1.0 - own, bool(heavy.any())
        kept[heavy] = t_cdf(nu, loc[heavy] / sd[heavy])
        if np.any(kept <= 0.0):
            return None
        log_norm = gammaln(0.5 * (nu + 1.0)) - gammaln(0.5 * nu) - 0.5 * math.log(nu * math.pi)
        probs = np.asarray(probs, dtype=float)
        lo = np.full(probs.shape, float(np.min(loc - z_tail * sd)))
        hi = np.full(probs.shape, float(np.max(loc + z_tail * sd)))
        if truncated:
            lo = np.maximum(lo, 0.0)
        mean = float(c @ loc)
        spread = math.sqrt(max(float(c @ (sd**2 + (loc - mean) ** 2)), 0.0))
        x = np.clip(mean + spread * ndtri(probs), lo, hi)  # the normal's, to start from
        weight, density_weight = c / kept, c / (sd * kept)
        tol = 1e-10 * np.minimum(probs, 1.0 - probs)
        for _ in range(200):
            z = (x[:, None] - loc) / sd
            above = np.where(z >= z_tail, c, 0.0).sum(axis=1)  # cells wholly below x
            i, j = np.nonzero(np.abs(z) < z_tail)  # the cells whose CDF at x is neither 0 nor 1
            zn = z[i, j]
            # a cell's CDF at x above its truncation: T(z) - T(z0), or where it is heavy
            # T(-z0) - T(-z), both of its mass above 0
            part = t_cdf(nu, zn) - own[j]
            if any_heavy and (h := heavy[j]).any():
                part[h] = kept[j[h]] - t_cdf(nu, -zn[h])
            F = above + np.bincount(i, weight[j] * np.maximum(part, 0.0), minlength=len(x))
            f = np.bincount(i, density_weight[j] * np.exp(log_norm - 0.5 * (nu + 1.0)
                                                          * np.log1p(zn**2 / nu)), minlength=len(x))
            below = F < probs
            lo, hi = np.where(below, x, lo), np.where(below, hi, x)
            done = (np.abs(F - probs) <= tol) | (hi - lo <= 1e-12 * np.maximum(np.abs(x), spread))
            if done.all():
                break
            with np.errstate(divide="ignore", invalid="ignore"):
                step = x - (F - probs) / f
            x = np.where(done, x, np.where((f > 0) & (step > lo) & (step < hi), step, 0.5 * (lo + hi)))
        return x

    # --- summaries ------------------------------------------------------------------------------
    def n_quantiles(self, q):
        """The posterior quantiles ``q`` of n (from its fine grid)."""
        return np.interp(q, np.cumsum(self.fine_w), self.fine_n)

    def interval(self, level):
        why = self.identification()
        q = [(1.0 - level) / 2.0, (1.0 + level) / 2.0]
        out = dict.fromkeys("KBn")
        if not why["n"]:
            out["n"] = tuple(float(v) for v in self.n_quantiles(q))
        if not why["B"]:
            out["B"] = self.interval_of("B", level)
        if not why["K"]:
            out["K"] = self.interval_of("K", level, given_b_prior=bool(why["B"]))
        return out

    def absorbed_rate(self):
        """The rate ``v`` (m/s) at which K given B at its prior mean ``B0`` absorbs B, ``K + (B -
        B0) v``, at the most likely n: the data pin ``K'' + (L01 / L00) B'``, that is ``K' + (ubar
        + L01 / L00) B'``."""
        n = self.fine_n[int(np.argmax(self.fine_w))]
        return float(self.v_s * (self.ubar + self.at("L01", n) / self.at("L00", n)))

    def mean(self):
        mean = dict(zip("KBn", self.reference_samples().mean(axis=0).tolist(), strict=True))
        if self.identification()["B"]:
            mean["K"] = float(np.mean(self._k_given_b_prior()))
        return mean

    def mode(self):
        n = self.fine_n
        score = (self.log_density_n(n) + 0.5 * self._table("logdet")
                 - np.log(np.maximum(self._table("bn"), self.b0)) + 2.0 * n * self.ln_c)
        i = int(np.argmax(score))
        kp, bp = float(self.at("muk", n[i])), float(self.at("mub", n[i]))
        u = self.ubar
        if self.positive:  # the truncated posterior's mode: on the boundary, the conditional there
            L00, L01, L11 = (float(self.at(k, n[i])) for k in ("L00", "L01", "L11"))
            S00, S01, S11 = L11, -L01, L00
            if bp < 0.0:
                kp, bp = kp - S01 * bp / S11, 0.0
            if kp - u * bp < 0.0:
                ex, sa0, sa1 = kp - u * bp, S00 - u * S01, S01 - u * S11
                bp = max(bp - sa1 * ex / (sa0 - u * sa1), 0.0)
                kp = u * bp
        kp -= u * bp
        K, B = self._to_physical(kp, bp, n[i])
        return [float(K), float(B), float(n[i])]

    @contextmanager
    def deciding(self):
        """Within it, K's and B's 95 % intervals where the exact quantiles do not hold come from
        :data:`ROUGH` draws wherever their width lies far enough from the limits (identified,
        converged) to decide as the reference draws would: health's verdict after each sample, at
        a tenth of the cost. The intervals a user is shown, and the numbers a reason quotes, are
        the exact or the reference's."""
        before, self._rough = self._rough, True
        try:
            yield self
        finally:
            self._rough = before

    def identification(self):
        """{"K", "B", "n"}: "" where identified, else why not (bayes module docstring)."""
        if self._rough in self._why:
            return dict(self._why[self._rough])
        n = self.fine_n[int(np.argmax(self.fine_w))]
        w = self._weights(n)
        L00, L01, L11 = (float(self.at(k, n, w)) for k in ("L00", "L01", "L11"))
        lk, lb = float(self.at("lk", n, w)), float(self.at("lb", n, w))
        A00, A22, gram = (max(float(self.at(k, n, w)), 0.0) for k in ("A00", "A22", "gram"))
        det = math.exp(float(self.at("logdet", n, w)))
        why = dict.fromkeys("KBn", "")
        r, u = self.ratio, self.ubar
        # the variance inflation of the damping column d^n dd against the elastic d^n, uncentred
        # as fit's: 1 - cos^2 = Gram / (A00 A22), the Gram determinant being the centred one's
        vif = A00 * A22 / gram if gram > 0.0 else math.inf
        ratio_b = math.sqrt(max(lb * L00 / det, 0.0))
        if vif > VIF_LIMIT_B:
            why["B"] = (f"B d^n dd is collinear with K d^n (variance inflation {vif:.3g}): the rate "
                        "barely varies; K includes B times the rate")
        elif ratio_b > r:
            why["B"] = f"the data narrow B only to {ratio_b:.2g} of its prior's width"
        elif wide := self._too_wide("B", given_b_prior=False):
            cause = ("the rate barely varies apart from the stiffness"
                     if 1.0 - 1.0 / vif >= uncertainty.RATE_CORRELATION2 else
                     "the damping force is too small beside the noise, although the rate varies")
            why["B"] = f"{wide}: {cause}; K is given B at its prior mean"
        var_k = (L11 + 2.0 * u * L01 + u * u * L00) / det if not why["B"] else 1.0 / L00
        ratio_k = math.sqrt(max(lk * var_k, 0.0))
        ratio_n = self.n_sd / self.prior_sd_n
        lo, hi = self.grid[0], self.grid[-1]
        if not lo + self.h <= n <= hi - self.h:
            why["n"] = (f"the posterior of n runs against the end of its range [{lo:g}, {hi:g}] "
                        "(widen n_range)")
            why["K"] = "K is determined only together with n, which is not"
            why["B"] = why["B"] or "B is determined only together with n, which is not"
        elif ratio_n > r:
            why["n"] = (f"the data narrow n only to {ratio_n:.2g} of its prior's width (the depth "
                        "barely varies)")
            why["K"] = "K is determined only together with n, which is not"
        elif ratio_k > r:
            why["K"] = f"the data narrow K only to {ratio_k:.2g} of its prior's width"
        if not why["n"] and (wide := _too_wide(*self.n_quantiles(Q95))):
            why["n"] = wide
            why["K"] = why["K"] or "K is determined only together with n, which is not"
        if not why["K"]:
            why["K"] = self._too_wide("K", given_b_prior=bool(why["B"]))
        self._why[self._rough] = why
        return dict(why)

    def interval_of(self, name, level, given_b_prior=False):
        """The equal-tailed ``level`` interval of K or B (cached): its exact quantiles
        (:meth:`exact_quantiles`) wherever they hold, else from the reference draws, or, within
        :meth:`deciding`, from fewer draws where they decide alike. ``given_b_prior``: K's given
        B at its prior mean (where B is not identified)."""
        if given_b_prior and name != "K":
            raise ValueError("only K is drawn given B at its prior mean")
        key = (name, level, given_b_prior)
        q = [(1.0 - level) / 2.0, (1.0 + level) / 2.0]
        if key not in self._exact:
            exact = self.exact_quantiles(q, name, given_b_prior)
            self._exact[key] = None if exact is None else (float(exact[0]), float(exact[1]))
        if self._exact[key] is not None:
            return self._exact[key]
        if self._rough and level == 0.95:
            rough = self._rough_interval(name, given_b_prior)
            width = relative_width(*rough)
            if all(abs(width - limit) > ROUGH_MARGIN * limit
                   for limit in (uncertainty.IDENTIFIED_WIDTH, uncertainty.CONVERGED_WIDTH)):
                return rough
        if key not in self._quantiles:
            x = self._k_given_b_prior() if given_b_prior else self.reference_samples()[:, "KB".index(name)]
            self._quantiles[key] = tuple(float(v) for v in np.quantile(x, q))
        return self._quantiles[key]

    def force_interval(self, d, dd, level):
        """The equal-tailed ``level`` interval of the law's force ``d^n (K + B dd)`` at each depth
        ``d`` and rate ``dd`` (broadcast arrays): exact (:meth:`exact_quantiles`) where it holds,
        else from the reference draws. ``(lo, hi)`` arrays."""
        q = [(1.0 - level) / 2.0, (1.0 + level) / 2.0]
        d, dd = np.broadcast_arrays(np.asarray(d, dtype=float), np.asarray(dd, dtype=float))
        lo, hi = np.zeros(d.shape), np.zeros(d.shape)
        for i in np.ndindex(d.shape):
            if not d[i] > 0.0:
                continue  # out of contact: no force
            exact = self.exact_quantiles(q, "F", rate=float(dd[i]), depth=float(d[i]))
            if exact is None:
                x = self.reference_samples()
                f = np.where(d[..., None] > 0, np.abs(d[..., None]) ** x[:, 2]
                             * (x[:, 0] + x[:, 1] * dd[..., None]), 0.0)
                return tuple(np.quantile(f, q, axis=-1))
            lo[i], hi[i] = exact
        return lo, hi

    def _rough_interval(self, name, given_b_prior):
        """K's or B's 95 % interval from :data:`ROUGH` draws, seed 2 (cached)."""
        key = ("rough", given_b_prior)
        if key not in self._quantiles:
            rng = np.random.default_rng(2)
            x = self.given_b_prior(ROUGH, rng) if given_b_prior else self.samples(ROUGH, rng)
            self._quantiles[key] = np.quantile(x[:, :2], Q95, axis=0)
        i = "KB".index(name)
        return float(self._quantiles[key][0, i]), float(self._quantiles[key][1, i])

    def _too_wide(self, name, given_b_prior):
        return _too_wide(*self.interval_of(name, 0.95, given_b_prior))

    def conditional(self, n):
        j = int(np.clip(np.rint((n - self.grid[0]) / self.h), 0, len(self.grid) - 1))
        q = {k: float(v[j]) for k, v in self.q.items()}
        nj = float(self.grid[j])
        scale = self.f_s * math.exp(-nj * self.ln_c)
        T = np.diag([scale, scale / self.v_s]) @ np.array([[1.0, -self.ubar], [0.0, 1.0]])
        det = math.exp(q["logdet"])
        inv = np.array([[q["L11"], -q["L01"]], [-q["L01"], q["L00"]]]) / det
        bn = q["bn"]
        cov = T @ (bn / (self.a - 1.0) * inv) @ T.T if self.a > 1.0 else np.full((2, 2), math.inf)
        return {"n": nj, "mean": T @ np.array([q["muk"], q["mub"]]), "cov": cov, "dof": 2.0 * self.a,
                "a": self.a, "b": bn * self.f_s**2}

    def log_evidence(self):
        """Each node's log marginal likelihood of the forces in N (exact with forgetting 1)."""
        q = self.q
        return (q["l0"] - 0.5 * q["logdet"] + self.a0 * math.log(self.b0) - self.a * np.log(q["bn"])
                + gammaln(self.a) - gammaln(self.a0) - 0.5 * self.M * math.log(2.0 * math.pi)
                - self.M * math.log(self.f_s))


def t_cdf(nu, z):
    """The Student-t CDF with ``nu`` degrees of freedom: scipy's, or beyond
    :data:`EXPANDED_DOF` its first-order expansion about the normal, ``Phi(z) - phi(z) (z^3 + z)
    / (4 nu)``, within 3e-7 there (tests/test_bayes.py) at a fifth of the cost."""
    if nu < EXPANDED_DOF:
        return stdtr(nu, z)
    return ndtr(z) - np.exp(-0.5 * z * z) * (z**3 + z) / (4.0 * nu * math.sqrt(2.0 * math.pi))


def _merged(c, loc, sd):
    """Runs of neighbouring cells merged into one where their locations lie within
    :data:`MERGE_SPAN` of their scale and their scales within :data:`MERGE_SCALE` of each other
    (where n moves the quantity far less than its conditional spread): one Student-t of the run's
    mass, mean and variance (about the run's first location, without cancellation) in place of
    its nearly equal ones. The arrays given, unchanged, where there is little to merge."""
    if len(c) < 2:
        return c, loc, sd
    moved = np.abs(np.diff(loc)) / sd[:-1] / MERGE_SPAN + np.abs(np.diff(np.log(sd))) / MERGE_SCALE
    run = np.floor(np.concatenate([[0.0], np.cumsum(moved)]))
    edges = np.flatnonzero(np.concatenate([[True], run[1:] != run[:-1]]))
    if len(edges) > 0.8 * len(c):
        return c, loc, sd
    ref = np.repeat(loc[edges], np.diff(np.append(edges, len(c))))
    mass = np.add.reduceat(c, edges)
    shift = np.add.reduceat(c * (loc - ref), edges) / mass
    var = np.add.reduceat(c * (sd**2 + (loc - ref) ** 2), edges) / mass - shift**2
    sd_merged = np.sqrt(np.maximum(var, np.minimum.reduceat(sd, edges) ** 2))
    return mass, loc[edges] + shift, sd_merged


def relative_width(lo, hi):
    """An interval's half-width relative to its centre (the measure of the common identification
    rule, :data:`~huntcrossley.estimators.uncertainty.IDENTIFIED_WIDTH`)."""
    return (hi - lo) / abs(hi + lo) if hi + lo != 0.0 else math.inf


def _too_wide(lo, hi):
    """Why a parameter whose 95 % interval is ``[lo, hi]`` is not identified, or ``""``."""
    width = relative_width(lo, hi)
    if width < uncertainty.IDENTIFIED_WIDTH:
        return ""
    return (f"its 95 % interval is +-{100 * width:.3g} % of its centre (identified needs under "
            f"{100 * uncertainty.IDENTIFIED_WIDTH:.3g} %)")
