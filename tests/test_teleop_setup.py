"""TeleopSetup's components: each validates itself, and its rules hold for every caller (Python,
a TOML config through the CLI, a sweep spec); each teleoperator part takes only its component."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from huntcrossley._validate import InputError
from huntcrossley.teleop.environment import ContactEnvironment
from huntcrossley.teleop.settings import (
    ChannelSettings,
    Devices,
    Estimation,
    OperatorSettings,
    Rendering,
    SensorNoise,
)
from huntcrossley.teleop.setup import COMPONENTS, TELEOP, TeleopSetup

#: (component, its settings, a needle of the one-line refusal): each component's own rules
RULES = [
    (ChannelSettings, {"burst": 4.0}, "burst 4 (the mean length of loss bursts) needs loss above 0"),
    (ChannelSettings, {"jitter_dist": "pareto"}, "jitter_dist 'pareto' (the jitter's distribution) "
                                                 "needs jitter above 0"),
    (ChannelSettings, {"loss": 1.0}, "loss must be in [0, 1)"),
    (ChannelSettings, {"loss": 0.6, "burst": 1.2}, "needs loss <= burst / (burst + 1)"),
    (ChannelSettings, {"reorder": 1.5}, "reorder must be in [0, 1]"),
    (ChannelSettings, {"pareto_shape": 2.0, "jitter": 0.01}, "pareto shape must be > 2"),
    (ChannelSettings, {"rtt": 0.0005}, "rtt must be a whole number of 0.001 s samples"),
    (ChannelSettings, {"rtt": -1.0}, "rtt must be non-negative"),
    (ChannelSettings, {"rtt": 7201.0}, "rtt must be at most 7200 s"),
    (ChannelSettings, {"packet_rate": 300.0}, "packet_rate must divide the control rate 1000 Hz"),
    (ChannelSettings, {"delay_trace": "d.csv", "jitter": 0.1}, "give delay_trace or jitter, not both"),
    (ChannelSettings, {"delay_trace": "d.csv", "rtt": 0.5}, "give delay_trace or rtt, not both"),
    (ChannelSettings, {"delay_trace": 3}, "delay_trace must be a file name"),
    (ChannelSettings, {"loss": "0.05"}, "loss must be a number, got '0.05' (str)"),
    (Devices, {"mass": 0.0}, "mass must be positive"),
    (Devices, {"damping": -1.0}, "damping must be non-negative"),
    (Devices, {"stiffness": -1.0}, "stiffness must be non-negative"),
    (Devices, {"force_limit": 0.0}, "force_limit must be positive"),
    (Devices, {"force_rate_limit": -5.0}, "force_rate_limit must be positive"),
    (Estimation, {"estimator": "kalman"}, "unknown estimator 'kalman'"),
    (Estimation, {"estimator_settings": {"q": 1.0}}, "estimator_settings apply to a registered "
                                                     "estimator, not guape"),
    (Estimation, {"estimator": "lm", "estimator_settings": {"nope": 1}}, "lm has no setting nope"),
    (Estimation, {"estimator": {"a": 1}}, "unknown estimator {'a': 1}"),
    (Estimation, {"estimator": "lm", "estimator_settings": (1, 2)}, "estimator_settings must be a table"),
    (Estimation, {"estimator": "bayes", "estimator_settings": {"forgetting": "x"}},
     "forgetting must be a number, got 'x'"),
    (Estimation, {"estimator": "haddadi", "estimator_settings": {"theta0": 1.0}},
     "theta0 must have 3 entries [ln K, B/K, n], got 1.0"),
    (Estimation, {"estimator": "lm", "estimator_settings": {"strict": True}},
     "estimator_settings strict: the follower's estimator skips a bad sample"),
    (Estimation, {"estimator": "chebyshev_kf", "estimator_settings": {"terms": 5}},
     "estimator_settings terms: the follower's estimator takes the setup's basis"),
    (Estimation, {"c1": 0.0}, "c1 must be positive"),
    (Estimation, {"c2": -20.0}, "c2 must be positive"),
    (Estimation, {"reference_omega": 0.0}, "reference_omega must be positive"),
    (Estimation, {"forgetting": -0.1}, "forgetting must be non-negative"),
    (Estimation, {"prior_scale": 0.0}, "prior_scale must be positive"),
    (Estimation, {"handover_tol": 0.0}, "handover_tol must be positive"),
    (Estimation, {"handover_window": -0.5}, "handover_window must be positive"),
    (Rendering, {"gamma": 0.0}, "gamma must be positive"),
    (Rendering, {"beta_offset": -1.0}, "beta_offset must be non-negative"),
    (Rendering, {"taper_depth": -0.001}, "taper_depth must be non-negative"),
    (Rendering, {"no_pull": "yes"}, "no_pull must be true or false"),
    (OperatorSettings, {"peak_force": 0.0}, "peak_force must be positive"),
    (OperatorSettings, {"operator_trace": 7}, "operator_trace must be a file name"),
    (OperatorSettings, {"user_bias": "2.5"}, "user_bias must be a number"),
    (OperatorSettings, {"user_bias": math.nan}, "user_bias must be finite, got nan"),
    (OperatorSettings, {"user_omega": math.inf}, "user_omega must be finite, got inf"),
    (SensorNoise, {"noise_force": -1.0}, "noise_force must be non-negative"),
    (SensorNoise, {"noise_position": 0.2}, "noise_position must be at most 0.1 m"),
    (SensorNoise, {"noise_velocity": 11.0}, "noise_velocity must be at most 10 m/s"),
]

#: the environment's rules, as the setup's material fields give them
CONTACT_RULES = [
    ({"K": -300.0}, "K must be non-negative, got -300"),
    ({"material_step": (-900.0, 122.0, 1.5, 2.0)}, "K must be non-negative, got -900"),
    ({"material_step": (900.0, 122.0, 1.5, -2.0)}, "material step time must be non-negative"),
    ({"material_ramp": -1.0}, "material_ramp must be non-negative"),
    ({"layer": (900.0, 122.0, 1.5, 0.0)}, "layer depth must be positive"),
    ({"surface_motion": (-0.001, 3.0)}, "surface amplitude must be non-negative"),
    ({"surface_motion": (0.001, -3.0)}, "surface frequency must be non-negative"),
]

#: what ties components together, checked by the setup
CROSS_RULES = [
    ({"material_step": (900.0, 122.0, 1.5, 12.0)}, "material_step changes the material at 12 s, "
                                                   "not within the run's 10 s duration"),
    ({"reference_omega": 2000.0}, "reference_omega must be below 2 / dt = 2000"),
    ({"handover_window": 2000.0}, "handover_window must be at most 1,000,000 samples"),
    ({"K": 1e12}, "the material K=1e+12, B=122, n=1.5 gives"),
    ({"layer": (1e12, 122.0, 1.5, 0.02)}, "the layer K=1e+12"),
    ({"duration": 0.005}, "duration must be at least 10 samples"),
    ({"K": 0.0}, "the material's K must be positive for teleoperation"),
]


#: a value of the wrong kind a sweep spec refuses as it reads it, in its own words
SPEC_WORDS = {"delay_trace must be a file name": "fixed.delay_trace must be a string, got 3",
              "operator_trace must be a file name": "fixed.operator_trace must be a string, got 7",
              "unknown estimator {'a': 1}": "fixed.estimator must be a string, got {'a': 1}"}


def _toml(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def _config(tmp_path, settings):
    path = tmp_path / "setup.toml"
    path.write_text("".join(f"{k} = {_toml(v)}\n" for k, v in settings.items()))
    return path


def _refused_by_cli(capsys, tmp_path, settings, needle):
    from huntcrossley.cli import main

    assert main(["teleop", "--config", str(_config(tmp_path, settings))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("huntcrossley: error:") and needle in err[0], err


def _refused_by_sweep(settings, needle):
    from huntcrossley.sweep.spec import parse_spec

    fixed = {k: list(v) if isinstance(v, tuple) else v for k, v in settings.items()}
    with pytest.raises(InputError) as caught:
        parse_spec({"experiment": "teleop", "fixed": fixed}, files=False)
    assert needle in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("cls,settings,needle", RULES,
                         ids=[f"{c.__name__}-{'-'.join(s)}" for c, s, _ in RULES])
def test_each_component_refuses_its_bad_settings_in_one_line(cls, settings, needle):
    with pytest.raises(InputError) as caught:
        cls(**settings)
    assert needle in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("cls,settings,needle", RULES,
                         ids=[f"{c.__name__}-{'-'.join(s)}" for c, s, _ in RULES])
def test_a_components_rule_holds_for_the_setup_a_config_and_a_sweep(capsys, tmp_path, cls,
                                                                    settings, needle):
    with pytest.raises(InputError) as caught:
        TELEOP.with_(**settings)
    assert needle in str(caught.value)
    with pytest.raises(InputError):
        TeleopSetup(**settings)
    _refused_by_cli(capsys, tmp_path, settings, needle)
    _refused_by_sweep(settings, SPEC_WORDS.get(needle, needle))


@pytest.mark.parametrize("settings,needle", CONTACT_RULES + CROSS_RULES)
def test_the_environments_and_the_setups_own_rules_hold_for_every_caller(capsys, tmp_path,
                                                                         settings, needle):
    with pytest.raises(InputError) as caught:
        TELEOP.with_(**settings)
    assert needle in str(caught.value)
    _refused_by_cli(capsys, tmp_path, settings, needle)
    _refused_by_sweep(settings, needle)


@pytest.mark.parametrize("settings,needle", CONTACT_RULES)
def test_the_environment_refuses_its_bad_settings_itself(settings, needle):
    fields = {"K": 300.0, "B": 122.0, "n": 1.5, "x_e": 0.01, **settings}
    with pytest.raises(InputError) as caught:
        ContactEnvironment.of(**fields)
    assert needle in str(caught.value)


def test_a_delay_trace_given_with_the_round_trip_is_refused_by_every_caller(capsys, tmp_path):
    # rtt = 2 is the default round trip: refused when given with a trace all the same, as the
    # command line always did
    from huntcrossley.cli import main

    trace = tmp_path / "trace.csv"
    trace.write_text("delay\n0.1\n")
    needle = "give delay_trace or rtt, not both"
    for rtt in (2.0, 0.5):
        with pytest.raises(InputError, match=needle):
            TELEOP.with_(delay_trace=str(trace), rtt=rtt)
        _refused_by_cli(capsys, tmp_path, {"delay_trace": str(trace), "rtt": rtt}, needle)
        assert main(["teleop", "--delay-trace", str(trace), "--rtt", f"{rtt:g}"]) == 2
        assert needle in capsys.readouterr().err
        _refused_by_sweep({"delay_trace": str(trace), "rtt": rtt}, needle)
    with pytest.raises(InputError, match="give delay_trace or rtt, not both"):
        TELEOP.with_(delay_trace=str(trace)).with_(rtt=2.0)
    # the trace alone, and the trace replaced by a round trip, are fine
    assert TELEOP.with_(delay_trace=str(trace)).delay_trace == str(trace)
    assert TELEOP.with_(delay_trace=str(trace)).with_(delay_trace=None, rtt=0.5).rtt == 0.5


def test_a_bursty_channel_without_loss_is_refused_by_a_sweep_grid_point():
    from huntcrossley.sweep.spec import parse_spec

    with pytest.raises(InputError, match=r"grid point \(burst=4.0, loss=0.0\): burst 4"):
        parse_spec({"experiment": "teleop", "grid": {"burst": [4.0], "loss": [0.0, 0.1]}})


def test_the_components_partition_the_setups_fields():
    run = {"duration", "dt", "terms", "n_delta", "seed", "environment"}
    contact = {"K", "B", "n", "x_e", "material_step", "material_ramp", "layer", "surface_motion"}
    owners = {}
    for name, cls in COMPONENTS.items():
        for f in dataclasses.fields(cls):
            owners.setdefault(f.name, []).append(name)
    flat = {f.name for f in dataclasses.fields(TeleopSetup)}
    assert set(owners) | contact | run == flat
    # each setting has one component, but the control period, which the channel counts in
    assert {k: v for k, v in owners.items() if len(v) > 1} == {}
    assert owners["dt"] == ["channel"] and not contact & set(owners)


def test_the_setup_builds_its_components_from_its_fields():
    s = TELEOP.with_(rtt=0.004, jitter=0.001, loss=0.1, burst=2.0, mass=1.25, c1=15.0, gamma=7.0,
                     user_bias=2.0, noise_force=0.01, material_step=(900.0, 122.0, 1.5, 4.0),
                     material_ramp=0.5, layer=(600.0, 50.0, 1.2, 0.03), surface_motion=(0.002, 3.0))
    assert s.channel == ChannelSettings(rtt=0.004, jitter=0.001, loss=0.1, burst=2.0)
    assert s.channel.delays == (2, 2) == s.delays
    assert s.devices == Devices(mass=1.25)
    assert s.estimation.c1 == 15.0 and s.gains.c1 == 15.0 and s.gains.omega == s.reference_omega
    assert s.rendering == Rendering(gamma=7.0)
    assert s.operator == OperatorSettings(user_bias=2.0)
    assert s.sensors == SensorNoise(noise_force=0.01)
    assert s.contact == ContactEnvironment(K=300.0, B=122.0, n=1.5, x_e=0.01, after=(900.0, 122.0, 1.5),
                                           change_at=4.0, ramp=0.5, layer=(600.0, 50.0, 1.2),
                                           layer_depth=0.03, amplitude=0.002, omega=3.0)
    # the built-in kernel's parameters, in the order of its P_* indices
    assert s.contact.parameters().tolist() == [0.01, 300.0, 122.0, 1.5, 4.0, 0.5, 900.0, 122.0, 1.5,
                                              0.03, 600.0, 50.0, 1.2, 0.002, 3.0]
    assert TELEOP.contact.parameters()[4] == math.inf  # no change: never
    assert TELEOP.channel.delays == (1000, 1000)  # the paper's 2 s round trip at 1 kHz
    assert ChannelSettings(rtt=0.003).delays == (1, 2)  # the forward half rounded down


def test_compose_gives_the_setup_of_the_flat_settings_and_back():
    flat = TELEOP.with_(rtt=0.5, loss=0.05, mass=1.0, gamma=5.0, K=400.0,
                        material_step=(900.0, 122.0, 1.5, 4.0))
    composed = TeleopSetup.compose(ChannelSettings(rtt=0.5, loss=0.05), Devices(mass=1.0),
                                   Rendering(gamma=5.0),
                                   ContactEnvironment(K=400.0, after=(900.0, 122.0, 1.5),
                                                      change_at=4.0))
    assert composed == flat and hash(composed) == hash(flat)
    again = TeleopSetup.compose(*(getattr(flat, name) for name in COMPONENTS), flat.contact,
                                duration=flat.duration)
    assert again == flat
    with pytest.raises(InputError, match="rtt is given twice, as 1.0 and 0.5"):
        TeleopSetup.compose(ChannelSettings(rtt=0.5), rtt=1.0)
    with pytest.raises(InputError, match="compose takes the setup's components"):
        TeleopSetup.compose(object())
    with pytest.raises(InputError, match="burst 4"):  # a component refuses itself first
        TeleopSetup.compose(ChannelSettings(burst=4.0))


def test_a_setup_stays_a_flat_record():
    s = TELEOP.with_(estimator="lm", estimator_settings={"max_iter": 5})
    assert [f.name for f in dataclasses.fields(s)][:4] == ["K", "B", "n", "x_e"]
    assert "channel" not in {f.name for f in dataclasses.fields(s)}
    assert s == TELEOP.with_(estimator="lm", estimator_settings={"max_iter": 5})
    assert hash(s) == hash(TELEOP.with_(estimator="lm", estimator_settings={"max_iter": 5}))
    assert s.with_mapping({"rtt": 1.0}).estimation.estimator_settings == {"max_iter": 5}


def test_the_master_and_the_follower_are_built_from_their_components_alone():
    from huntcrossley.teleop.follower import Follower
    from huntcrossley.teleop.master import Master, prior_model
    from huntcrossley.teleop.packets import backward_length
    from huntcrossley.teleop.signals import SIGNALS

    s = TELEOP
    prior = prior_model(s)
    master = Master(Devices(), Rendering(), prior, backward_length(len(prior)), 10, x_e=s.x_e, dt=s.dt)
    row = np.full(len(SIGNALS), np.nan)
    # no backward packet yet: the a-priori model at the start, 0 m, out of contact, gives 0 N;
    # one explicit Euler step of the 0.75 kg device at rest under the user's 2.5 N
    assert master.step(0, 0.0, 2.5, row) == 0.0
    assert master.x[0] == 0.0 and master.x[1] == pytest.approx(1e-3 * 2.5 / 0.75, rel=1e-12)
    follower = Follower(Devices(), Estimation(), estimator=_estimator(), x_e=s.x_e, dt=s.dt)
    assert follower.window == 500  # 0.5 s of 1 ms periods


def _estimator():
    from huntcrossley.estimators import make

    return make("chebyshev_kf")


def test_with_refuses_a_setting_it_does_not_have():
    from huntcrossley.experiments.scenarios import COMPARISON

    for settings in (TELEOP, COMPARISON):
        with pytest.raises(InputError, match="unknown setting 'bogus' of"):
            settings.with_(bogus=1)


@pytest.mark.parametrize(("change", "needle"), [
    ({"user_bias": 1e300}, "user_bias must be within +-1e+09 N"),
    ({"user_amplitude": -1e300}, "user_amplitude must be within +-1e+09 N"),
    ({"user_omega": -5.0}, "user_omega must be non-negative"),
    ({"user_omega": 4000.0}, "user_omega must be below pi / dt = 3141.59 rad/s"),
    ({"stiffness": 1e300}, "stiffness must be at most 1e+09 N/m"),
    ({"surface_motion": (1e300, 1e300)}, "surface_motion must be an amplitude within +-1 m"),
    ({"x_e": -1.0}, "x_e (the surface) must be from 0 to 1 m ahead of the devices' start"),
])
def test_a_setup_number_beyond_any_run_is_refused_naming_it(change, needle):
    """Numbers that once ran into infinities or a divergence at once (a user force of 1e300 N,
    a device of 1e300 N/m, a surface moving 1e300 m, one 1 m behind the start)."""
    with pytest.raises(InputError, match=re.escape(needle)):
        TELEOP.with_(**change)
