"""A depth at or below a picometre is no contact: a subnormal depth from a sensor's arithmetic
(5e-324, 2.2e-308, 1e-300) must not reach any estimator's state (``d^n`` of it under- or
overflows and poisons a regression)."""

import math

import numpy as np
import pytest

from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.model.vector import D_MIN

PROBES = [(0.03, 0.0), (0.05, 0.02), (0.07, -0.02)]


def _record(seconds=3.0):
    t = np.arange(int(seconds * 1000)) * 1e-3
    d = 0.05 + 0.02 * np.sin(2.0 * t)
    dd = 0.04 * np.cos(2.0 * t)
    force = d**1.5 * (300.0 + 122.0 * dd) + np.random.default_rng(3).normal(0.0, 0.01, t.size)
    return d, dd, force


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
@pytest.mark.parametrize("tiny", [5e-324, 2.2250738585072014e-308, 1e-300, 1e-13, D_MIN])
def test_a_subnormal_or_picometre_depth_is_no_contact_and_moves_no_prediction(name, tiny):
    est = make(name)
    est.run(*_record())
    before = [est.predict_force(d, dd) for d, dd in PROBES]
    theta = np.array(est.theta, dtype=float)
    out_of_contact = est.counts["out-of-contact"]
    for force in (0.0, 1.0, 1e3):  # whatever force the sensor reports with it
        est.update(tiny, 0.01, force)
    assert est.counts["out-of-contact"] == out_of_contact + 3
    after = [est.predict_force(d, dd) for d, dd in PROBES]
    assert np.array_equal(np.asarray(after), np.asarray(before), equal_nan=True)
    assert np.array_equal(np.array(est.theta, dtype=float), theta, equal_nan=True)


def test_the_floor_is_a_picometre_far_below_measured_contact():
    # the shallowest depth the battery and the phantoms hold is 0.1 mm: eight orders above it
    assert D_MIN == 1e-12 and math.ulp(0.0) < D_MIN < 1e-4 * 1e-4


@pytest.mark.parametrize("name", ["lm", "gradient_descent"])
def test_after_its_first_estimate_a_window_method_predicts_a_finite_force_through_a_change(name):
    """A damping-dominated material (K = 1, B = 122, n = 1) that changes tenfold: the window
    starts again from the change, and while it refills the last estimate still predicts."""
    t = np.arange(20000) * 1e-3
    d = 0.05 + 0.02 * np.sin(np.pi * t)
    dd = 0.02 * np.pi * np.cos(np.pi * t)
    scale = np.where(t < 10.0, 1.0, 10.0)
    force = scale * d * (1.0 + 122.0 * dd)
    force = force + np.random.default_rng(5).normal(0.0, 0.01 * np.abs(force).max(), t.size)
    est = make(name)
    history = est.run(d, dd, force)
    first = int(np.argmax(np.isfinite(history.predicted)))
    assert first <= 100  # the bootstrap's samples only
    assert np.all(np.isfinite(history.predicted[first:]))
    assert est.health_reason and history.status[first:].size


SPIKES = [("force", 5, 3000.0), ("depth", 5, 99.0), ("rate", 5, 50.0), ("force", 0, 9e8),
          ("rate", 5, 9e3), ("force", 49, 1e4)]


#: the paper's own filters hold no samples back (the first sets d and dd, from a given start)
HOLDING = sorted(n for n in ESTIMATORS if getattr(make(n), "scale_free", True))


def _predicts_as_without(name, channel, indices, values):
    """``name`` run on :func:`_record` with ``channel``'s samples ``indices`` set to ``values``
    predicts, at every probe, what it predicts on the record without those samples, to
    round-off; returns both estimators (spiked, clean)."""
    d, dd, force = _record()
    clean = make(name)
    clean.run(*(np.delete(x, indices) for x in (d, dd, force)))
    series = {"depth": d.copy(), "rate": dd.copy(), "force": force.copy()}
    series[channel][indices] = values
    spiked = make(name)
    spiked.run(series["depth"], series["rate"], series["force"])
    scale = float(np.sqrt(np.mean(force**2)))
    for probe in PROBES:
        assert abs(spiked.predict_force(*probe) - clean.predict_force(*probe)) < 1e-9 * scale
    return spiked, clean


@pytest.mark.parametrize("name", HOLDING)
@pytest.mark.parametrize("channel,index,value", SPIKES)
def test_a_spike_among_the_held_samples_moves_nothing(name, channel, index, value):
    """A spike among the first samples, the ones held back to set the scales and the start (so
    no innovation test can judge them), is dropped and counted as rejected: every prediction is
    that of the same record without that sample, to round-off."""
    spiked, clean = _predicts_as_without(name, channel, [index], [value])
    assert spiked.counts["rejected"] >= clean.counts["rejected"] + 1
    assert sum(spiked.counts.values()) == _record()[0].size


