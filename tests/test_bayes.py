"""The ``bayes`` estimator against independent computations: for a fixed n its Normal-Inverse-Gamma
posterior is batch Bayesian linear regression (NumPy) and its marginal likelihood the multivariate
Student-t density of the forces (SciPy); on the ARMCMC data-generator setup its estimates and
intervals; on a constant-rate ramp what it identifies."""

import math

import numpy as np
import pytest
from scipy.special import gammaln

from huntcrossley.estimators import make


def _batch_nig(X, y, mu0, V0, a0, b0):
    """Batch Bayesian linear regression, the textbook NIG posterior."""
    L0 = np.linalg.inv(V0)
    L = L0 + X.T @ X
    mu = np.linalg.solve(L, L0 @ mu0 + X.T @ y)
    a = a0 + len(y) / 2
    b = b0 + 0.5 * (y @ y + mu0 @ L0 @ mu0 - mu @ L @ mu)
    return mu, b / (a - 1) * np.linalg.inv(L), a, b


def test_a_node_is_batch_bayesian_regression_and_its_evidence_the_t_density():
    rng = np.random.default_rng(3)
    N = 300
    d = rng.uniform(0.002, 0.02, N)
    dd = rng.uniform(-0.05, 0.05, N)
    f = d**1.4 * (3e4 + 900.0 * dd) + rng.normal(0.0, 0.02, N)
    prior = {"K_prior": (1e4, 5e4), "B_prior": (0.0, 2e3), "noise_prior": (2.0, 0.05)}
    est = make("bayes", forgetting=1.0, **prior)
    est.run(d, dd, f)
    assert est.counts["used"] == N
    grid, log_ev = est.log_evidence()
    a0, sigma0 = prior["noise_prior"]
    b0 = a0 * sigma0**2
    for n in (1.4, 1.2):
        X = np.column_stack([d**n, d**n * dd])
        mu0 = np.array([prior["K_prior"][0], prior["B_prior"][0]])
        V0 = np.diag([prior["K_prior"][1] ** 2, prior["B_prior"][1] ** 2]) / sigma0**2
        mu, cov, a, b = _batch_nig(X, f, mu0, V0, a0, b0)
        node = est.conditional(n)
        assert node["n"] == pytest.approx(n, abs=1e-12)
        np.testing.assert_allclose(node["mean"], mu, rtol=1e-7)
        np.testing.assert_allclose(node["cov"], cov, rtol=1e-6)
        assert node["a"] == pytest.approx(a) and node["b"] == pytest.approx(b, rel=1e-6)
        # the marginal likelihood: F ~ t_{2 a0}(X mu0, (b0 / a0)(I + X V0 X^T))
        shape = b0 / a0 * (np.eye(N) + X @ V0 @ X.T)
        nu, r = 2 * a0, f - X @ mu0
        expected = (gammaln((nu + N) / 2) - gammaln(nu / 2) - N / 2 * math.log(nu * math.pi)
                    - 0.5 * np.linalg.slogdet(shape)[1]
                    - (nu + N) / 2 * math.log1p(r @ np.linalg.solve(shape, r) / nu))
        j = int(np.argmin(abs(grid - n)))
        assert log_ev[j] == pytest.approx(expected, rel=1e-8)


