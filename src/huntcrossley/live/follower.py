"""The live follower: its session (the handshake that binds it to one master) and its paced loop
(:mod:`huntcrossley.live.sides` describes both sides)."""

from __future__ import annotations

import gc
import secrets
from pathlib import Path

import numpy as np

from huntcrossley.live import process, wire
from huntcrossley.live.log import LogWriter, columns
from huntcrossley.live.process import live_setup
from huntcrossley.live.realtime import Clock, Pacer, realtime_priority, timing_metrics
from huntcrossley.teleop.signals import SIGNALS, SURFACE, T

__all__ = ["run_follower"]

def run_follower(listen, *, setup=None, peer=None, duration=None, out=".", clock_offset=0.0,
                 conn=None, on_ready=None, log_name="follower.csv", key=None):
    """Serve one session as the follower (module docstring); returns its result dict.

    Parameters
    ----------
    listen : (host, port)
        Address to bind (port 0: any free port).
    setup : TeleopSetup, optional
        The follower's device, controller, estimator and environment (default: the paper's).
    peer : (host, port), optional
        Accept packets from this address only (default: from the master whose start first
        carries this session's nonce, module docstring).
    duration : float, optional
        The longest session it runs (s; default: as long as the master asks).
    out : path
        Directory of the log.
    clock_offset : float
        Added to this side's clock (a stand-in for another host's clock, for tests).
    conn : multiprocessing connection, optional
        Receives ``("ready", address)`` once the follower is ready for a master.
    on_ready : callable, optional
        Called with the bound address once the follower is ready for a master.
    key : bytes, optional
        A key shared with the master (:func:`~huntcrossley.live.wire.read_key`): every packet
        carries its MAC, and one without is refused.
    """
    setup = live_setup(setup)
    clock = Clock(clock_offset)
    sock = process.Socket(wire.bind(tuple(listen)), clock, tuple(peer) if peer else None, key)
    address = sock.sock.getsockname()[:2]
    try:  # a follower that fails before it is ready leaves the process as it found it
        process.warm(setup)
        follower = process.follower_for(setup)  # built before a session, so that period 0 is on time
        kernel, params = process.environment(setup)
        process.freeze_heap()
        if conn is not None:
            conn.send(("ready", address))
        if on_ready is not None:
            on_ready(address)
    except BaseException:
        sock.sock.close()
        gc.unfreeze()
        raise
    writer = None
    claimed = process.claim()
    result = {"side": "follower", "listen": wire.format_address(address), "completed": False,
              "stop_reason": None, "realtime_priority": realtime_priority()}  # pongs on time too
    try:
        start, asked, dt, peer_timeout = _await_master(sock, setup.dt)
        result["peer"] = wire.format_address(sock.peer)
        run_for = asked if duration is None else min(asked, duration)
        steps = max(int(round(run_for / dt)), 1)
        master_steps = int(round(asked / dt))
        setup = setup.with_(duration=steps * dt)
        header = columns(follower.model_length)
        writer = LogWriter(Path(out) / log_name, header,
                           [f"huntcrossley live follower log: dt {dt:g} s; periods {steps}; "
                            f"surface x_e {setup.x_e:g} m; peer {wire.format_address(sock.peer)}"])
        result.update(_follower_loop(sock, follower, kernel, params, setup, start, steps,
                                     peer_timeout, writer, master_steps))
    except KeyboardInterrupt:
        result["stop_reason"] = result.get("stop_reason") or ("interrupted" if writer is not None else
                                                              "interrupted before a master came")
    finally:
        process.finishing()
        if writer is not None:
            result["log"] = str(writer.finish())
            if sock.peer is not None and result["stop_reason"] != "master stopped":
                for _ in range(3):
                    sock.send(wire.STOP, 0, clock())
        result["packets"] = sock.counts.as_dict(lost=None)
        sock.sock.close()
        gc.unfreeze()
        process.release(claimed)
    return result


