"""``bayes``: the posterior over K, B, n online, by conjugate filters over a grid of the exponent.

The law is eq. (1) of "Guaranteed Parameter Estimation of Hunt-Crossley Model with Chebyshev
Polynomial Approximation for Teleoperation", ``F = d^n (K + B dd)``, observed with Gaussian noise of
unknown variance ``sigma^2``. Given n it is linear in ``beta = [K, B]``, so over a grid of exponents
``n_1 < ... < n_G`` each node carries the exact Normal-Inverse-Gamma (NIG) posterior of
``(beta, sigma^2)`` and its own marginal likelihood; together they give the joint posterior over
``(K, B, n)`` in closed form up to the grid (and between nodes by interpolation, below).

Coordinates. After the first :data:`HOLD` samples in contact (held back, then fed in, so none is
lost) the record's scales are fixed: ``c`` the geometric-mean depth, ``v`` the RMS rate, ``F_s`` the
RMS force. Each node works with ``x = ln(d / c)``, ``u = dd / v``, ``y = F / F_s`` and the regressor
``phi = e^{n x} [1, u]``, whose coefficients are ``beta' = [K c^n / F_s, B c^n v / F_s]``; the
statistics are kept for the rate centred on the first samples' mean, ``phi = e^{n x} [1, u - u0]``
(coefficients ``[K' + u0 B', B']``, the prior sheared to match), so that a constant rate gives
exactly singular statistics rather than a cancellation.

The NIG update per node (forgetting ``lambda`` of the data, not of the prior). Prior
``sigma^2 ~ IG(a0, b0)``, ``beta' | sigma^2 ~ N(mu0, sigma^2 Lambda0^-1)``. Sufficient statistics,
per sample::

    A <- lambda A + phi phi^T,  r <- lambda r + phi y,  C <- lambda C + y^2,  M <- lambda M + 1,
    M2 <- lambda^2 M2 + 1

give, with ``A, r, C, M`` scaled by ``M / M2`` (below), the posterior ``Lambda = Lambda0 + A``,
``mu = Lambda^-1 (Lambda0 mu0 + r)``, ``a = a0 + M / 2``, ``b = b0 + (C + mu0^T Lambda0 mu0 - mu^T
Lambda mu) / 2``; ``beta'`` is then Student-t with ``2a`` degrees of freedom, location ``mu``, scale
``(b / a) Lambda^-1``, and the next force is Student-t too (location ``phi^T mu``, scale ``(b /
a)(1 + phi^T Lambda^-1 phi)``). With ``lambda = 1`` (``M / M2 = 1``) it is batch Bayesian linear
regression exactly (tested).

Forgetting. Sample ``i`` of ``N`` enters with the weight ``lambda^(N - i)``; the weighted sums alone
would make a posterior as sure as ``M = sum w_i`` samples, but the estimate they give varies as
that of ``M^2 / M2`` samples (``M2 = sum w_i^2``, Kish's effective count: the weighted
least-squares sandwich ``(X^T W X)^-1 X^T W^2 X (X^T W X)^-1``), up to twice as many: its intervals
were up to 1.4 times too wide (``benchmarks/calibration.py --duration 20``). So every data sum is
scaled by ``M / M2`` before use (a tempered likelihood, the same for every node, so the estimate
barely moves); the noise estimate ``b / a`` is unchanged by it (tested against the sandwich).

The marginal likelihood per node, the noise variance and ``beta`` integrated out::

    ln p(y | n) = (ln|Lambda0| - ln|Lambda|) / 2 + a0 ln b0 - a ln b + ln Gamma(a) - ln Gamma(a0)
                  - (M / 2) ln(2 pi)

so that ``p(n | data) ~ p(n) p(y | n)``. Between nodes ``b``, ``ln|Lambda|``, ``mu`` and ``Lambda``
are interpolated by cubics (four nodes), which resolves a posterior of n far narrower than the
grid's step: ``b(n)`` is smooth, nearly quadratic about its minimum, and ``-a ln b(n)`` is then the
Student-t shape the posterior of n takes (intervals cover at a force noise of 0.01 % of the peak,
tested at 1 %, measured down to 0.01 %; far below that, 1e-5 of the peak, the cubic is the
limit, and with n on a node its intervals can miss it: more ``nodes`` or a narrower ``n_range``
resolve it). The estimate the kernel keeps (``theta``, what
``update`` reports and the teleoperator renders) is ``n*``, the posterior median of n over the
two grid steps each side of its most likely node, read from the same interpolated density
(:mod:`~huntcrossley.estimators.posterior_point`: inside n's equal-tailed intervals), and the
posterior mean of K, B there (clipped at 0
with ``positive``: where the mean lies below 0, the mode of the truncated posterior, on the
boundary, K given B = 0 or B given K = 0).

Priors (settable). n: uniform over ``n_range`` (default 0.5 to 5, ``nodes`` 91, a step of 0.05), or a Gaussian
``n_prior=(mean, sd)`` on the grid. K, B: scale-free by default, ``beta' ~ N([0, 0], diag(10, 1)^2)``
given n (K c^n within 10 times the RMS force, the damping force at the RMS rate within once it),
or Gaussian in physical units, ``K_prior=(mean, sd)``, ``B_prior=(mean, sd)``. Noise:
``noise_prior=(a0, sigma0)`` (default ``a0 = 1``, ``sigma0`` 1 % of the RMS force). ``positive``
(default) truncates K and B to positive values in the samples, the intervals and ``theta``; the
weights of n are those of the untruncated posterior (the same wherever the posterior of K and B
has no mass below 0).

Identification. A parameter is identified when the data have narrowed it well beyond its prior:
for K and B the posterior standard deviation at a fixed noise level is at most
``identify_ratio`` (default 0.1) of the prior's (``sqrt((Lambda^-1)_ii / (Lambda0^-1)_ii)``,
independent of the noise level), and for B also the damping column is not collinear with the
elastic one (variance inflation at most 1000, as ``fit``); for n the posterior standard deviation
is at most ``identify_ratio`` of the prior's and its mode not within a step of the grid's end
(else the range cuts the posterior off: widen ``n_range``). Beyond the prior, every method's rule
(:data:`~huntcrossley.estimators.uncertainty.IDENTIFIED_WIDTH`): the equal-tailed 95 % interval
within +-50 % of its centre (a damping force lost in the noise narrows B well beyond a prior that
allows it the whole force, yet leaves it undetermined). Where B is not identified (a constant-rate
indentation, or that damping), K, its interval and its identification are those given B at its
prior mean (0 by default): K then absorbs B times the rate. (The noise level there is the one
the data give, not conditioned on that B, which would widen K by about ``sqrt(1 + z^2 / 2a)``,
``z`` the prior mean's distance from B's posterior in its standard deviations: negligible where B
is not identified.)

Intervals. Equal-tailed: n's from its fine grid; K's, B's and the force's the exact quantiles of
their marginal, a mixture over the fine grid's cells of each n's Student-t (truncated at 0 with
``positive``, per n, as the draws are), solved by safeguarded Newton
(:meth:`~huntcrossley.estimators.posterior.Posterior.exact_quantiles`); where the other
coefficient's mass below 0 is not negligible (the first samples, a damping whose sign is open), from
20,000 posterior draws.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._validate import InputError, finite, flag, in_unit_interval, real_sample, sample_array
from huntcrossley.estimators._base import Estimator
from huntcrossley.estimators.policy import drop_spikes, estimator_layout, kernel, project_hc
from huntcrossley.estimators.posterior import Posterior, relative_width
from huntcrossley.estimators.posterior_kernels import node_posterior
from huntcrossley.estimators.posterior_point import FINE_POINTS, between_nodes, median_n
from huntcrossley.estimators.registry import register
from huntcrossley.estimators.uncertainty import quantile

__all__ = ["Bayes", "HOLD", "MAX_NODES"]

#: samples held back to learn the record's scales; the largest grid of n
HOLD, MAX_NODES = 50, 256

STATE = estimator_layout(
    "BayesState", __name__, theta=(3,), stats=(MAX_NODES, 5), totals=(3,), prior=(MAX_NODES, 7),
    log_prior=(MAX_NODES,), noise=(2,), scales=(5,), held=(3, HOLD), nheld=(1,), node=(MAX_NODES, 7),
    fine=(2, FINE_POINTS), scratch=("node", "fine"),
    settings=("nodes", "n_lo", "n_step", "forgetting", "a0", "noise_abs", "noise_rel", "k_mean", "k_sd",
              "b_mean", "b_sd", "physical_k", "physical_b", "positive"))


@kernel
def bayes_force(s, g, d, dd):
    """The force of the current estimate ``theta = [K, B, n]``: eq. (1)."""
    return d ** s.theta[2] * (s.theta[0] + s.theta[1] * dd)


@kernel
def _absorb(s, g, d, dd, force):
    """One sample into every node's sufficient statistics, with forgetting (module docstring)."""
    x = math.log(d) - s.scales[0]
    u = dd / s.scales[1] - s.scales[4]
    y = force / s.scales[2]
    lam = g.forgetting
    s.totals[0] = lam * s.totals[0] + y * y
    s.totals[1] = lam * s.totals[1] + 1.0
    s.totals[2] = lam * lam * s.totals[2] + 1.0  # the weights' squares: the count they are worth
    p = math.exp(g.n_lo * x)
    ratio = math.exp(g.n_step * x)
    for j in range(int(g.nodes)):
        p2 = p * p
        s.stats[j, 0] = lam * s.stats[j, 0] + p2
        s.stats[j, 1] = lam * s.stats[j, 1] + p2 * u
        s.stats[j, 2] = lam * s.stats[j, 2] + p2 * u * u
        s.stats[j, 3] = lam * s.stats[j, 3] + p * y
        s.stats[j, 4] = lam * s.stats[j, 4] + p * u * y
        p *= ratio


