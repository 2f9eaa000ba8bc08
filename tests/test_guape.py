"""GuAPE (section IV): the analysis' identities along a trajectory, the convergence guarantee,
and why theta_hat is integrated implicitly."""

import json

import numpy as np
import pytest

from huntcrossley import ChebyshevBasis, InputError
from huntcrossley.cli import main
from huntcrossley.experiments.scenarios import GUAPE
from huntcrossley.experiments.simulate import ChebyshevEnvironment, simulate_guape
from huntcrossley.guape import GuAPE, GuapeGains
from huntcrossley.plant import MassSpringDamper, euler_step

BASIS = ChebyshevBasis(terms=3, n_delta=20.0)
THETA = np.array([4.0263, 4.8316, 0.6902, 1.6374, 1.9649, 0.2807])  # the paper's projection
DEVICE = MassSpringDamper(0.5, 2.0, 5.0)


def walk(steps=3000, theta0=None, gains=None, env_theta=THETA):
    """Step the plant (explicit Euler, as the filters) under GuAPE in a model-class environment,
    yielding the pre-step analysis quantities and the step's control."""
    ctrl = GuAPE(DEVICE.a1, DEVICE.a2, DEVICE.b, basis=BASIS, x_e=GUAPE.x_e,
                 theta0=1.5 * THETA if theta0 is None else theta0, gains=gains or GuapeGains())
    x = np.zeros(2)
    t = np.arange(steps) * ctrl.dt
    r = GUAPE.command(t)
    for k in range(steps):
        f = float(BASIS.force(env_theta, x[0] - GUAPE.x_e, x[1]))
        pre = {"x": x.copy(), "xr": ctrl.xr.copy(), "theta_hat": ctrl.theta.copy(),
               "varsigma": ctrl.varsigma(x), "W": ctrl.W.copy(), "Q": ctrl.Q.copy(),
               "psi": ctrl.psi.copy(), "M": ctrl.M(), "rate": ctrl.theta_rate(x),
               "z": ctrl.errors(x), "f": f, "r": r[k]}
        pre["u"] = ctrl.step(x, r[k])
        yield ctrl, pre
        euler_step(x, DEVICE.a1, DEVICE.a2, DEVICE.b, pre["u"], f, ctrl.dt)


def test_swapping_identity_varsigma_equals_W_theta_err():
    worst = 0.0
    for _, s in walk():
        expect = s["W"] @ (THETA - s["theta_hat"])
        worst = max(worst, np.max(np.abs(s["varsigma"] - expect)))
    assert worst < 1e-10


@pytest.mark.parametrize("sigma", [0.0, 0.3])
def test_accumulation_identity_psi_equals_Q_theta(sigma):
    worst, scale = 0.0, 0.0
    for _, s in walk(gains=GuapeGains(forgetting=sigma)):
        worst = max(worst, np.max(np.abs(s["psi"] - s["Q"] @ THETA)))
        scale = max(scale, np.max(np.abs(s["psi"])))
    assert scale > 1.0  # data did accumulate
    assert worst < 1e-10 * scale


def test_forgetting_decays_the_accumulation_at_its_rate():
    # out of contact W decays and stops feeding Q, so Q' = -sigma Q: e^(-sigma t) to O(dt)
    gains = GuapeGains(forgetting=0.5)
    ctrl = GuAPE(DEVICE.a1, DEVICE.a2, DEVICE.b, basis=BASIS, x_e=GUAPE.x_e, gains=gains)
    ctrl.Q[:] = np.eye(6)
    ctrl.psi[:] = THETA
    away = np.array([-0.05, 0.0])  # 6 cm above the surface: phi = 0, W stays 0
    for _ in range(2000):
        ctrl.step(away, -0.05)
    np.testing.assert_allclose(np.diag(ctrl.Q), (1 - 0.5e-3) ** 2000, rtol=1e-12)
    assert (1 - 0.5e-3) ** 2000 == pytest.approx(np.exp(-1.0), rel=3e-4)
    np.testing.assert_allclose(ctrl.psi, THETA * (1 - 0.5e-3) ** 2000, rtol=1e-12)


def test_lyapunov_derivative_identity():
    # V2' = z1 z1' + z2 z2' - theta_err^T Gamma_theta^-1 theta_hat', from the plant's own dynamics
    g = GuapeGains()
    w, zeta = g.omega, g.zeta  # the reference model y_r'' = w^2 (r - y_r) - 2 zeta w y_r'
    A_r, B_r = np.array([[0.0, 1.0], [-w**2, -2 * zeta * w]]), np.array([0.0, w**2])
    checked = 0
    for _, s in walk(2000):
        x1, x2 = s["x"]
        yr, yr_d = s["xr"]
        yr_dd = A_r[1] @ s["xr"] + B_r[1] * s["r"]
        x2_dot = -DEVICE.a1 * x1 - DEVICE.a2 * x2 + DEVICE.b * (s["u"] - s["f"])
        z1, z2 = x1 - yr, x2 - (-g.c1 * (x1 - yr) + yr_d)
        z1_dot = x2 - yr_d
        z2_dot = x2_dot - (-g.c1 * z1_dot + yr_dd)
        err = THETA - s["theta_hat"]
        v2_dot = z1 * z1_dot + z2 * z2_dot - err @ s["rate"] / g.gamma_theta
        expected = -g.c1 * z1**2 - g.c2 * z2**2 - err @ s["M"] @ err
        assert np.allclose(s["z"], (z1, z2), rtol=0, atol=1e-15)
        assert v2_dot == pytest.approx(expected, rel=1e-8, abs=1e-12)
        checked += abs(expected) > 1e-6
    assert checked > 1000


