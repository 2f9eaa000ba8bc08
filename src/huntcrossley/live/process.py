"""What the two live processes share: their timing constants, the socket, the set-up of the
testbed components they run, and the claim on the process (signals, scheduling, the heap) that
each holds while its session runs (:mod:`huntcrossley.live.sides`)."""

from __future__ import annotations

import contextlib
import gc
import select
import signal

import numpy as np

from huntcrossley.live import wire
from huntcrossley.live.realtime import restore_scheduling, scheduling
from huntcrossley.teleop.signals import SIGNALS

__all__ = ["CONNECT_TIMEOUT", "FADE", "HOLD", "PINGS", "Newest", "PeerError", "Socket", "claim",
           "environment", "finishing", "follower_for", "freeze_heap", "live_setup", "ms", "no_gc",
           "operator", "quantile", "release", "warm"]

#: seconds without a newer backward packet, beyond the held one's measured age, before the
#: master's force starts to fade
HOLD = 0.1


#: seconds over which the force fades to zero (and back)
FADE = 0.5


#: ping-pong exchanges for the clock offset
PINGS = 20


#: how long the master waits for the follower to answer a ping or the start (s)
CONNECT_TIMEOUT = 5.0


class PeerError(RuntimeError):
    """The peer did not answer, or answered with something that does not fit this side."""


def finishing():
    """Once a side is stopping, a second Ctrl-C (or SIGTERM) must not cut its log short."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _interrupt_on_sigterm():
    """SIGTERM stops a side as Ctrl-C does, and Ctrl-C stops it even when the process was started
    with SIGINT ignored (as a shell starts a background job). Returns the handlers it replaced,
    for :func:`release`."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    saved = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    return saved


def claim():
    """A side's hold on its process: Ctrl-C and SIGTERM stop it (:func:`_interrupt_on_sigterm`);
    returns what :func:`release` puts back."""
    return _interrupt_on_sigterm(), scheduling()


def release(claimed):
    """A side run in-process leaves the process as it found it: its Ctrl-C and SIGTERM handling
    (ignored signals are inherited by every program the process starts afterwards) and its
    scheduling (a real-time class left behind starves whatever the process runs next)."""
    handlers, saved = claimed
    signal.signal(signal.SIGINT, handlers[0])
    signal.signal(signal.SIGTERM, handlers[1])
    restore_scheduling(saved)


def quantile(values, q):
    """The ``q``-th percentile of ``values``, None for none."""
    return float(np.percentile(values, q)) if len(values) else None


class Socket:
    """A bound socket with its peer and its counts (the wire's refusal rules); with a shared
    ``key``, every packet sent carries its MAC over the session's ``nonce`` (0 for ping and pong)
    and every packet received must carry one."""

    def __init__(self, sock, clock, peer=None, key=None):
        self.sock, self.clock, self.peer, self.key = sock, clock, peer, key
        self.nonce = 0.0
        self.counts = wire.Counts()

    def _nonce(self, kind):
        return 0.0 if kind in (wire.PING, wire.PONG) else self.nonce

    def send(self, kind, seq, send_time, payload=(), to=None):
        try:
            data = wire.encode(kind, seq, send_time, payload, self.key, self._nonce(kind))
            self.sock.sendto(data, to or self.peer)
        except OSError:
            pass  # nobody listening (yet, or any more): the packet is lost like any other

    def packets(self):
        """The well-formed packets from the peer waiting now, with their arrival times on this
        side's clock; everything else is counted and dropped."""
        return [(packet, arrival) for packet, arrival, _ in self.packets_from(any_sender=False)]

    def packets_from(self, any_sender=True):
        """``(packet, arrival, address)`` of the well-formed packets waiting now: from the peer,
        or from any address while there is no peer and ``any_sender`` (for the handshake)."""
        out = []
        for data, address, stamp in wire.receive_all(self.sock):
            packet, reason = wire.decode(data)
            if packet is None:
                self.counts.refuse(reason)
                continue
            if self.key is not None and not wire.authentic(data, self.key, self._nonce(packet.type)):
                self.counts.refuse("auth", "a packet without the shared key's MAC")
                continue
            address = tuple(address[:2])
            if address != self.peer and not (self.peer is None and any_sender):
                self.counts.foreign += 1
                continue
            out.append((packet, self.clock.from_realtime(stamp) if stamp else self.clock(), address))
        return out

    def wait(self, timeout):
        select.select([self.sock], [], [], max(timeout, 0.0))


