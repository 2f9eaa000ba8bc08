"""Communication channels as data: what a channel does to each packet, drawn from a seeded model.

A :class:`Schedule` is the whole behaviour of one direction of a channel over a run: packet ``j``
(its sequence number) is sent at ``send_time[j]`` and arrives at ``arrival_time[j]``, or is lost
(``inf``). Nothing else: the offline loop consumes a schedule, a live link (a process forwarding
datagrams) can hold datagram ``j`` for ``delay[j]`` seconds or drop it, and a schedule recorded from
a live run (its send and receive times) can be replayed offline.

A :class:`ChannelModel` draws schedules:

delay
    the constant one-way delay ``D`` (s); with nothing else, packet ``j`` sent at ``t_j`` arrives
    at ``t_j + D`` (the paper's channel, section VI).
jitter
    ``D + J``, ``J`` of mean 0 and standard deviation ``jitter``: ``normal``; ``uniform`` on
    ``[-sqrt(3) s, sqrt(3) s]``; or ``pareto``, heavy-tailed: ``J = X - E[X]`` with ``X`` Pareto of
    shape ``a`` (> 2, default 3) and scale ``x_m = s sqrt((a - 1)^2 (a - 2) / a)``, so that
    ``Var X = x_m^2 a / ((a - 1)^2 (a - 2)) = s^2``. The delay and the jitter are at most
    :data:`MAX_DELAY` (an hour). A delay below 0 is clipped to 0 (a packet
    cannot arrive before it is sent).
loss
    Bernoulli (each packet lost with probability ``loss``) when ``burst`` is 1; for ``burst`` > 1
    a two-state Gilbert-Elliott chain that loses every packet in its bad state, with
    ``P(good -> bad) = loss / (burst (1 - loss))`` and ``P(bad -> good) = 1 / burst``: a stationary
    loss fraction ``loss`` and a mean loss-burst length ``burst`` packets (geometric bursts).
    The chain starts in its stationary distribution.
reordering
    each packet, with probability ``reorder``, is held back ``reorder_delay`` s more, so that the
    packets sent within that time overtake it.
packet rate
    one packet every ``period`` s (the control period, or a multiple of it for a lower rate).
trace
    a recorded one-way delay per packet (:func:`read_delay_trace`), replacing ``delay`` and
    jitter, cycled if the run has more packets than the trace; its lost rows stay lost, and the
    loss and reordering models apply on top.

Each random element draws from its own stream, spawned from the seed (``numpy.random.SeedSequence``),
so that for one seed the jitter realisation does not change when the loss is changed.

Receivers keep the newest packet by sequence number: one that arrives after a newer one is
dropped as late (:func:`delivery`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._validate import InputError, finite, nonnegative, positive

__all__ = ["JITTER_DISTRIBUTIONS", "MAX_DELAY", "ChannelModel", "Schedule", "delivery",
           "read_delay_trace"]

JITTER_DISTRIBUTIONS = ("normal", "uniform", "pareto")
#: the Pareto jitter's default shape and a reordered packet's default hold-back (s)
PARETO_SHAPE, REORDER_DELAY = 3.0, 0.005

#: the longest one-way delay, jitter (standard deviation) and reordering hold-back (s): an hour,
#: far beyond any run (at most 1000 s), and small enough that every arrival time, in control
#: periods, is a whole number a 64-bit integer holds
MAX_DELAY = 3600.0

#: arrival step of a lost packet (after any run)
NEVER = np.iinfo(np.int64).max // 4


@dataclass(frozen=True)
class Schedule:
    """What one direction of a channel does to each packet of a run (module docstring).

    Attributes
    ----------
    send_time : ndarray, shape (N,)
        When packet ``j`` (sequence number ``j``) is sent (s).
    arrival_time : ndarray, shape (N,)
        When it arrives (s), ``inf`` if it is lost.
    """

    send_time: np.ndarray
    arrival_time: np.ndarray

    def __post_init__(self):
        send = np.ascontiguousarray(self.send_time, dtype=float)
        arrival = np.ascontiguousarray(self.arrival_time, dtype=float)
        if send.ndim != 1 or send.shape != arrival.shape:
            raise InputError("send_time and arrival_time must be 1-D arrays of the same length")
        if not np.all(np.isfinite(send)) or np.any(np.diff(send) < 0):
            raise InputError("send times must be finite and in sending order")
        if np.any(np.isnan(arrival)) or np.any(arrival < send):
            raise InputError("a packet cannot arrive before it is sent (lost: arrival inf)")
        object.__setattr__(self, "send_time", send)
        object.__setattr__(self, "arrival_time", arrival)

    def __len__(self):
        return len(self.send_time)

    @property
    def seq(self):
        """Sequence numbers, ``0 .. N-1``."""
        return np.arange(len(self))

    @property
    def lost(self):
        """True where the channel drops the packet."""
        return ~np.isfinite(self.arrival_time)

    @property
    def delay(self):
        """One-way delay of each packet (s), ``inf`` if lost."""
        return self.arrival_time - self.send_time

    def arrival_steps(self, dt):
        """The control step at which each packet is first seen, ``ceil(arrival / dt)`` (a tolerance
        of 1e-9 samples absorbs round-off), :data:`NEVER` if lost."""
        out = np.full(len(self), NEVER, dtype=np.int64)
        ok = ~self.lost
        steps = np.ceil(self.arrival_time / dt - 1e-9)
        ok &= steps < NEVER  # later than any run: never
        out[ok] = steps[ok].astype(np.int64)
        return out

    def as_dict(self):
        """The schedule as plain lists (lost packets' arrival as None), for JSON."""
        return {"send_time": self.send_time.tolist(),
                "arrival_time": [None if not math.isfinite(a) else a for a in self.arrival_time]}


def delivery(schedule, dt, steps):
    """What a receiver that keeps the newest packet does with ``schedule`` over ``steps`` control
    periods, computed directly (the compiled loop does the same one packet at a time).

    Packets are taken in the order they are seen: by arrival step, then by sequence number.
    Returns ``(order, arrival_step, status)``: the packets in that order, each packet's arrival
    step, and each packet's status: 0 delivered (newer than any seen before), 1 late (older than
    one already held: dropped), 2 lost, 3 still in flight at the end of the run, 4 not sent
    within the run.
    """
    steps = int(steps)
    arrival = schedule.arrival_steps(dt)
    order = np.lexsort((schedule.seq, arrival)).astype(np.int64)
    status = np.full(len(schedule), 3, dtype=np.int8)
    status[schedule.lost] = 2
    seen = order[arrival[order] < steps]
    newest = np.maximum.accumulate(seen) if seen.size else seen
    late = np.zeros(seen.size, dtype=bool)
    late[1:] = seen[1:] < newest[:-1]
    status[seen] = np.where(late, 1, 0)
    sent_steps = np.ceil(schedule.send_time / dt - 1e-9)
    status[sent_steps >= steps] = 4
    return order, arrival, status


@dataclass(frozen=True)
class ChannelModel:
    """A model of one direction of a channel that draws :class:`Schedule` s (module docstring).

    Parameters
    ----------
    delay : float
        Mean one-way delay (s), >= 0.
    period : float
        Time between packets (s), > 0.
    jitter : float
        Standard deviation of the one-way delay (s), >= 0.
    jitter_dist : {"normal", "uniform", "pareto"}
        The jitter's distribution; other than normal only with jitter above 0.
    pareto_shape : float
        Shape ``a`` of the Pareto jitter, > 2 (its variance is finite).
    loss : float
        Fraction of packets lost, in [0, 1).
    burst : float
        Mean loss-burst length in packets, >= 1 (1: independent, Bernoulli, losses); above 1
        only with loss above 0.
    reorder : float
        Probability that a packet is held back, in [0, 1].
    reorder_delay : float
        How long it is held back (s), >= 0.
    trace : ndarray, optional
        Recorded one-way delays (s) per packet, NaN for a lost packet; replaces ``delay`` and
        ``jitter``.
    """

    delay: float
    period: float = 1e-3
    jitter: float = 0.0
    jitter_dist: str = "normal"
    pareto_shape: float = PARETO_SHAPE
    loss: float = 0.0
    burst: float = 1.0
    reorder: float = 0.0
    reorder_delay: float = REORDER_DELAY
    trace: np.ndarray | None = None

    def __post_init__(self):
        check_channel(self.delay, self.period, self.jitter, self.jitter_dist, self.pareto_shape,
                      self.loss, self.burst, self.reorder, self.reorder_delay)
        if self.trace is not None:
            trace = np.asarray(self.trace, dtype=float)
            known = trace[~np.isnan(trace)]
            if (trace.ndim != 1 or trace.size == 0 or np.any(known < 0)
                    or np.any(known > MAX_DELAY)):
                raise InputError(f"a delay trace must be a non-empty list of delays from 0 to "
                                 f"{MAX_DELAY:g} s (NaN: lost)")
            object.__setattr__(self, "trace", trace)

    @property
    def ideal(self):
        """True if the model is the constant delay alone."""
        return (self.jitter == 0 and self.loss == 0 and self.reorder == 0 and self.trace is None)

    def schedule(self, packets, seed=0, start=0.0):
        """A schedule of ``packets`` packets sent every ``period`` s from ``start``.

        Parameters
        ----------
        packets : int
        seed : int or numpy.random.SeedSequence
            Seed of every random element (module docstring).
        start : float
            Send time of packet 0 (s).
        """
        n = int(packets)
        seq = np.arange(n)
        send = start + seq * self.period
        streams = [np.random.default_rng(s) for s in _seed_sequence(seed).spawn(3)]
        if self.trace is not None:
            delay = self.trace[seq % self.trace.size]
        else:
            delay = np.full(n, float(self.delay))
            if self.jitter > 0:
                delay = delay + jitter_draws(self.jitter_dist, self.jitter, n, streams[0],
                                             self.pareto_shape)
        delay = np.maximum(delay, 0.0)  # NaN (a lost trace row) stays NaN
        if self.reorder > 0:
            delay = delay + np.where(streams[2].random(n) < self.reorder, self.reorder_delay, 0.0)
        lost = np.isnan(delay) | loss_draws(self.loss, self.burst, n, streams[1])
        arrival = np.where(lost, np.inf, send + np.where(np.isnan(delay), 0.0, delay))
        return Schedule(send, arrival)


def check_channel(delay, period, jitter, jitter_dist, pareto_shape, loss, burst, reorder,
                  reorder_delay):
    """Validate the settings of a channel model; raises :class:`InputError` naming the bad one.
    A setting that would change nothing (bursts without loss, a jitter distribution without
    jitter) is refused, not ignored."""
    for name, value in (("delay", delay), ("jitter", jitter), ("reorder delay", reorder_delay)):
        if nonnegative(name, value) > MAX_DELAY:
            raise InputError(f"{name} must be at most {MAX_DELAY:g} s, got {value:g} s")
    positive("packet period", period)
    if jitter_dist not in JITTER_DISTRIBUTIONS:
        raise InputError(f"jitter distribution must be one of {', '.join(JITTER_DISTRIBUTIONS)}, "
                         f"got {jitter_dist!r}")
    if not finite("pareto shape", pareto_shape) > 2:
        raise InputError(f"pareto shape must be > 2 (finite variance), got {pareto_shape:g}")
    loss = finite("loss", loss)
    if not 0 <= loss < 1:
        raise InputError(f"loss must be in [0, 1), got {loss:g}")
    burst = finite("burst", burst)
    if burst < 1:
        raise InputError(f"burst (mean loss-burst length, packets) must be at least 1, got {burst:g}")
    if burst > 1 and loss > burst / (burst + 1):
        raise InputError(f"loss {loss:g} with bursts of {burst:g} packets needs loss <= "
                         f"burst / (burst + 1) = {burst / (burst + 1):.4g}")
    # settings that would change nothing are refused, not ignored
    if burst > 1 and loss == 0:
        raise InputError(f"burst {burst:g} (the mean length of loss bursts) needs loss above 0")
    if jitter_dist != JITTER_DISTRIBUTIONS[0] and jitter == 0:
        raise InputError(f"jitter_dist {jitter_dist!r} (the jitter's distribution) needs jitter above 0")
    reorder = finite("reorder", reorder)
    if not 0 <= reorder <= 1:
        raise InputError(f"reorder must be in [0, 1], got {reorder:g}")
    if pareto_shape != PARETO_SHAPE and jitter_dist != "pareto":
        raise InputError(f"pareto_shape {pareto_shape:g} (the Pareto jitter's tail) needs "
                         "jitter_dist 'pareto'")
    if reorder_delay != REORDER_DELAY and reorder == 0:
        raise InputError(f"reorder_delay {reorder_delay:g} s (how long a reordered packet is held "
                         "back) needs reorder above 0")


def _seed_sequence(seed):
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be a whole number >= 0, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def jitter_draws(dist, std, n, rng, pareto_shape=PARETO_SHAPE):
    """``n`` draws of zero-mean jitter of standard deviation ``std`` (module docstring)."""
    if dist == "normal":
        return std * rng.standard_normal(n)
    if dist == "uniform":
        return std * math.sqrt(3.0) * (2.0 * rng.random(n) - 1.0)
    a = float(pareto_shape)
    x_m = std * math.sqrt((a - 1.0) ** 2 * (a - 2.0) / a)
    x = x_m * (1.0 - rng.random(n)) ** (-1.0 / a)  # Pareto(a, x_m) by inversion
    return x - a * x_m / (a - 1.0)


def loss_draws(loss, burst, n, rng):
    """``n`` loss flags: Bernoulli for ``burst`` 1, the Gilbert-Elliott chain otherwise."""
    if loss == 0:
        return np.zeros(n, dtype=bool)
    if burst == 1:
        return rng.random(n) < loss
    p_bg = 1.0 / burst
    p_gb = loss / (burst * (1.0 - loss))
    lost = np.empty(n, dtype=bool)
    state = rng.random() < loss  # stationary start: P(bad) = loss
    u = rng.random(n)
    for j in range(n):  # a Markov chain; 1e4 packets take a few ms
        lost[j] = state
        state = (u[j] >= p_bg) if state else (u[j] < p_gb)
    return lost


def read_delay_trace(path, max_bytes=None):
    """Read a recorded one-way delay trace (CSV), one row per packet in sending order.

    The header names the columns: ``delay`` (s) or ``delay_ms`` for both directions, or
    ``forward``/``backward`` (s; ``forward_ms``/``backward_ms`` in ms) for each; other columns
    (a time stamp, say) are ignored. An empty cell, ``nan`` or ``lost`` marks a lost packet.

    The file is streamed (:func:`huntcrossley.teleop.tables.iter_rows`: a regular UTF-8 file,
    a byte-order mark accepted, at most ``max_bytes``, default 64 MB, and a million rows, every
    row with as many fields as the header); only the delays are kept. Errors name the line and
    never echo the file's content beyond short names and numbers.

    Returns
    -------
    forward, backward : ndarray
        Delays in seconds (NaN where lost).
    """
    from array import array

    from huntcrossley.teleop.tables import iter_rows, shown

    name = f"delay trace {str(path)!r}"
    rows = iter_rows(path, "delay trace", max_bytes)
    header = next(rows, (0, None))[1]
    if not header:
        raise InputError(f"{name}: needs a header and at least one row")

    def column(col):
        found = [(i, scale) for unit, scale in (("", 1.0), ("_s", 1.0), ("_ms", 1e-3))
                 for i, h in enumerate(header) if h == col + unit]
        if len(found) > 1:
            raise InputError(f"{name}: names its {col} column {len(found)} times (or in two units); "
                             "keep one")
        return found[0] if found else None

    both = column("delay")
    fwd, bwd = column("forward"), column("backward")
    if both is not None and (fwd is not None or bwd is not None):
        raise InputError(f"{name}: has a 'delay' column for both directions and "
                         f"'{'forward' if fwd is not None else 'backward'}' too; keep one or the pair")
    if both is None and (fwd is None or bwd is None):
        names = [h for h in header if h]
        found = (", ".join(names) if names and len(names) <= 20
                 and all(shown(h) == repr(h) for h in names) else None)
        raise InputError(f"{name}: needs a 'delay' column, or 'forward' and 'backward' (seconds; "
                         "'_ms' for milliseconds); "
                         + (f"found {found}" if found else "its first line names no such columns"))
    wanted = [("delay", both)] if both is not None else [("forward", fwd), ("backward", bwd)]
    out = [array("d") for _ in wanted]
    for line, row in rows:
        for (label, (idx, scale)), values in zip(wanted, out, strict=True):
            cell = row[idx].strip().lower()
            if cell in ("", "nan", "lost"):
                values.append(math.nan)
                continue
            try:
                v = float(cell) * scale
            except ValueError:
                raise InputError(f"{name} line {line}: {label} {shown(cell)} is not a number") from None
            if not (math.isfinite(v) and 0 <= v <= MAX_DELAY):
                raise InputError(f"{name} line {line}: {label} must be a delay >= 0 and at most "
                                 f"{MAX_DELAY:g} s, got {shown(cell, quote=False)}")
            values.append(v)
    if not out[0]:
        raise InputError(f"{name}: needs a header and at least one row")
    arrays = [np.frombuffer(values, dtype=float).copy() for values in out]
    if both is not None:
        return arrays[0], arrays[0].copy()
    return arrays[0], arrays[1]
