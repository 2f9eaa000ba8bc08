"""The estimator core: declared state, settable attributes that the kernels read, rejected samples
that leave no trace, input checks, and a registry that a new estimator joins with one class."""

import math
import re

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley._state import Layout
from huntcrossley.estimators import ESTIMATORS, Estimator, make, register
from huntcrossley.estimators.policy import REJECTED, USED

SMALL = {"lm": {"window": 30}, "gradient_descent": {"window": 30}}


def record(n=400):
    t = np.arange(n) * 1e-3
    d = 0.055 + 0.025 * np.sin(2 * t) + 0.01 * np.sin(7.3 * t)
    dd = 0.05 * np.cos(2 * t) + 0.073 * np.cos(7.3 * t)
    return d, dd, d**1.5 * (300.0 + 122.0 * dd)


def fresh(name):
    return make(name, **SMALL.get(name, {}))


def test_layout_lays_fields_out_in_one_buffer():
    layout = Layout("Probe", __name__, theta=("p",), P=("p", "p"), work=(2, "p"), tag=(3,),
                    scratch=("work",), settings=("lam", "q"))
    state = layout.allocate(p=4)
    s = state.views
    assert s.theta.shape == (4,) and s.P.shape == (4, 4) and s.work.shape == (2, 4)
    for view in s:
        assert np.shares_memory(view, state.buffer)
    assert len(state.buffer) == 4 + 16 + 8 + 3 + 2
    # the scratch lies after the state proper, which is what a snapshot holds
    assert len(state.persistent) == 4 + 16 + 3 + 2
    assert not np.shares_memory(state.persistent, s.work)
    state.configure(lam=0.99, q=1e-3)
    assert state.settings == {"lam": 0.99, "q": 1e-3}
    views, settings = layout.unpack(state.buffer, 4)  # the kernels' view of the same buffer
    s.P[1, 2] = 7.0
    assert views.P[1, 2] == 7.0 and settings.lam == 0.99
    with pytest.raises(TypeError, match="needs sizes"):
        layout.allocate()
    # pickled, the views are made again on the buffer, not copied beside it
    import pickle

    again = pickle.loads(pickle.dumps(state))
    np.testing.assert_array_equal(again.buffer, state.buffer)
    assert all(np.shares_memory(view, again.buffer) for view in again.views)
    again.views.P[1, 2] = 8.0
    assert layout.unpack(again.buffer, 4)[0].P[1, 2] == 8.0 and s.P[1, 2] == 7.0
    assert again.settings == {"lam": 0.99, "q": 1e-3} and len(again.persistent) == len(state.persistent)
    from huntcrossley._state import _restore_state

    with pytest.raises(InputError, match="is not the one the state was pickled with"):
        _restore_state(layout.key, (4,), state.buffer[:-1], layout.fingerprint)
    with pytest.raises(InputError, match="cannot be imported here"):
        _restore_state(("no_such_module_here", "Probe"), (4,), state.buffer, layout.fingerprint)
    # the same name and size, the fields in another order (a module edited, then reloaded)
    blob = pickle.dumps(state)
    Layout("Probe", __name__, P=("p", "p"), theta=("p",), work=(2, "p"), tag=(3,),
           scratch=("work",), settings=("lam", "q"))
    try:
        with pytest.raises(InputError, match="its fields or their order differ"):
            pickle.loads(blob)
    finally:
        Layout("Probe", __name__, theta=("p",), P=("p", "p"), work=(2, "p"), tag=(3,),
               scratch=("work",), settings=("lam", "q"))


def settable(est):
    """A plausible new estimate for ``est``'s own parametrisation."""
    if est.name == "haddadi":
        return np.array([math.log(250.0), 0.3, 1.4])
    if est.parameter_names == ("K", "B", "n"):
        return np.array([250.0, 90.0, 1.4])
    return np.linspace(1.0, 2.0, len(est.theta))


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_setting_theta_sets_what_predict_and_update_use(name):
    d, dd, f = record()
    est = fresh(name)
    est.run(d, dd, f)
    est.theta = settable(est)
    np.testing.assert_allclose(est.theta, settable(est), rtol=1e-12)
    for sample in [(0.07, 0.03), (0.05, -0.04)]:
        expected = est.predict(*sample)
        est.update(sample[0], sample[1], 1.0)
        assert est.last_prediction == expected  # the update saw the value that was set