@kernel
def _estimate(s, g):
    """Every node's posterior (mean of beta', b, log marginal likelihood less its common terms),
    then theta: the posterior median of n about the most likely node
    (:func:`~huntcrossley.estimators.posterior_point.median_n`),
    K and B interpolated there."""
    G = int(g.nodes)
    worth = s.totals[1] / s.totals[2] if s.totals[2] > 0.0 else 1.0  # module docstring, "Forgetting"
    a = s.noise[0] + 0.5 * worth * s.totals[1]
    b0 = s.noise[1]
    best = 0
    best_L = -math.inf
    for j in range(G):
        det0 = s.prior[j, 2] * s.prior[j, 4] - s.prior[j, 3] * s.prior[j, 3]
        L00, L01, L11, det, _, muk, mub, bn = node_posterior(s.prior, s.stats, j, worth, worth * s.totals[0],
                                                             b0, det0)
        L = s.prior[j, 5] - 0.5 * math.log(det) - a * math.log(bn)
        s.node[j, 0] = muk
        s.node[j, 1] = mub
        s.node[j, 2] = bn
        s.node[j, 3] = L00
        s.node[j, 4] = L01
        s.node[j, 5] = L11
        s.node[j, 6] = math.log(det)
        if L > best_L:
            best_L = L
            best = j
    # the posterior median of n (a grid has three nodes or more), and K and B interpolated there
    n = median_n(s.node, s.prior, g.n_lo, g.n_step, G, a, b0, best, s.fine)
    muk = between_nodes(s.node, 0, g.n_lo, g.n_step, G, n)
    mub = between_nodes(s.node, 1, g.n_lo, g.n_step, G, n)
    scale = s.scales[2] * math.exp(-n * s.scales[0])
    ubar = s.scales[4]
    if g.positive > 0.0:  # the mode of the truncated posterior: on the boundary, the conditional
        j = best
        S00, S01, S11 = s.node[j, 5], -s.node[j, 4], s.node[j, 3]  # Lambda^-1 times its determinant
        if mub < 0.0:  # B = 0
            muk, mub = muk - S01 * mub / S11, 0.0
        if muk - ubar * mub < 0.0:  # K = 0: the line K'' = ubar B
            ex = muk - ubar * mub
            sa0, sa1 = S00 - ubar * S01, S01 - ubar * S11
            den = sa0 - ubar * sa1
            muk, mub = muk - sa0 * ex / den, max(mub - sa1 * ex / den, 0.0)
            muk = ubar * mub
    muk -= ubar * mub  # K' = K'' - ubar B'
    K = muk * scale
    B = mub * scale / s.scales[1]
    s.node[0, 0] = K
    s.node[0, 1] = B
    s.node[0, 2] = n
    if project_hc(s.node[0]):
        s.theta[0], s.theta[1], s.theta[2] = s.node[0, 0], s.node[0, 1], s.node[0, 2]