def test_with_forgetting_a_node_is_as_sure_as_its_weighted_least_squares():
    """Forgetting weighs sample i by ``w_i = lambda^(N - i)``; the weighted least-squares estimate's
    covariance is then the sandwich ``s^2 (X^T W X)^-1 X^T W^2 X (X^T W X)^-1`` (NumPy), which a
    posterior of the weighted sums alone, ``s^2 (X^T W X)^-1``, overstates by (1 + lambda) / (1 +
    lambda^N): 1.9 here."""
    rng = np.random.default_rng(5)
    N, lam, n = 3000, 0.999, 1.4
    d = rng.uniform(0.002, 0.02, N)
    dd = rng.uniform(-0.05, 0.05, N)
    f = d**n * (3e4 + 900.0 * dd) + rng.normal(0.0, 0.02, N)
    est = make("bayes", forgetting=lam, noise_prior=(1.0, 0.02))
    est.run(d, dd, f)
    node = est.conditional(n)
    X = np.column_stack([d**n, d**n * dd])
    w = lam ** np.arange(N - 1, -1, -1.0)
    bread = np.linalg.inv(X.T @ (w[:, None] * X))
    sandwich = bread @ (X.T @ ((w * w)[:, None] * X)) @ bread
    sigma2 = node["b"] / (node["a"] - 1.0)  # the node's own noise estimate, in N^2
    np.testing.assert_allclose(np.sqrt(np.diag(node["cov"])), np.sqrt(np.diag(sigma2 * sandwich)),
                               rtol=0.05)
    assert sigma2 == pytest.approx(0.02**2, rel=0.1)


def _armcmc(seed, b=0.5, samples=2000):
    """ARMCMC's data generator: F = d^1.7 (2 + b dd) + N(0, 0.5^2), d and dd uniform on [0, 2]."""
    rng = np.random.default_rng(seed)
    d, dd = rng.uniform(0.0, 2.0, samples), rng.uniform(0.0, 2.0, samples)
    return d, dd, d**1.7 * (2.0 + b * dd) + rng.normal(0.0, 0.5, samples), {"K": 2.0, "B": b, "n": 1.7}


def test_on_the_armcmc_setup_estimates_are_within_3_percent_and_intervals_cover():
    # b = 0.5 (ARMCMC leaves b to the user); 2,000 samples per seed, 30 seeds
    worst, covered = [], {k: 0 for k in "KBn"}
    for seed in range(30):
        d, dd, f, truth = _armcmc(seed)
        est = make("bayes")
        est.run(d, dd, f)
        mean = est.posterior_mean
        worst.append(max(abs(mean[k] / truth[k] - 1.0) for k in "KBn"))
        interval = est.interval(0.95)
        assert all(est.identified.values()), est.identification
        for k in "KBn":
            lo, hi = interval[k]
            covered[k] += lo <= truth[k] <= hi
    assert np.median(worst) <= 0.03, np.median(worst)
    for k in "KBn":
        assert covered[k] >= 24, (k, covered)


def test_a_constant_rate_ramp_identifies_k_and_n_not_b():
    K, B, n, v = 2e4, 800.0, 1.3, 0.01
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 1e-3
    d = 0.001 + v * t
    dd = np.full_like(d, v)
    clean = d**n * (K + B * dd)
    f = clean + rng.normal(0.0, 0.01 * clean.max(), len(d))
    est = make("bayes")
    est.run(d, dd, f)
    assert est.identified == {"K": True, "B": False, "n": True}, est.identification
    assert "collinear" in est.identification["B"]
    interval = est.interval(0.95)
    assert interval["B"] is None
    lo, hi = interval["K"]
    assert lo <= K + B * v <= hi  # K absorbs B times the rate
    assert est.K == pytest.approx(K + B * v, rel=0.05)
    assert interval["n"][0] <= n <= interval["n"][1] and est.n == pytest.approx(n, rel=0.02)
    # the force is determined at the ramp's rate, whatever B is
    f_lo, f_hi = est.force_interval(0.01, v)
    assert f_lo <= 0.01**n * (K + B * v) <= f_hi


def test_draws_are_seeded_positive_and_summaries_consistent():
    d, dd, f, truth = _armcmc(0)
    est = make("bayes")
    with pytest.raises(Exception, match="held back"):
        est.posterior_samples(10, 0)
    assert est.identified == {"K": False, "B": False, "n": False}
    assert est.interval() == {"K": None, "B": None, "n": None}
    est.run(d, dd, f)
    a, b = est.posterior_samples(500, seed=7), est.posterior_samples(500, seed=7)
    assert a.shape == (500, 3) and np.array_equal(a, b) and np.all(a[:, :2] >= 0)
    mode = est.map_estimate
    for k in "KBn":
        lo, hi = est.interval()[k]
        assert lo <= mode[k] <= hi and lo <= est.posterior_mean[k] <= hi
    assert est.n == pytest.approx(mode["n"], rel=0.01) and est.K == pytest.approx(mode["K"], rel=0.02)
    lo, hi = est.force_interval(np.array([0.5, 1.0]), np.array([0.0, 1.0]))
    assert np.all(lo < hi) and lo.shape == (2,)
    grid, density = est.n_marginal()
    assert math.isclose(float(np.sum(density) * (grid[1] - grid[0])), 1.0, rel_tol=1e-9)


