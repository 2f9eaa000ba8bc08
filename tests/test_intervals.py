"""Honest uncertainty (issue #22): each estimator's intervals cover the truth as often as they say,
"converged" is rarely wrong, a constant-speed ramp identifies K and n but not B, and the force
intervals agree with an independent computation (docs/estimators.md, "Uncertainty")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huntcrossley.estimators import ESTIMATORS, make, uncertainty
from huntcrossley.estimators.uncertainty import NO_HC, quantile

HC_METHODS = ("haddadi", "gradient_descent", "lm", "ekf", "ukf", "bayes")
#: (K, B, n, centre depth, amplitude, frequency): a soft gel, a damped gel (the damping force up
#: to B a w / K = 150 * 0.01 * 2 pi * 2 / 100 = 19 % of the elastic one), a silicone, a stiff
#: rubber
MATERIALS = {"gel": (40.0, 8.0, 1.2, 0.02, 0.01, 1.5),
             "damped-gel": (100.0, 150.0, 1.4, 0.02, 0.01, 2.0),
             "silicone": (2e4, 800.0, 1.3, 0.005, 0.003, 1.5),
             "rubber": (4e5, 6e3, 1.5, 0.002, 0.001, 1.5)}
SEEDS = 10


def record(material, seed, duration=5.0):
    """A sinusoidal indentation at 1 kHz with noise on force (1 % of the peak), depth (10 um) and
    rate (1 mm/s); the truth (K, B, n)."""
    K, B, n, centre, amplitude, hz = MATERIALS[material]
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * 1000)) * 1e-3
    w = 2 * np.pi * hz
    d = centre + amplitude * np.sin(w * t)
    dd = amplitude * w * np.cos(w * t)
    f = d**n * (K + B * dd)
    return (d + 1e-5 * rng.standard_normal(t.size), dd + 1e-3 * rng.standard_normal(t.size),
            f + 0.01 * np.abs(f).max() * rng.standard_normal(t.size), (K, B, n))


def ramp(seed, K=2e4, B=800.0, n=1.3, rate=0.002, duration=10.0):
    """The standard materials test: a constant-speed indentation, with the same noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * 1000)) * 1e-3
    d = 0.001 + rate * t
    dd = np.full_like(t, rate)
    f = d**n * (K + B * dd)
    return (d + 1e-5 * rng.standard_normal(t.size), dd + 1e-3 * rng.standard_normal(t.size),
            f + 0.01 * f.max() * rng.standard_normal(t.size), K + B * rate)


def _truth_of(est, interval, truth):
    """The truth each interval is of: K + B v where B is not identified (K absorbs B v)."""
    K, B, n = truth
    out = {"K": K, "B": B, "n": n}
    if interval["B"] is None and interval["K"] is not None:
        out["K"] = K + est.absorbed_rate * B  # the rate the estimator weighed (checked on a ramp below)
    return out


@pytest.fixture(scope="module")
def study():
    """Every K, B, n estimator over the seeded records: per estimator and parameter, how often
    its 95 % (and 50 %) interval covered the truth, of how many identified; how often
    "converged" came with a truth outside the 99.9 % interval."""
    out = {}
    for name in HC_METHODS:
        hits = {k: [0, 0, 0] for k in "KBn"}  # covered at 95 %, at 50 %, identified
        converged = wrong = runs = 0
        for material in MATERIALS:
            for seed in range(SEEDS):
                d, dd, f, truth = record(material, seed)
                est = make(name)
                est.run(d, dd, f)
                runs += 1
                i95, i50, i999 = est.interval(0.95), est.interval(0.5), est.interval(0.999)
                target = _truth_of(est, i95, truth)
                for k in "KBn":
                    if i95[k] is not None:
                        hits[k][2] += 1
                        hits[k][0] += i95[k][0] <= target[k] <= i95[k][1]
                        hits[k][1] += i50[k][0] <= target[k] <= i50[k][1]
                if est.health == "converged":
                    converged += 1
                    wrong += any(i999[k] is not None and not i999[k][0] <= target[k] <= i999[k][1]
                                 for k in "KBn")
        out[name] = {"hits": hits, "converged": converged, "wrong": wrong, "runs": runs}
    return out


@pytest.mark.parametrize("name", HC_METHODS)
def test_intervals_cover_the_truth_as_often_as_they_say(study, name):
    r = study[name]
    assert r["hits"]["K"][2] >= r["runs"] / 2, f"{name} identifies K in under half the runs"
    for k, (c95, c50, count) in r["hits"].items():
        if count < 20:  # too few identified to judge a coverage (B on low-damping records)
            continue
        assert c95 / count >= 0.85, f"{name} {k}: 95 % interval covers {c95} of {count}"
        # not grossly conservative: an interval whose 95 % form covered 99.5 % would have its
        # 50 % form cover 66.5 %; allow three binomial standard deviations of 36 runs
        assert c50 / count <= 0.665 + 3 * math.sqrt(0.25 / count), (
            f"{name} {k}: 50 % interval covers {c50} of {count}: too wide")


def test_converged_is_rarely_wrong(study):
    converged = sum(r["converged"] for r in study.values())
    wrong = sum(r["wrong"] for r in study.values())
    assert wrong <= max(0.02 * converged, 0), f"{wrong} of {converged} converged runs were wrong"


@pytest.mark.parametrize("name", ["haddadi", "gradient_descent", "lm", "ekf", "ukf"])
def test_a_constant_speed_ramp_identifies_K_and_n_not_B(name):
    d, dd, f, k_eff = ramp(seed=0)
    est = make(name)
    est.run(d, dd, f)
    interval, identified = est.interval(), est.identified
    assert identified == {"K": True, "B": False, "n": True}
    assert est.health == "partial" and "B not identified" in est.health_reason
    assert "K absorbs B times the rate" in est.identification["B"]
    assert interval["B"] is None
    assert 0.5 * sum(interval["K"]) == pytest.approx(k_eff, rel=0.05)
    assert 0.5 * sum(interval["n"]) == pytest.approx(1.3, rel=0.02)


@pytest.mark.parametrize("name", HC_METHODS)
def test_on_a_constant_speed_ramp_k_absorbs_b_at_the_ramps_speed(name):
    """Where B is not identified, ``absorbed_rate`` is the rate K absorbs B at: on a ramp at 2 mm/s
    (measured with 1 mm/s of noise), 2 mm/s; None where B is identified."""
    d, dd, f, _ = ramp(seed=0)
    est = make(name)
    est.run(d, dd, f)
    assert est.absorbed_rate == pytest.approx(0.002, rel=0.05)  # 3 sd of 1,000 samples of rate noise
    est = make(name)
    est.run(*record("damped-gel", seed=0)[:3])
    assert est.identified["B"] and est.absorbed_rate is None