PAIRS = [("force", 5, 3000.0), ("depth", 20, 99.0), ("rate", 44, -50.0), ("force", 46, 3000.0),
         ("force", 47, -3000.0), ("depth", 48, 99.0), ("force", 0, 3000.0), ("force", 1, 3000.0),
         ("depth", 1, 99.0), ("rate", 1, -50.0)]


@pytest.mark.parametrize("name", HOLDING)
@pytest.mark.parametrize("channel,index,value", PAIRS)
def test_two_spikes_in_a_row_among_the_held_samples_move_nothing(name, channel, index, value):
    """A glitch two samples long (both beyond both sides of the pair, the same way) is dropped
    as one spike, also where it ends one or none before the held samples do (47, 48; 48, 49)
    or starts on the first or second of them (0, 1; 1, 2: no side before it, the eleven after it
    judge), and the samples beside it are judged by the samples kept, not by the glitch: the
    predictions are those of the record without the two samples (a good first sample before a
    glitch at 1, 2 was dropped and the glitch kept)."""
    spiked, clean = _predicts_as_without(name, channel, [index, index + 1], [value, 0.9 * value])
    assert spiked.counts["rejected"] >= clean.counts["rejected"] + 2


GLITCHES = [("depth", 20, 3, 0.09), ("force", 10, 4, 30.0), ("rate", 30, 5, 5.0),
            ("force", 44, 3, -20.0), ("depth", 8, 5, 0.01), ("rate", 40, 4, -3.0),
            # within the first seven, where the start's test judges: on the first samples too
            ("force", 2, 3, 30.0), ("depth", 1, 4, 0.09), ("rate", 0, 5, 5.0), ("force", 0, 3, -20.0),
            ("depth", 3, 5, 0.01)]


@pytest.mark.parametrize("name", HOLDING)
@pytest.mark.parametrize("channel,index,length,value", GLITCHES)
def test_a_glitch_of_three_to_five_samples_among_the_held_samples_moves_nothing(
        name, channel, index, length, value):
    """A glitch of several samples in one channel (each beyond both sides of it, the same way,
    the channels back where they were after it) is dropped as one: the predictions are those of
    the record without it, also among the first samples, where fewer than two are kept before it
    (one that reaches the last held sample is judged only as a single spike is: docs/estimators.md,
    "Any material")."""
    indices = list(range(index, index + length))
    values = [value * (1.0 + 0.05 * j) for j in range(length)]
    spiked, clean = _predicts_as_without(name, channel, indices, values)
    assert spiked.counts["rejected"] >= clean.counts["rejected"] + length


@pytest.mark.parametrize("name", HOLDING)
@pytest.mark.parametrize("at", [5, 7])
def test_a_material_step_among_the_first_held_samples_costs_the_samples_before_it(name, at):
    """A tenfold stiffness step at the sixth or eighth held sample: the level before it is too
    short to tell from a glitch, and is dropped (it would mix two materials in the start): the
    predictions are those of the record without those samples."""
    d, dd, _ = _record()
    stiffness = np.where(np.arange(d.size) < at, 300.0, 3e3)
    force = d**1.5 * (stiffness + 122.0 * dd) + np.random.default_rng(3).normal(0.0, 0.01, d.size)
    stepped, clean = make(name), make(name)
    stepped.run(d, dd, force)
    clean.run(d[at:], dd[at:], force[at:])
    assert stepped.counts["rejected"] == clean.counts["rejected"] + at
    scale = float(np.sqrt(np.mean(force**2)))
    for probe in PROBES:
        assert abs(stepped.predict_force(*probe) - clean.predict_force(*probe)) < 1e-9 * scale


def _clean_records():
    """Records whose first samples change fast but hold no spike: a ramp then a hold, a 10 Hz
    press through a toe, a dwell then a press, a tenfold stiffness step among the first 50."""
    rng = np.random.default_rng(2)
    k = np.arange(400)
    d = 1e-4 + 1e-5 * np.minimum(k, 20) + 1e-8 * rng.standard_normal(400)
    dd = np.gradient(d, 1e-3)
    yield "ramp then hold", d, dd, d**1.5 * (1e4 + 50.0 * dd)
    k = np.arange(200)
    d = 1e-3 + 1e-5 * k
    force = 0.01 + 1e8 * np.clip(d - d[35], 0.0, None) ** 2 + 1e-3 * np.random.default_rng(0).normal(size=200)
    yield "10 Hz toe", d, np.full(200, 1e-4), force
    t = np.arange(3000) * 1e-3
    d = np.where(t < 0.04, 0.01, 0.01 + 0.02 * np.sin(2.0 * (t - 0.04)) ** 2)
    dd = np.gradient(d, 1e-3)
    yield "dwell then press", d, dd, d**1.5 * (300.0 + 122.0 * dd)
    d, dd = 0.05 + 0.02 * np.sin(2.0 * t), 0.04 * np.cos(2.0 * t)
    stiffness = np.where(np.arange(3000) < 46, 300.0, 3e3)
    yield "stiffness x10 at sample 46", d, dd, d**1.5 * (stiffness + 122.0 * dd)
    # a fast step of depth over three samples: its rate is a pulse three samples long that
    # returns, but the depth and the force step across it
    d = 0.05 + 0.02 * np.sin(2.0 * t) + 0.01 * np.clip((np.arange(3000) - 24) / 3.0, 0.0, 1.0)
    dd = np.gradient(d, 1e-3)
    yield "a depth step over three samples at sample 25", d, dd, d**1.5 * (300.0 + 122.0 * dd)