def test_forgetting_follows_a_material_that_changes():
    rng = np.random.default_rng(2)
    t = np.arange(20000) * 1e-3
    d = 0.01 + 0.005 * np.sin(2 * math.pi * t)
    dd = 0.005 * 2 * math.pi * np.cos(2 * math.pi * t)
    K = np.where(t < 10, 3e4, 3.3e4)  # a stiffening by a tenth, within the outlier test's limits
    f = d**1.5 * (K + 500.0 * dd) + rng.normal(0.0, 0.3, len(t))  # noise 1 % of the peak force
    est = make("bayes", forgetting=0.999)
    est.run(d, dd, f)
    assert est.K == pytest.approx(3.3e4, rel=0.05) and est.counts["rejected"] == 0
    lo, hi = est.interval()["K"]
    assert lo <= 3.3e4 <= hi


def test_settings_are_checked():
    from huntcrossley import InputError

    for bad in ({"nodes": 2}, {"n_range": (2.0, 1.0)}, {"forgetting": 0.0}, {"K_prior": (1.0, -1.0)},
                {"noise_prior": (0.0, None)}, {"identify_ratio": 1.5}):
        with pytest.raises(InputError):
            make("bayes", **bad)
    est = make("bayes", n_prior=(1.5, 0.1), nodes=41, n_range=(1.0, 2.0))
    assert len(est.grid) == 41


def _silicone_record(B):
    t = np.arange(4000) * 1e-3
    d = 0.01 + 0.005 * np.sin(2 * math.pi * t)
    dd = 0.005 * 2 * math.pi * np.cos(2 * math.pi * t)
    clean = d**1.3 * (2e4 + B * dd)
    return t, d, dd, clean + np.random.default_rng(0).normal(0.0, 0.01 * clean.max(), len(t))


def test_fit_method_bayes_reports_the_posterior_and_draws_it(tmp_path, capsys):
    import json

    from huntcrossley.cli import main

    t, d, dd, f = _silicone_record(3000.0)
    path = tmp_path / "silicone.csv"
    np.savetxt(path, np.column_stack([t, d, f, dd]), delimiter=",",
               header="time,position,force,velocity", comments="")
    assert main(["fit", str(path), "--method", "bayes", "--contact-offset", "0", "--json",
                 "--out", str(tmp_path / "figs")]) == 0
    out = json.loads(capsys.readouterr().out)
    for name, truth in (("K", 2e4), ("B", 3000.0), ("n", 1.3)):
        lo, hi = out["ci95"][name]
        assert lo <= truth <= hi and out["identifiable"][name]
    assert any(p.endswith("posterior_silicone.png") for p in out["figures"])
    assert (tmp_path / "figs" / "posterior_silicone.png").stat().st_size > 0


@pytest.mark.parametrize("B", [1.0, 800.0])
def test_a_damping_lost_in_the_noise_is_not_identified_as_by_every_method(B):
    """The common rule (a 95 % interval within +-50 % of its centre) holds for the posterior too:
    a damping force of 0.0001 % or 0.1 % of the elastic one under 1 % noise leaves B undetermined
    for bayes as for LM and the EKF (the posterior's truncation at 0 had made B = 1 "identified",
    its interval [1, 65]); K and n stay identified and covered, and health says "partial"."""
    _, d, dd, f = _silicone_record(B)
    for name in ("bayes", "lm", "ekf"):
        est = make(name)
        est.run(d, dd, f)
        assert est.identified == {"K": True, "B": False, "n": True}, (name, est.identification)
        assert "too small beside the noise" in est.identification["B"], est.identification["B"]
        interval = est.interval()
        assert interval["B"] is None
        assert interval["K"][0] <= 2e4 <= interval["K"][1] and interval["n"][0] <= 1.3 <= interval["n"][1]
        assert est.health == "partial", (name, est.health_reason)