@kernel
def _bootstrap(s, g):
    """The record's scales from the held samples, the prior in their units and the statistics
    emptied (:func:`bayes_correct` then feeds the held samples in)."""
    sum_ln = sum_f2 = sum_v2 = sum_v = 0.0
    for k in range(HOLD):
        sum_ln += math.log(s.held[0, k])
        sum_v += s.held[1, k]
        sum_v2 += s.held[1, k] ** 2
        sum_f2 += s.held[2, k] ** 2
    ln_c = sum_ln / HOLD
    v_s = math.sqrt(sum_v2 / HOLD)
    f_s = math.sqrt(sum_f2 / HOLD)
    s.scales[0] = ln_c
    s.scales[1] = v_s if v_s > 0.0 else 1.0
    s.scales[2] = f_s if f_s > 0.0 else 1.0
    s.scales[3] = 1.0
    ubar = sum_v / HOLD / s.scales[1]  # the rate is centred on the first samples' mean: K'' = K' + ubar B'
    s.scales[4] = ubar
    sigma0 = g.noise_abs / s.scales[2] if g.noise_abs > 0.0 else g.noise_rel
    s.noise[0] = g.a0
    s.noise[1] = g.a0 * sigma0 * sigma0
    for j in range(int(g.nodes)):
        n = g.n_lo + j * g.n_step
        to_k = math.exp(n * ln_c) / s.scales[2]  # K' = K c^n / F_s
        to_b = to_k * s.scales[1]
        mk, sk, mb, sb = g.k_mean, g.k_sd, g.b_mean, g.b_sd
        if g.physical_k > 0.0:
            mk, sk = mk * to_k, sk * to_k
        if g.physical_b > 0.0:
            mb, sb = mb * to_b, sb * to_b
        lk = sigma0 * sigma0 / (sk * sk)
        lb = sigma0 * sigma0 / (sb * sb)
        s.prior[j, 0] = mk + ubar * mb  # mean and precision of [K'', B']
        s.prior[j, 1] = mb
        s.prior[j, 2] = lk
        s.prior[j, 3] = -ubar * lk
        s.prior[j, 4] = ubar * ubar * lk + lb
        s.prior[j, 5] = s.log_prior[j] + 0.5 * math.log(lk * lb)
        s.prior[j, 6] = lk * mk * mk + lb * mb * mb
        for i in range(5):
            s.stats[j, i] = 0.0
    s.totals[0] = s.totals[1] = s.totals[2] = 0.0


