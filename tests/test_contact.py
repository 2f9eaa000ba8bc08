"""Hunt-Crossley law and the simulators' parameter conversions (paper eq. (1))."""

import math

import numpy as np
import pytest

from huntcrossley import (
    HuntCrossley,
    InputError,
    from_drake,
    from_rigidbodydynamics,
    from_simbody,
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


def test_simbody_conversion():
    # Simbody: f = k x^1.5 (1 + 1.5 c v)
    k, c, x, v = 2.0e5, 0.4, 0.003, 0.2
    simbody_force = k * x**1.5 * (1 + 1.5 * c * v)
    m = from_simbody(k, c)
    assert (m.K, m.B, m.n) == (k, 1.5 * c * k, 1.5)
    assert m.force(x, v) == pytest.approx(simbody_force, rel=1e-14)


def test_drake_conversion():
    # Drake point contact: f = k x (1 + d v)
    k, dis, x, v = 1.0e4, 0.2, 0.001, -0.3
    drake_force = k * x * (1 + dis * v)
    m = from_drake(k, dis)
    assert (m.K, m.B, m.n) == (k, k * dis, 1.0)
    assert m.force(x, v) == pytest.approx(drake_force, rel=1e-14)


def test_rigidbodydynamics_conversion():
    m = from_rigidbodydynamics(50.0, 3.0, 1.3)
    assert m.force(0.1, 0.5) == pytest.approx(0.1**1.3 * (50 + 3.0 * 0.5))


@pytest.mark.parametrize(
    "K,B,n,what",
    [(-1, 1, 1.5, "K"), (1, -1, 1.5, "B"), (1, 1, 0, "n"), (1, 1, -2, "n"), (math.nan, 1, 1, "K"),
     (1, math.inf, 1, "B")],
)
def test_bad_parameters_name_the_problem(K, B, n, what):
    with pytest.raises(InputError, match=rf"^{what} "):
        HuntCrossley(K, B, n)