@pytest.mark.parametrize("prior", [{"K_prior": (300.0, 0.01)}, {"n_prior": (1.5, 1e-3)}])
def test_a_prior_far_narrower_than_the_data_reads_out(prior):
    """A prior much tighter than the data's spread (on K in physical units, or on n within one
    grid step) leaves every read-out working: K under a tight K prior is the prior's, not the
    data's (not identified), and the rest cover the truth."""
    t = np.arange(3000) * 1e-3
    d, dd = 0.05 + 0.02 * np.sin(2 * t), 0.04 * np.cos(2 * t)
    est = make("bayes", **prior)
    est.run(d, dd, d**1.5 * (300.0 + 122.0 * dd))
    interval = est.interval()
    assert est.health in ("converging", "converged", "partial")
    for name, truth in (("B", 122.0), ("n", 1.5)):
        assert interval[name][0] <= truth <= interval[name][1]
    if "K_prior" in prior:
        assert not est.identified["K"] and interval["K"] is None
    else:
        assert interval["K"][0] <= 300.0 <= interval["K"][1]
    assert np.all(np.isfinite(est.posterior_samples(100, seed=0)))


def test_a_posterior_of_n_cut_by_its_range_leaves_B_undetermined_too():
    """On the damped gel (n = 1.4) with ``n_range=(0.5, 1.2)`` the posterior of n runs against
    the range's end: K and B are determined only together with n (B's interval had been
    (69, 71) for a truth of 150, "identified")."""
    t = np.arange(5000) * 1e-3
    w = 4 * np.pi
    d, dd = 0.02 + 0.01 * np.sin(w * t), 0.01 * w * np.cos(w * t)
    f = d**1.4 * (100.0 + 150.0 * dd)
    f = f + 0.01 * np.abs(f).max() * np.random.default_rng(0).standard_normal(t.size)
    est = make("bayes", n_range=(0.5, 1.2))
    est.run(d, dd, f)
    assert est.identified == {"K": False, "B": False, "n": False}, est.identification
    assert "together with n" in est.identification["B"]
    assert est.interval() == {"K": None, "B": None, "n": None}
    wide = make("bayes")
    wide.run(d, dd, f)
    assert wide.identified["B"] and wide.interval()["B"][0] <= 150.0 <= wide.interval()["B"][1]


def test_on_a_constant_speed_ramp_bayes_blames_the_rate():
    """A ramp at 2 mm/s whose measured rate carries noise: B is not identified, and the reason
    is the rate's, as for every method (it had said "although the rate varies")."""
    rng = np.random.default_rng(0)
    t = np.arange(10000) * 1e-3
    d = 0.001 + 0.002 * t
    f = d**1.3 * (2e4 + 800.0 * 0.002)
    est = make("bayes")
    est.run(d + 1e-5 * rng.standard_normal(t.size), 0.002 + 1e-3 * rng.standard_normal(t.size),
            f + 0.01 * f.max() * rng.standard_normal(t.size))
    assert not est.identified["B"]
    assert "the rate barely varies" in est.identification["B"], est.identification["B"]