@pytest.mark.parametrize("name", [n for n in ESTIMATORS if hasattr(make(n), "P")])
def test_setting_the_covariance_is_what_the_next_update_uses(name):
    d, dd, f = record()
    a, b = fresh(name), fresh(name)
    a.run(d, dd, f)
    b.run(d, dd, f)
    b.P = 4.0 * a.P
    before = a.theta.copy()
    sample = (0.07, 0.03, (1 + 1e-7) * 0.07**1.5 * (300.0 + 122.0 * 0.03))  # the law, a hair high
    assert a.update(*sample) and b.update(*sample)
    step_a, step_b = a.theta - before, b.theta - before
    if hasattr(a, "x"):
        # the joint filters: four times the prior uncertainty, a larger innovation covariance
        assert b.S[0, 0] > a.S[0, 0] > 0.0 and not np.allclose(step_a, step_b)
    else:
        # one force measurement: the step is P- phi err / (r + phi^T P- phi), and P- (forgetting
        # along phi included) scales with P, so b's step is a's times 4 (r + v) / (r + 4 v), in (1, 4)
        # (Haddadi's B/K, held out of its regression while the rate has barely varied, moves in
        # neither)
        moved = step_a != 0.0
        assert moved.sum() >= 2 and np.array_equal(step_b[~moved], step_a[~moved])
        ratio = step_b[moved] / step_a[moved]
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-6)
        assert 1.0 < ratio[0] < 4.0


@pytest.mark.parametrize("value,what", [([[1.0, 2.0], [3.0, 4.0]], "shape"),
                                        ("P", "shape|numbers"), (None, "shape|numbers")])
def test_bad_sets_are_refused_with_the_reason(value, what):
    est = make("chebyshev_kf")
    before = est.P.copy()
    with pytest.raises(InputError, match=what):
        est.P = value
    np.testing.assert_array_equal(est.P, before)


def test_a_covariance_must_be_symmetric_positive_definite():
    est = make("ekf")
    with pytest.raises(InputError, match="symmetric"):
        est.P = np.triu(np.ones((5, 5)))
    with pytest.raises(InputError, match="positive definite"):
        est.P = -np.eye(5)
    with pytest.raises(InputError, match="finite"):
        est.theta = [300.0, math.nan, 1.5]


IMPLAUSIBLE = [(150.0, 0.1, 1.0), (0.05, 2e4, 1.0), (0.05, 0.1, 2e9)]


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_a_rejected_sample_leaves_no_trace(name):
    d, dd, f = record()
    est = fresh(name)
    est.run(d, dd, f)
    before = est._state.snapshot()
    for sample in IMPLAUSIBLE:
        assert est.update(*sample) is False
    assert est.counts["rejected"] >= len(IMPLAUSIBLE)
    np.testing.assert_array_equal(est._state.snapshot(), before)
    # an update the kernel starts on and then refuses: one that would overflow (the linear
    # methods), or step out of the plausibility box (the joint Kalman filters: a 0.9 GN force at
    # 1 um asks for K ~ 1e18)
    if hasattr(est, "x"):
        est.P = np.eye(5) * 1e6
        sample = (1e-6, 0.0, 9e8)
    elif hasattr(est, "P"):
        est.P = (np.eye(len(est.P)) + np.ones_like(est.P)) * 1e300
        sample = (0.06, 0.01, 5.0)
    else:
        return
    before = est._state.snapshot()
    rejected, gated = est.counts["rejected"], est.counts["gated"]
    assert est.update(*sample) is False
    assert est.counts["rejected"] + est.counts["gated"] == rejected + gated + 1
    np.testing.assert_array_equal(est._state.snapshot(), before)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_a_restored_snapshot_replays_to_the_same_estimate(name):
    """The state proper holds all that decides what comes next (Haddadi's partial start and its
    rates' sums included): a snapshot restored and fed the same samples ends where the first pass
    did."""
    t = np.arange(3000) * 1e-3
    d_in, dd_in, f_in = in_and_out_of_contact(3000)
    d = np.concatenate([0.005 + 0.005 * t, d_in])  # a press at one rate, then in and out
    dd = np.concatenate([np.full_like(t, 0.005), dd_in])
    f = np.concatenate([d[:3000] ** 1.5 * (300.0 + 122.0 * 0.005), f_in])
    est = make(name)
    est.run(d[:2500], dd[:2500], f[:2500])
    if name == "haddadi":
        assert est._state.views.partial[0] == 1.0  # B/K held out at the snapshot
    snapshot = est._state.snapshot()
    est.run(d[2500:], dd[2500:], f[2500:])
    first = est.model().copy()
    est._state.restore(snapshot)
    est.run(d[2500:], dd[2500:], f[2500:])
    np.testing.assert_array_equal(est.model(), first)