@pytest.mark.parametrize("name", ["haddadi", "lm", "ekf"])
def test_b_not_identified_says_why_the_rate_or_the_noise(name):
    """On the silicone's sinusoid the rate swings about zero and B (0.2 % of the force) is lost
    in the noise; on a constant-speed ramp the rate does not vary: the reason says which."""
    d, dd, f, _ = record("silicone", seed=0)
    est = make(name)
    est.run(d, dd, f)
    assert not est.identified["B"]
    assert "too small beside the noise, although the rate varies" in est.identification["B"]
    est = make(name)
    est.run(*ramp(seed=0)[:3])
    assert "the rate barely varies" in est.identification["B"]


@pytest.mark.parametrize("name", HC_METHODS)
@pytest.mark.parametrize("press", [True, False], ids=["press-and-swing", "swing-about-a-depth"])
def test_a_rate_that_swings_past_zero_is_not_called_constant(name, press):
    """A press at 1 mm/s with a 1 Hz swing of twice that (the rate from -1 to 3 mm/s), or a 1 Hz
    swing of 3 mm about 5 mm, and a damping force far below the noise: B is lost in the noise, not
    in a constant rate. The filters' information also holds their estimate's lag, whose error
    correlates K and B (and their estimate of B is far off: 2200 for 1); the reason is judged on
    the data's own."""
    rng = np.random.default_rng(0)
    if press:
        t = np.arange(8000) * 1e-3
        w = 2 * np.pi
        d = 2e-4 + 1e-3 * t + 2e-3 / w * np.sin(w * t)
        dd = 1e-3 + 2e-3 * np.cos(w * t)
        f = d**1.5 * (2e5 + 1.0 * dd) + rng.normal(0.0, 0.02, t.size)
    else:
        t = np.arange(10000) * 1e-3
        d = 0.005 + 0.003 * np.sin(2 * np.pi * t)
        dd = 0.003 * 2 * np.pi * np.cos(2 * np.pi * t)
        f = d**1.4 * (2e4 + 1.0 * dd) + rng.normal(0.0, 0.02, t.size)
    est = make(name)
    est.run(d, dd, f)
    assert est.identified == {"K": True, "B": False, "n": True}, est.identification
    assert "too small beside the noise, although the rate varies" in est.identification["B"]


