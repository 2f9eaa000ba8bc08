"""Channels as data: schedules drawn from seeded models, checked against the models' closed forms."""

import math

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.teleop.channel import ChannelModel, Schedule, delivery, read_delay_trace

N = 200_000  # packets: standard errors of a few 1e-3 relative


def within(estimate, expected, standard_error, k=5.0):
    return abs(estimate - expected) <= k * standard_error


def test_a_constant_delay_arrives_exactly_that_many_samples_later():
    s = ChannelModel(delay=0.25, period=1e-3).schedule(1000)
    np.testing.assert_array_equal(s.seq, np.arange(1000))
    np.testing.assert_allclose(s.send_time, np.arange(1000) * 1e-3, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.delay, 0.25, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.arrival_steps(1e-3), np.arange(1000) + 250)
    _, _, status = delivery(s, 1e-3, 1000)
    assert np.all(status[:750] == 0) and np.all(status[750:] == 3)  # the rest in flight at the end


@pytest.mark.parametrize("dist", ["normal", "uniform", "pareto"])
def test_jitter_has_the_stated_mean_and_standard_deviation(dist):
    S, D = 0.05, 1.0
    delay = ChannelModel(delay=D, jitter=S, jitter_dist=dist).schedule(N, seed=3).delay
    assert within(delay.mean(), D, S / math.sqrt(N))
    if dist != "pareto":  # the Pareto's fourth moment is infinite: its sample variance converges slowly
        assert within(delay.std(), S, S / math.sqrt(2 * N))


def test_uniform_jitter_spans_plus_minus_sqrt3_sigma():
    S = 0.02
    delay = ChannelModel(delay=0.5, jitter=S, jitter_dist="uniform").schedule(N, seed=1).delay
    half = math.sqrt(3) * S
    assert delay.min() >= 0.5 - half and delay.max() <= 0.5 + half
    assert delay.min() < 0.5 - 0.999 * half and delay.max() > 0.5 + 0.999 * half


def test_pareto_jitter_follows_its_distribution_function():
    S, D, a = 0.05, 1.0, 3.0
    x_m = S * math.sqrt((a - 1) ** 2 * (a - 2) / a)
    mean_x = a * x_m / (a - 1)
    x = ChannelModel(delay=D, jitter=S, jitter_dist="pareto").schedule(N, seed=5).delay - D + mean_x
    assert x.min() >= x_m * (1 - 1e-12)
    for q in (0.1, 0.5, 0.9, 0.99, 0.999):
        point = x_m * (1 - q) ** (-1 / a)  # P(X <= point) = 1 - (x_m / point)^a = q
        frac = np.mean(x <= point)
        assert within(frac, q, math.sqrt(q * (1 - q) / N))


def test_bernoulli_loss_is_independent():
    P = 0.05
    lost = ChannelModel(delay=0.1, loss=P).schedule(N, seed=2).lost
    assert within(lost.mean(), P, math.sqrt(P * (1 - P) / N))
    after_loss = lost[1:][lost[:-1]]
    assert within(after_loss.mean(), P, math.sqrt(P * (1 - P) / after_loss.size))


def test_gilbert_elliott_loss_has_the_stated_rate_and_burst_length():
    P, burst = 0.05, 4.0
    lost = ChannelModel(delay=0.1, loss=P, burst=burst).schedule(N, seed=4).lost
    # the chain's stationary loss fraction is P; bursts are geometric with mean `burst`, so a loss
    # follows a loss with probability 1 - 1/burst. Correlated samples: the standard error of the
    # fraction is inflated by (1 + rho) / (1 - rho), rho = 1 - p_gb - p_bg the chain's correlation
    p_bg, p_gb = 1 / burst, P / (burst * (1 - P))
    rho = 1 - p_gb - p_bg
    assert within(lost.mean(), P, math.sqrt(P * (1 - P) / N * (1 + rho) / (1 - rho)))
    after_loss = lost[1:][lost[:-1]]
    assert within(after_loss.mean(), 1 - 1 / burst, math.sqrt(0.25 / after_loss.size))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]])))
    lengths = edges[1::2] - edges[::2]
    assert within(lengths.mean(), burst, math.sqrt(burst * (burst - 1) / lengths.size))


def test_held_back_packets_are_overtaken_and_dropped_as_late():
    r = 0.2  # each packet held back 5 ms with probability r: with packets every 1 ms, one is
    # overtaken (arrives after a newer one) unless the 4 sent after it are all held back too
    s = ChannelModel(delay=0.1, reorder=r, reorder_delay=0.005).schedule(N, seed=6)
    _, _, status = delivery(s, 1e-3, N + 200)
    expected = r * (1 - r**4)
    assert within(np.mean(status == 1), expected, math.sqrt(expected * (1 - expected) / N))