def in_and_out_of_contact(n=6000):
    """Three 2 s periods of a press that leaves the material for 40 % of each, ending in
    contact."""
    t = np.arange(n) * 1e-3
    d = 0.01 + 0.03 * np.sin(np.pi * t)
    dd = 0.03 * np.pi * np.cos(np.pi * t)
    return d, dd, np.where(d > 0, np.clip(d, 0, None) ** 1.5 * (300.0 + 122.0 * dd), 0.0)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_out_of_contact_health_stays_what_the_last_contact_made_it(name):
    """A tool lifted off the material is no fault: a second out of contact after a record that
    goes in and out leaves health and its reason as they were (it said "rejecting" once most
    recent samples were out of contact); samples that are not finite still count."""
    d, dd, f = in_and_out_of_contact()
    est = make(name)
    est.run(d, dd, f)
    before = (est.health, est.health_reason)
    assert est.counts["out-of-contact"] > 2000
    lifted = np.full(1000, -0.01)
    est.run(lifted, np.zeros(1000), np.zeros(1000))
    assert (est.health, est.health_reason) == before
    est.run(np.full(1000, -0.01), np.zeros(1000), np.full(1000, np.nan))  # a blank force, lifted
    assert (est.health, est.health_reason) == before
    est.run(np.full(1000, np.nan), np.zeros(1000), np.zeros(1000))
    assert est.health == "rejecting" and "% skipped (not finite)" in est.health_reason


@pytest.mark.parametrize("name", ["lm", "haddadi"])
def test_diverged_is_a_prediction_error_ten_times_the_force(name):
    """The rule in the units of the method's errors: forces for LM, relative errors (of ln F)
    for Haddadi, whose RMS force of a few newtons says nothing of them."""
    d, dd, f = record()
    est = make(name)
    est.run(d, dd, f)
    v = est._state.views
    # Haddadi's error e in ln F is a prediction off by a factor e^e: e^e - 1 times the force
    rms = (lambda ratio: math.log1p(ratio)) if name == "haddadi" else (
        lambda ratio: ratio * math.sqrt(v.force_var[0]))
    v.resid_var[0] = rms(9.9) ** 2
    assert est.health != "diverged"
    v.resid_var[0] = rms(11.0) ** 2
    unit = "force (RMS in ln F)" if name == "haddadi" else "RMS force"
    assert (est.health, est.health_reason) == ("diverged", f"its prediction error is 11 times the {unit}")


def test_a_record_out_of_contact_only_says_so():
    est = make("lm")
    est.run(np.full(50, -0.01), np.zeros(50), np.zeros(50))
    assert (est.health, est.health_reason) == ("converging", "no sample in contact yet")


