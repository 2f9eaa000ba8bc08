"""Property: fed any floats, NaN and infinities included, no estimator ever holds a non-finite
estimate, and the only error it raises is the documented one (InputError, in strict mode)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from huntcrossley import InputError
from huntcrossley.estimators import ESTIMATORS, make

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
plausible = st.tuples(st.floats(1e-4, 0.2), st.floats(-1.0, 1.0), st.floats(0.0, 50.0))
sample = st.one_of(st.tuples(any_float, any_float, any_float), plausible)


def finite_state(est):
    """The estimate and what it is built from: theta, and P, x, the LM/GD window where present."""
    arrays = [getattr(est, name) for name in ("theta", "P", "x", "window") if hasattr(est, name)]
    return all(np.all(np.isfinite(a)) for a in arrays)


@pytest.mark.parametrize("name", list(ESTIMATORS))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(samples=st.lists(sample, min_size=1, max_size=25))
def test_any_float_never_corrupts(name, samples):
    small = {"window": 20} if name in ("lm", "gradient_descent") else {}
    est = make(name, **small)
    for d, dd, f in samples:
        used = est.update(d, dd, f)
        assert isinstance(used, bool)
        assert finite_state(est), (d, dd, f)
        assert np.isfinite(est.predict(0.05, 0.0))


@pytest.mark.parametrize("name", list(ESTIMATORS))
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(samples=st.lists(sample, min_size=1, max_size=15))
def test_strict_raises_only_input_error(name, samples):
    small = {"window": 20} if name in ("lm", "gradient_descent") else {}
    est = make(name, strict=True, **small)
    for d, dd, f in samples:
        try:
            est.update(d, dd, f)
        except InputError:
            pass
        assert finite_state(est)