def test_the_rls_force_interval_is_least_squares():
    """Chebyshev RLS without forgetting, from a vague prior: its estimate's force variance is the
    least squares' ``phi^T (A^T A)^-1 phi`` times the residual variance it estimated (no model
    error is significant here); the interval it gives is the union of that one and the next
    terms' (both with the noise for a prediction interval)."""
    from huntcrossley.estimators.model_error import next_terms_interval

    d, dd, f, _ = record("silicone", 0)
    est = make("chebyshev_rls", forgetting=1.0, L_delta=0.02, p0=1e12)
    est.run(d, dd, f)
    A = est.basis.regressor(d, dd)
    theta = np.linalg.lstsq(A, f, rcond=None)[0]
    np.testing.assert_allclose(est.theta, theta, rtol=1e-5, atol=1e-6 * np.abs(theta).max())
    sigma2 = float(est._state.views.resid_var[0])
    inv = np.linalg.inv(A.T @ A)
    assert est.model_error == 0.0
    for x, v in [(0.004, 0.01), (0.006, -0.02), (0.003, 0.0)]:
        phi = est.basis.regressor(np.array([x]), np.array([v]))[0]
        var, noise = est._force_variance(x, v)
        assert var == pytest.approx(sigma2 * phi @ inv @ phi, rel=2e-4)
        assert noise == sigma2
        centre, z = est.predict_force(x, v), quantile(0.95)
        for prediction, spread in ((False, var), (True, var + noise)):
            nt = next_terms_interval(est._state.views, phi, est._next_terms(x, v), z, prediction)
            own = (centre - z * math.sqrt(spread), centre + z * math.sqrt(spread))
            assert est.force_interval(x, v, prediction=prediction) == pytest.approx(
                (min(own[0], nt[0]), max(own[1], nt[1])), rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_haddadis_covariance_is_the_least_squares_sandwich(seed):
    """Without forgetting, Haddadi's tracked error covariance is White's heteroscedasticity-
    consistent sandwich of the batch least squares of ``ln F`` on ``[1, dd, ln d]``,
    ``(A^T A)^-1 A^T diag(r^2) A (A^T A)^-1`` (the log of a force with constant noise has a
    variance that varies as ``1 / F^2``: the plain ``sigma^2 (A^T A)^-1`` is a quarter too
    narrow for n here and 30 % too wide for B/K)."""
    K, B, n, centre, amplitude, hz = MATERIALS["silicone"]
    t = np.arange(10000) * 1e-3
    w = 2 * np.pi * hz
    d = centre + amplitude * np.sin(w * t)
    dd = amplitude * w * np.cos(w * t)
    f0 = d**n * (K + B * dd)
    f = f0 + 0.01 * f0.max() * np.random.default_rng(seed).standard_normal(t.size)
    est = make("haddadi", forgetting=1.0)
    est.run(d, dd, f)
    assert est.counts["used"] == t.size
    A = np.stack([np.ones_like(d), dd, np.log(d)], axis=1)
    y = np.log(f)
    r = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
    inv = np.linalg.inv(A.T @ A)
    sandwich = inv @ (A.T * r**2) @ A @ inv
    np.testing.assert_allclose(np.sqrt(np.diag(est._theta_covariance())),
                               np.sqrt(np.diag(sandwich)), rtol=0.01)


@pytest.mark.parametrize("material", [(100.0, 150.0, 1.4, 0.02, 0.01, 2.0),
                                      (100.0, 100.0, 1.4, 0.02, 0.01, 2.0),
                                      (2e4, 3e3, 1.3, 0.005, 0.003, 1.5)])
def test_haddadis_tracked_bias_is_its_error_on_noise_free_data(material):
    """Noise-free, Haddadi's error is all its linearisation's, ``ln(1 + z) ~ z``: the bias its
    intervals carry is that error, against the truth, within 5 % (damping shares up to 19 %)."""
    from huntcrossley.estimators.haddadi_error import linearisation_bias

    K, B, n, centre, amplitude, hz = material
    t = np.arange(10000) * 1e-3
    w = 2 * np.pi * hz
    d = centre + amplitude * np.sin(w * t)
    dd = amplitude * w * np.cos(w * t)
    est = make("haddadi")
    est.run(d, dd, d**n * (K + B * dd))
    v = est._state.views
    error = est.theta - np.array([math.log(K), B / K, n])
    bias = linearisation_bias(v.err_bias, v.err_moments, est.theta[1])
    np.testing.assert_allclose(bias, error, rtol=0.05)
    # and the intervals hold the truth: the bias is on each variance, and on each force's
    got = est.interval()
    for name, truth in zip("KBn", (K, B, n), strict=True):
        assert got[name][0] <= truth <= got[name][1], (name, got[name], truth)
    for x, v in [(centre, 0.0), (centre + 0.5 * amplitude, 0.5 * amplitude * w),
                 (centre - 0.5 * amplitude, -0.5 * amplitude * w)]:
        lo, hi = est.force_interval(x, v)
        assert lo <= x**n * (K + B * v) <= hi, (x, v, lo, hi)


@pytest.mark.parametrize("material", ["gel", "silicone", "rubber"])
def test_the_window_force_interval_is_the_delta_method(material):
    """LM's force interval: the law's gradient through ``sigma^2 (J^T J)^-1`` over its window, on
    materials whose information spans many decades in K, B, n units too (the silicone's and the
    rubber's smallest eigenvalue is below 1e-13 of the largest: a pseudo-inverse cut in those units
    dropped a direction and gave half-widths two to four times too narrow)."""
    d, dd, f, _ = record(material, 1)
    est = make("lm")
    est.run(d, dd, f)
    count = int(est._state.views.ring[1])
    ln_d, rate, h = est.window[0, :count], est.window[1, :count], est.window[2, :count]
    K, B, n = est.theta
    dn = np.exp(n * ln_d)
    F = dn * (K + B * rate)
    J = np.stack([dn, dn * rate, F * ln_d], axis=1)
    cov = np.sum((h - F) ** 2) / (count - 3) * np.linalg.inv(J.T @ J)
    *_, centre, amplitude, hz = MATERIALS[material]
    x, v = centre + 0.1 * amplitude, amplitude * 2.0 * math.pi * hz  # within the record, at its top rate
    g = np.array([x**n, x**n * v, x**n * (K + B * v) * math.log(x)])
    lo, hi = est.force_interval(x, v)
    assert (hi - lo) / 2 == pytest.approx(quantile(0.95) * math.sqrt(g @ cov @ g), rel=1e-6)


@pytest.mark.parametrize("name", ["chebyshev_rls", "chebyshev_kf", "quadpoly"])
def test_the_regressions_have_force_intervals_and_no_hc_intervals(name):
    d, dd, f, _ = record("silicone", 2)
    est = make(name)
    est.run(d, dd, f)
    assert est.interval() == {"K": None, "B": None, "n": None}
    assert est.identified == {"K": False, "B": False, "n": False}
    reasons = set(est.identification.values())
    assert reasons == ({NO_HC} if name != "quadpoly" else reasons) and all(reasons)
    lo, hi = est.force_interval(0.005, 0.01)
    assert lo < est.predict_force(0.005, 0.01) < hi
    assert est.force_interval(-0.001, 0.0) == (0.0, 0.0)


def _misfit_by_numpy(est, d, dd, f):
    """The model error's two mean squares and N_eff recomputed here: the residuals of the final
    estimate over every sample (all used), forgotten with memory ``MISFIT_MEMORY``."""
    from huntcrossley.estimators.model_error import MISFIT_MEMORY

    A, y = est._design(d, dd, f)
    e = y - A @ est.theta
    w = (1.0 - 1.0 / MISFIT_MEMORY) ** np.arange(e.size)[::-1]
    mean_e2 = np.sum(w * e**2) / w.sum()
    mean_de2 = np.sum(w[1:] * np.diff(e) ** 2) / w[1:].sum()
    return mean_e2, mean_de2, w.sum() ** 2 / np.sum(w**2)


@pytest.mark.parametrize("material", ["gel", "silicone", "rubber"])
def test_the_model_error_is_the_residuals_part_beyond_the_noise(material):
    """Quad Poly's regressor only approximates ``d^n``: its model error is the residuals' mean
    square less half that of their differences (recomputed here), and that is, within a fifth,
    the mean square of the estimate's error against the noise-free law."""
    d, dd, f, (K, B, n) = record(material, 4)
    est = make("quadpoly")
    est.run(d, dd, f)
    assert est.counts["used"] == d.size
    mean_e2, mean_de2, _ = _misfit_by_numpy(est, d, dd, f)
    assert est.model_error ** 2 == pytest.approx(mean_e2 - mean_de2 / 2, rel=1e-6)
    A, _ = est._design(d, dd, f)
    w = (1.0 - 1.0 / 1000) ** np.arange(d.size)[::-1]
    law = d**n * (K + B * dd)  # the law at the depths and rates the regression was given
    assert est.model_error ** 2 == pytest.approx(np.sum(w * (law - A @ est.theta) ** 2) / w.sum(),
                                                 rel=0.2)


def test_the_model_error_is_zero_where_the_regressor_holds_the_law():
    """``F = d^2 (K + B dd)`` is in Quad Poly's span: over 20 noise seeds its model error is
    significant in at most one (three standard deviations: about one in 700 by chance), and its
    estimate's force variance is then the regression's alone."""
    K, B, n = 2e4, 800.0, 2.0
    t = np.arange(5000) * 1e-3
    w = 2 * np.pi * 1.5
    d0 = 0.005 + 0.003 * np.sin(w * t)
    dd0 = 0.003 * w * np.cos(w * t)
    f0 = d0**n * (K + B * dd0)
    nonzero = 0
    for seed in range(20):
        f = f0 + 0.01 * f0.max() * np.random.default_rng(seed).standard_normal(t.size)
        est = make("quadpoly")
        est.run(d0, dd0, f)
        nonzero += est.model_error > 0.0
        if est.model_error == 0.0:
            mean_e2, mean_de2, n_eff = _misfit_by_numpy(est, d0, dd0, f)
            assert mean_e2 - mean_de2 / 2 <= 3.0 * (mean_de2 / 2) / math.sqrt(n_eff) * (1 + 1e-9)
            cov = est._theta_covariance()
            phi = est._design(np.array([0.006]), np.array([0.01]), np.array([1.0]))[0][0]
            assert est._force_variance(0.006, 0.01)[0] == pytest.approx(phi @ cov @ phi, rel=1e-12)
    assert nonzero <= 1


@pytest.mark.parametrize("name", ["quadpoly", "chebyshev_rls", "chebyshev_kf"])
@pytest.mark.parametrize("material", ["damped-gel", "silicone", "rubber"])
def test_the_regressions_force_intervals_cover_the_law(name, material):
    """The mean force's 95 % interval covers the law's force over a cycle, the ends of the depths
    visited included, in at least 90 % of 80 points (10 seeds, 8 phases), with half-widths that
    stay useful. Quad Poly's quadratic misses ``d^n`` by about 1 % of the force, three Chebyshev
    terms by less, most at the ends. Measured by switching each part off: Quad Poly's covered 64
    to 72 of 80 without the model error's variance, 1 to 3 without it and the next terms'
    interval; Chebyshev's 29 to 44 of 80 without the next terms' interval."""
    K, B, n, centre, amplitude, hz = MATERIALS[material]
    covered, halves = 0, []
    for seed in range(SEEDS):
        d, dd, f, _ = record(material, seed)
        est = make(name)
        est.run(d, dd, f)
        sigma = 0.01 * np.abs(d**n * (K + B * dd)).max()  # about the force noise's sd
        for phase in np.linspace(-0.5 * np.pi, 1.5 * np.pi, 9)[:-1]:
            x = centre + amplitude * math.sin(phase)
            v = amplitude * 2 * math.pi * hz * math.cos(phase)
            lo, hi = est.force_interval(x, v)
            assert lo <= est.predict_force(x, v) <= hi
            covered += lo <= x**n * (K + B * v) <= hi
            halves.append((hi - lo) / 2 / sigma)
    assert covered >= 0.9 * 8 * SEEDS
    # and not by being useless: after 5000 samples, well under the noise for Chebyshev, within
    # twice it for Quad Poly, whose model error is about the noise
    assert np.median(halves) <= (2.0 if name == "quadpoly" else 0.3)


@pytest.mark.parametrize("name, settings", [("quadpoly", {}), ("chebyshev_kf", {}),
                                            ("chebyshev_kf", {"terms": 1}), ("chebyshev_rls", {"terms": 2}),
                                            ("chebyshev_rls", {"terms": 5}),
                                            ("chebyshev_kf", {"L_delta": 0.012})])
def test_the_next_terms_interval_is_weighted_least_squares(name, settings):
    """The interval of the regression with the next two terms, recomputed here: numpy's weighted
    least squares of the force on ``[phi, psi]`` over the record (every sample used), the
    weights those of the misfit sums' memory, the variance ``s^2 x^T (A^T W A)^-1 x`` times
    ``sum w^2 / sum w`` with ``s^2`` on ``N_eff - p - 2`` degrees of freedom."""
    from huntcrossley.estimators.model_error import MISFIT_MEMORY, next_terms_interval

    d, dd, f, _ = record("silicone", 6)
    est = make(name, **settings)
    est.run(d, dd, f)
    assert est.counts["used"] == d.size
    A, y = est._design(d, dd, f)
    Z = np.hstack([A, np.stack([est._next_terms(a, b) for a, b in zip(d, dd, strict=True)])])
    if name != "quadpoly":  # the next terms are T_m and dd T_m of the basis, by numpy
        t = np.polynomial.chebyshev.chebval(est.basis.n_delta * d - 1, [0] * est.basis.terms + [1])
        np.testing.assert_allclose(Z[:, -2:], np.stack([t, t * dd], axis=1), rtol=1e-12, atol=1e-12)
    w = (1.0 - 1.0 / MISFIT_MEMORY) ** np.arange(d.size)[::-1]
    sw = np.sqrt(w)
    theta, *_ = np.linalg.lstsq(Z * sw[:, None], y * sw, rcond=None)
    n_eff = w.sum() ** 2 / np.sum(w**2)
    s2 = np.sum(w * (y - Z @ theta) ** 2) / w.sum() * n_eff / (n_eff - Z.shape[1])
    inverse = np.linalg.inv((Z.T * w) @ Z)
    for x, v in [(0.002, 0.02), (0.005, -0.01), (0.008, 0.0)]:
        zq = np.concatenate([est._design_row(x, v), est._next_terms(x, v)])
        sd = math.sqrt(s2 * zq @ inverse @ zq * np.sum(w**2) / w.sum())
        lo, hi = next_terms_interval(est._state.views, est._design_row(x, v), est._next_terms(x, v),
                                     quantile(0.95))
        assert (lo + hi) / 2 == pytest.approx(zq @ theta, rel=1e-7)
        assert (hi - lo) / 2 == pytest.approx(quantile(0.95) * sd, rel=1e-5)
        plo, phi_ = next_terms_interval(est._state.views, est._design_row(x, v), est._next_terms(x, v),
                                        quantile(0.95), prediction=True)
        assert (phi_ - plo) / 2 == pytest.approx(quantile(0.95) * math.sqrt(sd**2 + s2), rel=1e-5)
        own = est.predict_force(x, v) + np.array([-1, 1]) * quantile(0.95) * math.sqrt(
            est._force_variance(x, v)[0])
        assert est.force_interval(x, v) == pytest.approx((min(own[0], lo), max(own[1], hi)), rel=1e-12)


@pytest.mark.parametrize("name", ["quadpoly", "chebyshev_kf"])
def test_a_material_change_starts_the_model_error_afresh(name):
    """The gate takes a tenfold stiffening for a changed material: the sums start again there, so
    they count the samples used since (forgotten) and no older one."""
    from huntcrossley.estimators.model_error import MISFIT_MEMORY, W_SUM

    d, dd, f, _ = record("silicone", 7)
    est = make(name)
    est.run(d[:3000], dd[:3000], f[:3000])
    before = est.counts["used"]
    est.run(d[3000:], dd[3000:], 10.0 * f[3000:])
    assert est._state.views.changes[0] >= 1, est.counts  # the gate saw the change
    lam = 1.0 - 1.0 / MISFIT_MEMORY
    used = est.counts["used"] - before  # the stiffer material's samples used, from the change on
    # (kept, the sums would hold (1 - lam^(before + used)) / (1 - lam), a seventh more)
    assert est._state.views.mis_s[W_SUM] == pytest.approx((1 - lam**used) / (1 - lam), rel=1e-9)


def test_on_a_ramp_the_next_terms_widen_only_the_depths_remembered():
    """A constant-speed ramp: the sums remember the last second's depths; the next terms' fit
    widens the interval there and nowhere else (at the ramp's first depths that fit would
    extrapolate 20 times the force), and no interval is wider than a tenth of its force."""
    d, dd, f, _ = ramp(0)
    est = make("chebyshev_rls")
    est.run(d, dd, f)
    last = d[-1000:]
    for x in (0.003, 0.008, 0.012, 0.016, float(np.median(last)), float(last.min()) + 1e-4):
        lo, hi = est.force_interval(x, 0.002)
        own = est.predict_force(x, 0.002) + np.array([-1, 1]) * quantile(0.95) * math.sqrt(
            est._force_variance(x, 0.002)[0])
        inside = x >= np.percentile(last, 1)
        if not inside:
            assert (lo, hi) == pytest.approx(tuple(own), rel=1e-12)
        assert hi - lo < 0.2 * est.predict_force(x, 0.002)


def test_a_wider_chebyshev_basis_starts_the_model_error_afresh():
    """The misfit sums are of the regressor in its basis: a deeper sample that widens the basis
    starts them again, so they count the samples since (forgotten) and no older one."""
    from huntcrossley.estimators.model_error import MISFIT_MEMORY, W_SUM

    d, dd, f, _ = record("silicone", 5)
    est = make("chebyshev_kf")
    est.run(d[:2000], dd[:2000], f[:2000])
    before, n_delta = est.counts["used"], est.basis.n_delta
    deeper = np.full(300, 1.5 * d.max())
    est.run(deeper, np.zeros(300), deeper**1.3 * 2e4)  # the law there, at rest
    assert est.basis.n_delta < n_delta
    used = est.counts["used"] - before
    assert used >= 250
    lam = 1.0 - 1.0 / MISFIT_MEMORY
    # the samples used since the first deeper one, learned in the old basis, widened it
    since = (1 - lam ** (used - 1)) / (1 - lam)
    assert est._state.views.mis_s[W_SUM] == pytest.approx(since, rel=1e-12)
    assert make("haddadi").model_error is None


def test_the_threshold_and_level_are_settable(monkeypatch):
    d, dd, f, truth = record("gel", 3)
    est = make("lm")
    est.run(d, dd, f)
    assert all(est.identified.values())
    wide, narrow = est.interval(0.99), est.interval(0.5)
    for k in "KBn":
        assert wide[k][0] < narrow[k][0] < narrow[k][1] < wide[k][1]
    monkeypatch.setattr(uncertainty, "IDENTIFIED_WIDTH", 1e-9)
    assert not any(est.identified.values()) and est.interval()["K"] is None
    assert est.health == "unexcited"
    monkeypatch.setattr(uncertainty, "IDENTIFIED_WIDTH", 0.5)
    monkeypatch.setattr(uncertainty, "CONVERGED_WIDTH", 1e-9)
    assert est.health == "converging" and "converged needs under" in est.health_reason
    with pytest.raises(Exception, match="level"):
        est.interval(1.5)


def test_no_estimate_yet_has_no_interval():
    est = make("ekf")
    assert est.interval() == {"K": None, "B": None, "n": None}
    assert est.identification["K"] == "no estimate yet"
    assert est.force_interval(0.01, 0.0) is None


def test_the_data_step_is_weighted_least_squares():
    """``data_step``: the weighted least squares' solution less the estimate, and its sandwich
    covariance ``sigma^2 (J^T W J)^-1 J^T W^2 J (J^T W J)^-1``, against numpy's least squares."""
    rng = np.random.default_rng(4)
    J = rng.standard_normal((300, 3)) * [1.0, 1e3, 1e-2]
    z = J @ [2.0, -3e-3, 40.0] + 0.1 * rng.standard_normal(300)
    w = 0.99 ** np.arange(300)[::-1]
    theta = np.array([1.5, 1e-3, 10.0])
    step, cov = uncertainty.data_step(J.T @ (w[:, None] * J), J.T @ (w[:, None] ** 2 * J),
                                      J.T @ (w * (z - J @ theta)), 0.01)
    solution = np.linalg.lstsq(np.sqrt(w)[:, None] * J, np.sqrt(w) * z, rcond=None)[0]
    np.testing.assert_allclose(theta + step, solution, rtol=1e-9)
    inv = np.linalg.inv(J.T @ (w[:, None] * J))
    np.testing.assert_allclose(cov, 0.01 * inv @ (J.T @ (w[:, None] ** 2 * J)) @ inv, rtol=1e-9)
    # a direction the data do not excite (the third column a copy of the first) gets no step
    # and no variance
    J[:, 2] = J[:, 0]
    step, cov = uncertainty.data_step(J.T @ J, J.T @ J, J.T @ (z - J @ theta), 0.01)
    null = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0)
    assert abs(step @ null) < 1e-9 * np.abs(step).max()
    assert abs(null @ cov @ null) < 1e-9 * np.abs(cov).max()
    # with keep, the step in those coordinates with the others held: least squares on their columns
    J = rng.standard_normal((300, 3))
    step, _ = uncertainty.data_step(J.T @ J, J.T @ J, J.T @ (z - J @ theta), 0.01, keep=(0, 2))
    held = np.linalg.lstsq(J[:, [0, 2]], z - J @ theta, rcond=None)[0]
    np.testing.assert_allclose(step, [held[0], 0.0, held[1]], rtol=1e-9, atol=1e-12)