def test_haddadi_on_millinewton_forces_is_not_called_diverged():
    """Haddadi's prediction errors are of ln F, relative already: compared with the RMS force in
    N they called every contact of a few millinewtons diverged (a stiff-exponent gel, n = 2.5,
    at 2 mm: forces under 1 mN); noise-free, every interval holds the truth."""
    t = np.arange(10000) * 1e-3
    d = 0.002 + 0.0005 * np.sin(2 * np.pi * t)
    dd = 0.0005 * 2 * np.pi * np.cos(2 * np.pi * t)
    est = make("haddadi")
    est.run(d, dd, d**2.5 * (5e3 + 200.0 * dd))
    assert est.health == "converged", est.health_reason
    intervals = est.interval()
    for name, truth, width in (("K", 5e3, 0.01), ("B", 200.0, 0.1), ("n", 2.5, 0.001)):
        lo, hi = intervals[name]
        assert lo <= truth <= hi and hi - lo < 2 * width * truth, (name, lo, hi)
    assert est.n == pytest.approx(2.5, rel=1e-3)


@pytest.mark.parametrize("bad", [None, "0.05", [0.05], np.array([0.05, 0.1]), True, object()])
def test_update_takes_numbers_only(bad):
    est = make("lm")
    with pytest.raises(InputError, match="real number"):
        est.update(bad, 0.0, 1.0)
    with pytest.raises(InputError, match="real number"):
        est.update(0.05, 0.0, bad)
    assert sum(est.counts.values()) == 0
    assert est.update(np.float32(0.05), 0, np.array(1.0)) is True  # numpy scalars are numbers


def test_an_estimate_of_negative_stiffness_is_not_called_converged():
    """The force's sign flipped (a load cell reading compression as negative): lm fits the law
    exactly, K = -300, and says that no contact has it; bayes, centred on 0, says so without an
    infinite percentage."""
    t = np.arange(0, 2, 1e-3)
    d = 0.005 * (1 - np.cos(2 * np.pi * t)) / 2 + 1e-4
    dd = np.gradient(d, t)
    force = -d**1.5 * (300.0 + 122.0 * dd)
    est = make("lm")
    est.run(d, dd, force)
    assert est.K == pytest.approx(-300.0, rel=1e-6)
    assert est.health == "diverged" and "K = -300 is below zero" in est.health_reason
    est = make("bayes")
    est.run(d, dd, -force)
    est.run(d, dd, force)
    assert "inf %" not in est.health_reason


def test_a_record_of_anything_but_real_numbers_and_a_bad_make_are_refused_as_input_errors():
    est = make("lm")
    for bad in ([0.01 + 1j], [None], [True]):  # complex, None (not NaN), booleans
        with pytest.raises(InputError, match="d must be an array of real numbers"):
            est.run(bad, [0.0], [1.0])
    assert sum(est.counts.values()) == 0
    with pytest.raises(InputError, match="d is beyond the float range"):
        est.update(10**400, 0.0, 1.0)
    with pytest.raises(InputError, match="unknown method"):
        make(["lm"])
    with pytest.raises(InputError, match="lm has no setting 'bogus'; its settings: theta0, window"):
        make("lm", bogus=1)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_predict_of_nan_or_infinity_is_nan(name):
    est = make(name)
    assert math.isnan(est.predict(math.nan, 0.0)) and math.isnan(est.predict(0.05, math.nan))
    for d, dd in ((math.inf, 0.0), (-math.inf, 0.0), (0.05, math.inf), (0.05, -math.inf)):
        assert math.isnan(est.predict(d, dd)), (d, dd)
    assert est.predict(-0.01, 0.0) == 0.0


