"""The teleoperation testbed: components that pass packets, channels, any estimator in the loop,
environments, the rendered force that never pulls."""

import json
import math
import re
import warnings

import numpy as np
import pytest

from huntcrossley import ChebyshevBasis, HuntCrossley, InputError
from huntcrossley.estimators import Estimator
from huntcrossley.experiments.scenarios import TELEOP
from huntcrossley.guape import GuAPE, GuapeGains
from huntcrossley.plant import MassSpringDamper
from huntcrossley.teleop import (
    ContactEnvironment,
    Environment,
    environment_kernel,
    simulate_stepwise,
    simulate_teleop,
)
from huntcrossley.teleop.channel import delivery
from huntcrossley.teleop.operator import Operator

BASIS = ChebyshevBasis(terms=3, n_delta=20.0)


def section_vi_reference(setup):
    """Section VI as the paper states it, transcribed independently of the testbed: exact delays
    as index offsets into the histories, GuAPE stepped from Python, the master's forces as
    regressor dot products, the raw blend rendered."""
    dev = MassSpringDamper(setup.mass, setup.damping, setup.stiffness)
    theta_true = BASIS.project(HuntCrossley(setup.K, setup.B, setup.n))
    prior = setup.prior_scale * theta_true
    follower = GuAPE(dev.a1, dev.a2, dev.b, basis=BASIS, x_e=setup.x_e, theta0=prior, dt=setup.dt,
                     gains=GuapeGains(c1=setup.c1, c2=setup.c2, omega=setup.reference_omega,
                                      forgetting=setup.forgetting))
    d_f, d_b = setup.delays
    window = round(setup.handover_window / setup.dt)
    steps = round(setup.duration / setup.dt)
    xm, xf = [0.0, 0.0], [0.0, 0.0]
    out = {k: np.empty(steps) for k in ("x_m", "x_f", "r", "F_e", "F_render", "alpha")}
    thetas, ready, errors, contact = np.empty((steps, 6)), np.zeros(steps, bool), [], []
    started, beta, a0 = False, 0.0, 0.0

    def euler(x, u, f):
        acc = -dev.a1 * x[0] - dev.a2 * x[1] + dev.b * (u - f)
        return [x[0] + setup.dt * x[1], x[1] + setup.dt * acc]

    for k in range(steps):
        t = k * setup.dt
        out["x_m"][k], out["x_f"][k] = xm[0], xf[0]
        r = out["x_m"][k - d_f] if k >= d_f else 0.0
        d = xf[0] - setup.x_e
        fe = max(d**setup.n * (setup.K + setup.B * xf[1]), 0.0) if d > 0 else 0.0
        u = follower.step(xf, r)
        errors.append((follower.out[5] - fe) ** 2)
        contact.append(xf[0] > setup.x_e)
        ready[k] = ready[k - 1] if k else False
        if not ready[k] and k >= window - 1 and all(contact[-window:]):
            ready[k] = math.sqrt(sum(errors[-window:]) / window) < setup.handover_tol
        thetas[k] = follower.theta
        out["r"][k], out["F_e"][k] = r, fe
        xf = euler(xf, u, fe)
        if k >= d_b and ready[k - d_b] and not started:
            started, beta = True, t + setup.beta_offset
            a0 = 1 - 1 / (1 + math.exp(setup.gamma * (t - beta)))
        alpha = (1 - 1 / (1 + math.exp(setup.gamma * (t - beta))) - a0) / (1 - a0) if started else 0.0
        phi = BASIS.regressor(xm[0] - setup.x_e, xm[1])
        f1 = phi @ prior
        f2 = phi @ thetas[k - d_b] if k >= d_b else f1
        out["F_render"][k] = alpha * f2 + (1 - alpha) * f1
        out["alpha"][k] = alpha
        fu = setup.user_bias + setup.user_amplitude * math.sin(setup.user_omega * t)
        xm = euler(xm, fu, out["F_render"][k])
    return out, thetas


@pytest.fixture(scope="module")
def default_run():
    return simulate_teleop(TELEOP, monitor=False)


@pytest.fixture(scope="module")
def raw_run():
    return simulate_teleop(TELEOP.with_(no_pull=False), monitor=False)