def test_information_and_marginals_against_numpy_inverses():
    """``information_of`` is the inverse of a regular covariance and, of a singular one, the
    pseudo-inverse in unit-diagonal scaling; ``marginal`` gives the diagonal of the inverse
    information and the variance inflation (that diagonal in unit-diagonal scaling), inf for what
    a degenerate information does not reach; all against numpy's (LAPACK's) inverses."""
    rng = np.random.default_rng(6)
    for _ in range(200):
        J = rng.standard_normal((3, 12)) * 10.0 ** rng.uniform(-4, 4, size=(3, 1))
        info = J @ J.T
        cov = np.linalg.inv(info)
        np.testing.assert_allclose(uncertainty.information_of(cov), info, rtol=1e-7,
                                   atol=1e-9 * np.abs(info).max())
        var, vif = uncertainty.marginal(info)
        np.testing.assert_allclose(var, np.diag(cov), rtol=1e-9)
        scale = np.sqrt(np.diag(info))
        np.testing.assert_allclose(vif, np.diag(np.linalg.inv(info / np.outer(scale, scale))), rtol=1e-9)
        var, vif = uncertainty.marginal(info, keep=(0, 2))  # the parameters K and n given B
        np.testing.assert_allclose(var, np.diag(np.linalg.inv(info[np.ix_([0, 2], [0, 2])])), rtol=1e-9)
    # a singular covariance (no variance along (1, -1, 0) in unit-diagonal scaling): the
    # pseudo-inverse there, no information along that direction
    cov = np.array([[4.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 9.0]])
    scale = np.sqrt(np.diag(cov))
    expected = np.linalg.pinv(cov / np.outer(scale, scale)) / np.outer(scale, scale)
    np.testing.assert_allclose(uncertainty.information_of(cov), expected, atol=1e-14)
    assert uncertainty.information_of(np.diag([1.0, np.nan, 1.0])) is None
    # K and B confounded (equal columns): their marginals are infinite, n's is its own
    var, vif = uncertainty.marginal(np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 4.0]]))
    assert np.isinf(var[:2]).all() and np.isinf(vif[:2]).all()
    assert var[2] == pytest.approx(0.25, rel=1e-14) and vif[2] == pytest.approx(1.0, rel=1e-14)
    # a parameter without information: infinite, the others as if it were absent
    var, vif = uncertainty.marginal(np.array([[2.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 3.0]]))
    np.testing.assert_allclose(var[[0, 2]], np.diag(np.linalg.inv([[2.0, 1.0], [1.0, 3.0]])), rtol=1e-14)
    assert math.isinf(var[1]) and math.isinf(vif[1])


