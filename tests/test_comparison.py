"""The section III study: what the issue says it must show, against the truth and Table I."""

import json
import re

import numpy as np
import pytest

from huntcrossley import InputError, paper
from huntcrossley.cli import main
from huntcrossley.estimators import ESTIMATORS
from huntcrossley.experiments.comparison import compare, convergence_time, paper_row
from huntcrossley.experiments.scenarios import COMPARISON, comparison_trajectory

TRUTH = {"K": 300.0, "B": 122.0, "n": 1.5}
NOISE_FREE = COMPARISON.with_(noise_force=0.0, noise_position=0.0, noise_velocity=0.0)


@pytest.fixture(scope="module")
def noise_free():
    return compare(NOISE_FREE, keep_history=False)[1]


@pytest.fixture(scope="module")
def noisy():
    return compare(COMPARISON, keep_history=False)[1]


def rel_err(result, key):
    return abs(result.stats[key]["mean"] - TRUTH[key]) / TRUTH[key]


@pytest.mark.parametrize("name,tol", [("haddadi", 0.01), ("lm", 0.01), ("gradient_descent", 0.05),
                                      ("ekf", 0.05), ("ukf", 0.01)])
def test_noise_free_recovery(noise_free, name, tol):
    r = noise_free[name]
    assert r.converged
    for key in TRUTH:
        assert rel_err(r, key) < tol, (name, key, r.stats[key])


@pytest.mark.parametrize("name", ["chebyshev_rls", "chebyshev_kf"])
def test_noise_free_chebyshev_converges(noise_free, name):
    assert noise_free[name].converged
    assert len(noise_free[name].stats["theta"]["mean"]) == 2 * COMPARISON.terms


TABLE_I_ROWS = [n for n, cls in ESTIMATORS.items() if cls.paper_row and not cls.variant_of]


def test_every_table_i_row_has_its_estimator():
    assert sorted(ESTIMATORS[n].paper_row for n in TABLE_I_ROWS) == sorted(paper.TABLE_I)


@pytest.mark.parametrize("name", TABLE_I_ROWS)
def test_noise_free_force_mse_at_or_below_table_i_or_its_floor(noise_free, name):
    r = noise_free[name]
    theirs = paper_row(name)["force_mse"]
    if r.force_mse > theirs:
        # only allowed where the method's own approximation cannot reach the paper's value
        assert r.floor is not None and r.floor > theirs, (name, r.force_mse, r.floor, theirs)


def test_haddadi_floor_is_the_log_linearisation():
    # the ln(1+z) ~ z floor: above the paper's 1.219e-5, near the 2.4e-5 the issue measured
    r = compare(NOISE_FREE, ["haddadi"], keep_history=False)[1]["haddadi"]
    assert 2.0e-5 < r.floor < 3.0e-5
    assert r.force_mse >= 0.9 * r.floor


@pytest.mark.parametrize("name", ["haddadi", "lm", "gradient_descent", "ekf", "ukf"])
def test_noisy_estimates_within_a_few_percent(noisy, name):
    r = noisy[name]
    for key in TRUTH:
        assert rel_err(r, key) < 0.05, (name, key, r.stats[key])


def test_paper_formulation_ekf_differs_and_fails_to_converge(noisy):
    # the paper's EKF formulation (K, B linear, no rate measurement) does not converge, and does
    # not identify n; the log-form EKF with the rate measured does
    assert not noisy["ekf_paper"].converged
    assert noisy["ekf_paper"].stats["n"]["mean"] < 1.0
    assert noisy["ekf"].converged and rel_err(noisy["ekf"], "n") < 0.01


def test_seeded_runs_are_deterministic():
    short = COMPARISON.with_(duration=1.0)
    a = comparison_trajectory(short)
    b = comparison_trajectory(short)
    c = comparison_trajectory(short.with_(seed=1))
    np.testing.assert_array_equal(a.force_meas, b.force_meas)
    assert not np.array_equal(a.force_meas, c.force_meas)
    ra = compare(short, ["lm", "chebyshev_kf"], keep_history=False)[1]
    rb = compare(short, ["lm", "chebyshev_kf"], keep_history=False)[1]
    assert ra["lm"].stats == rb["lm"].stats and ra["lm"].force_mse == rb["lm"].force_mse


def test_trajectory_stays_in_the_stated_depth_range():
    tr = comparison_trajectory(NOISE_FREE.with_(duration=5.0))
    assert 0.049 < tr.d.min() and tr.d.max() < 0.151
    # the force is the Hunt-Crossley law of the true state
    np.testing.assert_allclose(tr.force, tr.d**1.5 * (300 + 122 * tr.dd), rtol=1e-12)


def test_convergence_time_definition():
    t = np.arange(1000) * 0.01
    step = np.where(t < 3.0, 0.0, 1.0)[:, None]  # settles at t = 3 s exactly
    tc = convergence_time(t, step + 1.0, tol=0.05, smooth=0.0)
    assert tc == pytest.approx(3.0)
    assert convergence_time(t, (1.0 + (t > 9.0))[:, None], smooth=0.0) is None  # settles too late