def test_health_from_the_deciding_draws_is_the_verdict_of_the_reference_draws():
    """Health decides from the exact quantiles wherever they hold, and elsewhere from 2,000 draws
    wherever their width lies far from a limit: its verdict is the one the exact quantiles and the
    20,000 reference draws give."""
    from huntcrossley.estimators import Estimator
    from huntcrossley.estimators.posterior import ROUGH, ROUGH_MARGIN, relative_width
    from huntcrossley.experiments.calibration import MATERIALS, CoveragePoint

    verdicts, rough_used, exact_used = set(), 0, 0
    for material in MATERIALS:
        d, dd, f, _ = CoveragePoint(material=material, seed=3, duration=3.0).record()
        est = make("bayes")
        start = 0
        for stop in (150, 400, 1000, 3000):
            est.run(d[start:stop], dd[start:stop], f[start:stop])
            start = stop
            precise = Estimator._assess(est)  # every decision exact or from the 20,000 draws
            assert est.health == precise[0], (material, stop)
            assert est.health_reason.startswith(precise[1]), (material, stop)  # + running findings
            verdicts.add(est.health)
            p = est._posterior()
            rough_used += any(k[0] == "rough" for k in p._quantiles)
            exact_used += bool(p._exact) and all(q is not None for q in p._exact.values())
            # the intervals shown are the exact or reference draws', whatever health drew before
            untouched = make("bayes")
            untouched.run(d[:stop], dd[:stop], f[:stop])
            assert est.interval() == untouched.interval(), (material, stop)
            for name, given_b in (("K", False), ("B", False), ("K", True)):
                reference = relative_width(*p.interval_of(name, 0.95, given_b))
                rng = np.random.default_rng(11)
                draws = p.given_b_prior(ROUGH, rng) if given_b else p.samples(ROUGH, rng)
                x = draws[:, "KB".index(name)]
                rough = relative_width(*np.quantile(x, [0.025, 0.975]))
                # the margin is several times what the rough widths err by
                assert abs(rough / reference - 1.0) < ROUGH_MARGIN / 2, (material, stop, name)
    # of 16 states: the first samples' leave the damping's sign open, and the draws decide there
    assert {"converged", "partial"} <= verdicts and rough_used >= 2 and exact_used >= 12


def test_the_t_cdf_expansion_is_within_3e_7_of_scipy():
    from scipy.special import stdtr

    from huntcrossley.estimators.student_t import EXPANDED_DOF, t_cdf

    z = np.linspace(-9.0, 9.0, 4001)
    for nu in (EXPANDED_DOF, 1500.0, 4000.0, 1e5):
        assert np.max(np.abs(t_cdf(nu, z) - stdtr(nu, z))) < 3e-7, nu
        assert list(t_cdf(nu, [-np.inf, -1e200, -50.0, 50.0, 1e200, np.inf])) == [0, 0, 0, 1, 1, 1]


def _t_cdf_closed_form(nu, z):
    """The Student-t CDF where it has a closed form: Cauchy's (nu = 1) and nu = 2's."""
    if nu == 1.0:
        return 0.5 + np.arctan(z) / np.pi
    return 0.5 + z / (2.0 * np.sqrt(2.0 + z * z))


@pytest.mark.parametrize("nu", [1.0, 2.0, 3.5, 10.0, 61.0, 400.0, 999.0])
def test_the_t_cdf_below_the_expansion_is_the_incomplete_beta(nu):
    """Against the closed forms at nu = 1 and 2 (where scipy's ``stdtr`` is off by 1.6e-9 near
    0), else scipy's: both tails, relative to their own size (the truncation masses are read from
    the smaller), and across the switch between the two continued fractions."""
    from scipy.special import stdtr

    from huntcrossley.estimators.student_t import t_cdf

    z = np.concatenate([np.linspace(-40.0, 40.0, 8001), [0.0, 1e-8, -1e-8, 1e-3, 7.0, -7.0]])
    got = t_cdf(nu, z)
    want = _t_cdf_closed_form(nu, z) if nu <= 2.0 else stdtr(nu, z)
    assert np.max(np.abs(got - want)) < 1e-14, nu
    small = want < 0.5
    assert np.max(np.abs(got[small] / want[small] - 1.0)) < 1e-11, nu
    assert t_cdf(nu, 0.0) == 0.5
    assert list(t_cdf(nu, [-np.inf, -1e200, 1e200, np.inf])) == [0.0, 0.0, 1.0, 1.0]