def test_guarantee_model_class_environment_converges_within_1_percent():
    env = ChebyshevEnvironment(BASIS, THETA)
    run = simulate_guape(GUAPE, environment=env, theta0=1.5 * THETA)
    s = run.summary()
    assert s["Q_rank"] == 6 and s["M_pd_since"] is not None and s["M_pd_since"] < 1.0
    np.testing.assert_allclose(run.controller.theta, THETA, rtol=0.01)
    # and it is a convergence, not a start near the answer
    assert np.max(np.abs(run.theta_hat[0] / THETA - 1)) == pytest.approx(0.5)


def test_hunt_crossley_environment_settles_and_force_error_vanishes():
    run = simulate_guape(GUAPE)
    last2 = run.t >= run.t[-1] - 2.0
    # over the last 2 s no entry moves by more than 0.5 % of |theta| (beta_2, the least excited,
    # still creeps by about 3 % of its own small value)
    drift = np.ptp(run.theta_hat[last2], axis=0) / np.linalg.norm(run.theta_true)
    assert np.all(drift < 0.005)
    first = run.t < 0.5
    err0 = np.mean((run.force_hat[first] - run.force[first]) ** 2)
    s = run.summary()
    assert s["force_mse"] < 5e-5 and s["force_mse"] < 1e-3 * err0
    assert s["tracking_rmse"] < 1e-3
    assert np.all(np.isfinite(run.theta_hat))


def test_naive_explicit_step_diverges_at_1khz_with_the_papers_gains():
    with pytest.raises(FloatingPointError, match="diverged") as caught:
        simulate_guape(GUAPE.with_(duration=2.0), implicit=False)
    # it says when, and keeps the finite run up to there
    run = caught.value.run
    assert 0 < len(run.t) < 2000 and caught.value.time == pytest.approx(len(run.t) * 1e-3)
    assert f"t = {caught.value.time:.4g} s, step {len(run.t) + 1} of 2000" in str(caught.value)
    assert np.all(np.isfinite(run.x)) and np.all(np.isfinite(run.theta_hat))
    assert len(run.u) == len(run.force_hat) == len(run.t)
    import pickle

    again = pickle.loads(pickle.dumps(caught.value))  # as a sweep's worker would hand it back
    assert str(again) == str(caught.value) and len(again.run.t) == len(run.t)


def test_a_basis_scaled_far_below_the_rates_diverges_saying_so():
    # N_d = 1e-3 /m maps the ~6 cm stroke onto 6e-5 of the basis's interval: the projection's
    # coefficients grow from ~4 to ~1e7 (project(300, 122, 1.5, n_delta=1e-3)), and the loop with them
    from huntcrossley.experiments.simulate import GuapeDiverged

    with pytest.raises(GuapeDiverged, match=r"diverged at t = .* of 1000"):
        simulate_guape(GUAPE.with_(duration=1.0, n_delta=1e-3))


def test_explicit_step_is_fine_when_not_stiff():
    # the same explicit code path is correct with gains for which dt * Gamma_theta * M is small:
    # it differs from the implicit solution only by O(dt)
    gains = GuapeGains(gamma_theta=0.01, gamma_psi=1.0)
    a = simulate_guape(GUAPE.with_(duration=2.0), gains=gains, implicit=False)
    b = simulate_guape(GUAPE.with_(duration=2.0), gains=gains, implicit=True)
    np.testing.assert_allclose(a.controller.theta, b.controller.theta, rtol=1e-3)


@pytest.mark.parametrize("kw,what", [({"lambda_x": 20.0}, "lambda_x"), ({"gamma_psi": -1.0}, "gamma_psi"),
                                     ({"lambda_r": 0.0}, "lambda_r")])
def test_gains_must_have_the_right_sign(kw, what):
    with pytest.raises(InputError, match=what):
        GuAPE(10.0, 4.0, 2.0, gains=GuapeGains(**kw))


@pytest.mark.parametrize("kw,what", [
    ({"damping": -3.0}, "damping must be non-negative"), ({"stiffness": -1.0}, "stiffness must be"),
    ({"prior_scale": 0.0}, "prior_scale must be positive"), ({"depth": -0.01}, "depth must be positive"),
    ({"amplitude": -0.01}, "amplitude must be non-negative"), ({"omegas": (5.0,)}, "omegas must be two"),
    ({"omegas": (5.0, float("nan"))}, "omegas must be two"), ({"omegas": (5.0, True)}, "omegas must be two"),
    ({"omegas": ("5", 13.0)}, "omegas must be two"),
    # (K + B |dd|) d^n at the command's deepest depth 0.0625 m and fastest rate 0.1725 m/s
    ({"K": 1e12}, "1.56e[+]10 N at the command's deepest depth 0.0625 m"),
])
def test_a_guape_setup_refuses_what_it_cannot_run(kw, what):
    with pytest.raises(InputError, match=what):
        GUAPE.with_(**kw)


def test_a_guape_setup_reads_its_frequencies_as_a_tuple():
    assert GUAPE.with_(omegas=[2, 3.5]).omegas == (2.0, 3.5)
    assert hash(GUAPE.with_(omegas=[2, 3.5])) == hash(GUAPE.with_(omegas=(2.0, 3.5)))


def test_guape_cli_json(capsys, tmp_path):
    assert main(["guape", "--duration", "3", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"theta_true", "theta_hat", "force_mse", "tracking_rmse", "M_pd_since"}
    assert out["theta_true"] == pytest.approx(THETA, abs=5e-5)
    assert 0 < out["M_pd_since"] < 3
    assert (tmp_path / "guape.png").exists() and (tmp_path / "guape.svg").exists()