class MeanStiffness(Estimator):
    """A small estimator for the registry test: n and B known (1.5 and 0), K the least-squares
    ratio ``sum(F d^1.5) / sum(d^3)`` of the samples so far, in plain Python."""

    name = "mean_stiffness_test"
    description = "K by least squares with n = 1.5 and B = 0 known"
    figure = 2
    parameter_names = ("K", "B", "n")
    layout = Layout("MeanStiffnessState", __name__, theta=(3,), sums=(2,))

    def _init_state(self):
        self._state = self.layout.allocate()
        self._state.views.theta[:] = [1.0, 0.0, 1.5]
        self._step = self._python_step

    @property
    def theta(self):
        return self._state.views.theta

    def _python_step(self, d, dd, force):
        if not (math.isfinite(d) and math.isfinite(force)):
            return 1, math.nan
        if d <= 0:
            return 2, 0.0
        predicted = self._predict(d, dd)
        s = self._state.views
        s.sums[:] += [force * d**1.5, d**3]
        s.theta[0] = s.sums[0] / s.sums[1]
        return 0, predicted

    def _run(self, d, dd, force, theta_hist, predicted, status):
        for k in range(len(d)):
            status[k], predicted[k] = self._python_step(d[k], dd[k], force[k])
            theta_hist[k] = self.theta

    def _predict(self, d, dd):
        return self.theta[0] * d**1.5 if d > 0 else 0.0


@pytest.fixture
def extra_estimator():
    register(MeanStiffness)
    yield MeanStiffness
    del ESTIMATORS[MeanStiffness.name]


def test_a_registered_estimator_joins_the_study_the_figures_and_the_report(extra_estimator, tmp_path):
    from huntcrossley.experiments.comparison import compare, format_table
    from huntcrossley.experiments.scenarios import COMPARISON
    from huntcrossley.report import figures, reproduce

    setup = COMPARISON.with_(duration=2.0, noise_force=0.0, noise_position=0.0, noise_velocity=0.0)
    traj, results = compare(setup, ["haddadi", extra_estimator.name])
    r = results[extra_estimator.name]
    # K of the n = 1.5, B = 0 fit, computed independently over the whole record
    K = np.sum(traj.force * traj.d**1.5) / np.sum(traj.d**3)
    assert r.stats["K"]["mean"] == pytest.approx(K, rel=0.05)
    assert extra_estimator.name in format_table(results, setup)
    assert figures.figure_2(traj, results, setup) is not None
    ex = reproduce.exp_comparison(tmp_path, quick=True)
    assert extra_estimator.name in [row[0] for row in ex.rows]
    assert make(extra_estimator.name).defaults() == {}


def test_registry_metadata_is_complete():
    from huntcrossley import paper

    for name, cls in ESTIMATORS.items():
        assert cls.name == name and cls.description
        assert cls.paper_row is None or cls.paper_row in paper.TABLE_I
        assert cls.figure in (2, 3, None)
        assert cls.variant_of is None or cls.variant_of in ESTIMATORS
    assert list(ESTIMATORS)[:8] == ["haddadi", "quadpoly", "chebyshev_rls", "chebyshev_kf",
                                    "gradient_descent", "lm", "ekf", "ukf"]  # Table I's order
    assert ESTIMATORS["ekf_paper"].defaults()["log_params"] is False
    assert USED == 0 and REJECTED == 4


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_the_exported_model_renders_what_the_estimator_predicts(name):
    d, dd, f = record(1000)
    est = fresh(name)
    est.run(d, dd, f)
    model = est.model()
    depths, rates = np.array([0.04, 0.06, 0.08]), np.array([0.02, -0.03, 0.0])
    rendered = est.model_forces(model, depths, rates)
    if name == "quadpoly":  # exported as the K, B, n its polynomials imply, not the polynomials
        np.testing.assert_allclose(rendered, depths**est.n * (est.K + est.B * rates), rtol=1e-12)
    else:
        np.testing.assert_allclose(rendered, [est.predict(a, b) for a, b in zip(depths, rates, strict=True)],
                                   rtol=1e-12)


