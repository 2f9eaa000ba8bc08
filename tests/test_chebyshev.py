"""Chebyshev approximation (paper section II; the corrected projection of docs/paper-notes.md)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from huntcrossley import ChebyshevBasis, HuntCrossley, InputError, chebyshev_moments, project
from huntcrossley.model.chebyshev import chebyshev_force, chebyshev_t, fill_regressor

PAPER_THETA = [4.0263, 4.8316, 0.6902, 1.6374, 1.9649, 0.2807]  # section VI, to 4 decimals


def test_paper_check_value():
    alpha, beta = project(300, 122, 1.5, terms=3, n_delta=20)
    np.testing.assert_allclose(np.concatenate([alpha, beta]), PAPER_THETA, atol=5e-5)
    # the paper's own print: 4.026, 4.831, 0.690, 1.63738, 1.964, 0.280
    assert beta[0] == pytest.approx(1.63738, abs=5e-6)


def _quad_projection(scale, n, i, L):
    """The corrected depth-integral form (docs/paper-notes.md), by adaptive quadrature."""
    nd = 2.0 / L
    n_pi = 1 / math.pi if i == 0 else 2 / math.pi

    def integrand(x):  # x = xb, T_i(x) = cos(i arccos x)
        return nd**-n * math.cos(i * math.acos(x))

    # the algebraic weight carries (1 + x)^n / sqrt(1 - x^2) exactly
    val, _ = quad(integrand, -1, 1, weight="alg", wvar=(n - 0.5, -0.5), epsabs=1e-14, epsrel=1e-12)
    return n_pi * scale * val


@pytest.mark.parametrize("n", [0.7, 1.0, 1.5, 2.3, 3.0])
@pytest.mark.parametrize("L", [0.1, 0.02, 0.35])
def test_projection_matches_scipy_quad(n, L):
    alpha, beta = project(300.0, 122.0, n, terms=7, L_delta=L)
    for i in range(7):
        ref_a = _quad_projection(300.0, n, i, L)
        ref_b = _quad_projection(122.0, n, i, L)
        scale = abs(alpha[0])
        assert alpha[i] == pytest.approx(ref_a, rel=1e-11, abs=1e-13 * scale)
        assert beta[i] == pytest.approx(ref_b, rel=1e-11, abs=1e-13 * scale)


def test_depth_integral_form_equals_normalised_form():
    # section II in depth: N_pi K N_d * integral_0^L d^n T_i(N_d d - 1) / sqrt(1 - (N_d d - 1)^2) dd
    L, n = 0.1, 1.5
    nd = 2 / L
    for i in range(4):
        def f(d, i=i):
            return math.cos(i * math.acos(min(1.0, max(-1.0, nd * d - 1))))
        # in depth, 1 / sqrt(1 - x^2) = (d (L - d))^-1/2 / N_d; d^n joins the algebraic weight
        val, _ = quad(f, 0, L, weight="alg", wvar=(n - 0.5, -0.5), epsrel=1e-13)
        n_pi = 1 / math.pi if i == 0 else 2 / math.pi
        ref = n_pi * 300 * nd * val / nd
        assert project(300, 0, n, terms=4, L_delta=L)[0][i] == pytest.approx(ref, rel=1e-10)


def test_moments_closed_form_small_cases():
    # integral (1+x)^1 T_1 / sqrt(1-x^2) = pi/2 ; integral (1+x)^0 T_0 ... = pi
    np.testing.assert_allclose(chebyshev_moments(1.0, 3), [math.pi, math.pi / 2, 0.0], atol=1e-15)


def test_polynomial_environment_reproduced_exactly():
    # K d^2 is a degree-2 polynomial: 3 terms reproduce it exactly, the 4th and 5th vanish
    basis = ChebyshevBasis(terms=5, L_delta=0.1)
    model = HuntCrossley(300.0, 122.0, 2.0, clip_tensile=False)
    theta = basis.project(model)
    np.testing.assert_allclose(theta[[3, 4, 8, 9]], 0.0, atol=1e-13)
    d = np.linspace(0.001, 0.1, 50)
    dd = np.linspace(-0.3, 0.3, 50)
    np.testing.assert_allclose(basis.force(theta, d, dd), model.force(d, dd), rtol=1e-12)


def test_approximation_error_shrinks_with_terms():
    model = HuntCrossley(300.0, 122.0, 1.5)
    d = np.linspace(0.0005, 0.1, 500)
    errs = []
    for m in (3, 4, 5, 8):
        b = ChebyshevBasis(terms=m, n_delta=20)
        errs.append(np.max(np.abs(b.force(b.project(model), d, 0.0) - model.force(d, 0.0))))
    assert errs == sorted(errs, reverse=True)
    # coefficients of (1 + x)^1.5 decay like i^-(2n+1) = i^-4, so the error falls like m^-3
    assert errs[-1] < (3 / 8) ** 3 * errs[0]


def test_regressor_layout_and_out_of_contact_zero():
    b = ChebyshevBasis(terms=4, n_delta=20)
    d, dd = 0.03, 0.2
    x = 20 * d - 1
    t = [1, x, 2 * x * x - 1, 4 * x**3 - 3 * x]
    np.testing.assert_allclose(b.regressor(d, dd), t + [v * dd for v in t], rtol=1e-14)
    np.testing.assert_array_equal(b.regressor(0.0, 1.0), np.zeros(8))
    np.testing.assert_array_equal(b.regressor(-0.01, 1.0), np.zeros(8))
    out = np.empty(8)
    fill_regressor(out, d, dd, 20.0, 4)
    np.testing.assert_allclose(out, b.regressor(d, dd), rtol=1e-14)
    fill_regressor(out, -1.0, dd, 20.0, 4)
    np.testing.assert_array_equal(out, 0.0)


def test_the_compiled_recurrence_is_numpys_chebyshev_polynomials():
    """The one compiled recurrence (``next_chebyshev``) behind ``chebyshev_t``, ``fill_regressor``
    and ``chebyshev_force`` against numpy's Chebyshev series, inside [-1, 1] and beyond it (a
    basis extrapolates past L_d), up to 12 terms."""
    for x in (-1.5, -1.0, -0.3, 0.0, 0.7, 1.0, 1.8):
        for j in range(12):
            unit = np.zeros(j + 1)
            unit[j] = 1.0
            assert chebyshev_t(j, x) == pytest.approx(np.polynomial.chebyshev.chebval(x, unit),
                                                      rel=1e-12, abs=1e-12)
    rng = np.random.default_rng(4)
    for terms in (1, 2, 5, 12):
        theta = np.concatenate([[9.0, 9.0], rng.normal(size=2 * terms)])  # two header entries
        for d, dd in ((0.03, 0.2), (0.12, -0.05)):  # x = -0.4 and 1.4 at N_d = 20
            x = 20.0 * d - 1.0
            out = np.empty(2 * terms)
            fill_regressor(out, d, dd, 20.0, terms)
            t = np.polynomial.chebyshev.chebvander(x, terms - 1)[0]
            np.testing.assert_allclose(out, np.concatenate([t, t * dd]), rtol=1e-12, atol=1e-12)
            expected = t @ theta[2:2 + terms] + dd * (t @ theta[2 + terms:])
            assert chebyshev_force(theta, 2, d, dd, 20.0, terms) == pytest.approx(expected, rel=1e-12)
    assert chebyshev_force(np.ones(26), 2, 0.0, 1.0, 20.0, 12) == 0.0  # out of contact


@pytest.mark.parametrize(
    "kwargs,what",
    [({"terms": 0}, "terms"), ({"L_delta": 0.0}, "L_delta"), ({"n_delta": -1.0}, "n_delta"),
     ({"L_delta": math.nan}, "L_delta"), ({"terms": 2.5}, "terms")],
)
def test_bad_basis_settings(kwargs, what):
    with pytest.raises(InputError, match=rf"^{what} "):
        ChebyshevBasis(**kwargs)


def test_bad_projection_inputs():
    with pytest.raises(InputError, match="^n "):
        project(300, 122, 0.0, terms=3, n_delta=20)
    with pytest.raises(InputError, match="^K "):
        project(-300, 122, 1.5, terms=3, n_delta=20)


def test_projection_formed_in_logarithms_where_its_factors_overflow():
    # n = 1100, N_d = 2: the moment I_0 ~ 2^n overflows and N_d^-n underflows, but
    # alpha_0 = K 2^-n C(2n, n) N_d^-n = K C(2200, 1100) / 4^1100, about K / sqrt(1100 pi), is
    # representable (exact rational arithmetic here)
    from fractions import Fraction

    alpha, beta = project(300.0, 122.0, 1100.0, terms=1, n_delta=2.0)
    exact = Fraction(math.comb(2200, 1100), 4**1100)
    assert alpha[0] == pytest.approx(float(300 * exact), rel=1e-9)
    assert beta[0] == pytest.approx(float(122 * exact), rel=1e-9)
    # a law that underflows everywhere on [0, L_d] projects to zeros, not NaN
    alpha, beta = project(300.0, 122.0, 1e6, terms=3, n_delta=20.0)
    assert np.all(alpha == 0) and np.all(beta == 0)


def test_coefficients_beyond_the_float_range_and_too_many_terms_refused():
    with pytest.raises(InputError, match="overflow a float"):
        project(300.0, 122.0, 1.5, terms=3, n_delta=1e-300)
    with pytest.raises(InputError, match="overflow a float"):
        chebyshev_moments(2000.0, 3)
    from huntcrossley.model.chebyshev import MAX_TERMS

    with pytest.raises(InputError, match=f"terms must be at most {MAX_TERMS}"):
        ChebyshevBasis(terms=MAX_TERMS + 1)
    with pytest.raises(InputError, match=f"terms must be at most {MAX_TERMS}"):
        chebyshev_moments(1.5, 10_000_000)
    assert len(chebyshev_moments(1.5, MAX_TERMS)) == MAX_TERMS


def test_a_nan_depth_or_rate_gives_a_nan_force_not_the_out_of_contact_zero():
    basis = ChebyshevBasis(terms=3, n_delta=20.0)
    theta = basis.project(HuntCrossley(300.0, 122.0, 1.5))
    assert np.isnan(basis.force(theta, np.nan, 0.0)) and np.isnan(basis.force(theta, 0.05, np.nan))
    out = basis.force(theta, np.array([0.05, np.nan, -0.01]), 0.0)
    assert out[0] == pytest.approx(basis.force(theta, 0.05, 0.0)) and np.isnan(out[1]) and out[2] == 0.0


@pytest.mark.parametrize("name", ["chebyshev_rls", "chebyshev_kf"])
def test_a_depth_spike_the_update_refuses_leaves_the_basis_range(name):
    """One depth sample of 6 cm in a sinusoid of 4-12 mm (a glitch of the depth sensor) is
    refused: the range stays the one the held samples set, and the verdict and the force are those
    of the record without it. (Widened for the spike, the basis spanned 9 cm, resolved the depths
    visited with a sliver of its polynomials, and the RLS said "unexcited".)"""
    from huntcrossley.estimators import make
    from huntcrossley.estimators.regression import BOOTSTRAP

    rng = np.random.default_rng(1)
    t = np.arange(20000) * 1e-3
    d, dd = 0.008 + 0.004 * np.sin(6 * t), 0.024 * np.cos(6 * t)
    truth = d**1.4 * (2e4 + 300.0 * dd)
    f = truth + rng.normal(0.0, 0.05, d.size)
    clean, spiked = make(name), make(name)
    clean.run(d, dd, f)
    d_spike = d.copy()
    d_spike[5000] = 0.06
    f_spike = f.copy()
    f_spike[5000] = 80.0
    spiked.run(d_spike, dd, f_spike)
    assert spiked.counts["rejected"] == 1
    held = d[:BOOTSTRAP]  # the samples the start held back set the range
    assert spiked.basis.n_delta == clean.basis.n_delta == pytest.approx(2.0 / (1.5 * held.max()), rel=1e-12)
    assert spiked.health == clean.health == "converged"
    for x, v in zip(d[-3000::300], dd[-3000::300], strict=True):
        want = x**1.4 * (2e4 + 300.0 * v)
        assert spiked.predict_force(x, v) == pytest.approx(want, abs=0.05)


def test_the_most_terms_a_basis_takes_run_in_the_compiled_kernels():
    """2 m = 998 parameters: the largest tuple size numba takes is 999; one term more is refused
    before anything compiles (it failed inside numba)."""
    from huntcrossley.estimators import make
    from huntcrossley.model.chebyshev import MAX_TERMS

    est = make("chebyshev_rls", terms=MAX_TERMS, L_delta=0.1)
    est.update(0.05, 0.0, 0.05**1.5 * 300.0)
    assert est.theta.shape == (2 * MAX_TERMS,) and np.isfinite(est.predict_force(0.05, 0.0))
    with pytest.raises(InputError, match=f"terms must be at most {MAX_TERMS}, got {MAX_TERMS + 1}"):
        make("chebyshev_rls", terms=MAX_TERMS + 1)
