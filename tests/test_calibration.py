"""The calibration study (huntcrossley.experiments.calibration): its records are the law plus the
stated noise, its fractions and their Wilson intervals are the textbook's, its points are refused
with one line where they are bad, and it runs as the sweep experiment ``coverage``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huntcrossley._validate import InputError
from huntcrossley.experiments.calibration import MATERIALS, CoveragePoint, coverage_table


def test_a_noise_free_record_is_the_law():
    K, B, n, centre, amplitude, hz = MATERIALS["damped-gel"]
    d, dd, f, truth = CoveragePoint(material="damped-gel", noise_force=0.0, noise_position=0.0,
                                    noise_velocity=0.0, duration=1.0).record()
    t = np.arange(1000) * 1e-3
    np.testing.assert_allclose(d, centre + amplitude * np.sin(2 * np.pi * hz * t), rtol=1e-14)
    np.testing.assert_allclose(dd, 2 * np.pi * hz * amplitude * np.cos(2 * np.pi * hz * t), rtol=1e-12,
                               atol=1e-15)
    np.testing.assert_allclose(f, d**n * K + B * d**n * dd, rtol=1e-12)
    assert truth == (K, B, n)
    # the damped gel's damping is about a fifth of its force, the silicone's 0.2 %: one high and
    # one low damping share
    assert 0.1 < np.max(np.abs(B * dd)) / K < 0.3


def test_the_noise_is_as_stated_and_seeded():
    clean = CoveragePoint(noise_force=0.0, noise_position=0.0, noise_velocity=0.0).record()
    noisy = CoveragePoint(seed=3).record()
    again = CoveragePoint(seed=3).record()
    other = CoveragePoint(seed=4).record()
    for a, b in zip(noisy[:3], again[:3], strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(noisy[2], other[2])
    peak = np.abs(clean[2]).max()
    for got, want in ((noisy[0] - clean[0], 1e-5), (noisy[1] - clean[1], 1e-3),
                      (noisy[2] - clean[2], 0.01 * peak)):
        assert np.std(got) == pytest.approx(want, rel=0.05)  # 5000 draws: 1 % standard error


@pytest.mark.parametrize("change, message", [
    ({"method": "nosuch"}, "method must be a registered estimator"),
    ({"material": "steel"}, "unknown material 'steel'"),
    ({"seed": -1}, "seed must be a non-negative whole number"),
    ({"seed": True}, "seed must be a non-negative whole number"),
    ({"duration": 0.01}, "duration must be from 0.1 to 600 s"),
    ({"noise_force": 2.0}, "noise_force is a fraction of the peak force"),
    ({"noise_velocity": -1e-3}, "noise_velocity"),
])
def test_bad_points_are_refused_in_one_line(change, message):
    with pytest.raises(InputError, match=message) as info:
        CoveragePoint(**change)
    assert "\n" not in str(info.value)


def _wilson(k, n, z=1.959963984540054):
    """Wilson's score interval, written out (Wilson 1927, as in every statistics text)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def _row(method, K_cov, B_cov, health="converged", wrong=False):
    return {"method": method, "health": health, "converged_wrong": wrong,
            "K_identified": K_cov is not None, "K_covered": K_cov,
            "B_identified": B_cov is not None, "B_covered": B_cov,
            "n_identified": True, "n_covered": True}


def test_the_table_counts_and_its_intervals_are_wilsons():
    rows = ([_row("lm", True, True)] * 17 + [_row("lm", False, None, "partial")] * 3
            + [_row("lm", True, False, "converged", True)] + [{"method": "lm", "error": "X: y"}])
    table = coverage_table(rows)["lm"]
    assert (table["runs"], table["failed"], table["converged"], table["converged_wrong"]) == (21, 1, 18, 1)
    assert (table["K"]["identified"], table["K"]["covered"]) == (21, 18)
    assert (table["B"]["identified"], table["B"]["covered"]) == (18, 17)
    assert table["K"]["fraction"] == pytest.approx(18 / 21)
    np.testing.assert_allclose(table["K"]["fraction_interval"], _wilson(18, 21), rtol=1e-9)
    np.testing.assert_allclose(table["n"]["fraction_interval"], _wilson(21, 21), rtol=1e-9)
    never = coverage_table([_row("ekf", True, None)])["ekf"]["B"]
    assert never["fraction"] is None and never["fraction_interval"] is None


