"""The online estimators' running checks of the model (huntcrossley.estimators.consistency): the
innovations' lag-1 autocorrelation the policy keeps, recomputed from the record and the run's
predictions; quiet on records of the law, firing on viscoelastic ones, in health_reason too."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.estimators.consistency import RHO_LIMIT
from huntcrossley.estimators.policy import ALPHA, USED

sys.path.insert(0, str(Path(__file__).parent))
from adequacy_records import hc_record, ve_record  # noqa: E402

#: the methods whose estimate is right on every record of the law (gradient descent's and the
#: filters' misses on some records are findings, not false alarms: benchmarks/online_adequacy.py)
STEADY = ("lm", "bayes")


def _in_contact(record):
    keep = record.d > 0
    return record.d[keep], record.dd[keep], record.force[keep]


def _example_estimator():
    """The contract's example (examples/custom_estimator.py): every sample it uses goes through
    the policy's learn with the force it predicted before the update, as History records it."""
    path = Path(__file__).resolve().parents[1] / "examples" / "custom_estimator.py"
    spec = importlib.util.spec_from_file_location("custom_estimator_consistency", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_running_lag_one_autocorrelation_is_that_of_the_innovations():
    """The policy's running mean squared error and mean product of consecutive errors, recomputed
    in NumPy from the samples used and the forces predicted before each update (History)."""
    _example_estimator()
    try:
        record, _ = ve_record(0)
        d, dd, f = _in_contact(record)
        est = make("known_exponent")
        hist = est.run(d, dd, f)
    finally:
        ESTIMATORS.pop("known_exponent", None)
        sys.modules.pop("custom_estimator_consistency", None)
    err = (f - hist.predicted)[hist.status == USED]
    assert np.all(np.isfinite(err)) and len(err) > 1000
    var = lag = last = n = 0.0
    for e in err:  # policy.learn's recursions, written out again
        n += 1.0
        a = max(1.0 / n, ALPHA)
        var += a * (e * e - var)
        lag += a * (e * last - lag)
        last = e
    v = est._state.views
    assert v.resid_n[0] == n
    assert v.resid_var[0] == pytest.approx(var, rel=1e-9)
    assert v.resid_lag[0] == pytest.approx(lag, rel=1e-9)
    # the statistic is about numpy's correlation of the last ~1/ALPHA errors (the running form
    # weighs them exponentially)
    recent = err[-int(1 / ALPHA):]
    rho = np.corrcoef(recent[:-1], recent[1:])[0, 1]
    assert v.resid_lag[0] / v.resid_var[0] == pytest.approx(rho, abs=0.15)


@pytest.mark.parametrize("name", STEADY)
def test_records_of_the_law_fire_in_at_most_5_percent(name):
    fired = {}
    for seed in range(20):
        record, _ = hc_record(seed)
        est = make(name)
        est.run(*_in_contact(record))
        if est.adequacy:
            fired[seed] = [a["effect"] for a in est.adequacy]
    assert len(fired) <= 1, fired


@pytest.mark.parametrize("name", STEADY)
def test_viscoelastic_records_fire_and_health_reason_says_so(name):
    missed = []
    for seed in range(10):
        record, _ = ve_record(seed)
        est = make(name)
        est.run(*_in_contact(record))
        found = est.adequacy
        if not found:
            missed.append(seed)
            continue
        assert "the model may not fit" in est.health_reason
        assert {"effect", "evidence", "suggestion"} == set(found[0])
        if found[0]["effect"] == "non-white innovations":
            v = est._state.views
            assert v.resid_lag[0] / v.resid_var[0] > RHO_LIMIT
    assert len(missed) <= 1, missed


def test_no_check_judges_a_diverged_or_unexcited_estimate():
    est = make("chebyshev_rls")
    est.run(np.full(3000, 2e-3), np.zeros(3000), np.full(3000, 0.05))
    assert est.health == "unexcited" and est.adequacy == []
    assert "may not fit" not in est.health_reason
    assert math.isfinite(est._state.views.resid_var[0])
