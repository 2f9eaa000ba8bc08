"""Restitution and damping: the exact relation against its closed form and an independent simulation
of an impact; the approximate relations' published formulas; bad input."""

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import lambertw

from huntcrossley import HuntCrossley, InputError
from huntcrossley.model import restitution as rs


def bounce(K, B, n, mass, v0):
    """The exit speed over the entry speed of a mass meeting ``F = K x^n + B x^n x'`` at ``v0``:
    ``m x'' = -(K x^n + B x^n x')`` from ``x = 0`` until x returns to 0 (scipy's DOP853, a
    terminal event)."""
    depth = ((n + 1) * mass * v0**2 / (2 * K)) ** (1 / (n + 1))  # the elastic impact's deepest
    period = depth / v0

    def rhs(t, y):
        x, v = y
        xn = max(x, 0.0) ** n
        return [v, -(K * xn + B * xn * v) / mass]

    def out(t, y):
        return y[0]

    out.terminal, out.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 1e3 * period), [0.0, v0], method="DOP853", events=out, rtol=1e-13,
                    atol=[1e-15 * depth, 1e-15 * v0], max_step=period / 20)
    assert sol.status == 1, "no separation"
    return -sol.y_events[0][0][1] / v0


def closed_form(a):
    """e = [1 + W0(-(1 + a) exp(-(1 + a)))] / a."""
    return float((1.0 + lambertw(-(1.0 + a) * math.exp(-(1.0 + a)), 0).real) / a)


TARGETS = [0.05, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 0.95, 0.99]
CASES = [  # K (N/m^n), n, v0 (m/s), mass (kg)
    (2e4, 1.5, 0.5, 0.1), (300.0, 1.0, 0.05, 2.0), (5e7, 2.2, 3.0, 0.01), (80.0, 0.8, 0.2, 0.5),
]


@pytest.mark.parametrize("K,n,v0,mass", CASES)
@pytest.mark.parametrize("e", TARGETS)
def test_exact_relation_matches_closed_form_and_simulation(K, n, v0, mass, e):
    material = HuntCrossley.from_restitution(K, n, e, v0)
    a = material.B * v0 / material.K
    # the relation itself, in logarithms: ln(1 + a) - ln(1 - a e) = a (1 + e) (1 - a e is 1.6e-8 at
    # e = 0.05: its round-off in a is amplified)
    assert math.log1p(a) - math.log1p(-a * e) == pytest.approx(a * (1 + e), rel=1e-6)
    got = material.restitution(v0)
    assert abs(got - e) < 1e-9
    assert abs(got - closed_form(a)) < 1e-6
    assert abs(bounce(material.K, material.B, n, mass, v0) - e) < 1e-6


@pytest.mark.parametrize("a,e", [(0.1, 0.937476), (1.0, 0.593624)])
def test_the_issues_spot_values(a, e):
    assert round(rs.exact_restitution(a), 6) == e
    assert round(HuntCrossley(K=1e3, B=1e3 * a / 0.4, n=1.5).restitution(0.4), 6) == e
    assert round(bounce(1e3, 1e3 * a / 0.4, 1.5, 0.3, 0.4), 6) == e


def test_restitution_does_not_depend_on_mass_k_or_n():
    B_over_K, v0 = 2.0, 0.5  # a = 1
    runs = [bounce(K, K * B_over_K, n, m, v0) for K, n, m in ((1e3, 1.5, 1.0), (1e5, 1.0, 0.01),
                                                               (50.0, 2.5, 3.0))]
    assert max(runs) - min(runs) < 1e-8
    assert runs[0] == pytest.approx(closed_form(1.0), abs=1e-9)


def test_small_damping_keeps_its_digits():
    # e = 1 - 2a/3 + 4a^2/9 + O(a^3) near a = 0, where the closed form loses digits to W's branch point
    for a in (1e-9, 1e-7, 1e-5, 1e-4):
        assert rs.exact_restitution(a) == pytest.approx(1 - 2 * a / 3 + 4 * a * a / 9, abs=a**3 + 3e-16)
    assert rs.exact_restitution(0.0) == 1.0 and rs.exact_damping_factor(1.0) == 0.0


@pytest.mark.parametrize("e", np.linspace(0.02, 0.999, 25))
def test_the_inverse_inverts(e):
    a = rs.exact_damping_factor(e)
    assert rs.exact_restitution(a) == pytest.approx(e, abs=1e-13)
    assert closed_form(a) == pytest.approx(e, abs=1e-9)


PUBLISHED = {  # a = (B / K) v0 as each reference prints it
    "hunt-crossley": lambda e: 3 * (1 - e) / 2,
    "lankarani-nikravesh": lambda e: 3 * (1 - e**2) / 4,
    "flores": lambda e: 8 * (1 - e) / (5 * e),
    "gonthier": lambda e: (1 - e**2) / e,
}


