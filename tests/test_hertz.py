"""Hertz and flat-punch conversions from elastic constants, their inverse, and a Hertz sphere that
bounces at its stated restitution in an independent simulation."""

import math
import re
import sys
from pathlib import Path

import pytest

from huntcrossley import HuntCrossley, InputError
from huntcrossley.model import hertz

sys.path.insert(0, str(Path(__file__).parent))
from test_restitution import bounce  # noqa: E402


def test_sphere_on_plane_is_the_formula():
    E, nu, R = 2.1e6, 0.45, 0.012
    m = HuntCrossley.from_hertz(E, nu, R)
    E_star = E / (1 - nu**2)  # the plane is rigid
    assert m.K == pytest.approx(4 / 3 * E_star * math.sqrt(R), rel=1e-12)
    assert m.n == 1.5 and m.B == 0.0


def test_sphere_on_sphere_is_the_formula():
    E1, nu1, R1, E2, nu2, R2 = 2.0e11, 0.29, 0.005, 7.0e10, 0.33, 0.02
    m = HuntCrossley.from_hertz(E1, nu1, R1, other_youngs_modulus=E2, other_poisson_ratio=nu2,
                                other_radius=R2)
    E_star = 1 / ((1 - nu1**2) / E1 + (1 - nu2**2) / E2)
    R_star = 1 / (1 / R1 + 1 / R2)
    assert m.K == pytest.approx(4 / 3 * E_star * math.sqrt(R_star), rel=1e-12)
    # sphere on an elastic plane: the plane's radius infinite, its modulus counted
    m = HuntCrossley.from_hertz(E1, nu1, R1, other_youngs_modulus=E2, other_poisson_ratio=nu2)
    assert m.K == pytest.approx(4 / 3 * E_star * math.sqrt(R1), rel=1e-12)


def test_a_hertz_sphere_with_restitution_bounces_at_it():
    E, nu, R, v0 = 5e6, 0.48, 0.01, 1.2
    m = HuntCrossley.from_hertz(E, nu, R, restitution=0.8, impact_speed=v0)
    assert m.B > 0
    mass = 1100.0 * 4 / 3 * math.pi * R**3  # a rubber ball
    assert abs(bounce(m.K, m.B, m.n, mass, v0) - 0.8) < 1e-6
    assert abs(m.restitution(v0) - 0.8) < 1e-9


def test_flat_punch_is_sneddons_law():
    E, nu, a = 3e4, 0.49, 0.002
    m = HuntCrossley.from_flat_punch(E, nu, a)
    assert m.K == pytest.approx(2 * E / (1 - nu**2) * a, rel=1e-12) and m.n == 1.0


def test_equivalent_modulus_inverts():
    E, nu, R = 2.1e6, 0.45, 0.012
    m = HuntCrossley.from_hertz(E, nu, R)
    assert hertz.equivalent_modulus(m.K, m.n, radius=R) == pytest.approx(E / (1 - nu**2), rel=1e-12)
    assert hertz.equivalent_modulus(m.K, m.n, radius=R, poisson_ratio=nu) == pytest.approx(E, rel=1e-12)
    p = HuntCrossley.from_flat_punch(E, nu, 0.003)
    assert hertz.equivalent_modulus(p.K, 1.0, geometry="flat-punch", radius=0.003,
                                    poisson_ratio=nu) == pytest.approx(E, rel=1e-12)
    # another n: the sphere's modulus carrying the same force at the reference depth
    K, n, d = 1.4e4, 1.1, 0.003
    E_sec = hertz.equivalent_modulus(K, n, radius=R, depth=d)
    assert 4 / 3 * E_sec * math.sqrt(R) * d**1.5 == pytest.approx(K * d**n, rel=1e-12)
    with pytest.raises(InputError, match="give a reference depth"):
        hertz.equivalent_modulus(K, n, radius=R)


@pytest.mark.parametrize("kwargs,needle", [
    ({"youngs_modulus": -1.0}, "youngs_modulus must be positive"),
    ({"poisson_ratio": 0.6}, "poisson_ratio must be in (-1, 0.5]"),
    ({"radius": 0.0}, "radius must be positive"),
    ({"youngs_modulus": math.inf}, "both bodies are rigid"),
    ({"radius": math.inf}, "both radii are infinite"),
    ({"restitution": 0.8}, "together"),
    ({"restitution": 1.5, "impact_speed": 1.0}, "restitution must be in (0, 1]"),
])
def test_bad_input(kwargs, needle):
    args = {"youngs_modulus": 1e6, "poisson_ratio": 0.3, "radius": 0.01} | kwargs
    with pytest.raises(InputError, match=None) as info:
        HuntCrossley.from_hertz(args.pop("youngs_modulus"), args.pop("poisson_ratio"),
                                args.pop("radius"), **args)
    assert needle in str(info.value)


