"""Hunt-Crossley law (eq. (1)) and the engines' parameter conversions, against their laws and recordings."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from huntcrossley import (
    HuntCrossley,
    InputError,
    from_drake,
    from_drake_combined,
    from_rigidbodydynamics,
    from_simbody,
    from_simbody_combined,
    hunt_crossley_force,
)


def test_scalar_force_matches_closed_form():
    # 300 * 0.02^1.5 * (1 + 122/300 * 0.1), by hand
    expected = 300 * 0.02**1.5 + 122 * 0.02**1.5 * 0.1
    assert hunt_crossley_force(0.02, 0.1, 300, 122, 1.5) == pytest.approx(expected, rel=1e-15)
    assert isinstance(hunt_crossley_force(0.02, 0.1, 300, 122, 1.5), float)


def test_no_force_out_of_contact():
    assert hunt_crossley_force(0.0, 1.0, 300, 122, 1.5) == 0.0
    assert hunt_crossley_force(-0.01, -1.0, 300, 122, 1.5) == 0.0
    f = hunt_crossley_force(np.array([-0.1, 0.0, 0.01]), 0.0, 300, 122, 1.5)
    np.testing.assert_allclose(f, [0.0, 0.0, 300 * 0.01**1.5])


def test_tensile_clipping_default_and_optional():
    # fast withdrawal: K + B dd < 0 -> the raw law pulls
    raw = 0.05**1.5 * (300 + 122 * (-3.0))
    assert raw < 0
    assert hunt_crossley_force(0.05, -3.0, 300, 122, 1.5) == 0.0
    assert hunt_crossley_force(0.05, -3.0, 300, 122, 1.5, clip_tensile=False) == pytest.approx(raw)
    arr = hunt_crossley_force(np.array([0.05]), np.array([-3.0]), 300, 122, 1.5, clip_tensile=False)
    assert arr[0] == pytest.approx(raw)


def test_vectorised_equals_scalar():
    rng = np.random.default_rng(0)
    d = rng.uniform(-0.02, 0.15, 200)
    dd = rng.uniform(-0.5, 0.5, 200)
    vec = hunt_crossley_force(d, dd, 300, 122, 1.5)
    scal = [hunt_crossley_force(a, b, 300, 122, 1.5) for a, b in zip(d, dd, strict=True)]
    np.testing.assert_allclose(vec, scal, rtol=1e-14, atol=0)


def simbody_force(x, v, radius, E1, c1, E2, c2):
    """Simbody's HuntCrossleyForce calcForce as the engine writes it (each surface's stiffness kept
    as E^(2/3)): s1 = p2 / (p1 + p2), k = p1 s1, c = c1 s1 + c2 (1 - s1),
    fH = (4/3) k x sqrt(R k x), f = fH (1 + 1.5 c v), no force where f <= 0."""
    p1, p2 = E1 ** (2 / 3), E2 ** (2 / 3)
    s1 = p2 / (p1 + p2)
    k = p1 * s1
    c = c1 * s1 + c2 * (1 - s1)
    fH = 4 / 3 * k * x * np.sqrt(radius * k * x)
    f = fH * (1 + 1.5 * c * v)
    return np.where(f > 0, f, 0.0)


def drake_force(x, v, k1, d1, k2, d2):
    """Drake's point contact: k = k1 k2 / (k1 + k2), d = (k2 d1 + k1 d2) / (k1 + k2), f = k x (1 + d v),
    reported only where positive."""
    k = k1 * k2 / (k1 + k2)
    d = k2 / (k1 + k2) * d1 + k1 / (k1 + k2) * d2
    f = k * x * (1 + d * v)
    return np.where(f > 0, f, 0.0)


@pytest.mark.parametrize("seed", range(5))
def test_simbody_conversion_follows_the_engines_law(seed):
    rng = np.random.default_rng(seed)
    E1, E2 = 10 ** rng.uniform(4, 9, 2)  # Pa
    c1, c2 = rng.uniform(0, 5, 2)  # s/m
    radius = 10 ** rng.uniform(-3, -0.5)
    x = rng.uniform(1e-5, 5e-3, 50)
    v = rng.uniform(-0.5, 0.5, 50)
    m = from_simbody(E1, c1, radius, other_stiffness=E2, other_dissipation=c2)
    assert m.n == 1.5
    np.testing.assert_allclose(m.force(x, v), simbody_force(x, v, radius, E1, c1, E2, c2), rtol=1e-12)


def test_simbody_defaults_the_other_surface_to_the_same():
    # equal surfaces: E = E1 / 2^1.5, so the engine's stiffness is 9.5 times K for a 5 cm sphere
    E, c, R = 2.0e6, 0.4, 0.05
    m = from_simbody(E, c, R)
    assert m.K == pytest.approx(4 / 3 * math.sqrt(R) * E / 2**1.5, rel=1e-14)
    assert E / m.K == pytest.approx(9.4868, abs=1e-4)
    assert m.B == pytest.approx(1.5 * c * m.K, rel=1e-14)
    combined = from_simbody_combined(E / 2**1.5, c, R)
    assert (combined.K, combined.B) == pytest.approx((m.K, m.B), rel=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_drake_conversion_follows_the_engines_law(seed):
    rng = np.random.default_rng(seed)
    k1, k2 = 10 ** rng.uniform(2, 7, 2)
    d1, d2 = rng.uniform(0, 10, 2)
    x = rng.uniform(1e-6, 2e-3, 50)
    v = rng.uniform(-0.2, 0.2, 50)
    m = from_drake(k1, d1, other_stiffness=k2, other_dissipation=d2)
    assert m.n == 1.0
    np.testing.assert_allclose(m.force(x, v), drake_force(x, v, k1, d1, k2, d2), rtol=1e-12)
    same = from_drake(k1, d1)
    assert (same.K, same.B) == pytest.approx((k1 / 2, k1 / 2 * d1), rel=1e-14)
    assert from_drake_combined(k1, d1).B == pytest.approx(k1 * d1, rel=1e-14)


@pytest.mark.parametrize("name", ["opensim_sphere", "drake_sphere"])
def test_conversions_reproduce_the_engines_recordings(name):
    # the records in data/engines were made by the engines themselves (tools/make_engine_records.py)
    root = Path(__file__).resolve().parents[1] / "data" / "engines"
    side = json.loads((root / f"{name}.json").read_text())
    t, d, dd, f = np.loadtxt(root / f"{name}.csv", delimiter=",", comments="#", skiprows=4).T
    s = side["surfaces"]
    if side["engine"] == "OpenSim":
        m = from_simbody(s["sphere"]["stiffness"], s["sphere"]["dissipation"],
                         side["geometry"]["sphere"]["radius"], other_stiffness=s["plane"]["stiffness"],
                         other_dissipation=s["plane"]["dissipation"])
    else:
        m = from_drake(s["sphere"]["point_stiffness"], s["sphere"]["hunt_crossley_dissipation"],
                       other_stiffness=s["plane"]["point_stiffness"],
                       other_dissipation=s["plane"]["hunt_crossley_dissipation"])
    np.testing.assert_allclose(m.force(d, dd), f, rtol=1e-12)
    assert len(f) == 3001


def test_rigidbodydynamics_conversion():
    m = from_rigidbodydynamics(50.0, 3.0, 1.3)
    assert m.force(0.1, 0.5) == pytest.approx(0.1**1.3 * (50 + 3.0 * 0.5))


@pytest.mark.parametrize(
    "K,B,n,what",
    [(-1, 1, 1.5, "K"), (1, -1, 1.5, "B"), (1, 1, 0, "n"), (1, 1, -2, "n"), (math.nan, 1, 1, "K"),
     (1, math.inf, 1, "B"), (1, 1, "1.5", "n must be a number, got")],
)
def test_bad_parameters_name_the_problem(K, B, n, what):
    with pytest.raises(InputError, match=rf"^{what} "):
        HuntCrossley(K, B, n)



@pytest.mark.parametrize("k1,d1,k2,d2", [(2e4, 6.0, 5e4, 2.0), (1e300, 0.5, 1e300, 0.5),
                                         (1e-200, 0.5, 1e-200, 0.5), (0.0, 0.5, 3.0, 1.0)])
def test_drakes_pair_combination_without_overflow_or_underflow(k1, d1, k2, d2):
    """k = k1 k2 / (k1 + k2), d = (k2 d1 + k1 d2) / (k1 + k2), in exact rationals: 1e300 each
    gave inf, 1e-200 each 0, where the pair's k is 5e299 and 5e-201."""
    from fractions import Fraction

    from huntcrossley.model.contact import from_drake

    F = [Fraction(x) for x in (k1, d1, k2, d2)]
    k = F[0] * F[2] / (F[0] + F[2])
    d = (F[2] * F[1] + F[0] * F[3]) / (F[0] + F[2])
    m = from_drake(k1, d1, other_stiffness=k2, other_dissipation=d2)
    assert m.K == pytest.approx(float(k), rel=1e-15) and m.B == pytest.approx(float(k * d), rel=1e-15)
    assert m.n == 1.0


@pytest.mark.parametrize("call,needle", [
    (lambda m: m.force(None, 0.1), "d must be a real number, got None"),
    (lambda m: m.force("0.1", 0.1), "d must be a real number, got '0.1'"),
    (lambda m: m.force(0.1, True), "dd must be a real number, got True"),
    (lambda m: m.force(np.array([0.1, 0.2]), np.array([0.1, 0.2, 0.3])),
     "d and dd do not broadcast together (shapes (2,) and (3,))"),
])
def test_the_law_refuses_samples_of_the_wrong_kind(call, needle):
    from huntcrossley import HuntCrossley, InputError

    with pytest.raises(InputError, match=re.escape(needle)):
        call(HuntCrossley(300.0, 122.0, 1.5))