def test_coverage_runs_as_a_sweep(tmp_path):
    """Four points through the sweep: the stored rows are the points' own, and the figures map
    the mean force's coverage, which a force regression (no K, B, n intervals) has too."""
    from huntcrossley.sweep import load, parse_spec, run_sweep
    from huntcrossley.sweep.plots import write_figures

    spec = {"experiment": "coverage", "grid": {"method": ["lm", "quadpoly"], "seed": [0, 1]},
            "fixed": {"material": "silicone", "duration": 2.0}}
    summary = run_sweep(parse_spec(spec), tmp_path / "store", workers=1, processes=False)
    assert (summary["points"], summary["computed"], summary["failed"]) == (4, 4, 0)
    ds = load(tmp_path / "store")
    for seed in (0, 1):
        direct = CoveragePoint(method="lm", material="silicone", seed=seed, duration=2.0).run()
        stored = ds.sel({"method": "lm", "seed": seed})
        for key in ("K_lo", "K_hi", "n_lo", "n_hi", "K_true", "F_lo", "F_hi", "F_z"):
            assert float(stored[key]) == pytest.approx(direct[key], rel=1e-12)
        assert bool(stored["K_covered"]) == direct["K_covered"]
        assert str(stored["health"].values) == direct["health"]
        regression = CoveragePoint(method="quadpoly", material="silicone", seed=seed, duration=2.0).run()
        assert regression["K_covered"] is None and regression["F_covered"] is not None
        assert bool(ds.sel({"method": "quadpoly", "seed": seed})["F_covered"]) == regression["F_covered"]
    names = sorted(p.name for p in write_figures(ds, tmp_path / "figures", formats=("png",)))
    assert names == ["box_method=lm.png", "box_method=quadpoly.png", "line_F_covered.png"]


def test_the_standardised_error_reads_an_interval_as_centre_plus_minus_z_sd():
    from scipy.stats import norm

    from huntcrossley.experiments.calibration import standardised_error

    # [8, 12] at 95 %: centre 10, sd 2 / 1.95996...; truth 9 lies 1 / sd below the centre
    assert standardised_error(8.0, 12.0, 9.0) == pytest.approx(norm.ppf(0.975) / 2.0, rel=1e-12)
    assert standardised_error(8.0, 12.0, 10.0) == 0.0
    assert standardised_error(8.0, 12.0, 13.0, level=0.5) == pytest.approx(-3.0 * norm.ppf(0.75) / 2.0)
    # about an estimate of 9 in [8, 12]: the half-width on the truth's side, 3 above, 1 below
    z = norm.ppf(0.975)
    assert standardised_error(8.0, 12.0, 10.5, centre=9.0) == pytest.approx(-1.5 / (3.0 / z), rel=1e-12)
    assert standardised_error(8.0, 12.0, 8.5, centre=9.0) == pytest.approx(0.5 / (1.0 / z), rel=1e-12)
    rows = [{**_row("lm", True, None), "K_z": z, "n_z": None} for z in (1.0, -2.0, 2.0)]
    table = coverage_table(rows)["lm"]
    assert table["K"]["z_rms"] == pytest.approx(math.sqrt(3.0))
    assert table["B"]["z_rms"] is None and table["n"]["z_rms"] is None
    assert table["K"]["z_rms_chance"] == pytest.approx((0.2682, 1.7653), abs=5e-4)  # sqrt(chi2(3) / 3)
    assert table["B"]["z_rms_chance"] is None


@pytest.mark.parametrize("runs", [20, 40, 80])
def test_the_chance_range_of_the_rms_holds_95_percent_of_right_widths_rms(runs):
    from huntcrossley.experiments.calibration import chance_range

    # independent: the RMS of standard normal errors (intervals of the right width), drawn
    rms = np.sqrt(np.mean(np.random.default_rng(runs).standard_normal((40_000, runs)) ** 2, axis=1))
    lo, hi = chance_range(runs)
    assert np.mean(rms < lo) == pytest.approx(0.025, abs=0.003)
    assert np.mean(rms > hi) == pytest.approx(0.025, abs=0.003)
    assert chance_range(0) is None


@pytest.mark.parametrize("method", ["ekf", "ukf"])
@pytest.mark.parametrize("duration", [2.0, 20.0])
def test_the_filters_intervals_have_the_right_width_on_short_and_long_records(method, duration):
    """The filters' errors over their intervals' sd have an RMS near 1 on records of 2 s and of
    20 s (K and n, 4 materials x 20 seeds: the RMS of 80 draws is within 8 % of its value, one
    sd; of 20, a third of the time beyond 16 %): the data's sums behind the intervals remember at least
    as long as the filters do (with a memory of 2 s, a 20 s record's RMS was 0.42: intervals
    more than twice too wide, all 40 of 40 covered)."""
    from huntcrossley.experiments.calibration import coverage_rows

    table = coverage_table(coverage_rows((method,), tuple(MATERIALS), 20, duration=duration))[method]
    for k in ("K", "n"):
        assert table[k]["identified"] >= 60
        assert 0.75 <= table[k]["z_rms"] <= 1.3, (k, table[k])