def _near_singular(eps):
    """A unit-diagonal 3 x 3 whose eigenvalues are 2 - eps, 1 and eps, the last along
    (1, -1, 0) / sqrt(2)."""
    c = 1.0 - eps
    return np.array([[1.0, c, 0.0], [c, 1.0, 0.0], [0.0, 0.0, 1.0]])


def test_the_cuts_on_small_eigenvalues_fall_where_documented():
    """Either side of each cut by a factor of ten: ``data_step`` steps along a direction whose
    unit-diagonal eigenvalue is above ``1e-12`` times the largest and not below it;
    ``information_of`` gives information along a variance above ``1e-14`` times the largest and
    none below; ``marginal`` leaves K and B finite where the eigenvalue is above ``1e-12`` and
    infinite below, and a parameter infinite where it loads a null direction by more than
    ``1e-6``."""
    null = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
    scale = np.array([1e3, 2.0, 1e-2])  # unit-diagonal scaling undoes these
    outer = np.outer(scale, scale)
    for eps, kept in ((1e-11, True), (1e-13, False)):  # relative to the largest, 2 - eps
        M = _near_singular(eps) * outer
        step, _ = uncertainty.data_step(M, M, null * scale, 1.0)
        along = (step * scale) @ null  # the step in unit-diagonal coordinates, along the null
        assert (abs(along - 1.0 / eps) < 1e-3 / eps) if kept else abs(along) < 1e-6
    for eps, kept in ((2e-13, True), (2e-15, False)):
        info = uncertainty.information_of(_near_singular(eps) * outer) * outer
        assert (abs(null @ info @ null - 1.0 / eps) < 0.1 / eps) if kept else abs(null @ info @ null) < 10.0
    for eps, finite in ((1e-11, True), (1e-13, False)):
        var, _ = uncertainty.marginal(_near_singular(eps) / outer)
        assert np.isfinite(var[:2]).all() == finite and math.isfinite(var[2])
    for delta, finite in ((1e-2, False), (1e-4, True)):  # the third parameter's load: 5e-5, 5e-9
        v = np.array([1.0, -1.0, delta]) / math.sqrt(2.0 + delta**2)
        C = np.eye(3) - np.outer(v, v)
        d = np.sqrt(np.diag(C))
        u = np.linalg.eigh(C / np.outer(d, d))[1][:, 0]  # the null direction after scaling
        assert (u[2] ** 2 < 1e-6) == finite
        var, vif = uncertainty.marginal(C)
        assert math.isfinite(var[2]) == finite and math.isinf(var[0]) and math.isinf(var[1])


