"""The eight estimators of section III: exact recoveries, agreement with scipy, the bad-sample
policy, and one-sample updates equal to batch runs."""

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from huntcrossley import ChebyshevBasis, InputError
from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.estimators.nonlinear import fit_least_squares


def excitation(n=4000, dt=1e-3):
    """Depth and rate of a two-tone probe inside [0.02, 0.09] m."""
    t = np.arange(n) * dt
    d = 0.055 + 0.025 * np.sin(2 * t) + 0.01 * np.sin(7.3 * t)
    dd = 0.05 * np.cos(2 * t) + 0.073 * np.cos(7.3 * t)
    return d, dd


def hc_force(d, dd, K=300.0, B=122.0, n=1.5):
    return d**n * (K + B * dd)


def test_haddadi_exact_on_log_linear_environment():
    # F = K d^n exp((B/K) dd) makes ln F = ln K + n ln d + (B/K) dd exactly linear
    d, dd = excitation()
    K, B, n = 250.0, 90.0, 1.4
    f = K * d**n * np.exp(B / K * dd)
    est = make("haddadi", forgetting=1.0, p0=1e6, r=1e-8)
    est.run(d, dd, f)
    assert est.K == pytest.approx(K, rel=1e-6)
    assert est.B == pytest.approx(B, rel=1e-6)
    assert est.n == pytest.approx(n, rel=1e-6)


def test_haddadi_gates_and_counts():
    d, dd = excitation(500)
    d = d.copy()
    d[100:150] = 5e-4  # below d_min: 5 % of the record's centre depth (about 2.5 mm here)
    est = make("haddadi")
    h = est.run(d, dd, hc_force(d, dd))
    assert h.counts["gated"] == 50 and est.counts["gated"] == 50
    assert (h.status[100:150] == 3).all()


def test_haddadi_learns_a_viscous_material_probed_slowly():
    """B/K is in s/m: a viscous gel (B/K = 100 s/m) probed at 0.6 mm/s has a damping share of 6 %,
    well inside the linearisation, and Haddadi learns it (its bound is on B/K times the rate, not
    on B/K in s/m, which refused every update from B/K = 50 s/m on)."""
    t = np.arange(20000) * 1e-2
    w = 2 * np.pi * 0.05
    d, dd = 0.005 + 0.002 * np.sin(w * t), 0.002 * w * np.cos(w * t)
    K, B, n = 100.0, 1e4, 1.5
    est = make("haddadi")
    est.run(d, dd, hc_force(d, dd, K, B, n))
    assert est.counts["rejected"] == 0
    assert est.health == "converged"
    # the log-linearisation's own error at a 6 % damping share
    assert est.K == pytest.approx(K, rel=0.01)
    assert est.B == pytest.approx(B, rel=0.01)
    assert est.n == pytest.approx(n, rel=0.002)


def test_haddadi_at_one_rate_gives_k_plus_b_v_and_n_then_learns_b_once_the_rate_varies():
    """A constant-speed indentation leaves B/K out of Haddadi's regression: at one rate v the law
    is exactly ln F = ln(K + B v) + n ln d, so K + B v and n come out exact (closed form) and B is
    not identified ("partial"). When the probe then oscillates, the full regression, run beside it
    on the same samples, takes over: on the log-linear environment F = K d^n exp((B/K) dd) it is
    exact, as the method is where it is not held."""
    K, B, n, v = 250.0, 90.0, 1.4, 0.02
    ramp_t = np.arange(2000) * 1e-3
    d_ramp, dd_ramp = 0.01 + v * ramp_t, np.full_like(ramp_t, v)
    est = make("haddadi", forgetting=1.0, r=1e-8)
    est.run(d_ramp, dd_ramp, d_ramp**n * (K + B * v))
    assert est.K == pytest.approx(K + B * v, rel=1e-9) and est.n == pytest.approx(n, rel=1e-9)
    assert est.identified == {"K": True, "B": False, "n": True} and est.health == "partial"
    assert "K absorbs B times the rate" in est.identification["B"]

    est = make("haddadi", forgetting=1.0, r=1e-8)
    t = np.arange(6000) * 1e-3
    depth_end = d_ramp[-1] + v * 1e-3
    d = np.concatenate([d_ramp, depth_end + 0.01 * np.sin(5 * t)])
    dd = np.concatenate([dd_ramp, 0.05 * np.cos(5 * t)])
    h = est.run(d, dd, K * d**n * np.exp(B / K * dd))
    assert (h.theta[:2000, 1] == 0.0).all()  # held out while the rate stayed at v
    assert est.K == pytest.approx(K, rel=1e-6) and est.B == pytest.approx(B, rel=1e-6)
    assert est.n == pytest.approx(n, rel=1e-6)


