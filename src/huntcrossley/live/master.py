"""The live master: its link, the handshake with the follower, and its paced loop that renders
within the device's limits (:mod:`huntcrossley.live.sides` describes both sides)."""

from __future__ import annotations

import gc
import math
import multiprocessing
import time
from pathlib import Path

import numpy as np

from huntcrossley.live import process, wire
from huntcrossley.live.log import LogWriter, columns
from huntcrossley.live.process import CONNECT_TIMEOUT, FADE, HOLD, PINGS, PeerError, live_setup
from huntcrossley.live.realtime import Clock, Pacer, estimate_offset, realtime_priority, timing_metrics
from huntcrossley.teleop.signals import F_ENV_MASTER, SIGNALS, T

__all__ = ["run_master"]

def run_master(follower, *, setup=None, emulate=True, bind=("127.0.0.1", 0), out=".", conn=None,
               log_name="master.csv", key=None):
    """Run one session as the master against the follower at ``follower`` (module docstring);
    returns its result dict.

    Parameters
    ----------
    follower : (host, port)
    setup : TeleopSetup, optional
        The master's device, model, hand-over, operator, and the channel to emulate (``rtt``,
        ``jitter``, ``loss``, ``seed``, ...): the paper's by default.
    emulate : bool
        Relay through a link process applying ``setup``'s channel (:mod:`huntcrossley.live.link`);
        False talks to the follower directly (a real network's delays only).
    bind : (host, port)
        This side's socket (127.0.0.1 unless told otherwise).
    out : path
        Directory of the log.
    conn : multiprocessing connection, optional
        Receives ``("ready", address)`` once the session has started.
    key : bytes, optional
        A key shared with the follower (as :func:`run_follower`'s).
    """
    from huntcrossley.teleop import Master

    setup = live_setup(setup)
    clock = Clock()
    sock = process.Socket(wire.bind(tuple(bind)), clock, key=key)
    link = link_conn = None
    result = {"side": "master", "follower": wire.format_address(follower), "completed": False,
              "stop_reason": None, "emulated": bool(emulate)}
    writer = None
    claimed = process.claim()
    try:
        if emulate:
            link, link_conn, peer = _start_link(setup, follower, sock.sock.getsockname()[:2], bind[0])
        else:
            peer = tuple(follower)
        sock.peer = peer
        process.warm(setup)
        process.freeze_heap()
        result["realtime_priority"] = realtime_priority()  # before the pings: a fair offset
        offset, ping_rtt, nonce = _ping(sock)
        sock.nonce = nonce
        result["clock_offset_s"], result["ping_rtt_ms"] = offset, 1e3 * ping_rtt
        steps = int(round(setup.duration / setup.dt))
        peer_timeout = 2.0 + setup.rtt + 6 * setup.jitter
        master = Master.for_setup(setup)
        expect = master.sizes[1] - 2
        kernel, params = process.environment(setup)
        operator = process.operator(setup)
        writer = LogWriter(Path(out) / log_name, columns(0),
                           [f"huntcrossley live master log: dt {setup.dt:g} s; periods {steps}; "
                            f"rtt {setup.rtt:g} s; jitter {setup.jitter:g} s; loss {setup.loss:g}; "
                            f"seed {setup.seed}"])
        start = _start(sock, offset, setup, peer_timeout, max(0.2, 4 * ping_rtt), nonce)
        if conn is not None:
            conn.send(("ready", sock.sock.getsockname()[:2]))
        result.update(_master_loop(sock, master, expect, kernel, params, operator, setup,
                                   start, steps, peer_timeout, writer, link))
    except KeyboardInterrupt:
        result["stop_reason"] = result.get("stop_reason") or "interrupted"
    finally:
        process.finishing()
        if writer is not None and result.get("stop_reason") != "follower stopped":
            for _ in range(3):
                sock.send(wire.STOP, 0, clock())
        if link is not None:  # before the log is written: a link left running forwards packets
            result["link"] = _stop_link(link, link_conn)  # to a follower that stopped reading
        if writer is not None:
            result["log"] = str(writer.finish())
        result["packets"] = sock.counts.as_dict(lost=None)
        if result.get("link") is not None:
            result["packets"]["lost"] = result["link"]["counts"]["backward"]["dropped"]
        sock.sock.close()
        gc.unfreeze()
        process.release(claimed)
    return result


def _render_limit(master, setup, peak):
    """The master's render limits and what they clamped (as the offline summary's
    ``render_limit``)."""
    return {"force_limit": setup.force_limit, "force_rate_limit": setup.force_rate_limit,
            "max_abs_rendered_force": peak, **master.limited}


def _start_link(setup, follower, master, bind_host):
    from huntcrossley.live.link import run_link

    ctx = multiprocessing.get_context("fork")
    mine, theirs = ctx.Pipe()
    link_process = ctx.Process(target=run_link, args=(setup, tuple(follower), tuple(master), theirs),
                          kwargs={"bind_host": bind_host}, name="huntcrossley-link", daemon=True)
    link_process.start()
    if not mine.poll(10.0):
        link_process.kill()
        raise PeerError("the link process did not start")
    kind, (master_side, _) = mine.recv()
    return link_process, mine, tuple(master_side)


def _stop_link(link_process, conn):
    result = None
    try:
        conn.send("stop")
    except OSError:
        pass
    if conn.poll(3.0):
        try:
            kind, result = conn.recv()
        except EOFError:
            result = None
    link_process.join(2.0)
    if link_process.is_alive():
        link_process.kill()
        link_process.join()
    return result