def test_a_compiled_driver_steps_any_estimator_through_its_kernels():
    from numba import njit

    @njit
    def drive(step, args, export, export_args, d, dd, f, model):
        used = 0
        for k in range(d.shape[0]):
            status, _ = step(*args, d[k], dd[k], f[k])
            used += status == 0
        export(*export_args, model)
        return used

    d, dd, f = record(300)
    for name in ("chebyshev_kf", "lm", "ekf"):
        a, b = fresh(name), fresh(name)
        model = np.zeros(a.model_length())
        used = drive(*a.step_kernel, *a.model_kernel, d, dd, f, model)
        b.run(d, dd, f)
        assert used == b.counts["used"] > 0
        np.testing.assert_array_equal(a.theta, b.theta)
        np.testing.assert_array_equal(model, b.model())


@pytest.mark.parametrize("name,settings,needle", [
    ("lm", {"max_iter": 10**19}, "max_iter must be from 1 to 2147483647"),
    ("gradient_descent", {"iterations": 2**63}, "iterations must be from 1 to 2147483647"),
    ("lm", {"window": None}, "window must be a whole number, got None"),
    ("chebyshev_rls", {"terms": [3]}, "terms must be a whole number, got [3]"),
    ("lm", {"window": 1e300}, "window must be from 1 to 2147483647"),
    ("lm", {"min_samples": 600}, "min_samples (600) exceeds the window (500 samples)"),
])
def test_counts_beyond_what_the_loops_hold_are_refused(name, settings, needle):
    """A count a compiled loop would overflow (it ran no iteration and reported an estimate), a
    count that is not a number, and a window too short to ever solve, are refused by name."""
    with pytest.raises(InputError, match=re.escape(needle)):
        make(name, **settings)


@pytest.mark.parametrize("name,settings,needle", [
    ("ekf", {"p0": (0.0, 0.0, 0.0)}, "p0_log must be positive"),
    ("ukf", {"scale_free": False, "p0": (0.0,) * 5}, "p0 must be positive"),
    ("ekf", {"dt": True}, "dt must be a number, got True"),
    ("ekf", {"scale_free": False, "theta0": "abc"}, "theta0 must be numbers, got 'abc'"),
    ("lm", {"window": "500"}, "window must be a whole number, got '500'"),
    ("haddadi", {"forgetting": "0.99"}, "forgetting must be a number, got '0.99'"),
    ("haddadi", {"theta0": ["1", "2", "1.5"]}, "theta0 must be numbers"),
    ("ukf", {"alpha": 1e10}, "alpha must be in (0, 1]"),
])
def test_settings_that_would_break_a_read_out_later_are_refused_now(name, settings, needle):
    """A zero prior variance (the filter's P singular: health raised LinAlgError), a bool for a
    number, text for an array or a number (``float("500")`` would take it), a sigma-point spread
    beyond the state's own (alpha 1e10: the interval then excluded the estimate)."""
    with pytest.raises(InputError, match=re.escape(needle)):
        make(name, **settings)


@pytest.mark.parametrize("name,setting", [("ekf", "log_params"), ("ukf", "use_rate"),
                                          ("ekf", "scale_free"), ("bayes", "positive"),
                                          ("lm", "strict")])
@pytest.mark.parametrize("value", ["no", math.nan, [1.0], 2])
def test_a_flag_takes_true_or_false_not_anything_truthy(name, setting, value):
    """``bool("no")`` is True: a flag given text, a NaN or a list would have been switched on."""
    with pytest.raises(InputError, match=f"{setting} must be true or false"):
        make(name, **{setting: value})