def ramp_then_oscillation(K, B, n, seed, noise=0.01):
    """5 s pressing at 2 mm/s, then 6 s of a 2 Hz, 4 mm oscillation; force noise ``noise`` of
    the peak."""
    v, w = 0.002, 2 * np.pi * 2.0
    t0, t1 = np.arange(5000) * 1e-3, np.arange(6000) * 1e-3
    d = np.concatenate([0.002 + v * t0, 0.002 + v * 5.0 + 0.004 * np.sin(w * t1)])
    dd = np.concatenate([np.full_like(t0, v), 0.004 * w * np.cos(w * t1)])
    f = d**n * (K + B * dd)
    return d, dd, f + noise * f.max() * np.random.default_rng(seed).standard_normal(f.size)


def test_haddadi_after_its_partial_start_has_honest_intervals():
    """A press at one rate (B/K held out), then an oscillation (B/K joins): the estimate is the
    method's own regression on all the samples, so its intervals are in the units of its noise
    estimate (the regression run beside the partial one is unweighted; weighted, its information
    was overstated and K's, B's and n's intervals all missed the truth)."""
    K, B, n = 1000.0, 3000.0, 1.4
    est = make("haddadi")
    est.run(*ramp_then_oscillation(K, B, n, seed=0))
    interval = est.interval()
    for name, truth in (("K", K), ("B", B), ("n", n)):
        assert interval[name][0] <= truth <= interval[name][1], (name, interval[name])
    assert est.K == pytest.approx(K, rel=0.02) and est.B == pytest.approx(B, rel=0.02)
    assert est.n == pytest.approx(n, rel=0.002)


def test_setting_haddadis_theta_during_its_partial_start_ends_it():
    """A theta set by hand while B/K is held out is the estimate from then on (B/K joins the
    regression from it); the regression run beside would otherwise replace it at the switch."""
    K, B, n = 250.0, 90.0, 1.4
    d, dd, _ = ramp_then_oscillation(K, B, n, seed=0)
    f = K * d**n * np.exp(B / K * dd)  # the log-linear environment: the method is exact on it
    est = make("haddadi", forgetting=1.0, r=1e-8)
    est.run(d[:2000], dd[:2000], f[:2000])
    assert est.theta[1] == 0.0  # held out
    est.theta = [math.log(K), B / K, n]
    h = est.run(d[2000:], dd[2000:], f[2000:])
    np.testing.assert_allclose(h.theta[:, 1], B / K, rtol=1e-6)


def test_quadpoly_exact_on_quadratic_environment():
    d, dd = excitation()
    a1, a2, b1, b2 = 20.0, 900.0, 8.0, 300.0
    f = a1 * d + a2 * d**2 + (b1 * d + b2 * d**2) * dd
    est = make("quadpoly", forgetting=1.0, p0=1e12)
    est.run(d, dd, f)
    np.testing.assert_allclose(est.theta, [a1, a2, b1, b2], rtol=1e-6)


def test_quadpoly_recovers_power_law_on_pure_power():
    # for F = K d^2 (B = 0, a quadratic without the linear term) the log-space refit is exact
    d, dd = excitation()
    est = make("quadpoly", forgetting=1.0, p0=1e12)
    est.run(d, dd, 400.0 * d**2 + 50.0 * d**2 * dd)
    assert est.n == pytest.approx(2.0, rel=1e-6)
    assert est.K == pytest.approx(400.0, rel=1e-6)
    assert est.B == pytest.approx(50.0, rel=1e-5)


@pytest.mark.parametrize("name", ["chebyshev_rls", "chebyshev_kf"])
def test_chebyshev_exact_on_chebyshev_environment(name):
    # the environment force is itself a 3-term Chebyshev regression: theta is recoverable exactly
    basis = ChebyshevBasis(terms=3, L_delta=0.1)
    theta = np.array([4.0, 5.0, 0.7, 1.6, 2.0, 0.3])
    d, dd = excitation()
    t = np.polynomial.chebyshev.chebvander(20 * d - 1, 2)  # T_0..T_2 by numpy, independently
    f = t @ theta[:3] + (t @ theta[3:]) * dd
    kw = {"forgetting": 1.0, "p0": 1e10} if name == "chebyshev_rls" else {"q": 0.0, "r": 1e-8}
    est = make(name, terms=3, L_delta=0.1, **kw)
    est.run(d, dd, f)
    np.testing.assert_allclose(est.theta, theta, rtol=1e-5, atol=1e-6)
    assert est.predict(0.05, 0.1) == pytest.approx(float(basis.force(theta, 0.05, 0.1)), rel=1e-6)
    with pytest.raises(AttributeError):
        _ = est.K