@pytest.mark.parametrize("p", [1, 2, 4, 5])
def test_the_uncertainty_arithmetic_for_any_number_of_parameters(p):
    """``data_step``, ``information_of`` and ``marginal`` for ``p`` parameters against numpy's
    solves and inverses, and a ``keep`` given out of order (the results in index order)."""
    rng = np.random.default_rng(p)
    J = rng.standard_normal((p, 30)) * 10.0 ** rng.uniform(-3, 3, size=(p, 1))
    M, M2, score = J @ J.T, 0.5 * J @ J.T, rng.standard_normal(p)
    step, cov = uncertainty.data_step(M, M2, score, 0.2)
    np.testing.assert_allclose(step, np.linalg.solve(M, score), rtol=1e-9)
    inv = np.linalg.inv(M)
    np.testing.assert_allclose(cov, 0.2 * inv @ M2 @ inv, rtol=1e-8, atol=1e-12 * np.abs(cov).max())
    np.testing.assert_allclose(uncertainty.information_of(inv), M, rtol=1e-7, atol=1e-9 * np.abs(M).max())
    var, _ = uncertainty.marginal(M)
    np.testing.assert_allclose(var, np.diag(inv), rtol=1e-9)
    if p > 2:
        keep = (p - 1, 0)
        var, _ = uncertainty.marginal(M, keep=keep)
        np.testing.assert_allclose(var, np.diag(np.linalg.inv(M[np.ix_([0, p - 1], [0, p - 1])])), rtol=1e-9)