@pytest.mark.parametrize("name", HOLDING)
def test_the_spike_screen_drops_nothing_of_a_record_that_changes_fast_at_its_start(name):
    """A fast rise, a step of depth or of material agrees with one side of it: no spike. The
    screen runs once the first 50 samples are held and recounts what it drops as rejected, after
    the history recorded it as used: every rejection is one the history shows (bayes's own
    innovation test judges held samples too)."""
    from huntcrossley.estimators.policy import REJECTED

    for label, d, dd, force in _clean_records():
        est = make(name)
        status = np.asarray(est.run(d[:50], dd[:50], force[:50]).status)
        assert est.counts["rejected"] == np.count_nonzero(status == REJECTED), label
        assert name == "bayes" or est.counts["rejected"] == 0, label


def test_a_spike_beside_a_good_sample_drops_only_the_spike():
    d, dd, force = _record()
    force[48] *= 50.0
    est = make("lm")
    est.run(d, dd, force)
    assert est.counts["rejected"] == 1


@pytest.mark.parametrize("name", HOLDING)
@pytest.mark.parametrize("at", [48, 49])
def test_a_step_on_the_last_held_places_is_kept_not_dropped_for_ever(name, at):
    """The last two held samples have one side only: beyond it, arrivals are dropped until the
    third in a row beyond it the same way, which is kept (a step seen three times is the data).
    Dropped every time, every sample after the step would be rejected in turn and the holding
    would never end (it froze every estimator)."""
    d, dd, force = _record()
    stiffness = np.where(np.arange(d.size) < at, 300.0, 3e3)
    force = d**1.5 * (stiffness + 122.0 * dd) + np.random.default_rng(4).normal(0.0, 0.01, d.size)
    est = make(name)
    est.run(d, dd, force)
    # the rest is the innovation test's: a change of material after a streak of rejections
    assert est.counts["used"] >= 0.9 * d.size, est.counts
    assert est.health != "rejecting", est.health_reason
    if name == "gradient_descent":  # as slow after a change at sample 46, where no end is involved
        assert est.health != "converged"
        return
    for probe in PROBES:  # the stiffer material's force, as far as each method's model reaches
        truth = probe[0] ** 1.5 * (3e3 + 122.0 * probe[1])
        assert est.predict_force(*probe) == pytest.approx(truth, rel=0.1)


@pytest.mark.parametrize("name", HOLDING)
def test_a_spike_arriving_on_the_last_held_place_after_one_dropped_there_is_dropped_too(name):
    """The end's memory keeps a step that is seen three times, not any sample that follows a
    dropped one: two different spikes, each arriving on the last held place, are both dropped."""
    _predicts_as_without(name, "force", [49, 50], [3000.0, -40.0])


def _hold_like_the_regressions(d, dd, force, held=50):
    """The regressions' holding loop around ``policy.drop_spikes`` (``regression.hold_back``):
    samples go in until ``held`` are in, the screen runs, what it drops leaves, the holding goes
    on. Returns the stream indices of the samples dropped, and the screen's calls."""
    from huntcrossley.estimators.policy import drop_spikes

    buf = np.zeros((3, held))
    index = np.zeros(held, dtype=int)
    counts, memory = np.zeros(5), np.zeros(4)
    n, dropped, calls = 0, [], 0
    for i in range(d.size):
        buf[:, n], index[n] = (d[i], dd[i], force[i]), i
        n += 1
        if n < held:
            continue
        before = index.copy()
        kept, _ = drop_spikes(counts, memory, buf[0], buf[1], buf[2], held, False)
        calls += 1
        # the screen moves the kept samples down in order: match them to the stream in order
        alive, row = [], 0
        for j in before:
            if row < kept and (buf[0, row], buf[1, row], buf[2, row]) == (d[j], dd[j], force[j]):
                alive.append(j)
                row += 1
        assert len(alive) == kept
        dropped += [j for j in before if j not in alive]
        index[:kept] = alive
        n = kept
        if kept == held:
            return dropped, calls
    return dropped, calls