def test_receivers_keep_the_newest_packet():
    s = ChannelModel(delay=0.05, jitter=0.01, loss=0.1).schedule(5000, seed=7)
    order, arrival, status = delivery(s, 1e-3, 6000)
    kept = [j for j in order if status[j] == 0]
    assert kept == sorted(kept)  # each kept packet is newer than the one before
    position = np.empty(len(s), dtype=int)
    position[order] = np.arange(len(s))
    arrived = arrival < 6000
    for j in range(len(s) - 1):  # dropped as late exactly when a newer packet was seen before it
        if arrived[j]:
            newer_first = np.any(arrived[j + 1:] & (position[j + 1:] < position[j]))
            assert (status[j] == 1) == newer_first
    assert np.count_nonzero(status == 2) == np.count_nonzero(s.lost)
    counts = np.bincount(status, minlength=5)
    assert counts.sum() == len(s) and counts[3] == counts[4] == 0


def test_a_lower_packet_rate_spaces_the_packets():
    s = ChannelModel(delay=0.1, period=4e-3).schedule(100)
    np.testing.assert_allclose(np.diff(s.send_time), 4e-3, rtol=1e-12)


def test_one_seed_one_schedule_and_the_jitter_does_not_depend_on_the_loss():
    a = ChannelModel(delay=0.1, jitter=0.01).schedule(1000, seed=11)
    b = ChannelModel(delay=0.1, jitter=0.01).schedule(1000, seed=11)
    c = ChannelModel(delay=0.1, jitter=0.01).schedule(1000, seed=12)
    lossy = ChannelModel(delay=0.1, jitter=0.01, loss=0.3).schedule(1000, seed=11)
    np.testing.assert_array_equal(a.arrival_time, b.arrival_time)
    assert not np.array_equal(a.arrival_time, c.arrival_time)
    kept = ~lossy.lost
    np.testing.assert_array_equal(lossy.arrival_time[kept], a.arrival_time[kept])


def test_a_delay_trace_is_replayed_and_cycled(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("# one-way delays\ntime,forward_ms,backward_ms\n0,100,150\n1,120,\n2,lost,130\n")
    fwd, bwd = read_delay_trace(path)
    np.testing.assert_allclose(fwd, [0.1, 0.12, np.nan])
    np.testing.assert_allclose(bwd, [0.15, np.nan, 0.13])
    s = ChannelModel(delay=1.0, trace=fwd).schedule(7)
    np.testing.assert_allclose(s.delay[~s.lost], [0.1, 0.12, 0.1, 0.12, 0.1])
    np.testing.assert_array_equal(s.lost, [False, False, True, False, False, True, False])
    both = tmp_path / "both.csv"
    both.write_text("delay\n0.2\n0.3\n")
    fwd, bwd = read_delay_trace(both)
    np.testing.assert_allclose(fwd, [0.2, 0.3]) and np.testing.assert_allclose(bwd, [0.2, 0.3])


@pytest.mark.parametrize("text,message", [
    ("latency\n0.1\n", "needs a 'delay' column"),
    ("delay\nabc\n", "line 2: delay 'abc' is not a number"),
    ("delay\n-0.1\n", "must be a delay >= 0"),
    ("delay\n", "at least one row"),
])
def test_a_bad_delay_trace_is_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_delay_trace(path)
    with pytest.raises(InputError, match="is a directory; only regular files are read"):
        read_delay_trace(tmp_path)
    with pytest.raises(InputError, match="no such regular file"):
        read_delay_trace(tmp_path / "missing.csv")


@pytest.mark.parametrize("settings,message", [
    ({"loss": 1.0}, r"loss must be in \[0, 1\)"),
    ({"loss": -0.1}, r"loss must be in \[0, 1\)"),
    ({"jitter": -0.01}, "jitter must be non-negative"),
    ({"jitter_dist": "cauchy"}, "jitter distribution must be one of"),
    ({"burst": 0.5}, "at least 1"),
    ({"loss": 0.9, "burst": 2.0}, "burst / \\(burst \\+ 1\\)"),
    ({"burst": 3.0}, r"burst 3 \(the mean length of loss bursts\) needs loss above 0"),
    ({"jitter_dist": "uniform"}, r"jitter_dist 'uniform' \(the jitter's distribution\) needs jitter above 0"),
    ({"pareto_shape": 2.0}, "finite variance"),
    ({"reorder": 1.5}, r"reorder must be in \[0, 1\]"),
    ({"jitter": 0.01, "pareto_shape": 4.0}, r"pareto_shape 4 \(the Pareto jitter's tail\) needs "
                                            "jitter_dist 'pareto'"),
    ({"reorder_delay": 0.01}, r"reorder_delay 0.01 s \(how long a reordered packet is held back\) "
                              "needs reorder above 0"),
])
def test_bad_channel_settings_are_refused(settings, message):
    with pytest.raises(InputError, match=message):
        ChannelModel(delay=0.1, **settings)


def test_a_schedule_cannot_deliver_before_sending():
    with pytest.raises(InputError, match="before it is sent"):
        Schedule([0.0, 1e-3], [0.5, 0.0])