def test_the_uncertainty_arithmetic_refuses_mismatched_shapes_and_non_finite_information():
    from huntcrossley._validate import InputError

    with pytest.raises(InputError, match="M2 must be a 3 x 3 matrix"):
        uncertainty.data_step(np.eye(3), np.eye(2), np.ones(3), 1.0)
    with pytest.raises(InputError, match="score must have 3 entries"):
        uncertainty.data_step(np.eye(3), np.eye(3), np.ones(2), 1.0)
    with pytest.raises(InputError, match="info must be a square matrix"):
        uncertainty.marginal(np.ones((2, 3)))
    info = np.eye(3)
    info[0, 1] = info[1, 0] = np.nan
    var, vif = uncertainty.marginal(info)
    assert np.isinf(var).all() and np.isinf(vif).all()
    huge = np.diag([1e308, 1e308, 1.0])
    huge[0, 1] = huge[1, 0] = 0.9e308  # the symmetric part without overflow
    step, _ = uncertainty.data_step(huge, huge, np.array([1e308, 0.0, 1.0]), 1.0)
    np.testing.assert_allclose(step, np.linalg.solve(huge / 1e308, [1.0, 0.0, 1e-308]), rtol=1e-9)


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_the_filters_gather_the_data_they_used(name):
    """The EKF's and UKF's interval data (``fit_M``, ``fit_M2``, ``fit_u``): the forgetting sums of
    ``J J^T`` and ``J z`` over the samples they learned from, at each sample's prior estimate, and
    over the samples the start was fitted to, at the start, recomputed from the record and the
    run's history."""
    from huntcrossley.estimators.kalman_data import FIT_MEMORY

    d, dd, f, _ = record("damped-gel", 5)
    est = make(name)
    h = est.run(d, dd, f)
    v = est._state.views
    ln_c = v.ln_c[0]
    learned = np.flatnonzero((h.status == 0) & np.isfinite(h.predicted))
    held = np.arange(learned[0])  # the start was fitted to these: linearised at the start
    used = np.concatenate([held, learned])
    prior = np.concatenate([np.full(held.size, held[-1]), learned - 1])
    K, B, n = h.K[prior], h.B[prior], h.n[prior]  # each sample's prior estimate
    shift = np.exp(n * ln_c)
    x = np.log(d[used]) - ln_c
    dn = np.exp(n * x)
    F = dn * (K * shift + B * shift * dd[used])
    J = np.stack([dn, dn * dd[used], F * x], axis=1)
    # the working response f - F + J theta: the law is linear in K c^n and B c^n
    z = f[used] - F + J[:, 0] * K * shift + J[:, 1] * B * shift + J[:, 2] * n
    lam = 1.0 - 1.0 / FIT_MEMORY
    w = lam ** np.arange(len(used))[::-1]
    np.testing.assert_allclose(v.fit_M, J.T @ (w[:, None] * J), rtol=1e-8)
    np.testing.assert_allclose(v.fit_M2, J.T @ (w[:, None] ** 2 * J), rtol=1e-8)
    np.testing.assert_allclose(v.fit_u, J.T @ (w * z), rtol=1e-8)


