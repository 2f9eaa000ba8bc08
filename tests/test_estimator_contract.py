"""The estimator contract (docs/estimators.md): every registered estimator, and the example written
to the contract alone (examples/custom_estimator.py), goes through the section III study, the
material battery, the compiled teleoperation loop, health and the model export.

The example estimates K and B for a known exponent; its numbers are checked against the material
the records were made from (K = 300, B = 122, n = 1.5), not against what the code reports elsewhere.
"""

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from huntcrossley.estimators import ESTIMATORS, ORDER, Estimator, estimator_health, make, register

EXAMPLE_PATH = Path(__file__).resolve().parents[1] / "examples" / "custom_estimator.py"
EXAMPLE = "known_exponent"
NAMES = list(ORDER) + [EXAMPLE]
HEALTH = {"converging", "converged", "partial", "unexcited", "rejecting", "diverged"}
K, B, N = 300.0, 122.0, 1.5


def _import_example():
    spec = importlib.util.spec_from_file_location("custom_estimator_example", EXAMPLE_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def example():
    module = _import_example()
    yield module
    ESTIMATORS.pop(EXAMPLE, None)
    sys.modules.pop("custom_estimator_example", None)


def record(n=3000, dt=1e-3):
    t = np.arange(n) * dt
    d = 0.1 + 0.05 * np.sin(2.0 * math.pi * 0.5 * t)
    dd = 0.05 * math.pi * np.cos(2.0 * math.pi * 0.5 * t)
    return d, dd, d**N * (K + B * dd)


def test_the_example_registers_with_one_call_after_the_built_in_order(example):
    assert list(ESTIMATORS)[:len(ORDER)] == list(ORDER)
    assert list(ESTIMATORS)[-1] == EXAMPLE
    cls = ESTIMATORS[EXAMPLE]
    # written to the contract only: none of the built-in families' private hooks
    for hook in ("_init_state", "_run", "_predict", "_has_estimate", "_excitation"):
        assert hook not in vars(cls), hook
    assert register(cls) is cls and list(ESTIMATORS)[-1] == EXAMPLE  # registering twice: a no-op


def test_registration_order_does_not_depend_on_import_order():
    code = ("import huntcrossley.estimators.ukf, huntcrossley.estimators.haddadi\n"
            "from huntcrossley.estimators import ESTIMATORS, ORDER\n"
            "print(list(ESTIMATORS) == list(ORDER))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True"]


def test_the_example_learns_the_material(example):
    d, dd, f = record()
    est = make(EXAMPLE)
    hist = est.run(d, dd, f)
    # the RLS solution of a noise-free record of the law is the material itself
    assert est.K == pytest.approx(K, rel=1e-6) and est.B == pytest.approx(B, rel=1e-6)
    assert est.n == N and hist.K[-1] == pytest.approx(K, rel=1e-6)
    assert est.predict_force(0.07, 0.02) == pytest.approx(0.07**N * (K + B * 0.02), rel=1e-6)
    assert est.predict(0.07, 0.02) == est.predict_force(0.07, 0.02)
    assert est.predict_force(-0.01, 0.0) == 0.0 and math.isnan(est.predict_force(math.nan, 0.0))
    # a spike is rejected by the policy the base wraps around the method
    before = est.theta
    assert est.update(0.1, 0.0, 1e6) is False and est.counts["rejected"] >= 1
    np.testing.assert_array_equal(est.theta, before)
    # theta is a copy (as for every estimator): changing it changes nothing
    theta = est.theta
    theta[0] = 0.0
    assert est.K == pytest.approx(K, rel=1e-6)
    est.theta = [200.0, 100.0, N]
    assert est.K == 200.0


@pytest.mark.parametrize("name", NAMES)
def test_model_health_and_step_kernel(example, name):
    d, dd, f = record(2500)
    est = make(name)
    est.run(d[:2000], dd[:2000], f[:2000])
    step, args = est.step_kernel
    for k in range(2000, 2500):  # the compiled step, as a compiled driver calls it
        status, predicted = step(*args, float(d[k]), float(dd[k]), float(f[k]))
        assert 0 <= status <= 4 and (math.isfinite(predicted) or status != 0)
    assert sum(est.counts.values()) == 2500
    model = est.model()
    assert model.shape == (est.model_length(),) and np.all(np.isfinite(model))
    export, export_args = est.model_kernel
    out = np.zeros(est.model_length())
    export(*export_args, out)
    np.testing.assert_array_equal(out, model)
    health, why = estimator_health(est)
    assert health in HEALTH and why
    theta = est.theta
    theta[:] = 12345.0
    assert not np.any(est.theta == 12345.0)  # theta is a copy for every estimator


@pytest.mark.parametrize("name", NAMES)
def test_every_estimator_pickles_and_goes_on_as_the_original(example, name):
    import copy
    import pickle

    d, dd, f = record(3000)
    est = make(name)
    est.run(d[:1500], dd[:1500], f[:1500])
    est.note = math.sqrt  # an attribute of the user's that is a function is kept
    twins = [pickle.loads(pickle.dumps(est)), copy.deepcopy(est)]
    for twin in twins:  # bound to their own buffers, both the step and the export
        assert twin._state.buffer is not est._state.buffer and twin.note is math.sqrt
        assert twin.step_kernel[1][0] is twin._state.buffer
        assert twin.model_kernel[1][0] is twin._state.buffer
    # sample by sample (the bound step) and then as a record
    here = [est.update(float(d[k]), float(dd[k]), float(f[k])) for k in range(1500, 1700)]
    rest = est.run(d[1700:], dd[1700:], f[1700:])
    for twin in twins:
        assert [twin.update(float(d[k]), float(dd[k]), float(f[k])) for k in range(1500, 1700)] == here
        got = twin.run(d[1700:], dd[1700:], f[1700:])
        np.testing.assert_array_equal(got.theta, rest.theta)
        np.testing.assert_array_equal(got.predicted, rest.predicted)
        assert twin.counts == est.counts and estimator_health(twin) == estimator_health(est)


def test_a_pickled_estimator_goes_on_in_another_process(tmp_path):
    import pickle

    d, dd, f = record(3000)
    est = make("ekf")
    est.run(d[:1500], dd[:1500], f[:1500])
    (tmp_path / "ekf.pickle").write_bytes(pickle.dumps(est))
    np.save(tmp_path / "rest.npy", np.stack([d[1500:], dd[1500:], f[1500:]]))
    code = ("import pickle, sys, numpy as np; p = sys.argv[1]; "
            "est = pickle.loads(open(p + '/ekf.pickle', 'rb').read()); "
            "d, dd, f = np.load(p + '/rest.npy'); np.save(p + '/theta.npy', est.run(d, dd, f).theta)")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    here = est.run(d[1500:], dd[1500:], f[1500:]).theta
    np.testing.assert_array_equal(np.load(tmp_path / "theta.npy"), here)


@pytest.fixture(scope="module")
def study(example):
    from huntcrossley.experiments.comparison import compare
    from huntcrossley.experiments.scenarios import COMPARISON

    setup = COMPARISON.with_(duration=2.0, noise_force=0.0, noise_position=0.0, noise_velocity=0.0)
    return (setup, *compare(setup, NAMES))


@pytest.mark.parametrize("name", NAMES)
def test_every_estimator_goes_through_compare(study, name):
    setup, traj, results = study
    r = results[name]
    assert r.name == name and r.health in HEALTH
    assert sum(r.counts.values()) == len(traj.t)
    if name == EXAMPLE:  # noise-free, the exponent known (the paper's 1.5): K and B found exactly
        assert setup.n == N
        assert r.stats["K"]["mean"] == pytest.approx(setup.K, rel=1e-3)
        assert r.stats["B"]["mean"] == pytest.approx(setup.B, rel=1e-3)


@pytest.mark.parametrize("name", NAMES)
def test_every_estimator_goes_through_the_battery(example, name):
    from huntcrossley.experiments.battery import run_case, select_cases

    case = select_cases("paper")[0]
    r = run_case(name, case)
    assert r.method == name and r.health in HEALTH and isinstance(r.passed, bool)
    assert sum(r.counts.values()) == int(round(case.duration * 1000.0))
    if name == EXAMPLE:
        assert r.passed, r.why
        assert r.estimate["K"] == pytest.approx(case.K, rel=1e-3)
        assert r.estimate["B"] == pytest.approx(case.B, rel=1e-3)


@pytest.mark.parametrize("name", NAMES)
def test_every_estimator_drives_the_compiled_teleoperator(example, name):
    from huntcrossley.teleop import simulate_teleop
    from huntcrossley.teleop.setup import TELEOP

    run = simulate_teleop(TELEOP.with_(estimator=name, duration=0.5))
    assert len(run.t) == int(round(0.5 / TELEOP.dt))
    assert np.all(np.isfinite(run.models))
    assert run.summary()["estimator"] == name


def test_an_estimator_without_the_contract_says_what_it_lacks():
    class Nothing(Estimator):
        name = "nothing"

    with pytest.raises(NotImplementedError, match="layout, initialise, predict_kernel"):
        Nothing()


def test_the_example_runs_as_a_script():
    out = subprocess.run([sys.executable, str(EXAMPLE_PATH)], capture_output=True, text=True,
                         timeout=1200)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert [line.split()[0] for line in lines] == ["compare", "compare", "battery", "teleop",
                                                   "health", "model"]
    assert "paper: pass" in lines[2]


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_the_scale_free_settings_have_their_own_names(name):
    d, dd, f = record(1500)
    new = make(name, p0_log=(2.0, 3.0, 0.2), q_log=(1e-9, 1e-9, 1e-10), r_rel=(2e-3, 1e-5, 2e-3))
    old = make(name, p0=(2.0, 3.0, 0.2), q=(1e-9, 1e-9, 1e-10), r=(2e-3, 1e-5, 2e-3))
    assert new.p0_log.tolist() == [2.0, 3.0, 0.2] and new.r_rel.tolist() == [2e-3, 1e-5, 2e-3]
    a, b = new.run(d, dd, f), old.run(d, dd, f)
    np.testing.assert_array_equal(a.theta, b.theta)  # the old names mean the same settings
    from huntcrossley import InputError

    with pytest.raises(InputError, match="r_rel and r are the same setting"):
        make(name, r=(1e-3, 1e-5, 1e-3), r_rel=(1e-3, 1e-5, 1e-3))
    with pytest.raises(InputError, match="scale-free settings"):
        make(name, scale_free=False, q_log=(1e-9, 1e-9, 1e-10))
    plain = make(name, scale_free=False)
    assert plain.p0_log is None and len(plain.p0) == 5


def test_a_step_that_is_not_compiled_is_named_as_such():
    from huntcrossley._state import Layout

    class PythonStep(Estimator):
        name = "python_step"

        def _init_state(self):
            self._state = Layout("PythonStepState", __name__, theta=(3,)).allocate()
            self._step = lambda d, dd, force: (0, 0.0)

    with pytest.raises(TypeError, match="no compiled step kernel: write it to the estimator contract"):
        _ = PythonStep().step_kernel


@pytest.mark.parametrize("name", NAMES)
def test_has_estimate_is_false_until_the_data_gave_one(name, example):
    """Before any sample the state holds the start, no estimate; after a record of the material
    every method holds one (``has_estimate``, which fit and health read)."""
    est = make(name)
    assert est.has_estimate is False
    est.run(*record())
    assert est.has_estimate is True