def _quadrature_quantile(p, name, given_b, q, guess):
    """The ``q`` quantile of K or B by adaptive quadrature (SciPy) of the posterior of n (its
    interpolated density) against each n's Student-t CDF, truncated at 0, and a root finder:
    independent of the cells, merging, expansion and Newton of ``exact_quantiles``."""
    from scipy import integrate, optimize
    from scipy.special import stdtr

    nu, u = 2 * p.a, p.ubar
    lo, hi, peak = p.fine_n[0], p.fine_n[-1], p.fine_n[np.argmax(p.fine_w)]
    top = float(p.log_density_n(np.array([peak]))[0])

    def dens(n):
        return math.exp(float(p.log_density_n(np.array([n]))[0]) - top)

    def conditional(n):  # location and scale of K or B given n, as the module docstring has them
        g = {k: float(p.at(k, np.array([n]))[0])
             for k in ("muk", "mub", "L00", "L01", "L11", "logdet", "bn", "mb")}
        s2 = max(g["bn"], p.b0) / p.a
        scale = p.f_s * math.exp(-n * p.ln_c)
        if given_b:
            loc = g["muk"] - g["L01"] / g["L00"] * (g["mb"] - g["mub"]) - u * g["mb"]
            return scale * loc, scale * math.sqrt(s2 / g["L00"])
        var = s2 / math.exp(g["logdet"])
        if name == "K":
            return (scale * (g["muk"] - u * g["mub"]),
                    scale * math.sqrt(var * (g["L11"] + 2 * u * g["L01"] + u * u * g["L00"])))
        return scale / p.v_s * g["mub"], scale / p.v_s * math.sqrt(var * g["L00"])

    def integral(fn):
        return integrate.quad(fn, lo, hi, points=[peak], limit=400, epsabs=0.0, epsrel=1e-10)[0]

    total = integral(dens)

    def cdf(x):
        def part(n):
            m, s = conditional(n)
            below = stdtr(nu, -m / s)
            return dens(n) * max(stdtr(nu, (x - m) / s) - below, 0.0) / (1.0 - below)
        return integral(part) / total

    return optimize.brentq(lambda x: cdf(x) - q, 0.9 * guess, 1.1 * guess, xtol=1e-12 * guess)


def _narrow_depths():
    """Depths within +-2 % of 5 mm, no damping, 5 % noise: n barely pinned, so the scale of B
    given n varies some 300-fold over the posterior of n (cells of unequal scales)."""
    t = np.arange(3000) * 1e-3
    d = 0.005 * (1 + 0.02 * np.sin(2 * np.pi * 3 * t))
    dd = 0.005 * 0.02 * 2 * np.pi * 3 * np.cos(2 * np.pi * 3 * t)
    f = d**1.5 * 1e4
    return d, dd, f + 0.05 * np.sqrt(np.mean(f**2)) * np.random.default_rng(0).standard_normal(t.size)


@pytest.mark.parametrize(("material", "name", "given_b"), [
    ("damped-gel", "K", False),  # K's marginal, B's sign settled
    ("silicone", "B", False),  # a damping near 0: each n's Student-t truncated at 0
    ("silicone", "K", True),  # K given B at its prior mean
    ("narrow depths", "B", False),  # and scales that differ from cell to cell
])
def test_exact_quantiles_are_the_quadrature_of_the_posterior(material, name, given_b):
    from huntcrossley.experiments.calibration import CoveragePoint

    if material == "narrow depths":
        d, dd, f = _narrow_depths()
    else:
        d, dd, f, _ = CoveragePoint(material=material, seed=0, duration=3.0).record()
    est = make("bayes")
    est.run(d, dd, f)
    p = est._posterior()
    exact = p.exact_quantiles([0.025, 0.975], name, given_b)
    assert exact is not None
    quad = [_quadrature_quantile(p, name, given_b, q, x) for q, x in zip((0.025, 0.975), exact, strict=True)]
    # within 1e-3 of the half-width: 20,000 draws err by about 1e-2
    np.testing.assert_allclose(exact, quad, atol=1e-3 * (quad[1] - quad[0]) / 2, rtol=0)
    shown = est.interval()[name]  # the interval a user reads is this one, where it is identified
    assert shown is None if name == "B" else shown == pytest.approx(tuple(exact), rel=1e-12)