def test_the_ideal_channel_reproduces_section_vi_sample_for_sample(raw_run):
    # the paper's rendering (no_pull off) over the constant-delay channel against an independent
    # transcription: equal to round-off (the master sums the regression along the Chebyshev
    # recurrence where the transcription takes a dot product)
    ref, thetas = section_vi_reference(TELEOP)
    assert raw_run.completed and len(raw_run.t) == len(ref["x_m"])
    for name, values in ref.items():
        scale = max(1.0, np.max(np.abs(values)))
        np.testing.assert_allclose(getattr(raw_run, name), values, rtol=0, atol=1e-9 * scale,
                                   err_msg=name)
    np.testing.assert_allclose(raw_run.theta_hat, thetas, rtol=0, atol=1e-9)
    assert raw_run.summary()["min_rendered_force"] < -0.1  # the raw blend pulls at first contact


def test_the_rendered_force_never_pulls_nor_steps_at_first_contact(default_run, raw_run):
    run = default_run
    assert run.summary()["min_rendered_force"] >= 0.0
    d = run.x_m - TELEOP.x_e
    first = np.flatnonzero(d > 0)[0]
    # identical to the paper's rendering until the master first touches
    np.testing.assert_array_equal(run.signals[:first + 1, :7], raw_run.signals[:first + 1, :7])
    # until an estimate arrives (1 s) the master renders the a-priori regression, tapered by
    # s^2 (3 - 2 s) over 5 mm and clipped at 0: the closed form at the master's own states
    early = (run.t < 1.0) & (d > 0)
    s = np.clip(d[early] / TELEOP.taper_depth, 0, 1)
    prior = BASIS.force(TELEOP.prior_scale * BASIS.project(HuntCrossley(300, 122, 1.5)), d[early],
                        run.v_m[early])
    np.testing.assert_allclose(run.F_render[early], np.maximum(s * s * (3 - 2 * s) * prior, 0),
                               rtol=1e-12, atol=1e-12)
    assert run.F_render[first] < 1e-3  # no step at the surface (the raw blend starts at -0.17 N)
    assert raw_run.F_render[first] < -0.15
    # by how much it moves the paper's numbers: the error after the hand-over within 5 %
    assert run.summary()["force_mse"] == pytest.approx(raw_run.summary()["force_mse"], rel=0.05)


def test_an_ideal_channel_spelled_out_is_the_default_run(default_run):
    spelled = simulate_teleop(TELEOP.with_(jitter=0.0, loss=0.0, burst=1.0, reorder=0.0, seed=7),
                              monitor=False)
    np.testing.assert_array_equal(spelled.signals, default_run.signals)


def test_the_components_stepped_from_python_are_the_compiled_loop():
    # the live driver's way, period by period through each component's own steps, over a channel
    # with jitter, bursty loss and reordering: bit for bit the offline loop
    setup = TELEOP.with_(duration=2.5, rtt=0.4, jitter=0.03, loss=0.05, burst=3.0, reorder=0.1,
                         seed=3)
    a, b = simulate_teleop(setup, monitor=False), simulate_stepwise(setup)
    np.testing.assert_array_equal(a.signals, b.signals)
    np.testing.assert_array_equal(a.models, b.models)
    np.testing.assert_array_equal(a.received, b.received)


@pytest.mark.parametrize("name,model_length", [("guape", 3 + 6), ("lm", 3 + 3),
                                               ("chebyshev_kf", 3 + 6)])
def test_both_sides_built_from_one_setup_agree_on_the_packets(name, model_length):
    from huntcrossley.teleop import Follower, Master

    setup = TELEOP.with_(estimator=name)
    follower, master = Follower.for_setup(setup), Master.for_setup(setup)
    assert follower.packet_length == master.sizes[1] == 7 + model_length
    packet = follower.emit(0, 0.0)
    assert master.receive(packet) and not master.receive(packet)  # the same one again: not newer
    assert follower.receive(master.emit(0, 0.0))


def test_an_estimator_stepped_from_python_is_the_compiled_loop():
    setup = TELEOP.with_(duration=2.5, rtt=0.4, estimator="chebyshev_kf", loss=0.1,
                         packet_rate=250.0, seed=1)
    a, b = simulate_teleop(setup, monitor=False), simulate_stepwise(setup)
    np.testing.assert_array_equal(a.signals, b.signals)
    np.testing.assert_array_equal(a.models, b.models)