def _await_master(sock, dt):
    """The handshake (module docstring): answer pings with this session's nonce until a start
    that carries it comes (from the peer, if one is given), bind to its sender; returns ``(start
    on this clock, duration, dt, peer_timeout)``."""
    nonce = sock.nonce = float(secrets.randbits(wire.NONCE_BITS))
    while True:
        sock.wait(0.2)
        for packet, _, address in sock.packets_from(any_sender=True):
            if packet.type == wire.PING:
                sock.send(wire.PONG, packet.seq, sock.clock(), [packet.send_time, nonce], to=address)
            elif packet.type == wire.START:
                problem = wire.start_problem(packet, sock.clock(), dt, nonce)
                if problem is not None:
                    sock.counts.refuse(*problem)
                    continue
                sock.peer = address
                sock.send(wire.START_ACK, packet.seq, sock.clock(), [nonce])
                return tuple(float(v) for v in packet.payload[:4])
            else:
                sock.counts.refuse("session", f"a {wire.TYPES[packet.type]} packet outside a session")


def _follower_loop(sock, follower, kernel, params, setup, start, steps, peer_timeout, writer,
                   master_steps):
    with process.no_gc():
        return _follower_periods(sock, follower, kernel, params, setup, start, steps, peer_timeout,
                                 writer, master_steps)


def _follower_periods(sock, follower, kernel, params, setup, start, steps, peer_timeout, writer,
                      master_steps):
    from huntcrossley.teleop.loop import sensor_noise

    clock, dt = sock.clock, setup.dt
    pacer = Pacer(clock, start, dt)
    noise = sensor_noise(setup, steps)  # the follower's sensor errors, as offline (none: no rows)
    row = np.full(len(SIGNALS), np.nan)
    back = np.empty(follower.packet_length)
    starts, ends = np.zeros(steps), np.zeros(steps)
    delays, newest = [], process.Newest()
    stop_reason, done, fault = None, 0, None
    counts = sock.counts
    try:
        for k in range(steps):
            began = pacer.wait(k)
            t = k * dt
            rx = rx_late = 0
            for packet, arrival in sock.packets():
                if packet.type == wire.FORWARD:
                    run_arrival = arrival - start
                    problem = wire.forward_problem(packet, master_steps, dt, run_arrival)
                    if problem is not None:
                        counts.refuse("bounds", problem)
                        continue
                    counts.received += 1
                    rx += 1
                    delays.append((packet.seq, run_arrival - packet.send_time))
                    if not newest.offer(follower.receive(packet.vector()), packet.seq, run_arrival,
                                        counts):
                        rx_late += 1
                elif packet.type == wire.STOP:
                    stop_reason = "master stopped"
                elif packet.type == wire.START and packet.payload[4] == sock.nonce:
                    # the master's start again (our acknowledgement lost): acknowledged with the
                    # session's nonce; one without it is not this session's, and gets no echo
                    sock.send(wire.START_ACK, packet.seq, clock(), [sock.nonce])
                elif packet.type == wire.PING:
                    sock.send(wire.PONG, packet.seq, clock(), [packet.send_time, 0.0])
            row[:] = np.nan
            row[T] = t
            try:
                fe, row[SURFACE] = kernel(params, t, follower.x[0], follower.x[1])
                follower.step(t, fe, row, noise[k] if len(noise) else None)
            except ArithmeticError as exc:  # FloatingPointError, OverflowError, ZeroDivisionError
                fault = stop_reason = f"numeric error in period {k}: {exc}"
                break
            follower.emit(k, t, back)
            sock.send(wire.BACKWARD, k, t, back[2:])
            counts.sent += 1
            ended = clock()
            starts[k], ends[k] = began, ended
            miss = ended > start + (k + 1) * dt
            writer.add([k, *row.tolist(), newest.seq, rx, rx_late, began - start, ended - start, miss, 0.0,
                        *follower.model.tolist()])
            writer.maybe_flush(ended)
            done = k + 1
            quiet = ended - start - (newest.arrival if newest.arrival is not None else 0.0)
            if stop_reason is None and quiet > peer_timeout:
                stop_reason = f"master silent for {quiet:.2f} s" + newest.stale_words()
            if stop_reason is not None:
                break
    except KeyboardInterrupt:
        stop_reason = "interrupted"
    seq_delay = np.array(delays).reshape(-1, 2)
    return {"completed": done == steps and stop_reason is None, "periods": done,
            "stop_reason": stop_reason or "duration reached", "fault": fault,
            "timing": timing_metrics(starts[:done], ends[:done], start, dt),
            "one_way_delay_ms_p50": process.ms(process.quantile(seq_delay[:, 1], 50)),
            "_delays": seq_delay}