@pytest.mark.parametrize("knee", [46, 47, 48, 49, 50])
def test_a_rise_that_starts_on_the_last_held_places_costs_at_most_two_samples(knee):
    """A dwell, then a press (a knee in depth, rate and force) where the held samples end: the
    first arrivals after the knee are beyond the flat side before them; the third in a row is
    kept (a rise, seen three times), so the knee costs at most two samples, not the rest of the
    rise (142 of them, before: each new arrival was compared with the same flat side)."""
    t = np.arange(400.0)
    d = np.where(t < knee, 1e-3, 1e-3 + 1e-4 * (t - knee + 1))
    dd = np.where(t < knee, 0.0, 0.1)
    force = 1e5 * d**1.5
    dropped, calls = _hold_like_the_regressions(d, dd, force)
    assert len(dropped) <= 2 and calls <= 3, (dropped, calls)
    assert all(j >= knee for j in dropped)


def test_a_glitch_after_a_dropped_end_sample_is_dropped_not_taken_for_a_step():
    """The run of arrivals beyond the side ends at one within it: spikes at 49, 51 and 52 with a
    good sample at 50 between are all dropped (the good one kept)."""
    t = np.arange(200.0)
    d, dd = 1e-3 + 1e-5 * t, np.full(200, 1e-2)
    force = 5.0 + 0.1 * t
    force[[10, 49, 51, 52]] = 1000.0
    dropped, _ = _hold_like_the_regressions(d, dd, force)
    assert dropped == [10, 49, 51, 52]


@pytest.mark.parametrize("name", ["ekf", "ukf", "lm", "gradient_descent", "bayes"])
def test_where_the_law_would_pull_the_surface_has_left_the_probe(name):
    """A damping-dominated material (B / K = 20 s/m) retracted at up to 0.057 m/s: the law pulls
    (B dd < -K) on 15 % of the samples, and the force there is zero, the surface left behind.
    Those samples are out of contact, as many as numpy counts; fitted to the raw law they biased
    K by -5 % and B by -7.5 %, every 95 % interval missing the truth. Now each covers it."""
    K, B, n = 2000.0, 4e4, 1.5
    t = np.arange(0, 10.0, 1e-3)
    depth = 0.0055 + 0.0045 * np.sin(4 * np.pi * t)
    rate = 0.0045 * 4 * np.pi * np.cos(4 * np.pi * t)
    law = depth**n * (K + B * rate)
    pulls = float(np.mean(law < 0))
    assert 0.15 < pulls < 0.16
    for seed in range(2):
        rng = np.random.default_rng(seed)
        est = make(name)
        est.run(depth + rng.normal(0, 1e-5, t.size), rate + rng.normal(0, 1e-3, t.size),
                np.maximum(law, 0.0) + rng.normal(0, 0.01, t.size))
        assert est.counts["out-of-contact"] / t.size == pytest.approx(pulls, abs=0.003), est.counts
        interval = est.interval(0.95)
        for key, true in (("K", K), ("B", B), ("n", n)):
            assert interval[key] is not None and interval[key][0] <= true <= interval[key][1], (seed, key,
                                                                                                 interval)


@pytest.mark.parametrize("name", ["lm", "gradient_descent", "ekf", "ukf", "bayes", "haddadi"])
def test_a_damping_below_zero_beyond_its_interval_is_no_converged_estimate(name):
    """A force lagging the depth (a sensor's filter, a bus delay) reads as negative damping: here the
    record's own B is -60 N s/m^2.5 (K = 300, n = 1.5, 0-40 mm at 1 Hz, 0.01 N of noise). Every
    method that identifies B below zero says so, "diverged" as for a negative K; those that hold B
    positive (the filters' ln B, bayes's truncation) cannot fit it, and do not say "converged"."""
    t = np.arange(0, 20.0, 1e-3)
    d = 0.02 * (1 - np.cos(2 * np.pi * t)) + 1e-4
    dd = 0.02 * 2 * np.pi * np.sin(2 * np.pi * t)
    force = d**1.5 * (300.0 - 60.0 * dd) + np.random.default_rng(0).normal(0, 0.01, t.size)
    est = make(name)
    est.run(d, dd, force)
    assert est.health != "converged", est.health_reason
    if name in ("lm", "gradient_descent", "haddadi"):  # B free in sign
        interval = est.interval(0.999)["B"]
        assert interval is not None and interval[1] < 0, (est.health, est.health_reason)
        assert est.health == "diverged" and "below zero beyond its 99.9 % interval" in est.health_reason