@pytest.fixture(scope="module")
def degraded():
    return simulate_teleop(TELEOP.with_(jitter=0.05, loss=0.05), monitor=False)


def test_jitter_and_loss_at_two_seconds(degraded):
    s = degraded.summary()
    assert s["switch_time"] is not None
    assert s["force_mse"] <= 3e-5
    assert s["min_rendered_force"] >= 0.0
    for direction in ("forward", "backward"):
        c = s["channel"][direction]
        assert c["sent"] == 10000
        assert abs(c["lost"] / c["sent"] - 0.05) < 5 * math.sqrt(0.05 * 0.95 / c["sent"])
        assert c["delivered"] + c["late_dropped"] + c["lost"] + c["in_flight"] == c["sent"]


def test_jitter_and_loss_hold_for_every_seed():
    # the target is for the channel, not for one draw of it
    for seed in range(1, 16):
        s = simulate_teleop(TELEOP.with_(jitter=0.05, loss=0.05, seed=seed), monitor=False).summary()
        assert s["switch_time"] is not None, seed
        assert s["force_mse"] <= 3e-5, seed


def test_the_follower_tracks_the_newest_command_and_the_master_renders_the_newest_estimate(degraded):
    run = degraded
    steps = len(run.t)
    fwd, bwd = run.schedules
    for schedule, counts in zip(run.schedules, run.received, strict=True):
        _, _, status = delivery(schedule, TELEOP.dt, steps)
        assert list(counts) == [np.count_nonzero(status == 0), np.count_nonzero(status == 1)]
    # the newest forward packet seen by each period, from the schedule alone
    arrival = fwd.arrival_steps(TELEOP.dt)
    newest = np.full(steps, -1)
    for j in np.flatnonzero(arrival < steps):
        newest[arrival[j]] = max(newest[arrival[j]], j)
    newest = np.maximum.accumulate(newest)
    held = newest >= 0
    np.testing.assert_array_equal(run.r[held], run.x_m[newest[held]])  # packet j carries x_m(j)
    np.testing.assert_allclose(run.age_fwd[held], run.t[held] - newest[held] * TELEOP.dt, atol=1e-12)
    assert np.all(run.r[~held] == 0.0)  # the start position, before any command
    # the master renders the model the follower exported with the newest backward packet
    arrival = bwd.arrival_steps(TELEOP.dt)
    newest = np.full(steps, -1)
    for j in np.flatnonzero(arrival < steps):
        newest[arrival[j]] = max(newest[arrival[j]], j)
    newest = np.maximum.accumulate(newest)
    k = np.flatnonzero(newest >= 0)[::53]
    f2 = [float(BASIS.force(run.theta_hat[newest[i]], run.x_m[i] - TELEOP.x_e, run.v_m[i])) for i in k]
    np.testing.assert_allclose(run.F2[k], f2, rtol=1e-12, atol=1e-12)


def test_the_smith_correction_uses_the_measured_round_trip(raw_run):
    d_f, d_b = TELEOP.delays
    k = np.arange(d_f + d_b, len(raw_run.t))
    np.testing.assert_allclose(raw_run.rtt_measured[k], TELEOP.rtt, atol=1e-12)
    # F + F_e(t - D_b) - F(t - D_f - D_b): the paper's corrected output, from the record
    np.testing.assert_allclose(raw_run.F_corrected[k], raw_run.F_render[k] + raw_run.F_e[k - d_b]
                               - raw_run.F_render[k - d_f - d_b], rtol=0, atol=1e-12)
    # with jitter, the round trip measured is the echoed time stamp's age
    run = simulate_teleop(TELEOP.with_(duration=3.0, rtt=0.5, jitter=0.02, seed=2), monitor=False)
    ok = np.isfinite(run.rtt_measured)
    assert ok.any() and np.all(run.rtt_measured[ok] >= run.age_bwd[ok] - 1e-12)
    assert abs(np.mean(run.rtt_measured[ok]) - 0.5) < 0.1


@pytest.mark.parametrize("name", ["chebyshev_rls", "chebyshev_kf", "lm", "ukf", "ekf", "gradient_descent",
                                  "haddadi"])