def test_lm_window_matches_scipy_least_squares():
    rng = np.random.default_rng(3)
    d, dd = excitation(500)
    h = hc_force(d, dd) + rng.normal(0, 0.01, d.size)
    theta = fit_least_squares([250.0, 100.0, 1.3], d, dd, h, max_iter=100, xtol=1e-12, gtol=0.0)

    def residual(p):
        return d ** p[2] * (p[0] + p[1] * dd) - h

    ref = least_squares(residual, [250.0, 100.0, 1.3], method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15).x
    np.testing.assert_allclose(theta, ref, rtol=1e-6)


def test_lm_noise_free_exact():
    d, dd = excitation(2000)
    est = make("lm")
    est.run(d, dd, hc_force(d, dd))
    np.testing.assert_allclose([est.K, est.B, est.n], [300.0, 122.0, 1.5], rtol=1e-9)


def _record(n=600, seed=0):
    rng = np.random.default_rng(seed)
    d, dd = excitation(n)
    return d, dd, hc_force(d, dd) + rng.normal(0, 0.01, n)


def _state(est):
    """Everything the estimator carries from one sample to the next (its declared state)."""
    return {"state": est._state.snapshot(), "theta": np.array(est.theta, copy=True)}


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_update_one_by_one_equals_batch(name):
    d, dd, f = _record()
    a, b = make(name), make(name)
    for x in zip(d, dd, f, strict=True):
        a.update(*x)
    hist = b.run(d, dd, f)
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(hist.theta[-1], b.theta)
    assert a.counts == b.counts


@pytest.mark.parametrize("name", [n for n in ESTIMATORS if make(n).estimates_hc])
def test_history_K_B_n_are_what_update_reported_at_each_sample(name):
    # Quad Poly's K, B, n depend on the depth range used so far: each row must use its own
    d, dd, f = _record()
    d = d * np.linspace(0.5, 1.0, len(d))  # the range keeps growing through the record
    a, b = make(name), make(name)
    hist = b.run(d, dd, f)
    for k, x in enumerate(zip(d, dd, f, strict=True)):
        a.update(*x)
        if k in (5, 50, 299, len(d) - 1):
            np.testing.assert_allclose([hist.K[k], hist.B[k], hist.n[k]], [a.K, a.B, a.n],
                                       rtol=1e-12, equal_nan=True)


BAD = [(math.nan, 0.1, 1.0), (0.05, math.inf, 1.0), (0.05, 0.1, -math.inf), (0.0, 0.1, 1.0),
       (-0.01, 0.1, 1.0), (math.nan, math.nan, math.nan)]


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_bad_samples_never_touch_the_state(name):
    d, dd, f = _record(300)
    est = make(name)
    est.run(d, dd, f)
    before = _state(est)
    for sample in BAD:
        assert est.update(*sample) is False
    after = _state(est)
    assert before.keys() == after.keys()
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])
    assert est.counts["non-finite"] == 4 and est.counts["out-of-contact"] == 2


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_bad_samples_in_a_record_are_as_if_absent(name):
    d, dd, f = _record(400)
    bad_at = [17, 120, 121, 333]
    d2, dd2, f2 = (np.insert(a, bad_at, np.nan) for a in (d, dd, f))
    d2[[50, 51]] = [-0.02, 0.0]  # two out-of-contact samples too
    dd2[[50, 51]] = 0.1
    f2[[50, 51]] = 0.0
    clean_idx = np.ones(len(d2), bool)
    clean_idx[[i + k for k, i in enumerate(bad_at)] + [50, 51]] = False
    a, b = make(name), make(name)
    a.run(d2, dd2, f2)
    b.run(d2[clean_idx], dd2[clean_idx], f2[clean_idx])
    np.testing.assert_array_equal(a.theta, b.theta)
    assert np.all(np.isfinite(a.theta))


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_strict_mode_raises_and_keeps_state(name):
    est = make(name, strict=True)
    d, dd, f = _record(50)
    est.run(d, dd, f)
    theta = est.theta.copy()
    with pytest.raises(InputError, match="non-finite"):
        est.update(math.nan, 0.0, 1.0)
    with pytest.raises(InputError, match="out of contact"):
        est.update(-0.01, 0.0, 1.0)
    with pytest.raises(InputError, match="non-finite"):
        est.run([0.05, math.nan], [0.0, 0.0], [1.0, 1.0])
    np.testing.assert_array_equal(est.theta, theta)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_reset_returns_to_the_start(name):
    fresh = make(name)
    est = make(name)
    est.run(*_record(100))
    est.reset()
    np.testing.assert_array_equal(est.theta, fresh.theta)
    assert all(v == 0 for v in est.counts.values())