def live_setup(setup):
    """The setup a live side runs (the paper's by default), refusing what a live side cannot
    do: it sends one packet every period, so a reduced ``packet_rate`` (the simulated testbed's)
    would do nothing live and fail the offline replay."""
    from huntcrossley._validate import InputError
    from huntcrossley.teleop.setup import TELEOP

    setup = TELEOP if setup is None else setup
    if setup.packet_rate is not None:
        raise InputError("packet_rate is the simulated testbed's (huntcrossley teleop); a live side "
                         "sends one packet every period")
    return setup


def environment(setup):
    """The setup's environment as ``(compiled kernel, its parameters)``, as the offline loop runs it."""
    from huntcrossley.teleop.environment import environment_for

    env = environment_for(setup)
    return env.compiled(), np.ascontiguousarray(env.parameters(), dtype=float)


def operator(setup):
    """The setup's operator as ``force(t)``, through the offline loop's compiled kernel."""
    from huntcrossley.teleop.operator import operator_for, user_force

    op = operator_for(setup)
    params, table = op.params, op.table_array
    return lambda t: user_force(params, table, t)


def follower_for(setup):
    """The follower component for a live side (no monitor: the loop records what it needs)."""
    from huntcrossley.teleop import Follower

    return Follower.for_setup(setup, monitor=False)


def warm(setup):
    """Run each side's steps once on throw-away components, so that loading the compiled code
    from numba's cache happens before period 0, not in it."""
    from huntcrossley.teleop import Master

    f, m = follower_for(setup), Master.for_setup(setup, history=4)
    kernel, params = environment(setup)
    row = np.full(len(SIGNALS), np.nan)
    f.receive(m.emit(0, 0.0))
    f.step(0.0, kernel(params, 0.0, f.x[0], f.x[1])[0], row)
    m.receive(f.emit(0, 0.0))
    m.step(0, 0.0, operator(setup)(0.0), row)


def freeze_heap():
    """Collect once and freeze what survives (out of later collections), before the session's
    start is agreed: a full collection over a large heap (a test session's, a notebook's) takes up
    to seconds, which must not fall between agreeing on period 0 and running it. Undone by
    ``gc.unfreeze()`` when the side finishes."""
    gc.collect()
    gc.freeze()


@contextlib.contextmanager
def no_gc():
    """No garbage collection during the loop: a collection takes milliseconds, a deadline or
    more. The loop creates no reference cycles, so nothing accumulates."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def ms(v):
    """Seconds as milliseconds, None kept."""
    return None if v is None else 1e3 * v


class Newest:
    """The newest data packet a side holds, its arrival (the side's run time, s) and how many
    packets came since, every one older and dropped as late: what the silence timeout counts from
    (docs/live.md, "Faults") and what its stop reason adds (:meth:`stale_words`)."""

    __slots__ = ("arrival", "seq", "stale")

    def __init__(self):
        self.seq, self.arrival, self.stale = -1, None, 0

    def offer(self, held, seq, arrival, counts):
        """A packet of period ``seq`` the side ``held`` (newer than the one it held) or dropped as
        late (counted in ``counts``); returns ``held``."""
        if held:
            self.seq, self.arrival, self.stale = seq, arrival, 0
        else:
            counts.late += 1
            self.stale += 1
        return held

    def stale_words(self):
        """What a silence stop reason adds when packets did come, every one older than the newest
        held: the peer was not silent, its packets were stale ("" when none came)."""
        if not self.stale:
            return ""
        return (f" (nothing newer than period {self.seq} arrived; {self.stale} older packets did, "
                "dropped as late)")