def test_a_registered_estimator_drives_the_masters_model(name):
    run = simulate_teleop(TELEOP.with_(estimator=name), monitor=False)
    s = run.summary()
    assert run.completed and s["estimator"] == name
    assert s["switch_time"] is not None and s["force_mse"] <= 1e-4
    assert s["min_rendered_force"] >= 0.0
    # the master renders, D_b periods later, the model the follower's estimator exported
    d_b = TELEOP.delays[1]
    k = np.arange(d_b, len(run.t), 211)
    f2 = [Estimator.model_forces(run.models[i - d_b], run.x_m[i] - TELEOP.x_e, run.v_m[i]) for i in k]
    np.testing.assert_allclose(run.F2[k], np.ravel(f2), rtol=1e-12, atol=1e-12)
    assert run.model_kind == ("chebyshev" if name.startswith("chebyshev") else "hunt-crossley")
    # the baseline controller tracks the delayed master as GuAPE does (10 mm swings)
    late = run.t >= 5.0
    assert np.sqrt(np.mean((run.x_f[late] - run.r[late]) ** 2)) < 3e-3


def test_a_material_step_is_tracked():
    # 300 -> 900 N/m^n at 8 s of 20, every estimator with its defaults: GuAPE's memory
    # (1 / forgetting) lets it forget the soft material; the others restart on the change
    step = TELEOP.with_(duration=20.0, material_step=(900.0, 122.0, 1.5, 8.0))
    for setup in (step, *(step.with_(estimator=name) for name in ("lm", "ukf", "chebyshev_kf"))):
        s = simulate_teleop(setup, monitor=False).summary()
        assert s["force_mse_last_2s"] <= 1e-4
        assert s["min_rendered_force"] >= 0.0


def test_the_built_in_environment_matches_its_closed_forms():
    env = ContactEnvironment(K=300, B=122, n=1.5, x_e=0.01, after=(900, 100, 1.2), change_at=2.0,
                             ramp=1.0, layer=(2000, 50, 1.0), layer_depth=0.03, amplitude=0.002,
                             omega=3.0)
    for t, x, v in [(0.5, 0.03, 0.1), (2.5, 0.035, -0.05), (4.0, 0.06, 0.02), (1.0, 0.0, 0.1)]:
        surface = 0.01 + 0.002 * math.sin(3 * t)
        d, dd = x - surface, v - 0.006 * math.cos(3 * t)
        w = min(max((t - 2.0) / 1.0, 0.0), 1.0)
        K, B, n = 300 + w * 600, 122 + w * (100 - 122), 1.5 + w * (1.2 - 1.5)
        if d <= 0:
            expected = 0.0
        elif d <= 0.03:
            expected = d**n * (K + B * dd)
        else:
            expected = 0.03**n * (K + B * dd) + (d - 0.03) * (2000 + 50 * dd)
        force, where = env.force(t, x, v)
        assert where == pytest.approx(surface, abs=1e-15)
        assert force == pytest.approx(max(expected, 0.0), rel=1e-12, abs=1e-15)
    assert env.material_at(2.5) == pytest.approx((600.0, 111.0, 1.35))


@environment_kernel
def kelvin_voigt(params, t, x, v):
    x_e, k, c = params[0], params[1], params[2]
    d = x - x_e
    return (max(k * d + c * v, 0.0) if d > 0 else 0.0), x_e


class KelvinVoigt(Environment):
    kernel = kelvin_voigt

    def parameters(self):
        return np.array([0.01, 200.0, 5.0])


def test_a_users_environment_runs_in_the_loop():
    run = simulate_teleop(TELEOP.with_(duration=3.0, rtt=0.5, environment=KelvinVoigt()),
                          monitor=False)
    d = run.x_f - 0.01
    np.testing.assert_allclose(run.F_e, np.where(d > 0, np.maximum(200 * d + 5 * run.v_f, 0), 0),
                               rtol=1e-12, atol=1e-15)
    dm = run.x_m - 0.01
    np.testing.assert_allclose(run.F_env_master, np.where(dm > 0, np.maximum(200 * dm + 5 * run.v_m,
                                                                          0), 0), rtol=1e-12)
    assert np.all(run.surface == 0.01)


def test_a_recorded_user_force_is_interpolated():
    table = np.array([[0.0, 0.5, 2.0], [1.0, 3.0, 2.0]])
    op = Operator(table=table)
    for t in (-1.0, 0.0, 0.2, 0.5, 1.3, 2.0, 5.0):
        assert op.force(t) == pytest.approx(np.interp(t, table[0], table[1]), rel=1e-14)
    assert Operator().force(1.0) == pytest.approx(2.5 + 0.5 * math.sin(6.0))