def _ping(sock):
    """:data:`PINGS` ping-pong exchanges: ``(offset of the follower's clock, best round trip,
    the follower's session nonce)``; a pong that answers no ping of these is refused."""
    samples, deadline, seq, nonce = [], time.monotonic() + CONNECT_TIMEOUT, 0, None
    while len(samples) < PINGS:
        if time.monotonic() > deadline:
            raise PeerError(f"no follower answers at {wire.format_address(sock.peer)} "
                            f"(nothing in {CONNECT_TIMEOUT:g} s; a follower serving another master "
                            "answers no one else)")
        t0 = sock.clock()
        sock.send(wire.PING, seq, t0)
        until = time.monotonic() + 0.05
        while time.monotonic() < until:
            sock.wait(until - time.monotonic())
            got = None
            for packet, arrival in sock.packets():
                if packet.type != wire.PONG:
                    continue
                problem = wire.pong_problem(packet, seq, t0)
                if problem is None and nonce not in (None, float(packet.payload[1])):
                    problem = "a pong with another session's nonce"
                if problem is not None:
                    sock.counts.refuse("session", problem)
                elif got is None:
                    got = packet, arrival
            if got:
                packet, arrival = got
                nonce = float(packet.payload[1])
                samples.append((t0, packet.send_time, arrival))
                break
        seq += 1
    return (*estimate_offset(samples), nonce)


def _start(sock, offset, setup, peer_timeout, lead, nonce):
    """Send *start* until acknowledged (with the session's nonce), for at most
    :data:`CONNECT_TIMEOUT` s; returns when period 0 begins on this side's clock."""
    start = sock.clock() + lead
    deadline = sock.clock() + CONNECT_TIMEOUT
    while True:
        sock.send(wire.START, 0, sock.clock(), [start + offset, setup.duration, setup.dt,
                                                 peer_timeout, nonce])
        sock.wait(0.01)
        if any(p.type == wire.START_ACK and p.payload[:1].tolist() == [nonce]
               for p, _ in sock.packets()):
            return start
        if sock.clock() > deadline:
            raise PeerError("the follower does not acknowledge the start")
        if sock.clock() > start - 0.02:
            start = sock.clock() + lead  # not answered in time: start later


def _master_loop(*args):
    with process.no_gc():
        return _master_periods(*args)


def _master_periods(sock, master, expect, kernel, params, operator, setup, start, steps,
                    peer_timeout, writer, link):
    clock, dt = sock.clock, setup.dt
    pacer = Pacer(clock, start, dt)
    row = np.full(len(SIGNALS), np.nan)
    fwd = np.empty(4)
    starts, ends = np.zeros(steps), np.zeros(steps)
    delays, echoes = [], []
    newest, fade = process.Newest(), 0.0
    stop_reason, done, fault, peak = None, 0, None, 0.0
    counts = sock.counts
    try:
        for k in range(steps):
            began = pacer.wait(k)
            t = k * dt
            master.emit(k, t, fwd)
            sock.send(wire.FORWARD, k, t, fwd[2:])
            counts.sent += 1
            rx = rx_late = 0
            for packet, arrival in sock.packets():
                if packet.type == wire.BACKWARD:
                    run_arrival = arrival - start
                    problem = wire.backward_problem(packet, steps, dt, expect, run_arrival)
                    if problem is not None:
                        counts.refuse(*problem)
                        continue
                    counts.received += 1
                    rx += 1
                    delays.append((packet.seq, run_arrival - packet.send_time))
                    echoes.append((packet.seq, packet.payload[0]))
                    if not newest.offer(master.receive(packet.vector()), packet.seq, run_arrival,
                                        counts):
                        rx_late += 1
                elif packet.type == wire.STOP:
                    stop_reason = "follower stopped"
            if newest.arrival is not None:  # the silent-peer fade (module docstring)
                target = min(max((t - newest.arrival - HOLD) / FADE, 0.0), 1.0)
                fade = target if target >= fade else max(target, fade - dt / FADE)
                master.fade = fade
            row[:] = np.nan
            row[T] = t
            try:
                row[F_ENV_MASTER] = kernel(params, t, master.x[0], master.x[1])[0]
                rendered = master.step(k, t, operator(t), row)
                if not math.isfinite(rendered):
                    raise FloatingPointError("the rendered force is not finite")
                peak = max(peak, abs(rendered))
            except ArithmeticError as exc:  # FloatingPointError, OverflowError, ZeroDivisionError
                fault = stop_reason = f"numeric error in period {k}: {exc}"
                break
            ended = clock()
            starts[k], ends[k] = began, ended
            miss = ended > start + (k + 1) * dt
            writer.add([k, *row.tolist(), newest.seq, rx, rx_late, began - start, ended - start, miss,
                        fade])
            writer.maybe_flush(ended)
            done = k + 1
            quiet = t - (newest.arrival if newest.arrival is not None else 0.0)
            if stop_reason is None and quiet > peer_timeout:
                stop_reason = f"follower silent for {quiet:.2f} s" + newest.stale_words()
                if counts.last_problem:
                    stop_reason += (f" ({sum(counts.checks.values())} of its packets refused, the "
                                    f"last: {counts.last_problem})")
            if stop_reason is None and link is not None and k % 100 == 0 and not link.is_alive():
                stop_reason = "the link process died"
            if stop_reason is not None:
                break
    except KeyboardInterrupt:
        stop_reason = "interrupted"
    return {"completed": done == steps and stop_reason is None, "periods": done,
            "stop_reason": stop_reason or "duration reached", "fault": fault,
            "render_limit": _render_limit(master, setup, peak),
            "timing": timing_metrics(starts[:done], ends[:done], start, dt),
            "_delays": np.array(delays).reshape(-1, 2), "_echoes": np.array(echoes).reshape(-1, 2)}