@pytest.mark.parametrize("relation", PUBLISHED)
def test_approximate_relations_are_their_published_formulas(relation):
    K, v0 = 3e4, 0.7
    for e in np.linspace(0.05, 1.0, 20):
        expected = PUBLISHED[relation](e)
        assert rs.damping_factor(e, relation) == pytest.approx(expected, rel=1e-9, abs=1e-15)
        B = HuntCrossley.from_restitution(K, 1.5, e, v0, relation=relation).B
        assert B == pytest.approx(expected * K / v0, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("relation,delivered", [("hunt-crossley", 0.663), ("lankarani-nikravesh", 0.725),
                                                ("gonthier", 0.488), ("flores", 0.470)])
def test_what_each_relation_delivers_at_one_half(relation, delivered):
    K, n, v0, mass = 2e4, 1.5, 0.5, 0.2
    B = PUBLISHED[relation](0.5) * K / v0
    assert round(bounce(K, B, n, mass, v0), 3) == delivered  # simulated
    assert round(rs.delivered_restitution(0.5, relation), 3) == delivered


@pytest.mark.parametrize("bad", [0.0, -0.2, 1.0000001, 2.0, math.nan, math.inf])
def test_restitution_outside_unit_interval_is_refused(bad):
    with pytest.raises(ValueError, match=r"restitution must be"):
        HuntCrossley.from_restitution(2e4, 1.5, bad, 0.5)
    with pytest.raises(InputError, match=r"restitution"):
        rs.damping_factor(bad, "flores")


def test_other_bad_input():
    with pytest.raises(InputError, match="unknown restitution relation 'newton'"):
        HuntCrossley.from_restitution(2e4, 1.5, 0.5, 0.5, relation="newton")
    with pytest.raises(InputError, match="impact speed must be positive"):
        HuntCrossley.from_restitution(2e4, 1.5, 0.5, 0.0)
    with pytest.raises(InputError, match="K must be positive"):
        HuntCrossley(K=0.0, B=1.0, n=1.5).restitution(0.5)
    assert HuntCrossley.from_restitution(2e4, 1.5, 1.0, 0.5).B == 0.0


def test_a_value_just_outside_is_named_as_given_not_rounded_in():
    with pytest.raises(InputError, match=re.escape("restitution must be in (0, 1], got 1.0000001")):
        HuntCrossley.from_restitution(2e4, 1.5, 1.0000001, 0.5)
    with pytest.raises(InputError, match=re.escape("must be in (-1, 0.5], got 0.50000001")):
        HuntCrossley.from_hertz(5e6, 0.50000001, 0.01)


@pytest.mark.parametrize("K,e,v0,relation,about", [
    (1e300, 0.8, 1e-300, "exact", "e+599"),  # B = 0.373 K / v0 would be inf
    (1e-300, 0.8, 1e300, "exact", "e-601"),  # ... and would underflow to 0
    (1e300, 0.5, 1e-10, "gonthier", "e+310"),
])
def test_a_damping_beyond_the_float_range_is_refused(K, e, v0, relation, about):
    with pytest.raises(InputError, match=r"^B is beyond the float range \(about [0-9.]+" + re.escape(about)):
        rs.damping(K, e, v0, relation)
    with pytest.raises(InputError, match="B is beyond the float range"):
        HuntCrossley.from_restitution(K, 1.5, e, v0, relation=relation)


def test_a_damping_in_range_whose_product_a_k_overflows_is_computed():
    B = rs.damping(1.5e308, 0.1, 100.0)  # a K = 1.5e309 on the way to B = 1.5e307
    assert closed_form(B / 1.5e308 * 100.0) == pytest.approx(0.1, abs=1e-9)
    # a e -> 1 as a grows: (1 + a) / (1 - a e) = exp(a (1 + e)) puts a e = 1 - (1 + a) exp(-a (1 + e))
    assert rs.restitution(1e300, 1e300, 1e10) == pytest.approx(1e-10, rel=1e-12)  # B v0 = 1e310


@pytest.mark.parametrize("call,about", [
    (lambda: rs.damping_factor(5e-324, "flores"), "3.24e+323"),  # 8 / (5 e): 1.6 / 4.94e-324
    (lambda: rs.damping_factor(5e-324, "gonthier"), "2.02e+323"),  # 1 / e
    (lambda: rs.damping_factor(5e-324, "exact"), "2.02e+323"),  # a e -> 1
    (lambda: rs.restitution(1e-300, 1e300, 1e300), "1e+900"),  # e ~ 1 / a would underflow to 0
    (lambda: rs.damping_ratio(1e300, 1e-300, 1e-300), "1e-900"),  # a would underflow to 0
])
def test_an_a_beyond_the_float_range_is_refused(call, about):
    with pytest.raises(InputError, match=re.escape(f"a = B v0 / K is beyond the float range (about {about}")):
        call()
