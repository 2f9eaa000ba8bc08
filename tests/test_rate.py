"""The derived depth rate: against the analytic derivative of sines up to 40 Hz at 1 kHz, with and
without position noise; its own error estimate; when it is not trusted; and the engine records
fitted without their rate column, against the K, B, n their sidecars' engine parameters imply."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from huntcrossley.fit import fit_record
from huntcrossley.io import Record, load, read_csv
from huntcrossley.rate import TRUST_LIMIT, estimate_rate

sys.path.insert(0, str(Path(__file__).parent))
from test_engine_records import DATA as ENGINES  # noqa: E402
from test_engine_records import implied_hc  # noqa: E402

RATE = 1000.0
T = np.arange(3001) / RATE


def sine(freq, amplitude=1e-3, mean=2e-3):
    w = 2 * math.pi * freq
    return mean + amplitude * np.sin(w * T), amplitude * w * np.cos(w * T)


def rel_rms(a, b):
    return math.sqrt(np.mean((a - b) ** 2) / np.mean(b**2))


@pytest.mark.parametrize("freq", [0.5, 4.0, 17.0, 25.0, 40.0])
def test_noise_free_sines_to_the_analytic_derivative(freq):
    d, truth = sine(freq)
    est = estimate_rate(T, d)
    peak = np.max(np.abs(truth))
    # a degree-5 local fit is exact to the 6th Taylor term: for 40 Hz at 1 kHz (w dt = 0.25) the
    # error is of order (w dt)^6 / 100 of the amplitude inside; the first and last samples, where
    # the end window's fit is evaluated off centre, err more
    assert np.max(np.abs(est.rate - truth)[10:-10]) < 1e-4 * peak
    assert np.max(np.abs(est.rate - truth)) < 2e-3 * peak
    assert est.trusted and est.error < 1e-3


@pytest.mark.parametrize("freq", [0.5, 4.0, 17.0, 25.0, 40.0])
@pytest.mark.parametrize("noise", [1e-6, 1e-5])
def test_noisy_sines_far_better_than_a_central_difference(freq, noise):
    d, truth = sine(freq)
    noisy = d + np.random.default_rng(int(freq * 10) + int(noise * 1e7)).normal(0.0, noise, d.size)
    est = estimate_rate(T, noisy)
    inner = slice(50, -50)
    err = rel_rms(est.rate[inner], truth[inner])
    raw = rel_rms(np.gradient(noisy, T)[inner], truth[inner])
    # the central difference of A sin(w t) is A w cos(w t) sin(x) / x, x = w dt, and its noise
    # sigma / (sqrt(2) dt) against an RMS rate of A w / sqrt(2)
    x = 2 * math.pi * freq / RATE
    expected_raw = math.hypot(noise / (1e-3 * x), 1 - math.sin(x) / x)
    assert raw == pytest.approx(expected_raw, rel=0.1)
    assert err < 0.3 * raw
    assert err < (0.005 if noise == 1e-6 else 0.02)
    # the estimate's own error figure is within a factor 2 of the truth
    assert 0.5 < est.error / err < 2.0


def test_uneven_sampling_goes_through_an_even_grid():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.7e-3, 1.3e-3, 3000))
    d = 2e-3 + 1e-3 * np.sin(2 * math.pi * 5 * t)
    truth = 1e-3 * 2 * math.pi * 5 * np.cos(2 * math.pi * 5 * t)
    est = estimate_rate(t, d)
    assert est.resampled and est.trusted
    assert rel_rms(est.rate[20:-20], truth[20:-20]) < 1e-4


def test_motion_too_fast_for_the_sampling_is_not_trusted():
    d, truth = sine(200.0)  # 5 samples a period
    est = estimate_rate(T, d)
    assert rel_rms(est.rate, truth) > TRUST_LIMIT  # really wrong
    assert not est.trusted and "estimated error" in est.reason
    assert est.error > TRUST_LIMIT


def test_a_gap_in_the_record_is_bridged_by_deriving_each_stretch_on_its_own():
    """100 samples missing: the rate is not known across the gap, but on each side it is; each
    stretch is derived alone, and the rate matches the analytic derivative on both."""
    d, truth = sine(4.0)
    keep = np.ones(T.size, bool)
    keep[1000:1100] = False
    est = estimate_rate(T[keep], d[keep])
    assert est.trusted and est.stretches == 2 and "2 stretches between the record's gaps" in est.describe()
    assert rel_rms(est.rate, truth[keep]) < 1e-4


def test_gaps_too_close_for_a_rate_between_them_are_not_trusted():
    """Every tenth sample of a stretch in the middle kept: 159 of the 1561 samples (the first of the
    160 kept joins the stretch before it) lie between gaps closer than the nine samples a rate is
    derived from, above 1 %."""
    d, _ = sine(4.0)
    keep = np.ones(T.size, bool)
    keep[1000:2600] = np.arange(1600) % 10 == 0
    est = estimate_rate(T[keep], d[keep])
    assert not est.trusted and "159 samples lie between gaps closer than 9 samples" in est.reason


def test_b_reported_unidentifiable_when_the_rate_cannot_be_trusted():
    d, truth = sine(200.0, amplitude=0.3e-3)
    f = d**1.5 * (3e5 + 1e6 * truth)
    rec = Record(T, d, estimate_rate(T, d).rate, f, rate_derived=True,
                 rate_estimate=estimate_rate(T, d))
    res = fit_record(rec)
    assert res.B is None and res.identifiable["B"] is False and res.ci95["B"] is None
    assert res.reasons["B"].startswith("the derived rate cannot be trusted: its estimated error is")


def test_fast_motion_b_recovered_from_a_derived_rate(tmp_path):
    """25 Hz at 1 kHz with 1 um of noise (a GCV smoothing spline's rate is near 0 here): B within 1 %."""
    d, rate = sine(25.0)
    rng = np.random.default_rng(7)
    K, B, n = 3e5, 1.2e6, 1.5
    force = d**n * (K + B * rate) + rng.normal(0, 0.01, d.size)
    noisy = d + rng.normal(0, 1e-6, d.size)
    path = tmp_path / "fast.csv"
    np.savetxt(path, np.column_stack([T, noisy, force]), delimiter=",", header="time,depth,force",
               comments="")
    rec = read_csv(path)
    assert rec.rate_derived and rec.rate_estimate.trusted
    res = fit_record(rec)
    assert res.identifiable["B"]
    assert res.K == pytest.approx(K, rel=0.01) and res.n == pytest.approx(n, rel=0.005)
    assert res.B == pytest.approx(B, rel=0.01)


@pytest.mark.parametrize("name", ["opensim_sphere", "drake_sphere"])
def test_engine_records_fitted_without_their_rate_column(tmp_path, name):
    lines = (ENGINES / f"{name}.csv").read_text().splitlines()
    body = [ln.split(",") for ln in lines if not ln.startswith("#")]
    assert body[0] == ["time (s)", "depth (m)", "depth rate (m/s)", "force (N)"]
    stripped = tmp_path / f"{name}.csv"
    stripped.write_text("\n".join(",".join((r[0], r[1], r[3])) for r in body) + "\n")
    K, B, n = implied_hc(json.loads((ENGINES / f"{name}.json").read_text()))
    rec = load(stripped)
    assert rec.rate_derived and rec.rate_estimate.trusted
    truth = np.array([float(r[2]) for r in body[1:]])
    assert rel_rms(rec.dd, truth) < 1e-5
    res = fit_record(rec)
    assert res.identifiable == {"K": True, "B": True, "n": True}
    assert res.K == pytest.approx(K, rel=1e-5)
    assert res.B == pytest.approx(B, rel=1e-5)
    assert res.n == pytest.approx(n, rel=1e-6)


@pytest.mark.parametrize("missing,stretches", [(4, 1), (5, 2)])
def test_a_gap_of_exactly_five_sample_intervals_is_bridged_by_the_derivative(missing, stretches):
    """Four rows missing at 1 kHz leave a 5 ms step, five median steps: at the limit, not beyond it
    (the time stamps' round-off made it read as 5.0000001); five missing split the record."""
    t = np.arange(4000) * 1e-3
    keep = np.ones(t.size, bool)
    keep[2000:2000 + missing] = False
    est = estimate_rate(t[keep], 0.003 + 0.002 * np.sin(5.0 * t[keep]))
    assert est.trusted and est.stretches == stretches
    assert rel_rms(est.rate, 0.01 * np.cos(5.0 * t[keep])) < 1e-6
