"""The link: a user-space network emulator between master and follower.

This machine has no kernel network emulation, so delay, jitter and loss are applied by a process
that relays the datagrams: the master sends to the link's master-side socket, the link sends to
the follower from its follower-side socket (the follower's peer is that socket), and back. Each
data packet ``j`` is held ``delay[j]`` s after it reached the link, or dropped, as the testbed's
seeded channel schedules say (:func:`huntcrossley.teleop.loop.channels_for`: the very schedules
the offline loop consumes for the same setup and seed). Control packets (ping-pong, start, stop)
pass at once: the emulated channel is the teleoperation stream's. Malformed datagrams and packets
from any address but the two peers' are dropped and counted.

The link waits in ``select`` until the next packet is due (no busy-waiting: the two 1 kHz loops
need the cores), so it adds its wake-up latency, some tens of microseconds, to each delay: the
live metrics' ``one_way_overhead_ms_p50``. It ends when its master tells it to, when that parent process
dies, on SIGTERM, or when it has heard nothing for ``idle_timeout`` s (a Ctrl-C at the terminal is
left to the master, which then stops it).
"""

from __future__ import annotations

import heapq
import math
import os
import select
import signal
import time

from huntcrossley.live import wire

__all__ = ["run_link"]


def run_link(setup, follower, master, conn, bind_host="127.0.0.1", idle_timeout=10.0):
    """Relay between ``master`` and ``follower`` (addresses) applying ``setup``'s channels.

    ``conn`` is a pipe end: the link sends ``("ready", (master_side, follower_side))`` (its two
    socket addresses), and at the end ``("result", counts)``; a ``"stop"`` received on it ends
    the link.
    """
    from huntcrossley.live.realtime import realtime_priority
    from huntcrossley.teleop.loop import channels_for

    _stop_on_signals()
    realtime_priority()
    parent = os.getppid()
    steps = int(round(setup.duration / setup.dt)) + 1
    fwd, bwd = channels_for(setup, steps)
    delays = {wire.FORWARD: fwd.delay, wire.BACKWARD: bwd.delay}
    a = wire.bind(("127.0.0.1", 0), "relay")
    b = wire.bind((bind_host, 0), "relay")
    conn.send(("ready", (a.getsockname()[:2], b.getsockname()[:2])))
    counts = {name: {"in": 0, "dropped": 0, "forwarded": 0, "beyond_schedule": 0}
              for name in ("forward", "backward", "control")}
    refused = wire.Counts()
    queue, order = [], 0
    heard = time.monotonic()
    routes = {a: (tuple(master), b, tuple(follower)), b: (tuple(follower), a, tuple(master))}
    stopping = False
    try:
        while not stopping:
            now = time.monotonic()
            while queue and queue[0][0] <= now:
                _, _, sock, dest, data, name = heapq.heappop(queue)
                _send(sock, data, dest)
                counts[name]["forwarded"] += 1
            timeout = 0.05 if not queue else max(0.0, min(0.05, queue[0][0] - now))
            ready, _, _ = select.select([a, b, conn], [], [], timeout)
            now = time.monotonic()
            if conn in ready:
                try:
                    stopping = conn.recv() == "stop"
                except EOFError:
                    stopping = True
            for sock in (a, b):
                if sock not in ready:
                    continue
                source, out, dest = routes[sock]
                for data, address, _ in wire.receive_all(sock):
                    packet, reason = wire.decode(data)
                    if packet is None:
                        refused.refuse(reason)
                        continue
                    if tuple(address[:2]) != source:
                        refused.foreign += 1
                        continue
                    heard = now
                    if packet.type not in delays:
                        counts["control"]["in"] += 1
                        _send(out, data, dest)
                        counts["control"]["forwarded"] += 1
                        continue
                    name = "forward" if packet.type == wire.FORWARD else "backward"
                    c = counts[name]
                    c["in"] += 1
                    delay = delays[packet.type]
                    if packet.seq >= len(delay):
                        c["beyond_schedule"] += 1
                        continue
                    d = delay[packet.seq]
                    if not math.isfinite(d):
                        c["dropped"] += 1
                        continue
                    order += 1
                    heapq.heappush(queue, (now + d, order, out, dest, data, name))
            if os.getppid() != parent or now - heard > idle_timeout:
                break
    except KeyboardInterrupt:
        pass
    finally:
        for name in counts:
            counts[name]["pending"] = sum(1 for q in queue if q[5] == name)
        result = {"counts": counts, "malformed": refused.malformed, "foreign": refused.foreign}
        try:
            conn.send(("result", result))
        except (OSError, ValueError):
            pass
        a.close()
        b.close()
    return result


def _send(sock, data, dest):
    try:
        sock.sendto(data, dest)
    except OSError:  # a peer gone (ICMP port unreachable) or a full buffer: the packet is lost
        pass


def _stop_on_signals():
    """SIGTERM stops the link cleanly (with its results); SIGINT is ignored: a Ctrl-C at the
    terminal reaches every process, and the link must outlive its master's last packets (the
    master stops it)."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