def _within_draws(exact, x, se_times=5.0):
    """Whether quantiles ``exact`` (2.5 %, 97.5 %) lie within ``se_times`` standard errors (from
    40 batches) of those of the draws ``x``."""
    batches = np.quantile(x.reshape(40, -1), [0.025, 0.975], axis=1)
    se = batches.std(axis=1, ddof=1) / math.sqrt(40)
    return bool(np.all(np.abs(np.asarray(exact) - np.quantile(x, [0.025, 0.975])) < se_times * se))


def test_exact_quantiles_agree_with_many_draws_and_give_way_to_them_where_a_truncation_counts():
    """The draws sample the same posterior (gamma, normal): 400,000 of them give the exact
    quantiles within five of their standard errors; where the other coefficient's mass below 0 is
    not negligible, the exact quantiles give way to the draws (None)."""
    from huntcrossley.experiments.calibration import CoveragePoint

    d, dd, f, _ = CoveragePoint(material="damped-gel", seed=0, duration=3.0).record()
    est = make("bayes")
    est.run(d, dd, f)
    p = est._posterior()
    x = p.samples(400000, np.random.default_rng(4))
    for i, name in enumerate("KB"):
        assert _within_draws(p.exact_quantiles([0.025, 0.975], name), x[:, i]), name
    # the force, also where it is negative (unloading faster than K / B: it is not truncated)
    for depth, rate in ((0.004, 0.01), (0.004, -1.0), (0.02, 0.3)):
        force = depth ** x[:, 2] * (x[:, 0] + x[:, 1] * rate)
        assert _within_draws(est.force_interval(depth, rate), force), (depth, rate)
    assert est.force_interval(0.004, -1.0)[1] < 0.0
    d, dd, f, _ = CoveragePoint(material="silicone", seed=0, duration=3.0).record()
    est = make("bayes")
    est.run(d, dd, f)
    p = est._posterior()
    assert p.exact_quantiles([0.025, 0.975], "K") is None  # B's sign is open
    x = p.reference_samples()  # the force's interval from the draws then
    expected = np.quantile(0.004 ** x[:, 2] * (x[:, 0] + x[:, 1] * 0.01), [0.025, 0.975])
    assert est.force_interval(0.004, 0.01) == pytest.approx(tuple(expected), rel=1e-12)


@pytest.mark.parametrize("n", [1.0, 1.02, 1.5])
def test_the_estimate_kept_is_inside_its_own_intervals_at_a_high_signal_to_noise(n):
    """K = 1e6 N/m^n to 1 mm, 0.01 N of force noise (1e-5 of the peak), no depth noise: the
    posterior of n is far narrower than the grid's step (0.05). The estimate the step keeps (and
    update reports) is the posterior median, inside n's and K's 95 % intervals and within 0.2 % of
    the generator's K; the vertex of a parabola through b at three nodes, kept before, was 0.8 % off
    at n = 1, outside both. (The intervals themselves can miss the truth at this signal to noise,
    on a node: the cubic between the nodes is then the limit.)"""
    t = np.arange(0, 10.0, 1e-3)
    depth = 1e-3 * (0.55 + 0.45 * np.sin(2 * np.pi * t))
    rate = 1e-3 * 0.45 * 2 * np.pi * np.cos(2 * np.pi * t)
    for seed in range(2):
        rng = np.random.default_rng(seed)
        force = depth**n * (1e6 + 3e4 * rate) + rng.normal(0, 0.01, t.size)
        est = make("bayes")
        est.run(depth, rate + rng.normal(0, 1e-3, t.size), force)
        interval = est.interval(0.95)
        assert interval["n"][0] <= est.n <= interval["n"][1], (est.n, interval["n"])
        assert interval["K"][0] <= est.K <= interval["K"][1], (est.K, interval["K"])
        assert est.K == pytest.approx(1e6, rel=2e-3)
