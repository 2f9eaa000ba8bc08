"""The posterior of the ``bayes`` estimator, read from its state: the nodes' Normal-Inverse-Gamma
posteriors, the density of n between them, draws, exact marginal quantiles, intervals, the mode
and identification.

The equations are in :mod:`huntcrossley.estimators.bayes`. Everything here is called when asked,
never in the 1 kHz loop: the arithmetic over the nodes and the fine grid's cells compiled
(:mod:`~huntcrossley.estimators.posterior_kernels`), the draws and what is read from them NumPy.
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
from scipy.special import gammaln, stdtrit

from huntcrossley._validate import InputError
from huntcrossley.estimators import posterior_kernels as kernels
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
#: at most this fraction, are merged (exact quantiles; tests/test_posterior_kernels.py checks the
#: result)
MERGE_SPAN, MERGE_SCALE = 0.3, 0.02
#: each node quantity's row in a posterior's stack of them
_ROW = {name: i for i, name in enumerate(kernels.NODE_ROWS)}


class Posterior:
    """The joint posterior over (K, B, n) held by a ``bayes`` state ``v`` on ``grid``."""

    def __init__(self, v, grid, positive, ratio, prior_sd_n):
        G = len(grid)
        self.grid, self.h, self.positive, self.ratio = grid, grid[1] - grid[0], positive, ratio
        self.prior_sd_n = prior_sd_n
        C, M, M2 = (float(x) for x in v.totals[:3])
        # the data's sums scaled to the count the forgotten samples are worth (bayes module
        # docstring, "Forgetting"): 1 without forgetting
        worth = M / M2 if M2 > 0.0 else 1.0
        C, M = C * worth, M * worth
        a0, b0 = float(v.noise[0]), float(v.noise[1])
        self.ln_c, self.v_s, self.f_s = (float(x) for x in v.scales[:3])
        self.ubar = float(v.scales[4])  # statistics and prior in [K'' = K' + ubar B', B'] (bayes)
        self.a, self.b0, self.a0, self.M = a0 + 0.5 * M, b0, a0, M
        self._stack = kernels.nodes(v.stats[:G], v.prior[:G], v.log_prior[:G], worth, C, b0, self.ubar)
        self.q = dict(zip(kernels.NODE_ROWS, self._stack, strict=True))
        self._fine()
        self._reference = self._conditional_k = self._cells = self._tables = None
        self._quantiles, self._why, self._exact = {}, {}, {}
        self._rough, self._tail, self._cell_table = False, None, None

    # --- between nodes ------------------------------------------------------------------------
    def at(self, name, n):
        """Quantity ``name`` at exponents ``n``, interpolated by the cubic through the four nodes
        about each (the quadratic through three at a grid of three)."""
        return self.at_all(n, (name,))[name]

    def at_all(self, n, names=None):
        """``{name: quantity at n}`` for ``names`` (all the node quantities by default), read at
        ``n`` together (:func:`~huntcrossley.estimators.posterior_kernels.interpolate`): floats
        for a number ``n``, arrays of its shape for an array."""
        names = tuple(self.q) if names is None else names
        m = np.asarray(n, dtype=float)
        rows = self._stack[[_ROW[k] for k in names]]
        y = kernels.interpolate(rows, self.grid, m.reshape(-1))
        if m.ndim == 0:  # a number for a number
            return {k: float(y[i, 0]) for i, k in enumerate(names)}
        return {k: y[i].reshape(m.shape) for i, k in enumerate(names)}

    def log_density_n(self, n):
        """The posterior log density of n (unnormalised)."""
        m = np.asarray(n, dtype=float)
        rows = self._stack[[_ROW[k] for k in kernels.DENSITY_NODES]]
        return kernels.log_density(rows, self.grid, self.a, self.b0, m.reshape(-1)).reshape(m.shape)

    def _fine(self):
        """The posterior of n on a fine grid, zoomed in until its mass spans many points."""
        rows = self._stack[[_ROW[k] for k in kernels.DENSITY_NODES]]
        found = kernels.fine_grid(rows, self.grid, self.a, self.b0, FINE)
        if found is None:
            raise InputError("the posterior is not finite on the grid of n: a prior far narrower "
                             "than the data's spread (K_prior, B_prior) leaves it beyond the "
                             "arithmetic; widen the prior")
        n, w = found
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
        """Quantity ``name`` at the drawn n: tabulated on the fine grid once (:meth:`at_all`), then
        linear within each cell (at least 200 cells span the posterior of n, :meth:`_fine`)."""
        y = self._table(name)
        return y[cell] + s * (y[cell + 1] - y[cell])

    def _table(self, name):
        """Quantity ``name`` on the fine grid of n (all of them worked out at once, then cached)."""
        if self._tables is None:
            self._tables = self.at_all(self.fine_n)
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
        """The table of the cells of n's fine grid that hold more than :data:`TAIL` of the mass
        (:func:`~huntcrossley.estimators.posterior_kernels.cells`; cached)."""
        if self._cell_table is None:
            rows = self._stack[[_ROW[k] for k in kernels.CELL_NODES]]
            self._cell_table = kernels.cells(rows, self.grid, self.fine_n, self.fine_w, TAIL, self.b0, self.a,
                                             self.f_s, self.ln_c)
        return self._cell_table

    def components(self, name, given_b_prior=False, rate=None, depth=None):
        """The marginal of ``name`` ("K", "B", or "F", the force ``d^n (K + B dd)`` at ``depth``
        d and ``rate`` dd; K given B at its prior mean with ``given_b_prior``) as a mixture over
        the cells of n's fine grid: ``(mass, loc, scale, own, other)``
        (:func:`~huntcrossley.estimators.posterior_kernels.marginal`)."""
        if name not in ("K", "B", "F"):
            raise ValueError(f"no marginal of {name!r}")
        key = "K|B0" if name == "K" and given_b_prior else name
        extra = {"rate": rate, "depth": depth} if name == "F" else {}
        return kernels.marginal(key, self._middles(), ubar=self.ubar, v_s=self.v_s, positive=self.positive,
                                nu=2.0 * self.a, z_tail=self._z_tail(), **extra)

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
        return kernels.exact_quantiles(probs, c, loc, sd, own, other, truncated=self.positive and name != "F",
                                       nu=2.0 * self.a, z_tail=self._z_tail(), negligible=NEGLIGIBLE,
                                       span=MERGE_SPAN, scale=MERGE_SCALE)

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
        y = {k: float(v) for k, v in self.at_all(n).items()}
        L00, L01, L11, lk, lb = (y[k] for k in ("L00", "L01", "L11", "lk", "lb"))
        A00, A22, gram = (max(y[k], 0.0) for k in ("A00", "A22", "gram"))
        det = math.exp(y["logdet"])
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


def relative_width(lo, hi):
    """An interval's half-width relative to its centre (the measure of the common identification
    rule, :data:`~huntcrossley.estimators.uncertainty.IDENTIFIED_WIDTH`)."""
    return (hi - lo) / abs(hi + lo) if hi + lo != 0.0 else math.inf


def _too_wide(lo, hi):
    """Why a parameter whose 95 % interval is ``[lo, hi]`` is not identified, or ``""``."""
    width = relative_width(lo, hi)
    if width < uncertainty.IDENTIFIED_WIDTH:
        return ""
    if not math.isfinite(width):  # centred on 0: no relative width to quote
        return (f"its 95 % interval, [{lo:.3g}, {hi:.3g}], is centred on 0 (identified needs a "
                f"half-width under {100 * uncertainty.IDENTIFIED_WIDTH:.3g} % of its centre)")
    return (f"its 95 % interval is +-{100 * width:.3g} % of its centre (identified needs under "
            f"{100 * uncertainty.IDENTIFIED_WIDTH:.3g} %)")