def test_unknown_method():
    with pytest.raises(InputError, match="unknown method 'kalman'"):
        make("kalman")


def test_mismatched_arrays():
    with pytest.raises(InputError, match="same length"):
        make("lm").run([0.1, 0.1], [0.0], [1.0, 1.0])


def filterpy_model_by_hand(dt):
    """The log-parameter model with the rate measured, written out independently for filterpy."""

    def fx(x, _dt):
        return np.array([x[0] + dt * x[1], x[1], x[2], x[3], x[4]])

    def hx(x):
        K, B, n = math.exp(x[2]), math.exp(x[3]), x[4]
        return np.array([x[0] ** n * (K + B * x[1]), x[0], x[1]])

    def jac(x):
        K, B, n = math.exp(x[2]), math.exp(x[3]), x[4]
        dn = x[0] ** n
        F = dn * (K + B * x[1])
        return np.array([[n * F / x[0], B * dn, K * dn, B * dn * x[1], F * math.log(x[0])],
                         [1.0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0]])

    return fx, hx, jac, 3


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_kalman_filters_match_filterpy(name):
    # filterpy, the reference library, on the same augmented model, tuning and data
    kalman = pytest.importorskip("filterpy.kalman")

    d, dd, f = _record(60)
    # the plain filter (no held samples, no centre), near the truth: no step leaves the box
    ours = make(name, scale_free=False, theta0=(280.0, 110.0, 1.45))
    fx, hx, jac, m = filterpy_model_by_hand(ours.dt)
    if name == "ukf":
        points = kalman.MerweScaledSigmaPoints(5, alpha=ours.alpha, beta=2.0, kappa=0.0)
        peer = kalman.UnscentedKalmanFilter(5, m, ours.dt, hx, fx, points)
    else:
        peer = kalman.ExtendedKalmanFilter(5, m)
        peer.F = np.eye(5)
        peer.F[0, 1] = ours.dt
    peer.x = ours.x.copy()
    peer.x[:2] = [d[0], dd[0]]
    peer.P, peer.Q, peer.R = ours.P.copy(), np.diag(ours.q), np.diag(ours.r[:m])
    ours.update(d[0], dd[0], f[0])
    compared = 0
    for k in range(1, 20):
        ours.update(d[k], dd[k], f[k])
        peer.predict()
        z = np.array([f[k], d[k], dd[k]])
        peer.update(z) if name == "ukf" else peer.update(z, jac, hx)
        assert ours.counts["rejected"] == 0
        np.testing.assert_allclose(ours.x, peer.x, rtol=1e-7, atol=1e-12)
        np.testing.assert_allclose(ours.P, peer.P, rtol=1e-6, atol=1e-15)
        compared += 1
    assert compared == 19


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_a_filter_whose_own_step_is_refused_in_a_row_starts_again(name):
    """A tenfold stiffer material where the filter has just started (a noise-free record holds
    500 samples before the filter starts): the innovation test accepts the samples, but each step
    towards them would leave the plausibility box, refused. Ten refusals in a row are a changed
    material, as ten rejections are: the filter starts again and follows (it rejected all 2,500
    remaining samples)."""
    t = np.arange(3000) * 1e-3
    d, dd = 0.05 + 0.02 * np.sin(2.0 * t), 0.04 * np.cos(2.0 * t)
    stiffness = np.where(np.arange(3000) < 500, 300.0, 3000.0)
    est = make(name)
    est.run(d, dd, d**1.5 * (stiffness + 122.0 * dd))
    assert est.counts["rejected"] <= 20 and est.K == pytest.approx(3000.0, rel=0.01)