def test_a_coverage_sweep_whose_batches_differ_in_what_was_identified_loads(tmp_path):
    """One batch in which B was identified in no run stores B's columns as nulls, another holds
    booleans: the store loads (it had raised pyarrow's "incompatible types: double vs bool"),
    with NaN where B was not identified, and the rows read back through pandas, whose missing
    values are NaN, make the same table as the points' own rows."""
    import pandas as pd

    from huntcrossley.sweep import load, parse_spec, run_sweep

    spec = {"experiment": "coverage", "grid": {"method": ["lm"], "material": ["silicone", "damped-gel"]},
            "fixed": {"seed": 0, "duration": 1.0}, "batch_size": 1}
    summary = run_sweep(parse_spec(spec), tmp_path / "store", workers=1, processes=False)
    assert summary["failed"] == 0
    ds = load(tmp_path / "store")
    direct = {m: CoveragePoint(method="lm", material=m, seed=0, duration=1.0).run()
              for m in ("silicone", "damped-gel")}
    assert direct["silicone"]["B_covered"] is None and direct["damped-gel"]["B_covered"] is not None
    assert math.isnan(float(ds["B_covered"].sel({"method": "lm", "material": "silicone"})))
    assert (float(ds["B_covered"].sel({"method": "lm", "material": "damped-gel"}))
            == float(direct["damped-gel"]["B_covered"]))
    rows = pd.read_parquet(tmp_path / "store" / "batches").to_dict("records")
    got, want = coverage_table(rows)["lm"], coverage_table(list(direct.values()))["lm"]
    assert (got["runs"], got["failed"]) == (2, 0)
    for k in ("K", "B", "n"):
        assert (got[k]["identified"], got[k]["covered"]) == (want[k]["identified"], want[k]["covered"])
        if want[k]["z_rms"] is None:
            assert got[k]["z_rms"] is None
        else:
            assert got[k]["z_rms"] == pytest.approx(want[k]["z_rms"], rel=1e-12)


def test_the_force_point_is_on_the_motion_and_its_force_the_laws():
    """The point F is judged at: on the record's motion (depth and rate on its ellipse), the law's
    force there, drawn from the seed apart from the record's noise (phases spread over the cycle)."""
    phases = []
    for material, (K, B, n, centre, amplitude, hz) in MATERIALS.items():
        for seed in range(20):
            x, v, F = CoveragePoint(material=material, seed=seed).force_point()
            s, c = (x - centre) / amplitude, v / (amplitude * 2 * np.pi * hz)
            assert s * s + c * c == pytest.approx(1.0, rel=1e-12)
            assert F == pytest.approx(x**n * (K + B * v), rel=1e-14)
            phases.append(math.atan2(s, c))
    assert CoveragePoint(seed=3).force_point() == CoveragePoint(seed=3).force_point()
    # 80 phases uniform on the circle: each quarter holds 20 +- 4 (one sd), all four at least 8
    counts = np.histogram(phases, bins=4, range=(-np.pi, np.pi))[0]
    assert counts.min() >= 8


def test_a_regression_is_judged_on_its_force_alone():
    """A force regression (no K, B, n intervals) runs as a point: K, B, n unidentified, F judged;
    the table says it gives no K, B, n intervals rather than "not identified"."""
    from huntcrossley.experiments.calibration import format_coverage

    point = CoveragePoint(method="chebyshev_kf", material="silicone", seed=0)
    row = point.run()
    assert not any(row[f"{k}_identified"] for k in "KBn")
    lo, hi = row["F_lo"], row["F_hi"]
    assert row["F_identified"] and lo < hi and row["F_covered"] == (lo <= row["F_true"] <= hi)
    assert row["F_true"] == point.force_point()[2]
    lm = CoveragePoint(method="lm", material="silicone", seed=0).run()
    table = coverage_table([row, lm])
    assert table["chebyshev_kf"]["identifies"] is False and table["lm"]["identifies"] is True
    assert (table["chebyshev_kf"]["F"]["identified"], table["chebyshev_kf"]["F"]["covered"]) == (
        1, int(row["F_covered"]))
    text = format_coverage(table)
    line = next(ln for ln in text.splitlines() if ln.startswith("chebyshev_kf"))
    assert "no K, B, n intervals" in line and "not identified" not in line