@pytest.mark.parametrize("name", ["ekf", "ukf"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_filters_intervals_on_a_short_slow_ramp_are_as_wide_as_least_squares(name, seed):
    """An instrument's indentation test: 300 samples at 10 Hz, 0.167 mm/s (the start holds 250 of
    them). K + B v and n are identified, their intervals cover the truth and are at most 3 times
    as wide as scipy's least-squares fit of F = K d^n to the same data (they were 10 to 15 times
    when the held samples' information was left out)."""
    from scipy.optimize import curve_fit

    rng = np.random.default_rng(seed)
    v, K, B, n = 1.0 / 6000.0, 6000.0, 2000.0, 1.1
    d = 2e-5 + v * np.arange(300) * 0.1
    f = d**n * (K + B * v)
    f = f + 0.005 * f.max() * rng.standard_normal(d.size)
    d = d + 1e-6 * rng.standard_normal(d.size)
    dd = v + 2e-6 * rng.standard_normal(d.size)
    _, cov = curve_fit(lambda x, k, e: k * x**e, d, f, p0=(K, n))
    half = quantile(0.95) * np.sqrt(np.diag(cov))
    est = make(name, dt=0.1)
    est.run(d, dd, f)
    interval = est.interval()
    assert est.identified == {"K": True, "B": False, "n": True}
    for i, (key, truth) in enumerate((("K", K + B * v), ("n", n))):
        lo, hi = interval[key]
        assert lo <= truth <= hi
        assert 0.5 * (hi - lo) < 3.0 * half[i]


def test_k_and_n_are_judged_by_the_information_given_b_where_b_is_not_identified():
    """identify's ``given_b``: where B is not identified, K's and n's variances are those of the
    information given B (diagonal here, so no rate: 1 / I_KK and 1 / I_nn); B's comes from
    ``info``, and where B is identified ``given_b`` is not used."""
    values = [100.0, 1.0, 1.5]
    info = np.diag([1.0, 1e-2, 1e4])  # B's 95 % interval +-1960 %: not identified
    given_b = np.diag([0.25, 1.0, 2500.0])
    _, var, identified, _ = uncertainty.identify(values, info, given_b)
    assert identified == {"K": True, "B": False, "n": True}
    np.testing.assert_allclose(var[[0, 2]], [4.0, 4e-4], rtol=1e-9)
    _, var, _, _ = uncertainty.identify(values, info)
    np.testing.assert_allclose(var[[0, 2]], [1.0, 1e-4], rtol=1e-9)
    info[1, 1] = 1e4  # B's 95 % interval +-1.96 %: identified, given_b ignored
    _, var, identified, _ = uncertainty.identify(values, info, given_b)
    assert all(identified.values())
    np.testing.assert_allclose(var, [1.0, 1e-4, 1e-4], rtol=1e-9)


@pytest.mark.parametrize("factor", [0.1, 10.0])
def test_haddadi_after_a_tenfold_material_change_is_right_or_says_so(factor):
    """A material ten times softer or stiffer halfway through 20 s, force noise 1 % of the peak:
    Haddadi's noise gate (forces within 5 noise deviations of zero) must not leave it claiming an
    estimate it does not have: its K within 25 % of the new material's or its health not
    "converged"/"partial"."""
    rng = np.random.default_rng(1)
    t = np.arange(20000) * 1e-3
    d = 0.005 + 0.003 * np.sin(2 * np.pi * t) + 0.001 * np.sin(2 * np.pi * 3.1 * t)
    dd = np.gradient(d, 1e-3)
    K, B = np.where(t < 10, 2e4, 2e4 * factor), np.where(t < 10, 800.0, 800.0 * factor)
    f = d**1.3 * (K + B * dd)
    f = f + 0.01 * np.abs(f).max() * rng.standard_normal(t.size)
    est = make("haddadi")
    est.run(d, dd + 1e-3 * rng.standard_normal(t.size), f)
    assert abs(est.K / (2e4 * factor) - 1) < 0.25 or est.health not in ("converged", "partial")


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_after_a_change_the_filter_did_not_see_its_K_interval_still_covers(name):
    """K up 10 % halfway through 20 s of the silicone's sinusoid: too small a step for the
    filters to start again, and their B runs off (12,000 for 800) to follow it. The data rule
    that B out, so K is not judged given it (the fit given that B put K's interval at +-0.6 %
    about the filter's 22,240, covering the new 22,000 in none of 10 seeds), and K + B v is
    taken at the rate the data weigh (the lag's share of the information had put it at
    -0.085 m/s, beyond the record's peak rate, and the interval beside the estimate)."""
    covered = 0
    t = np.arange(20000) * 1e-3
    w = 3 * np.pi
    d, dd = 0.005 + 0.003 * np.sin(w * t), 0.003 * w * np.cos(w * t)
    for seed in range(10):
        rng = np.random.default_rng(seed)
        f = d**1.3 * (np.where(t < 10.0, 2e4, 2.2e4) + 800.0 * dd)
        f = f + 0.01 * np.abs(f[:10000]).max() * rng.standard_normal(t.size)
        est = make(name)
        est.run(d + 1e-5 * rng.standard_normal(t.size), dd + 1e-3 * rng.standard_normal(t.size), f)
        lo, hi = est.interval()["K"]
        assert lo <= est.K <= hi
        covered += lo <= 2.2e4 <= hi
    assert covered >= 9


def test_health_and_intervals_are_worked_out_once_per_state(monkeypatch):
    d, dd, f, _ = record("silicone", 4)
    est = make("ekf")
    est.run(d, dd, f)
    calls = []
    inner = type(est)._hc_information
    monkeypatch.setattr(type(est), "_hc_information", lambda self: calls.append(1) or inner(self))
    first = est.interval()
    reads = (est.health, est.health_reason, est.identified, est.identification, est.interval())
    assert len(calls) == 1 and reads[-1] == first
    est.theta = np.asarray(est.theta)  # the same values: the state is as it was
    assert est.interval() == first and len(calls) == 1
    theta = np.asarray(est.theta).copy()
    theta[2] += 0.01  # n moved: what is derived from the state is derived again
    est.theta = theta
    assert est.interval()["n"] != first["n"] and len(calls) == 2
    est.update(d[100], dd[100], f[100])
    est.health  # noqa: B018
    assert len(calls) == 3
    # a list of inflation factors changed in place, or given as an array, is a new setting too
    factors = [1.0, 1.0, 1.0]
    monkeypatch.setitem(uncertainty.PARAMETER_INFLATION, "ekf", factors)
    plain = est.interval()
    factors[0] = 4.0
    wide = est.interval()
    assert wide["K"] != plain["K"] and len(calls) == 5
    # the same factors as an array: the same key by value, so no new work and no ambiguity
    monkeypatch.setitem(uncertainty.PARAMETER_INFLATION, "ekf", np.array([4.0, 1.0, 1.0]))
    assert est.interval() == wide and len(calls) == 5


def test_a_keyword_setting_changed_after_a_read_is_read_again():
    d, dd, f, _ = record("damped-gel", 5)
    est = make("bayes")
    est.run(d, dd, f)
    assert est.health == "converged" and all(est.identified.values())
    est.identify_ratio = 1e-9  # no posterior is that much narrower than its prior
    fresh = make("bayes", identify_ratio=1e-9)
    fresh.run(d, dd, f)
    assert est.identified == fresh.identified and not any(est.identified.values())
    assert est.health == fresh.health == "unexcited"


@pytest.mark.parametrize("record_of", ["sine", "ramp"])
def test_a_parameter_inflation_widens_that_parameters_interval(monkeypatch, record_of):
    # information scaled by 1 / sqrt(4) in K on both sides: K's variance 4 times, its interval
    # twice as wide about the same centre; where B is not identified (the ramp) K is judged by the
    # information given B, inflated the same way
    d, dd, f, *_ = record("damped-gel", 5) if record_of == "sine" else ramp(5)
    est = make("ekf")
    est.run(d, dd, f)
    plain = est.interval()
    assert plain["K"] is not None and (plain["B"] is None) == (record_of == "ramp")
    monkeypatch.setitem(uncertainty.PARAMETER_INFLATION, "ekf", (4.0, 1.0, 1.0))
    wide = est.interval()
    half = (plain["K"][1] - plain["K"][0]) / 2
    assert (wide["K"][1] - wide["K"][0]) / 2 == pytest.approx(2 * half, rel=1e-9)
    assert sum(wide["K"]) == pytest.approx(sum(plain["K"]), rel=1e-12)
    assert wide["n"] == pytest.approx(plain["n"], rel=1e-12)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_every_estimators_health_is_remembered_until_its_state_changes(name):
    # with its default settings (None, NaN and tuples among them), a second read is the same
    # result object, worked out once; a new sample works it out again
    d, dd, f, _ = record("damped-gel", 2)
    est = make(name)
    est.run(d[:-1], dd[:-1], f[:-1])
    first = est._assessed()
    assert est._assessed() is first
    est.update(d[-1], dd[-1], f[-1])
    assert est._assessed() is not first


def test_parameters_sharing_a_reason_are_named_once_with_it():
    """The paper's EKF identifies none of K, B, n, for one reason: the health says it once
    ("K, B, n not identified: ..."), not three times over."""
    from huntcrossley.estimators import make

    t = np.arange(0, 2, 1e-3)
    d, dd = 0.1 + 0.05 * np.sin(2 * t), 0.1 * np.cos(2 * t)
    est = make("ekf_paper")
    est.run(d, dd, d**1.5 * (300.0 + 122.0 * dd))
    assert est.health == "unexcited"
    assert est.health_reason.count("not identified") == 1
    assert est.health_reason.startswith("K, B, n not identified: ")


def test_an_estimate_without_a_covariance_is_not_called_no_estimate():
    """Haddadi on a force read by a coarse ADC (steps of 5 % of the peak) starts again near the end
    of a 20 s record (the paper's material, 0-40 mm at 1 kHz): it holds an estimate, but no
    covariance to judge it by yet; the reason says so, not "no estimate yet"."""
    rng = np.random.default_rng(0)
    t = np.arange(20000) * 1e-3
    d = 0.02 + 0.02 * np.sin(2 * np.pi * t)
    dd = 0.02 * 2 * np.pi * np.cos(2 * np.pi * t)
    force = np.maximum(d, 0) ** 1.5 * (300.0 + 122.0 * dd)
    nd, nv, nf = rng.normal(0, 1e-5, t.size), rng.normal(0, 1e-3, t.size), rng.normal(0, 0.01, t.size)
    step = 0.05 * force.max()
    est = make("haddadi")
    est.run(d + nd, dd + nv, np.round((force + nf) / step) * step)
    assert est.has_estimate and est.interval()["K"] is None
    assert est.identification["K"].startswith("its estimate has no covariance to judge it by")
    assert est.health != "converged"