@kernel
def _held_back(s, g, d, dd, force):
    """``(held, dropped, started)``: whether the first samples are still held back, this one among
    them; once ``HOLD`` are in, the spikes among them are dropped (``policy.drop_spikes``: they
    would set the scales) and the holding goes on until ``HOLD`` remain; then the start sets the
    scales and the prior (``started``), and the caller feeds the held samples in."""
    m = int(s.nheld[0])
    if m < HOLD:
        s.held[0, m], s.held[1, m], s.held[2, m] = d, dd, force
        s.nheld[0] = m + 1
        dropped = False
        started = False
        if m + 1 == HOLD:
            kept, dropped = drop_spikes(s.counts, s.spike_end, s.held[0], s.held[1], s.held[2], HOLD, False)
            s.nheld[0] = kept
            if kept == HOLD:
                _bootstrap(s, g)
                started = True
        return True, dropped, started
    return False, False, False


@kernel
def bayes_correct(s, g, d, dd, force, change):
    """Hold the first samples, then the NIG update of every node and the estimate (module
    docstring); a new material (``change``) forgets the data, back to the prior."""
    held, dropped, started = _held_back(s, g, d, dd, force)
    if held and not started:
        return not dropped
    if change and not started:
        for j in range(int(g.nodes)):
            for i in range(5):
                s.stats[j, i] = 0.0
        s.totals[0] = s.totals[1] = s.totals[2] = 0.0
    # the held samples once the start has set the scales, else this one: one call site each of
    # absorbing and estimating (the kernels inline them: a second would compile them twice)
    for k in range(HOLD if started else 1):
        if started:
            dk, ddk, fk = s.held[0, k], s.held[1, k], s.held[2, k]
        else:
            dk, ddk, fk = d, dd, force
        _absorb(s, g, dk, ddk, fk)
    _estimate(s, g)
    return True