@pytest.mark.parametrize("name,settings,needle", [
    ("ukf", {"beta": math.nan}, "beta must be finite"),
    ("ukf", {"kappa": math.inf}, "kappa must be finite"),
    ("haddadi", {"theta0": (math.nan, 0.0, 1.0)}, "theta0 has 1 non-finite value(s)"),
    ("haddadi", {"theta0": [0.0, "x", 1.0]}, "theta0 must be numbers"),
])
def test_non_finite_settings_are_refused_not_carried_into_the_state(name, settings, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        make(name, **settings)


def test_a_flag_takes_numpys_booleans_and_integers_0_and_1():
    assert make("ekf", log_params=np.bool_(False)).log_params is False
    assert make("ekf", use_rate=np.int64(1)).use_rate is True


@pytest.mark.parametrize("name,settings,needle", [
    ("bayes", {"forgetting": True}, "forgetting must be a number, got True"),
    ("bayes", {"forgetting": "x"}, "forgetting must be a number, got 'x'"),
    ("bayes", {"identify_ratio": None}, "identify_ratio must be a number, got None"),
    ("haddadi", {"theta0": 1.0}, "theta0 must have 3 entries [ln K, B/K, n], got 1.0"),
    ("haddadi", {"theta0": np.ones((3, 3))}, "theta0 must have 3 entries [ln K, B/K, n], got shape (3, 3)"),
])
def test_a_setting_of_the_wrong_kind_is_refused_in_one_line(name, settings, needle):
    with pytest.raises(InputError) as caught:
        make(name, **settings)
    assert str(caught.value) == needle


def test_a_kalman_state_beyond_the_float_range_is_refused_after_a_run():
    """theta is set in the filter's scaled parameters: 1e300 times the scale overflows there."""
    t = np.arange(2000) * 1e-3
    d, dd = 0.03 + 0.01 * np.sin(3 * t), 0.03 * np.cos(3 * t)
    est = make("ekf")
    est.run(d, dd, d**1.5 * (300.0 + 122.0 * dd))
    before = est.theta
    with pytest.raises(InputError, match="beyond the float range in the filter's scaled parameters"):
        est.theta = [1e300, 1e300, 1e300]
    np.testing.assert_array_equal(est.theta, before)


@pytest.mark.parametrize("name", ["gradient_descent", "lm"])
@pytest.mark.parametrize("theta0", [(-1.0, 1.0, 1.0), (300.0, -122.0, 1.5), (300.0, 122.0, 0.0),
                                    (1e16, 122.0, 1.5)])
def test_a_start_outside_the_plausibility_box_is_refused(name, theta0):
    with pytest.raises(InputError, match=r"theta0 must have K and B from 0 to 1e\+15 and n from 0.01 to 10"):
        make(name, theta0=theta0)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_an_interval_of_the_wrong_kind_is_refused_alike_by_every_estimator(name):
    t = np.arange(1500) * 1e-3
    d, dd = 0.03 + 0.01 * np.sin(3 * t), 0.03 * np.cos(3 * t)
    est = make(name)
    est.run(d, dd, d**1.5 * (300.0 + 122.0 * dd))
    for level, needle in ((None, "level must be a number, got None"), ("0.95", "level must be a number"),
                          (True, "level must be a number, got True"), (1.5, "level must lie in (0, 1)")):
        with pytest.raises(InputError, match=re.escape(needle)):
            est.interval(level)
        with pytest.raises(InputError, match=re.escape(needle)):
            est.force_interval(0.03, 0.0, level)
    for d_bad in (None, "0.05", True):
        with pytest.raises(InputError, match="d must be a"):
            est.force_interval(d_bad, 0.0)


@pytest.mark.parametrize("name", ["chebyshev_kf", "chebyshev_rls"])
def test_a_regression_set_beyond_the_plausibility_bound_says_diverged(name):
    """theta set to 1e300: it predicts 4e299 N where the truth is a few N, and every sample is then
    rejected as implausible; the health is "diverged" (it said "rejecting")."""
    t = np.arange(4000) * 1e-3
    d, dd = 0.05 + 0.02 * np.sin(3 * t), 0.06 * np.cos(3 * t)
    est = make(name)
    est.run(d[:500], dd[:500], d[:500] ** 1.5 * (300.0 + 122.0 * dd[:500]))
    est.theta = [1e300] * len(est.theta)
    est.run(d, dd, d**1.5 * (300.0 + 122.0 * dd))
    assert est.health == "diverged"
    assert est.health_reason.startswith("a coefficient of the estimate, 1e+300, is beyond the plausibility "
                                        "bound 1e+15")
