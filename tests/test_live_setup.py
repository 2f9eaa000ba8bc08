"""``live`` takes the teleoperator's material, estimator, config and noise like ``teleop``; its
summary explains a missing hand-over; its figures say live or offline."""

import pytest

from huntcrossley import InputError
from huntcrossley.cli import build_parser, main
from huntcrossley.cli.live import _format_live, _live_run_setup
from huntcrossley.live import run_follower, run_live, run_master
from huntcrossley.teleop.setup import TELEOP


def _setup(*argv):
    return _live_run_setup(build_parser().parse_args(["live", *argv]))


def test_live_flags_and_config_make_the_setup(tmp_path):
    assert _setup() == TELEOP
    config = tmp_path / "live.toml"
    config.write_text('estimator = "ukf"\nnoise_force = 0.02\nrtt = 0.4\n')
    s = _setup("--material", "2e3,300,1.5", "--material-step", "4e3,300,1.5@3", "--estimator", "lm",
               "--noise-position", "1e-5", "--noise-velocity", "1e-3", "--peak-force", "2",
               "--config", str(config), "--duration", "6")
    assert (s.K, s.B, s.n, s.estimator, s.rtt, s.duration) == (2e3, 300.0, 1.5, "lm", 0.4, 6.0)
    assert s.material_step == (4e3, 300.0, 1.5, 3.0) and s.peak_force == 2.0
    assert (s.noise_force, s.noise_position, s.noise_velocity) == (0.02, 1e-5, 1e-3)


def test_the_summary_explains_a_missing_handover():
    result = {"packets": {}, "completed": True, "periods": 3000, "force_mse": None,
              "offline_status": "no hand-over",
              "offline_status_reason": "the estimate never met the 0.01 N tolerance: ..."}
    text = "\n".join(_format_live(result, TELEOP, "live"))
    assert "no hand-over in the live run's 3 s" in text and "never met the 0.01 N tolerance" in text
    assert "= - N^2" not in text
    assert text.startswith("live, RTT 2 s")


def test_the_summary_names_a_delay_trace_not_the_round_trip_it_overrides(tmp_path):
    trace = tmp_path / "trace.csv"
    trace.write_text("delay\n0.05\n")
    result = {"packets": {}, "completed": True, "periods": 3000, "force_mse": None}
    text = "\n".join(_format_live(result, TELEOP.with_(delay_trace=str(trace)), "live"))
    assert text.startswith(f"live, delays from {trace}") and "RTT" not in text.splitlines()[0]


def test_figure_5_says_live_or_offline():
    from huntcrossley.report import figures
    from huntcrossley.teleop import simulate_teleop

    run = simulate_teleop(TELEOP.with_(rtt=0.2, duration=1.0))
    for kind in ("live", "offline replay of the live channel"):
        fig = figures.figure_5(run, kind)
        assert fig._suptitle.get_text().startswith(f"Fig. 5 ({kind}):")
    assert figures.figure_5(run)._suptitle.get_text().startswith("Fig. 5: ")


def test_a_live_run_with_noise_and_another_material_matches_its_offline_replay(tmp_path):
    from huntcrossley.live import run_live

    setup = TELEOP.with_(K=2e3, B=300.0, n=1.5, rtt=0.2, duration=1.5, estimator="lm",
                         noise_force=0.01, noise_position=1e-5, noise_velocity=1e-3)
    result = run_live(setup, tmp_path, figures=False)
    assert result["completed"]
    assert result["render_max_difference_N"] < 1e-9  # the follower drew the same noise


def test_a_reduced_packet_rate_is_refused_by_every_live_side_before_it_starts(tmp_path, capsys):
    """A live side sends one packet every period: a config's packet_rate would do nothing live
    and fail the offline replay after the session (it did, exit 1): refused up front."""
    setup = TELEOP.with_(packet_rate=100.0, duration=1.0, rtt=0.0)
    for run in (lambda: run_live(setup, tmp_path), lambda: run_follower(("127.0.0.1", 0), setup=setup),
                lambda: run_master(("127.0.0.1", 9), setup=setup)):
        with pytest.raises(InputError, match="packet_rate is the simulated testbed's"):
            run()
    config = tmp_path / "rate.toml"
    config.write_text("packet_rate = 100.0\n")
    assert main(["live", "--duration", "1", "--rtt", "0", "--config", str(config),
                 "--out", str(tmp_path / "out")]) == 2
    assert "packet_rate is the simulated testbed's" in capsys.readouterr().err