@pytest.mark.parametrize("kwargs,about", [
    ({"K": 13811.5, "n": 10, "radius": 1e-3, "depth": 1e300}, "3.28e+2555"),  # the review's case
    ({"K": 13811.5, "n": 10, "radius": 1e-3, "depth": 1e-300}, "3.28e-2545"),  # would underflow to 0
    ({"K": 1.0, "n": 1e300, "radius": 1.0, "depth": 2.0}, "10^3.01e+299"),
    ({"K": 1e-300, "n": 1.5, "radius": 1e300}, "7.5e-451"),  # 0.75 K / sqrt(R)
    ({"K": 1e-300, "n": 1.0, "radius": 1e300, "geometry": "flat-punch", "poisson_ratio": 0.5},
     "3.75e-601"),  # 0.75 K / (2 a)
])
def test_an_equivalent_modulus_beyond_the_float_range_is_refused(kwargs, about):
    # E* = K d^(n - n_geo) / c, c = (4/3) sqrt(R) or 2 a: for the first ln E* = ln 13811.5
    # + 8.5 ln 1e300 - ln(0.042164) = 9.533 + 5871.6 + 3.166 = 5884.3, E* = 10^2555.52 = 3.28e2555
    with pytest.raises(InputError, match=r"^the equivalent modulus E\*? ?is beyond the float range \(about "
                       + re.escape(about)):
        hertz.equivalent_modulus(**kwargs)


def test_a_secant_modulus_in_range_through_an_out_of_range_power_is_computed():
    # d^(n - n_geo) = 1e600 and 1e-600, beyond the float range; K d^2 / ((4/3) sqrt(1)) is not
    for K, d, E in ((1e-300, 1e300, 7.5e299), (1e300, 1e-300, 7.5e-301)):
        assert hertz.equivalent_modulus(K, 3.5, radius=1.0, depth=d) == pytest.approx(E, rel=1e-12)


@pytest.mark.parametrize("call,needle", [
    (lambda: hertz.hertz_law(1e300, 0.0, 1e300), "K is beyond the float range (about 1.33e+450 N/m^1.5"),
    (lambda: hertz.hertz_law(1e-300, 0.0, 1e-300), "K is beyond the float range (about 1.33e-450 N/m^1.5"),
    (lambda: hertz.flat_punch_law(1e300, 0.0, 1e300), "K is beyond the float range (about 2e+600 N/m^1"),
    (lambda: hertz.flat_punch_law(1e-300, 0.0, 1e-300), "K is beyond the float range (about 2e-600 N/m^1"),
    (lambda: hertz.contact_modulus(1e-320, 0.0), "E* is beyond the float range (about 1e-320 Pa"),
    (lambda: hertz.contact_modulus(1.7e308, 0.5), "E* is beyond the float range (about 2.27e+308 Pa"),
    (lambda: hertz.effective_radius(1e-320), "R* is beyond the float range (about 1e-320 m"),
    (lambda: HuntCrossley.from_hertz(1e-300, 0.0, 1.0, restitution=0.5, impact_speed=1e300),
     "B is beyond the float range"),  # B = 1.4328 (4/3) 1e-300 / 1e300
])
def test_a_constant_beyond_the_float_range_is_refused(call, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        call()


def test_a_stiffness_in_range_past_an_overflowing_product_is_computed():
    # (4/3) E = 2e308 overflows; (4/3) E sqrt(0.01) = 2e307 does not
    assert hertz.hertz_law(1.5e308, 0.0, 0.01)[0] == pytest.approx(2e307, rel=1e-12)


@pytest.mark.parametrize("call,needle", [
    (lambda: hertz.contact_modulus(True, 0.3), "youngs_modulus must be a number, got True"),
    (lambda: hertz.effective_radius("0.01"), "radius must be a number, got '0.01'"),
    (lambda: hertz.equivalent_modulus(1e4, 1.5, geometry=["sphere"], radius=0.01),
     "unknown geometry ['sphere']; choose one of sphere, flat-punch"),
    # an integer beyond the float range reads as infinite: a rigid body, a plane
    (lambda: hertz.contact_modulus(2**1100, 0.3), "both bodies are rigid"),
    (lambda: hertz.effective_radius(2**1100), "both radii are infinite"),
])
def test_constants_of_the_wrong_kind_are_refused_in_one_line(call, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        call()


def test_a_restitution_table_needs_a_sequence():
    from huntcrossley.model.restitution import restitution_table

    with pytest.raises(InputError, match="targets must be a sequence of restitutions, got None"):
        restitution_table(None)