def _pair(name, value):
    if value is None:
        return None
    try:
        mean, sd = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be (mean, sd), got {value!r}") from None
    if not (math.isfinite(mean) and sd > 0 and math.isfinite(sd)):
        raise InputError(f"{name} must be a finite mean and a positive sd, got {value!r}")
    return mean, sd


class Bayes(Estimator):
    """The posterior over K, B, n by conjugate filters over a grid of n (module docstring).

    Parameters
    ----------
    n_range : (float, float)
        The grid's range of n (the prior's support).
    nodes : int
        Grid nodes (3 to :data:`MAX_NODES`).
    n_prior : (mean, sd), optional
        A Gaussian prior density of n on the grid (default uniform).
    K_prior, B_prior : (mean, sd), optional
        Gaussian priors of K (N/m^n) and B (N s/m^(n+1)); default scale-free (module docstring).
    noise_prior : (a0, sigma0)
        The inverse-gamma prior of the noise variance: its shape and a guess of the noise's sd (N;
        None: 1 % of the RMS force of the first samples).
    positive : bool
        K and B positive (the posterior truncated).
    forgetting : float
        Forgetting factor of the data, in (0, 1] (memory ``1 / (1 - forgetting)`` samples).
    identify_ratio : float
        A parameter is identified when its posterior sd is at most this fraction of its prior's.
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.

    Beyond the interface every estimator has: :meth:`posterior_samples`, :meth:`interval`,
    :attr:`identified` (and :attr:`identification`, the reason where not), :meth:`force_interval`,
    :attr:`posterior_mean`, :attr:`map_estimate`, :meth:`conditional` (the posterior of K, B at a
    node), :meth:`log_evidence`, :meth:`n_marginal`.
    """

    name = "bayes"
    description = ("the posterior over K, B, n: Normal-Inverse-Gamma filters over a grid of n, "
                   "weighted by their marginal likelihoods")
    parameter_names = ("K", "B", "n")
    layout = STATE
    predict_kernel = bayes_force
    correct_kernel = bayes_correct
    targets = {"latency_us": 20.0}
    identifies = True

    def __init__(self, *, n_range=(0.5, 5.0), nodes=91, n_prior=None, K_prior=None, B_prior=None,
                 noise_prior=(1.0, None), positive=True, forgetting=0.9999, identify_ratio=0.1,
                 strict=False):
        try:
            lo, hi = (float(v) for v in n_range)
        except (TypeError, ValueError):
            raise InputError(f"n_range must be (low, high), got {n_range!r}") from None
        if not (0.0 < lo < hi <= 10.0):
            raise InputError(f"n_range must satisfy 0 < low < high <= 10, got {n_range!r}")
        if not (isinstance(nodes, int | np.integer) and 3 <= nodes <= MAX_NODES):
            raise InputError(f"nodes must be an integer from 3 to {MAX_NODES}, got {nodes!r}")
        forgetting = in_unit_interval("forgetting", forgetting)
        try:
            a0, sigma0 = noise_prior
            a0 = float(a0)
        except (TypeError, ValueError):
            raise InputError(f"noise_prior must be (a0, sigma0 or None), got {noise_prior!r}") from None
        if not (a0 > 0 and math.isfinite(a0)) or not (sigma0 is None or float(sigma0) > 0):
            raise InputError(f"noise_prior needs a0 > 0 and sigma0 > 0 or None, got {noise_prior!r}")
        if not 0.0 < finite("identify_ratio", identify_ratio) < 1.0:
            raise InputError(f"identify_ratio must be in (0, 1), got {identify_ratio!r}")
        self.n_range = (lo, hi)
        self.nodes = int(nodes)
        self.n_prior = _pair("n_prior", n_prior)
        self.K_prior = _pair("K_prior", K_prior)
        self.B_prior = _pair("B_prior", B_prior)
        self.noise_prior = (a0, None if sigma0 is None else float(sigma0))
        self.positive = flag("positive", positive)
        self.forgetting = float(forgetting)
        self.identify_ratio = float(identify_ratio)
        super().__init__(strict=strict)

    @property
    def grid(self):
        """The grid of n."""
        return np.linspace(*self.n_range, self.nodes)

    def initialise(self, state):
        v = state.views
        v.theta[:] = [0.0, 0.0, 0.5 * sum(self.n_range)]
        grid = self.grid
        v.log_prior[:] = 0.0
        if self.n_prior is not None:
            mean, sd = self.n_prior
            v.log_prior[:self.nodes] = -0.5 * ((grid - mean) / sd) ** 2
        k_mean, k_sd = self.K_prior or (0.0, 10.0)
        b_mean, b_sd = self.B_prior or (0.0, 1.0)
        state.configure(nodes=self.nodes, n_lo=self.n_range[0], n_step=grid[1] - grid[0],
                        forgetting=self.forgetting, a0=self.noise_prior[0],
                        noise_abs=self.noise_prior[1] or 0.0, noise_rel=0.01, k_mean=k_mean,
                        k_sd=k_sd, b_mean=b_mean, b_sd=b_sd, physical_k=self.K_prior is not None,
                        physical_b=self.B_prior is not None, positive=self.positive)

    def excitation(self):
        held = int(self._state.views.nheld[0])
        if held < HOLD:
            return True, f"{held} of the first {HOLD} samples held back to learn the record's scales"
        known = self.identified
        if not any(known.values()):
            return True, "the data do not determine K, B or n yet: " + "; ".join(
                self.identification.values())
        return False, ""

    # --- the posterior ------------------------------------------------------------------------
    @property
    def ready(self):
        """True once the first samples are in and the posterior describes data."""
        return bool(self._state.views.scales[3] > 0.0)

    def _posterior(self):
        """The posterior's pieces (worked out once per state)."""
        if not self.ready:
            raise InputError(f"no posterior yet: the first {HOLD} samples in contact are held back to "
                             "learn the record's scales")
        return self._remember("posterior", lambda: Posterior(
            self._state.views, self.grid, self.positive, self.identify_ratio, self._prior_sd_n()))

    def _assess(self):
        """The verdict from the exact quantiles, or where they do not hold the posterior's deciding
        draws (:meth:`Posterior.deciding`: at a tenth of the cost); the reason, when read, from
        the exact quantiles or the reference draws."""
        if not self.ready:
            return super()._assess()
        with self._posterior().deciding():
            verdict = super()._assess()[0]
        full = super()._assess
        return verdict, lambda: full()[1]

    def _prior_sd_n(self):
        if self.n_prior is None:
            return (self.n_range[1] - self.n_range[0]) / math.sqrt(12.0)
        w = np.exp(self._state.views.log_prior[:self.nodes])
        w /= w.sum()
        m = w @ self.grid
        # no narrower than the grid resolves: a prior within one node spans its step
        step = float(self.grid[1] - self.grid[0])
        return max(math.sqrt(float(w @ (self.grid - m) ** 2)), step / math.sqrt(12.0))

    def posterior_samples(self, size=2000, seed=None, *, as_reported=False):
        """``size`` draws of ``(K, B, n)`` from the joint posterior, an array ``(size, 3)``, stratified
        in n (each row's distribution is the posterior, the rows spread over it more evenly than
        independent draws, in shuffled order). With
        ``as_reported``, where B is not identified, draws of K and n given B at its prior mean (B's
        column that mean), the posterior :meth:`interval` reports."""
        p, rng = self._posterior(), np.random.default_rng(seed)
        if as_reported and p.identification()["B"]:
            return p.given_b_prior(int(size), rng)
        return p.samples(int(size), rng)

    @property
    def posterior_mean(self):
        """``{"K", "B", "n"}``: the posterior mean (from 20,000 draws, seed 0); where B is not
        identified, K's given B at its prior mean (as :meth:`interval`), B's the prior's doing."""
        return self._posterior().mean()

    @property
    def map_estimate(self):
        """``{"K", "B", "n"}``: the mode of the joint posterior density of (K, B, n)."""
        return dict(zip("KBn", self._posterior().mode(), strict=True))

    @property
    def identified(self):
        """``{"K": bool, "B": bool, "n": bool}`` (module docstring); before the first samples are
        in, all False."""
        if not self.ready:
            return dict.fromkeys("KBn", False)
        return {k: not why for k, why in self._posterior().identification().items()}

    @property
    def identification(self):
        """``{"K", "B", "n"}``: why each parameter is not identified ("" where it is)."""
        if not self.ready:
            return dict.fromkeys("KBn", f"the first {HOLD} samples in contact are held back")
        return self._posterior().identification()

    def _identification_widths(self):
        why = self.identification
        widths = {k: relative_width(*v) for k, v in self.interval(0.95).items() if v is not None}
        return {k: not r for k, r in why.items()}, why, widths

    @property
    def absorbed_rate(self):
        """The rate ``v`` (m/s) at which K absorbs B where B is not identified: K's interval is
        then of ``K + (B - B0) v``, ``B0`` B's prior mean (0 by default); None where B is
        identified."""
        if not self.ready or self.identified["B"]:
            return None
        return self._posterior().absorbed_rate()

    def interval(self, level=0.95):
        """Equal-tailed credible intervals ``{"K": (lo, hi) or None, "B": ..., "n": ...}`` (None
        where not identified; K given B at its prior mean where B is not, module docstring)."""
        quantile(level)  # level checked as every estimator checks it
        if not self.ready:
            return dict.fromkeys("KBn")
        return self._posterior().interval(level)

    def force_interval(self, d, dd, level=0.95):
        """The credible interval ``(lo, hi)`` of the force the law gives at depth ``d``, rate
        ``dd`` (floats or arrays; the model's force, without the measurement noise)."""
        quantile(level)
        if np.ndim(d) == 0 and np.ndim(dd) == 0:
            d, dd = real_sample("d", d), real_sample("dd", dd)
        else:
            d, dd = sample_array("d", d), sample_array("dd", dd)
            if d.shape != dd.shape:
                raise InputError(f"d and dd differ in shape ({d.shape} and {dd.shape})")
        if not self.ready:
            return None
        lo, hi = self._posterior().force_interval(d, dd, level)
        if np.ndim(lo) == 0:
            return float(lo), float(hi)
        return lo, hi

    def conditional(self, n):
        """The posterior of ``[K, B]`` given the grid node nearest ``n``: ``{"n", "mean", "cov",
        "dof", "a", "b"}`` (Student-t; mean and covariance in physical units, untruncated)."""
        return self._posterior().conditional(float(n))

    def log_evidence(self):
        """``(grid, ln p(F | n))``: each node's log marginal likelihood of the forces (N)."""
        return self.grid, self._posterior().log_evidence()

    def n_marginal(self):
        """``(n, density)`` of the posterior of n on its fine grid."""
        p = self._posterior()
        return p.fine_n.copy(), p.fine_w / p.step


register(Bayes)