def test_compare_cli_json(capsys, tmp_path):
    assert main(["compare", "--duration", "2", "--methods", "haddadi,chebyshev_kf", "--json",
                 "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    h = out["methods"]["haddadi"]
    assert set(h) >= {"converged", "convergence_time", "K", "B", "n", "force_mse"}
    assert set(h["K"]) == {"mean", "var"}
    assert len(out["methods"]["chebyshev_kf"]["theta"]) == 8
    # both are Fig. 3's (linearised): Fig. 2 would be empty, and is not drawn
    assert sorted(p.rsplit("/", 1)[1] for p in out["figures"]) == [
        "figure3_linearised.png", "figure3_linearised.svg"]
    assert "note: Fig. 2 not drawn: none of the methods run is in it" in captured.err
    assert main(["compare", "--duration", "2", "--methods", "lm,haddadi", "--json",
                 "--out", str(tmp_path / "both")]) == 0
    assert len(json.loads(capsys.readouterr().out)["figures"]) == 4


def test_compare_cli_bad_method():
    assert main(["compare", "--methods", "haddadi,nope"]) == 2


@pytest.mark.parametrize("changes,needle", [
    ({"seed": -1}, "seed must be a non-negative whole number"),
    ({"seed": 1.5}, "seed must be a non-negative whole number"),
    ({"seed": True}, "seed must be a non-negative whole number"),
    ({"noise_force": 2e6}, "noise_force must be at most 1e+06 N"),
    ({"noise_position": 0.2}, "noise_position must be at most 0.1 m"),
    ({"noise_velocity": 11.0}, "noise_velocity must be at most 10 m/s"),
    ({"duration": 1000.001}, "duration must be at most 1,000,000 samples"),
    ({"duration": 2.0, "dt": 1e-9}, "duration must be at most 1,000,000 samples (0.001 s at 1e+09 Hz)"),
    ({"K": 1e308}, "the material K=1e+308, B=122, n=1.5 gives 5.81e+306 N at the deepest depth 0.15 m"),
])
def test_scenario_settings_bounded(changes, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        COMPARISON.with_(**changes)


def test_the_longest_run_allowed_is_accepted_everywhere():
    from huntcrossley.experiments.scenarios import GUAPE, MAX_SAMPLES, TELEOP

    for setup in (COMPARISON, GUAPE, TELEOP):
        longest = setup.with_(duration=MAX_SAMPLES * setup.dt)
        assert longest.duration == 1000.0
        with pytest.raises(InputError, match="at most 1,000,000 samples"):
            setup.with_(duration=1e12)


def test_compare_refuses_no_method_and_a_method_twice():
    with pytest.raises(InputError, match="no method given"):
        compare(COMPARISON.with_(duration=0.05), [])
    with pytest.raises(InputError, match="lm given twice"):
        compare(COMPARISON.with_(duration=0.05), ["lm", "lm"])


def test_quad_polys_force_mse_brackets_the_papers_by_its_forgetting():
    """Table I's Quad Poly force MSE, 8.064e-3, is below ours (forgetting 0.999) and above the
    same estimator's with 0.998: the paper gives no forgetting factor, and the MSE falls with a
    shorter memory, which tracks the quadratic's local fit better (docs/paper-notes.md)."""
    from huntcrossley.estimators import make

    traj = comparison_trajectory(COMPARISON)
    half = len(traj.t) // 2
    mse = {}
    for forgetting in (0.999, 0.998):
        est = make("quadpoly", forgetting=forgetting)
        history = est.run(traj.d_meas, traj.dd_meas, traj.force_meas)
        mse[forgetting] = float(np.mean((history.predicted[half:] - traj.force[half:]) ** 2))
    theirs = paper.TABLE_I["Quad Poly"]["force_mse"]
    assert mse[0.998] < theirs < mse[0.999]


def test_the_section_iii_studys_quad_poly_is_at_or_below_the_papers_force_mse():
    """The study runs Quad Poly with the shorter memory of the test above (its
    ``study_forgetting``): converged, its force MSE at or below Table I's, as the paper's."""
    result = compare(COMPARISON, ["quadpoly"], keep_history=False)[1]["quadpoly"]
    row = paper.TABLE_I["Quad Poly"]
    assert result.converged == row["converged"]
    assert result.force_mse <= row["force_mse"]


def test_an_estimate_no_sample_moved_has_not_converged():
    """Table I's t_c is when the estimate settles; one that never moved (no sample in contact)
    settled at once, yet converged to nothing."""
    _, results = compare(NOISE_FREE.with_(offset=-0.2, duration=1.0), methods=["haddadi", "lm"])
    for result in results.values():
        assert result.counts["used"] == 0
        assert not result.converged and result.convergence_time is None


def test_a_run_too_short_for_a_first_estimate_reports_none_not_the_placeholder(capsys):
    """10 samples: lm, ekf, chebyshev_kf and haddadi hold only their starting placeholders, so
    no estimate is printed (their row's cells say "-"), none counts as converged, and the JSON
    gives null."""
    import json

    from huntcrossley.cli import main

    assert main(["compare", "--duration", "0.01", "--methods", "lm,ekf,chebyshev_kf,haddadi",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    results = out["methods"]
    for name in ("lm", "ekf", "haddadi"):
        row = results[name]
        assert row["converged"] is False and row["K"] is None and row["n"] is None, row
    assert results["chebyshev_kf"]["theta"] is None
    assert main(["compare", "--duration", "0.01", "--methods", "lm,chebyshev_kf"]) == 0
    text = capsys.readouterr().out
    lm = next(line for line in text.splitlines() if line.startswith("lm "))
    assert lm.split()[1:] == ["no", "-", "-", "-", "-", "-", "-"]
    assert "no estimate: the run ended before its first one" in text