def test_a_replayed_schedule_is_the_run_that_drew_it(degraded):
    replay = simulate_teleop(TELEOP, monitor=False, schedules=degraded.schedules)
    np.testing.assert_array_equal(replay.signals, degraded.signals)


@pytest.mark.parametrize("changes,message", [
    ({"loss": 1.0}, r"loss must be in \[0, 1\)"),
    ({"jitter": -0.01}, "jitter must be non-negative"),
    ({"estimator": "kalman"}, "unknown estimator 'kalman'"),
    ({"material_step": (300.0, 122.0, 8.0)}, "material_step must be 4"),
    ({"material_step": (300.0, -1.0, 1.5, 8.0)}, "B must be"),
    ({"packet_rate": 300.0}, "packet_rate must divide"),
    ({"seed": -1}, "seed must be"),
    ({"estimator": "lm", "estimator_settings": {"windw": 10}}, "lm has no setting windw"),
    ({"environment": "soft"}, "environment must be an Environment"),
])
def test_bad_settings_are_refused(changes, message):
    with pytest.raises(InputError, match=message):
        TELEOP.with_(**changes)


#: settings that would change nothing, as settings, as teleop flags, and the one line refusing them
CHANGES_NOTHING = [
    ({"burst": 4.0, "loss": 0.0}, ["--burst", "4", "--loss", "0"],
     "burst 4 (the mean length of loss bursts) needs loss above 0"),
    ({"jitter_dist": "pareto", "jitter": 0.0}, ["--jitter-dist", "pareto"],
     "jitter_dist 'pareto' (the jitter's distribution) needs jitter above 0"),
    ({"duration": 1.0, "material_step": (900.0, 122.0, 1.5, 5.0)},
     ["--duration", "1", "--material-step", "900,122,1.5@5"],
     "material_step changes the material at 5 s, not within the run's 1 s duration"),
]


