"""Honest outcomes of a teleoperation run: its status and reason, the exit status, the sweep's count."""

import json
import logging

import pytest

from huntcrossley.cli import main
from huntcrossley.sweep.run import run_sweep
from huntcrossley.sweep.spec import parse_spec
from huntcrossley.sweep.store import load
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.outcome import outcome
from huntcrossley.teleop.setup import TELEOP


def _teleop(capsys, *args):
    code = main(["teleop", *args, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_the_papers_run_is_ok_and_exits_0(capsys):
    code, out = _teleop(capsys, "--duration", "6")
    assert code == 0 and out["status"] == "ok" and "hand-over completed" in out["status_reason"]
    last2 = simulate_teleop(TELEOP.with_(duration=6.0))
    f = last2.F_env_master[last2.t >= last2.t[-1] - 2.0]
    assert out["environment_force_rms"] == pytest.approx(float((f**2).mean() ** 0.5), rel=1e-12)


def test_a_run_that_diverges_says_what_ran_away_and_exits_1(capsys, tmp_path):
    # a soft gel pressed to 3 N with the paper's 100 mm basis kept (a taper of its own): the
    # follower goes past the basis, and GuAPE's step stops being finite
    config = tmp_path / "gel.toml"
    config.write_text("K = 10.0\nB = 2.0\nn = 1.5\ntaper_depth = 0.0051\n")
    args = ["--config", str(config), "--duration", "3"]
    code, out = _teleop(capsys, *args)
    assert code == 1 and out["status"] == "diverged" and not out["completed"]
    assert "ran away" in out["status_reason"] and "mm past the surface" in out["status_reason"]
    assert "beyond the Chebyshev basis's 100 mm range" in out["status_reason"]
    assert main(["teleop", *args]) == 1
    text = capsys.readouterr().out
    assert "status: diverged: the follower ran away" in text


def test_a_run_that_stops_early_counts_its_packets_consistently(capsys):
    """The step a run stops in sent and received unrecorded: counted, so no channel shows more
    packets delivered than sent (it showed -1 in flight at a zero round trip)."""
    code, out = _teleop(capsys, "--rtt", "0", "--material", "1e-6,1,1.5", "--duration", "2")
    assert code == 1 and not out["completed"]
    for counts in out["channel"].values():
        assert counts["in_flight"] >= 0
        assert counts["sent"] == sum(counts[k] for k in ("delivered", "lost", "late_dropped", "in_flight"))


def test_a_run_too_short_for_the_handover_is_incomplete(capsys):
    code, out = _teleop(capsys, "--duration", "0.9")  # the 1 s backward delay: no estimate arrives
    assert code == 1 and out["status"] == "incomplete"
    assert "no estimate reached the master" in out["status_reason"]
    assert main(["teleop", "--duration", "0.9"]) == 1
    assert "no hand-over: no estimate reached the master" in capsys.readouterr().out


def test_no_estimate_in_time_names_the_delay_the_channel_realised_not_the_nominal_one():
    # every backward packet held back 3 s more than the 1 s half of the 2 s round trip: 4 s
    run = simulate_teleop(TELEOP.with_(duration=1.5, reorder=1.0, reorder_delay=3.0), monitor=False)
    result = outcome(run)
    assert result["status"] == "incomplete"
    assert result["status_reason"] == "no estimate reached the master in 1.5 s (one-way delay 4 s)"
    run = simulate_teleop(TELEOP.with_(duration=0.9), monitor=False)
    assert outcome(run)["status_reason"].endswith("(one-way delay 1 s)")


def test_an_estimate_that_never_meets_the_tolerance_says_how_far_it_is():
    run = simulate_teleop(TELEOP.with_(duration=3.0, handover_tol=1e-9))
    out = outcome(run)
    assert out["status"] == "no hand-over"
    reason = out["status_reason"]
    assert "never met the 1e-09 N tolerance" in reason and "came down to" in reason
    assert "theta_" in reason and "off by" in reason
    # its error still fell in the run's last tenth, but far from the tolerance: no promise made
    assert "still coming down at the end of the 3 s run" in reason and "a longer one" not in reason


def test_an_estimate_still_converging_near_the_tolerance_says_a_longer_run_may_meet_it():
    """A heavily damped soft material (B / K = 7.5 s, n = 2.2): the error is 1.15 times the
    tolerance at 10 s, still coming down; the same run for 20 s hands over."""
    import numpy as np
    from numpy.lib.stride_tricks import sliding_window_view

    setup = TELEOP.with_(K=40.0, B=300.0, n=2.2)
    run = simulate_teleop(setup, monitor=False)
    out = outcome(run)
    # the hand-over criterion recomputed: RMS force error over each 0.5 s window all in contact
    w = int(round(setup.handover_window / setup.dt))
    e2 = sliding_window_view((run.F_hat_follower - run.F_e) ** 2, w).mean(axis=1)
    inside = sliding_window_view(run.x_f > setup.x_e, w).all(axis=1)
    rms = np.concatenate([np.full(w - 1, np.nan), np.where(inside, np.sqrt(e2), np.nan)])
    tenth = int(0.9 * len(rms))
    assert np.nanargmin(rms) >= tenth and np.nanmin(rms) < 0.9 * np.nanmin(rms[:tenth])
    assert rms[-1] <= np.nanmin(rms[int(0.8 * len(rms)):tenth])  # it ends below the ninth tenth's best
    assert 1.0 < np.nanmin(rms) / setup.handover_tol <= 2.0
    assert out["status"] == "no hand-over"
    assert "still coming down at the end of the 10 s run (a longer one may meet it)" in out["status_reason"]
    assert outcome(simulate_teleop(setup.with_(duration=20.0), monitor=False))["status"] == "ok"
    # the same run with its estimate's force off by 0.05 N over the last 0.3 s: it rises at the end
    run.F_hat_follower[-300:] += 0.05
    assert "coming down" not in outcome(run)["status_reason"]


def test_a_sweep_stores_each_points_outcome_and_counts_those_not_ok(tmp_path):
    from dask.distributed import Client, LocalCluster

    spec = parse_spec({"experiment": "teleop", "grid": {"duration": [0.9, 5.0]}})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        first = run_sweep(spec, tmp_path / "store", client=c)
        again = run_sweep(spec, tmp_path / "store", client=c)  # every point reused
    assert (first["computed"], first["failed"], first["not_ok"]) == (2, 0, 1)
    assert (again["reused"], again["not_ok"]) == (2, 1)
    ds = load(tmp_path / "store")
    assert (ds.status == "ok").all()  # both ran; one did not hand over
    assert list(ds.outcome.values) == ["incomplete", "ok"]
    assert "no estimate reached the master" in str(ds.outcome_reason.sel(duration=0.9).values)


def test_a_handover_to_a_wrong_model_is_inaccurate_and_exits_1(capsys):
    """The paper's EKF form identifies no material: its parameters follow the depth, so its force
    meets the follower's tolerance on the states the follower visits while the model it sends
    misses the environment's force at the master. The run completes its hand-over, but it is not
    ok: judged against the environment's force over the last 2 s, after the hand-over."""
    import numpy as np

    from huntcrossley.teleop.outcome import ACCURACY

    code, out = _teleop(capsys, "--estimator", "ekf_paper", "--duration", "10")
    run = simulate_teleop(TELEOP.with_(estimator="ekf_paper"))
    judged = (run.alpha > 0.99) & (run.t >= run.t[-1] - 2.0)
    assert judged.any(), "the paper's EKF no longer hands over: this test needs another wrong model"
    err = np.sqrt(np.mean((run.F_render[judged] - run.F_env_master[judged]) ** 2))
    scale = np.sqrt(np.mean(run.F_env_master[judged] ** 2))
    assert err > ACCURACY * scale
    assert code == 1 and out["status"] == "inaccurate"
    assert "hand-over completed at" in out["status_reason"]
    assert f"{100 * err / scale:.3g} % of its" in out["status_reason"]
    # the paper's own estimator renders the environment's force within it: ok
    ok = simulate_teleop(TELEOP)
    judged = (ok.alpha > 0.99) & (ok.t >= ok.t[-1] - 2.0)
    err = np.sqrt(np.mean((ok.F_render[judged] - ok.F_env_master[judged]) ** 2))
    assert err <= ACCURACY * np.sqrt(np.mean(ok.F_env_master[judged] ** 2))
    assert outcome(ok)["status"] == "ok"