@pytest.mark.parametrize("settings,flags,message", CHANGES_NOTHING)
def test_a_setting_that_changes_nothing_is_refused_by_every_caller(settings, flags, message, tmp_path,
                                                                   capsys):
    """The setup refuses it when built, so Python, a TOML file, a sweep spec and the flags get the
    same one line."""
    from huntcrossley.cli import main
    from huntcrossley.sweep import parse_spec
    from huntcrossley.teleop.setup import TeleopSetup

    with pytest.raises(InputError, match=re.escape(message)):
        TeleopSetup(**settings)
    with pytest.raises(InputError, match=re.escape(message)):
        TELEOP.with_mapping({k: list(v) if isinstance(v, tuple) else v for k, v in settings.items()})
    with pytest.raises(InputError, match=re.escape("[fixed]: " + message)):
        parse_spec({"experiment": "teleop", "fixed": dict(settings)})
    # as one point of a grid whose other point is the default
    (key, bad), *rest = settings.items()
    grid = {key: [getattr(TELEOP, key), bad]}
    with pytest.raises(InputError, match=re.escape(f"grid point ({key}={bad!r}): {message}")):
        parse_spec({"experiment": "teleop", "grid": grid, "fixed": dict(rest)})
    config = tmp_path / "setup.toml"
    config.write_text("".join(f"{k} = {json.dumps(list(v) if isinstance(v, tuple) else v)}\n"
                              for k, v in settings.items()))
    for args in (flags, ["--config", str(config)]):
        assert main(["teleop", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"huntcrossley: error: {message}"]


@pytest.mark.parametrize("settings", [
    {}, {"burst": 1.0, "loss": 0.0}, {"burst": 4.0, "loss": 0.05}, {"jitter_dist": "normal"},
    {"jitter_dist": "pareto", "jitter": 0.01}, {"material_step": (900.0, 122.0, 1.5, 9.999)},
])
def test_the_defaults_and_settings_that_act_are_accepted(settings):
    from huntcrossley.teleop.setup import TeleopSetup

    setup = TeleopSetup(**settings)
    assert all(getattr(setup, k) == v for k, v in settings.items())


def test_a_setup_file_sets_any_field():
    setup = TELEOP.with_mapping({"jitter": 0.01, "material_step": [900, 122, 1.5, 8],
                                 "estimator": "lm", "estimator_settings": {"window": 200}})
    assert setup.material_step == (900.0, 122.0, 1.5, 8.0) and setup.estimator_settings == {"window": 200}
    assert hash(setup) == hash(setup.with_()) and setup == setup.with_()  # a setup can key a dict
    with pytest.raises(InputError, match="unknown setting 'jiter'"):
        TELEOP.with_mapping({"jiter": 0.01})


# --- the command line ------------------------------------------------------------------------

def teleop_json(capsys, *args):
    from huntcrossley.cli import main

    code = main(["teleop", *args, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["status"] == "ok" else 1)  # a run that is not ok exits 1
    return out


def test_teleop_cli_channel_estimator_and_material_flags(capsys, tmp_path):
    trace = tmp_path / "trace.csv"
    trace.write_text("delay_ms\n" + "\n".join(str(200 + (i % 7)) for i in range(50)) + "\n")
    out = teleop_json(capsys, "--rtt", "0.4", "--duration", "3", "--jitter", "0.01", "--jitter-dist",
                      "uniform", "--loss", "0.02", "--burst", "2", "--seed", "3", "--estimator",
                      "chebyshev_kf", "--material", "400,100,1.4", "--material-step", "800,100,1.4@2")
    assert out["estimator"] == "chebyshev_kf"
    assert {"force_mse_last_2s", "transparency_rmse", "min_rendered_force", "tracking_rmse"} <= set(out)
    for direction in ("forward", "backward"):
        assert {"sent", "delivered", "lost", "late_dropped"} <= set(out["channel"][direction])
        assert out["channel"][direction]["sent"] == 3000
    setup = out["setup"]
    assert (setup["jitter"], setup["jitter_dist"], setup["loss"], setup["burst"], setup["seed"]) == (
        0.01, "uniform", 0.02, 2.0, 3)
    assert (setup["K"], setup["B"], setup["n"]) == (400.0, 100.0, 1.4)
    assert setup["material_step"] == [800.0, 100.0, 1.4, 2.0] and out["paper"] is None
    out = teleop_json(capsys, "--duration", "2", "--delay-trace", str(trace))
    assert out["rtt"] is None  # the trace's delays replace the nominal round trip
    fwd = out["channel"]["forward"]
    assert fwd["delay_mean"] == pytest.approx(np.mean([0.2 + (i % 7) * 1e-3 for i in range(50)]),
                                              abs=1e-3)  # arrivals rounded up to the next period


def test_an_ideal_channel_spelled_out_on_the_command_line_prints_the_default(capsys):
    default = teleop_json(capsys, "--duration", "4")
    spelled = teleop_json(capsys, "--duration", "4", "--jitter", "0", "--loss", "0")
    assert spelled == default


def test_a_setup_file_and_flags(capsys, tmp_path):
    config = tmp_path / "setup.toml"
    config.write_text('rtt = 0.5\nduration = 3.0\njitter = 0.02\nestimator = "lm"\n'
                      "[estimator_settings]\nwindow = 200\n")
    out = teleop_json(capsys, "--config", str(config), "--jitter", "0")
    assert out["setup"]["rtt"] == 0.5 and out["setup"]["duration"] == 3.0
    assert out["setup"]["jitter"] == 0.0  # the flag overrides the file
    assert out["setup"]["estimator_settings"] == {"window": 200} and out["estimator"] == "lm"


@pytest.mark.parametrize("changes,comparable", [
    ({}, True), ({"forgetting": 0.0}, True), ({"seed": 5}, True), ({"rtt": 0.5}, False),
    ({"duration": 5.0}, False), ({"jitter": 0.01}, False), ({"estimator": "lm"}, False),
    ({"material_step": (900.0, 122.0, 1.5, 5.0)}, False), ({"K": 400.0}, False),
])
def test_the_papers_values_apply_to_its_scenario_only(changes, comparable):
    from huntcrossley.experiments.teleop_report import paper_comparable

    assert paper_comparable(TELEOP.with_(**changes)) is comparable


def test_teleop_text_says_what_applies(capsys):
    from huntcrossley.cli import main

    assert main(["teleop", "--rtt", "0", "--duration", "3"]) in (0, 1)
    text = capsys.readouterr().out
    assert "paper" not in text  # the paper's values are for its 2 s, 10 s run only
    assert main(["teleop", "--rtt", "20", "--duration", "3"]) == 1  # incomplete: no estimate arrives
    text = capsys.readouterr().out
    assert "tracking RMSE: - (no command reached the follower" in text
    assert "no estimate reached the master" in text
    assert main(["teleop"]) == 0
    assert "(paper: 4.425e-7)" in capsys.readouterr().out


@pytest.mark.parametrize("args,needle", [
    (["--loss", "1"], "loss must be in [0, 1)"),
    (["--loss", "-0.1"], "loss must be in [0, 1)"),
    (["--jitter", "-0.01"], "--jitter"),
    (["--estimator", "kalman"], "unknown estimator 'kalman'"),
    (["--material-step", "900,122,1.5"], "--material-step"),
    (["--material-step", "900,122,1.5@-1"], "--material-step"),
    (["--material-step", "900,122@8"], "--material-step"),
    (["--material", "300,-1,1.5"], "--material"),
    (["--burst", "0.5", "--loss", "0.1"], "burst"),
    (["--burst", "3"], "burst 3 (the mean length of loss bursts) needs loss above 0"),
    (["--jitter-dist", "pareto"], "jitter_dist 'pareto' (the jitter's distribution) needs jitter above 0"),
    (["--material-step", "900,122,1.5@5"], "at 5 s, not within the run's 1 s duration"),
    (["--seed", "-1"], "--seed"),
    (["--config", "missing.toml"], "no such regular file"),
    (["--delay-trace", "missing.csv"], "no such regular file"),
    (["--jitter", "1e300"], "jitter must be at most 3600 s"),
    (["--jitter", "1e20"], "jitter must be at most 3600 s"),
    (["--rtt", "1e9"], "rtt must be at most 7200 s"),
    (["--material", "-300,122,1.5"], "K must be non-negative, got -300"),
    (["--material", "1e300,122,1.5"], "the material K=1e+300, B=122, n=1.5 gives 3.16e+298 N"),
    (["--material", "300,1e12,1.5"], "above the 1e+09 N beyond which the estimators reject"),
    (["--material-step", "1e12,122,1.5@1"], "the stepped material K=1e+12"),
    (["--material", "300,122,1.5", "--material-step", "-300,122,1.5@2"],
     "K must be non-negative, got -300"),
])
def test_bad_teleop_values_get_one_line_and_exit_2(capsys, args, needle):
    from huntcrossley.cli import main

    assert main(["teleop", "--duration", "1", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("huntcrossley: error:") and needle in err[0]


@pytest.mark.parametrize("text,needle", [
    ("jiter = 0.1\n", "unknown setting 'jiter'"), ("rtt = \n", "config"), ('loss = "much"\n', "loss"),
    ('loss = "0.05"\n', "loss must be a number, got '0.05' (str)"),
    ('rtt = "2"\n', "rtt must be a number, got '2' (str)"),
    ('duration = "3"\n', "duration must be a number, got '3' (str)"),
    ('jitter = "0.1"\n', "jitter must be a number, got '0.1' (str)"),
    ('K = "300"\n', "K must be a number, got '300' (str)"),
    ('burst = "3"\n', "burst must be a number, got '3' (str)"),
    ("rtt = true\n", "rtt must be a number, got True (bool)"),
    ('terms = "3"\n', "terms must be a number, got '3' (str)"),
    ('packet_rate = "500"\n', "packet_rate must be a number"),
])
def test_a_bad_setup_file_gets_one_line_and_exit_2(capsys, tmp_path, text, needle):
    from huntcrossley.cli import main

    config = tmp_path / "bad.toml"
    config.write_text(text)
    assert main(["teleop", "--config", str(config)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("huntcrossley: error:") and needle in err[0]


@pytest.mark.parametrize("kw", [{"loss": "0.05"}, {"rtt": True}, {"burst": "3"}, {"K": "300"}])
def test_the_api_refuses_a_number_of_the_wrong_kind(kw):
    from huntcrossley._validate import InputError
    from huntcrossley.experiments.scenarios import TELEOP

    with pytest.raises(InputError, match=f"{next(iter(kw))} must be a number, got"):
        TELEOP.with_(**kw)
    assert TELEOP.with_(rtt=np.int64(1), K=np.float64(400.0)).rtt == 1  # numpy numbers are numbers


def test_a_setup_file_too_large_or_not_a_file_is_refused_unread(capsys, tmp_path):
    import os

    from huntcrossley.cli import main

    big = tmp_path / "big.toml"
    with big.open("wb") as fh:  # sparse: no disk used, and never read
        fh.truncate(65 * 2**20)
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path, needle in ((big, "is larger than 1 MB"),
                         (fifo, "is not a regular file (a pipe, device or socket)"),
                         (tmp_path, "is a directory")):
        assert main(["teleop", "--config", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("huntcrossley: error: config") and needle in err[0]


@pytest.mark.parametrize("rows,needle", [
    ("1e300\n", "delay must be a delay >= 0 and at most 3600 s, got 1e300"),
    ("3601\n", "delay must be a delay >= 0 and at most 3600 s"),
])
def test_a_delay_trace_beyond_an_hour_is_refused(capsys, tmp_path, rows, needle):
    from huntcrossley.cli import main

    trace = tmp_path / "trace.csv"
    trace.write_text("delay\n" + rows)
    assert main(["teleop", "--duration", "1", "--delay-trace", str(trace)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("huntcrossley: error:") and needle in err[0]


def test_huge_delays_are_refused_by_the_api_and_a_late_arrival_is_never():
    from huntcrossley.teleop.channel import NEVER, ChannelModel, Schedule

    for kw in ({"jitter": 3601.0}, {"rtt": 7202.0}):
        with pytest.raises(InputError, match="at most"):
            TELEOP.with_(**kw)
    with pytest.raises(InputError, match="from 0 to 3600 s"):
        ChannelModel(0.0, trace=np.array([1e300]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        steps = Schedule(np.zeros(2), np.array([1e300, 0.5])).arrival_steps(1e-3)
    assert steps.tolist() == [NEVER, 500]


@pytest.mark.parametrize("flags", [["--rtt", "0.5"], ["--jitter", "0.1"],
                                   ["--rtt", "0.5", "--jitter", "0.1"]])
def test_a_delay_trace_with_rtt_or_jitter_is_refused(capsys, tmp_path, flags):
    from huntcrossley.cli import main

    trace = tmp_path / "trace.csv"
    trace.write_text("delay\n0.1\n")
    assert main(["teleop", "--duration", "1", "--delay-trace", str(trace), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "delay_trace replaces the round trip and the jitter" in err[0]
    config = tmp_path / "setup.toml"
    config.write_text(f'delay_trace = "{trace}"\n{flags[0][2:]} = {flags[1]}\n')
    assert main(["teleop", "--duration", "1", "--config", str(config)]) == 2
    assert "delay_trace replaces the round trip" in capsys.readouterr().err
    with pytest.raises(InputError, match="delay_trace or jitter, not both"):
        TELEOP.with_(delay_trace=str(trace), jitter=0.1)


def test_an_all_lost_delay_trace_says_so_not_the_ignored_round_trip(capsys, tmp_path):
    from huntcrossley.cli import main

    trace = tmp_path / "trace.csv"
    trace.write_text("delay\nlost\nnan\n")
    assert main(["teleop", "--duration", "1", "--delay-trace", str(trace)]) == 1
    out = capsys.readouterr().out
    assert "one-way delay" not in out and "backward delay" not in out
    # the status, the hand-over and the tracking lines
    assert out.count("the delay trace delivered no packet: every packet was lost") == 3
    trace.write_text("delay\n5\n")
    assert main(["teleop", "--duration", "1", "--delay-trace", str(trace)]) == 1
    out = capsys.readouterr().out
    assert "one-way delay" not in out and "the delay trace's shortest delay is 5 s" in out


def test_a_stiff_material_prints_short_numbers_without_warnings(capsys):
    from huntcrossley.cli import main

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["teleop", "--material", "1.5e10,1.5e10,1.5", "--duration", "3"]) in (0, 1)
    out = capsys.readouterr().out
    # the basis follows the material (a 3 N push): its coefficients are newtons, printed short
    assert "nan" not in out and re.search(r"theta \(projection\)  = \[-?\d+\.\d{4}, ", out)
    assert max(len(line) for line in out.splitlines()) < 200
    with pytest.raises(InputError, match="the layer K=1e"):
        TELEOP.with_(layer=(1e300, 1.0, 1.5, 0.01))
