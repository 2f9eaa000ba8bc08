"""The live sides against faulty and hostile peers: fake peers on 127.0.0.1 sending every packet
fault (issue 23's audit), with every loop bounded and every wait under a timeout.

The master runs in a subprocess wherever a fault could once crash it by a signal (a model whose
``terms`` indexed compiled code out of bounds); it must end by itself, with its JSON, having
rendered only finite forces within its limit. The follower must never hang, never crash, and never
be steered by a second sender.
"""

import json
import math
import os
import select
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from huntcrossley.cli import main
from huntcrossley.experiments.scenarios import TELEOP
from huntcrossley.live import wire
from huntcrossley.live.log import read_log

DT = TELEOP.dt
#: a valid backward model: GuAPE's, 3 Chebyshev terms, N_d 20 (coefficients of about the
#: paper's material's projection)
MODEL = [1.0, 20.0, 3.0, 2.0, 2.5, 0.7, 0.8, 1.0, 0.3]
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))


def _udp():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    return sock


def _receive(sock, timeout):
    """``(packet, address)`` of the next well-formed datagram within ``timeout`` s, or None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([sock], [], [], max(0.0, deadline - time.monotonic()))
        if not ready:
            return None
        data, address = sock.recvfrom(65536)
        packet, _ = wire.decode(data)
        if packet is not None:
            return packet, address
    return None


def _backward(seq, model=MODEL, *, send_time=None, echo=math.nan, ready=1.0, force=1.0, x=0.03,
              v=0.0, length=None):
    payload = [echo, ready, force, x, v, *model]
    if length is not None:
        payload = payload[:length]
    return wire.encode(wire.BACKWARD, seq, seq * DT if send_time is None else send_time, payload)


# every backward fault of the audit, each a datagram a fake follower sends in period ``seq``
BACKWARD_FAULTS = {
    "terms 1e9": lambda k: _backward(k, [1.0, 20.0, 1e9, *MODEL[3:]]),
    "terms NaN": lambda k: _backward(k, [1.0, 20.0, math.nan, *MODEL[3:]]),
    "terms 100": lambda k: _backward(k, [1.0, 20.0, 100.0, *MODEL[3:]]),
    "terms -5": lambda k: _backward(k, [1.0, 20.0, -5.0, *MODEL[3:]]),
    "n_delta 0": lambda k: _backward(k, [1.0, 0.0, 3.0, *MODEL[3:]]),
    "kind 7": lambda k: _backward(k, [7.0, 20.0, 3.0, *MODEL[3:]]),
    "theta 1e308": lambda k: _backward(k, [1.0, 20.0, 3.0, 1e308, *MODEL[4:]]),
    "theta inf": lambda k: _backward(k, [1.0, 20.0, 3.0, math.inf, *MODEL[4:]]),
    "seq 2^64-1": lambda k: _backward(2**64 - 1, send_time=k * DT),
    "send time NaN": lambda k: _backward(k, send_time=math.nan),
    "send time 1e308": lambda k: _backward(k, send_time=1e308),
    "echo 1e308": lambda k: _backward(k, echo=1e308),
    "ready 0.5": lambda k: _backward(k, ready=0.5),
    "force NaN": lambda k: _backward(k, force=math.nan),
    "x NaN": lambda k: _backward(k, x=math.nan),
    "v 1e308": lambda k: _backward(k, v=1e308),
    "short": lambda k: _backward(k, length=8),
    # its own period's send time, but 0.3 s ahead of the master's clock: held, it would have
    # made every real packet late for 0.3 s (wire.AHEAD_MAX)
    "from the future": lambda k: _backward(k + 300),
}


class FakeFollower:
    """Serves the master's handshake, then sends, every ``every`` periods, a backward packet from
    ``packet(k)`` (for the period ``k`` it is in), until the master stops or ``limit`` s pass."""

    def __init__(self, packet, every=5, limit=30.0):
        self.sock = _udp()
        self.address = self.sock.getsockname()
        self.packet, self.every, self.limit = packet, every, limit
        self.sent = 0
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self):
        nonce, began = 424242.0, time.monotonic()
        start = master = None
        while start is None and time.monotonic() - began < self.limit:
            got = _receive(self.sock, 1.0)
            if got is None:
                continue
            packet, master = got
            if packet.type == wire.PING:
                self.sock.sendto(wire.encode(wire.PONG, packet.seq, time.monotonic(),
                                             [packet.send_time, nonce]), master)
            elif packet.type == wire.START:
                start = float(packet.payload[0])
                self.sock.sendto(wire.encode(wire.START_ACK, 0, time.monotonic(), [nonce]), master)
        if start is None:
            return
        next_k = 0
        while time.monotonic() - began < self.limit:
            got = _receive(self.sock, 0.001)
            if got is not None and got[0].type == wire.STOP:
                return
            k = int((time.monotonic() - start) / DT)
            if k >= next_k:
                data = self.packet(k)
                if data is not None:
                    self.sock.sendto(data, master)
                    self.sent += 1
                next_k = k + self.every


def _run_master(tmp_path, follower, *extra, duration=1.0):
    """The master CLI in a subprocess against ``follower``: ``(returncode, master.json, log)``."""
    proc = subprocess.run(
        [sys.executable, "-m", "huntcrossley.cli", "master", "--follower",
         f"127.0.0.1:{follower.address[1]}", "--rtt", "0", "--duration", str(duration), "--out",
         str(tmp_path), "--json", *extra], env=ENV, capture_output=True, text=True, timeout=240)
    result = json.loads((tmp_path / "master.json").read_text())
    names, rows = read_log(tmp_path / "master.csv")
    return proc, result, dict(zip(names, rows.T, strict=True))


def test_no_backward_packet_crashes_the_master_or_reaches_its_device(tmp_path):
    """Every fault of the audit, each sent once among valid packets: each is refused and counted,
    the master never dies by a signal, renders finite forces within its limit and ends with
    its JSON."""
    faults = list(BACKWARD_FAULTS.values())
    sent_faults, calls = [], [0]

    def packet(k):
        calls[0] += 1
        if calls[0] % 4 == 2 and len(sent_faults) < len(faults):  # every fourth packet a fault
            sent_faults.append(k)
            return faults[len(sent_faults) - 1](k)
        return _backward(k)

    fake = FakeFollower(packet)
    fake.thread.start()
    proc, result, log = _run_master(tmp_path, fake)
    fake.thread.join(10)
    assert proc.returncode == 0, proc.stderr  # not -11 (SIGSEGV), not a traceback's 1
    assert len(sent_faults) == len(faults)
    packets = result["packets"]
    assert packets["malformed"] == len(faults)
    by = packets["malformed_by_reason"]
    assert by["model"] == 8 and by["bounds"] == len(faults) - 8
    # every valid packet was taken, but for the last few still in flight when the master ended
    assert 0 <= fake.sent - len(faults) - packets["received"] <= 5
    render = log["F_render"]
    assert len(render) == 1000 and np.all(np.isfinite(render))
    assert np.max(np.abs(render)) <= result["render_limit"]["force_limit"] == TELEOP.force_limit
    # the held packets were the valid ones: every held sequence number a period of the run
    assert np.all(log["held_seq"] < 1000)


def test_a_model_asking_for_more_than_the_device_gives_is_clamped_and_counted(tmp_path):
    """A valid model far stronger than the device (theta 1e12, within the plausibility box):
    the rendered force stays within the limit, rises no faster than the rate limit, and the
    clamped periods are counted in the JSON."""
    huge = [1.0, 20.0, 3.0, 1e12, 0.0, 0.0, 0.0, 0.0, 0.0]
    fake = FakeFollower(lambda k: _backward(k, huge), every=1)
    fake.thread.start()
    proc, result, log = _run_master(tmp_path, fake, "--force-limit", "8", "--force-rate-limit",
                                    "2000")
    fake.thread.join(10)
    assert proc.returncode == 0, proc.stderr
    render, t = log["F_render"], log["t"]
    assert np.all(np.isfinite(render))
    assert np.max(np.abs(render)) <= 8.0
    assert np.max(np.abs(np.diff(render))) <= 2000 * DT * (1 + 1e-12)
    limit = result["render_limit"]
    assert limit["force_limit"] == 8.0 and limit["force_rate_limit"] == 2000.0
    # in contact, once the hand-over has begun, the model asks for about 1e12 N: each such
    # period is clamped at the force limit (and the rise to it by the rate limit)
    assert limit["force_limited"] >= int(np.count_nonzero(render == 8.0)) > 0
    assert limit["max_abs_rendered_force"] == np.max(np.abs(render)) == 8.0
    assert limit["rate_limited"] > 0 and limit["not_a_number"] == 0
    assert t[-1] == pytest.approx(0.999)


def test_the_compiled_kernels_never_index_with_an_unchecked_number():
    """Handed bad model vectors directly (no Python check in between), the compiled force of a
    model and the master's compiled steps give NaN or fall back to the a-priori model: in a
    subprocess, where an out-of-bounds read could end it by a signal."""
    code = """
import math, numpy as np
from huntcrossley.model.vector import model_force_array as _model_force_array
from huntcrossley.teleop import Master
from huntcrossley.teleop.master import master_receive, master_step
from huntcrossley.experiments.scenarios import TELEOP
good = [1.0, 20.0, 3.0, 2.0, 2.5, 0.7, 0.8, 1.0, 0.3]
bad = []
for i, v in ((2, 1e9), (2, math.nan), (2, 100.0), (2, -5.0), (1, 0.0), (0, 7.0), (2, 2.0**62)):
    m = np.array(good); m[i] = v; bad.append(m)
out = np.empty(3)
for m in bad:
    _model_force_array(m, np.array([0.01, 0.03, 0.06]), np.array([0.0, 0.1, -0.1]), out)
    assert np.all(np.isnan(out)), (m, out)
_model_force_array(np.array([1.0, 20.0, 3.0]), np.array([0.03]), np.array([0.0]), out[:1])
assert math.isnan(out[0])
setup = TELEOP.with_(duration=0.1)
row = np.full(40, np.nan)
for m in bad:
    master = Master.for_setup(setup)
    packet = np.concatenate([[0.0, 0.0, math.nan, 1.0, 0.0, 0.03, 0.0], m])
    assert master_receive(*master.args, packet)
    for k in range(50):
        f = master_step(*master.args, k, k * setup.dt, 2.5, row)
        assert math.isfinite(f) and abs(f) <= setup.force_limit
# a structurally valid model asking for an unbounded force (theta 1e308, inf: the live master's
# check refuses them; a compiled driver handed one directly renders within the limits)
for theta in (1e308, math.inf, -1e308):
    master = Master.for_setup(setup)
    master.x[0] = 0.03  # in contact
    packet = np.concatenate([[0.0, 0.0, math.nan, 1.0, 0.0, 0.03, 0.0], good])
    packet[7 + 3] = theta
    assert master_receive(*master.args, packet)
    forces = [master_step(*master.args, k, k * setup.dt, 2.5, row) for k in range(100)]
    assert all(math.isfinite(f) and abs(f) <= setup.force_limit for f in forces), forces
    steps = np.abs(np.diff([0.0, *forces]))
    assert steps.max() <= setup.force_rate_limit * setup.dt * (1 + 1e-12)
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_the_offline_teleoperator_renders_within_its_limits():
    """The paper's run is far inside the default limits (nothing clamped, so its numbers are
    the unlimited ones); with a 1 N limit and 20 N/s the same run is clamped, counted, and its
    rendered force stays within both."""
    from huntcrossley.teleop import simulate_teleop

    setup = TELEOP.with_(duration=4.0, rtt=0.5)
    free = simulate_teleop(setup, monitor=False)
    limit = free.summary()["render_limit"]
    assert limit["force_limited"] == limit["rate_limited"] == limit["not_a_number"] == 0
    assert limit["max_abs_rendered_force"] == np.max(np.abs(free.F_render)) < setup.force_limit
    assert limit["max_abs_rate"] == pytest.approx(np.max(np.abs(np.diff(free.F_render))) / DT)
    assert limit["max_abs_rate"] < setup.force_rate_limit
    tight = simulate_teleop(setup.with_(force_limit=1.0, force_rate_limit=20.0), monitor=False)
    limit = tight.summary()["render_limit"]
    assert np.max(np.abs(tight.F_render)) == 1.0 == limit["max_abs_rendered_force"]
    assert np.max(np.abs(np.diff(tight.F_render))) <= 20.0 * DT * (1 + 1e-12)
    # the free run renders more than 1 N in these periods: each is clamped
    assert limit["force_limited"] >= int(np.count_nonzero(tight.F_render == 1.0)) > 100
    assert limit["rate_limited"] > 0 and limit["not_a_number"] == 0


def test_model_forces_refuses_what_is_not_a_model():
    from huntcrossley import InputError
    from huntcrossley.estimators import Estimator

    for i, v, message in ((2, 1e9, "terms must be a whole number"), (2, 100.0, "203 values"),
                          (2, -5.0, "terms"), (1, 0.0, "n_delta"), (3, math.inf, "finite"),
                          (3, 1e308, "exceeds")):
        model = np.array(MODEL)
        model[i] = v
        with pytest.raises(InputError, match=message):
            Estimator.model_forces(model, [0.03], [0.0])
    # T_0 - T_1 + T_2 at d = 0.01, N_d = 20 (xb = -0.8: T = 1, -0.8, 0.28), no rate
    got = Estimator.model_forces([1.0, 20.0, 3.0, 0.5, 1.0, 0.2, 0, 0, 0], [0.01], [0.0])
    assert got[0] == pytest.approx(0.5 - 0.8 + 0.2 * 0.28, rel=1e-12)


def test_a_follower_sending_only_stale_packets_is_silent_and_the_master_says_why(tmp_path):
    """After period 100 the fake follower replays period 100's packet: nothing newer is ever
    held, so once the silence timeout (2 s with no emulated channel) has passed the master
    stops and reports the follower silent, naming the stale packets, not completed."""
    fake = FakeFollower(lambda k: _backward(min(k, 100)), every=1)
    fake.thread.start()
    proc, result, log = _run_master(tmp_path, fake, duration=4.0)
    fake.thread.join(10)
    assert proc.returncode == 1, proc.stderr
    assert result["completed"] is False
    assert result["stop_reason"].startswith("follower silent for 2.0")
    assert "nothing newer than period 100 arrived" in result["stop_reason"]
    assert "dropped as late" in result["stop_reason"]
    assert np.max(log["held_seq"]) == 100
    # stopped 2 s after the last packet held (period 100's, 0.1 s in), well before the end
    assert 2.0 < log["t"][-1] < 2.3


# --- the follower ---------------------------------------------------------------------------


class Follower:
    """The follower CLI in a subprocess, its listening address read from its stderr."""

    def __init__(self, tmp_path, *extra):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "huntcrossley.cli", "follower", "--listen", "127.0.0.1:0",
             "--out", str(tmp_path), "--json", *extra], env=ENV, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        line = self.proc.stderr.readline()
        assert "listening on 127.0.0.1:" in line, line
        self.address = ("127.0.0.1", int(line.rsplit(":", 1)[1]))
        # without --peer or a key it warns, on the next line
        open_to_any = "--peer" not in extra and "--key-file" not in extra
        self.warning = self.proc.stderr.readline() if open_to_any else ""

    def finish(self, timeout=60):
        try:
            out, err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.communicate()
        return self.proc.returncode, json.loads(out), err


def _period_now(t0):
    """The master's period now, in a session started at ``t0`` (none before it)."""
    return max(int((time.monotonic() - t0) / DT), 0)


def _handshake(sock, follower, *, lead=0.3, duration=1.0, start=None):
    """Ping ``follower`` and start a session of ``duration`` s ``lead`` s ahead: ``(period 0 on
    the shared clock, nonce)`` once period 0 has begun, or None if it does not answer."""
    sock.sendto(wire.encode(wire.PING, 0, time.monotonic()), follower)
    got = _receive(sock, 2.0)
    if got is None or got[0].type != wire.PONG:
        return None
    nonce = float(got[0].payload[1])
    t0 = time.monotonic() + lead if start is None else start
    sock.sendto(wire.encode(wire.START, 0, time.monotonic(), [t0, duration, DT, 2.0, nonce]), follower)
    got = _receive(sock, 2.0)
    if got is None or got[0].type != wire.START_ACK or got[0].payload.tolist() != [nonce]:
        return None
    time.sleep(max(0.0, t0 - time.monotonic()))  # as a master: nothing of the session before period 0
    return t0, nonce


def _forward(seq, x=0.0, v=0.0, send_time=None):
    return wire.encode(wire.FORWARD, seq, seq * DT if send_time is None else send_time, [x, v])


FORWARD_FAULTS = {
    "x NaN": lambda k: _forward(k, x=math.nan),
    "x 1e308": lambda k: _forward(k, x=1e308),
    "v -inf": lambda k: _forward(k, v=-math.inf),
    "seq 2^64-1": lambda k: _forward(2**64 - 1, send_time=k * DT),
    "send time 1e308": lambda k: _forward(k, send_time=1e308),
    "three values": lambda k: wire.encode(wire.FORWARD, k, k * DT, [0.0, 0.0, 0.0]),
    "from the future": lambda k: _forward(k + 300, x=0.0),
}


def test_no_forward_packet_crashes_or_freezes_the_follower(tmp_path):
    follower = Follower(tmp_path)
    master = _udp()
    try:
        session = _handshake(master, follower.address, duration=1.0)
        assert session is not None
        t0, _ = session
        sent = faults = 0
        deadline = t0 + 0.9
        k_fault = iter(FORWARD_FAULTS.values())
        while time.monotonic() < deadline:
            k = _period_now(t0)
            master.sendto(_forward(k, x=0.02), follower.address)
            sent += 1
            if k > 50 and faults < len(FORWARD_FAULTS) and sent % 5 == 0:
                master.sendto(next(k_fault)(k), follower.address)
                faults += 1
            time.sleep(0.005)
        assert faults == len(FORWARD_FAULTS)
        code, result, err = follower.finish()
    finally:
        master.close()
    assert code == 0, err
    assert "Traceback" not in err
    assert result["packets"]["malformed"] == faults
    assert result["packets"]["malformed_by_reason"]["bounds"] == faults
    # every valid command was used: the last held is one of the last sent, not 2^64 - 1
    names, rows = read_log(tmp_path / "follower.csv")
    held = rows[:, names.index("held_seq")]
    assert held.max() < 1000 and held[-1] > 800
    assert np.all(np.isfinite(rows[:, names.index("x_f")]))
    assert result["packets"]["received"] == sent


def test_a_master_sending_only_stale_packets_is_silent_to_the_follower(tmp_path):
    follower = Follower(tmp_path)
    master = _udp()
    try:
        session = _handshake(master, follower.address, duration=4.0)
        assert session is not None
        t0, _ = session
        while time.monotonic() < t0 + 3.5:  # period 100's command replayed after period 100
            k = _period_now(t0)
            master.sendto(_forward(min(k, 100), x=0.02), follower.address)
            time.sleep(0.005)
        code, result, err = follower.finish()
    finally:
        master.close()
    assert code == 1, err
    assert result["stop_reason"].startswith("master silent for 2.0")
    assert "nothing newer than period 100 arrived" in result["stop_reason"]
    assert result["packets"]["late"] > 100 and result["packets"]["malformed"] == 0


def test_a_start_during_the_session_is_acknowledged_only_with_its_nonce(tmp_path):
    """A start resent by the master (its acknowledgement lost) is acknowledged with the session's
    nonce; one carrying another value (1e308, NaN) gets no answer, so nothing is echoed."""
    follower = Follower(tmp_path)
    master = _udp()
    try:
        session = _handshake(master, follower.address, duration=3.0)
        assert session is not None
        t0, nonce = session
        acks = []

        def start_with(value, wait):
            """Resend the start and serve the follower for ``wait`` s, or until an acknowledgement
            (a loaded machine's follower may take longer than the silence windows to answer)."""
            master.sendto(wire.encode(wire.START, 0, time.monotonic(), [t0, 3.0, DT, 2.0, value]),
                          follower.address)
            deadline = time.monotonic() + wait
            while (got := _receive(master, max(0.0, deadline - time.monotonic()))) is not None:
                if got[0].type == wire.START_ACK:
                    acks.append(got[0].payload.tolist())
                    return
                master.sendto(_forward(_period_now(t0)), follower.address)

        start_with(1e308, 0.2)
        start_with(math.nan, 0.2)
        assert acks == []
        start_with(nonce, 2.0)
        assert acks == [[nonce]]
        follower.finish()
    finally:
        master.close()


def test_a_start_far_ahead_is_refused_and_the_follower_serves_the_next(tmp_path):
    follower = Follower(tmp_path)
    master = _udp()
    try:
        assert _handshake(master, follower.address, start=time.monotonic() + 1e6) is None
        assert _handshake(master, follower.address, start=math.nan) is None
        assert _handshake(master, follower.address, lead=0.2, duration=60.0) is not None
        began = time.monotonic()
        code, result, err = follower.finish(timeout=30)  # the silence timeout (2 s) ends it
        assert time.monotonic() - began < 10
    finally:
        master.close()
    assert code == 1 and "master silent" in result["stop_reason"], err
    assert result["packets"]["malformed_by_reason"]["bounds"] == 2
    assert (tmp_path / "follower.csv").exists()


def test_a_second_sender_never_gets_in(tmp_path):
    """Without --peer: the follower warns; an intruder that pings first owns nothing; once the
    master's start binds the session, the intruder's pings go unanswered and its start and
    commands are dropped as foreign."""
    follower = Follower(tmp_path)
    assert "open to any sender" in follower.warning
    master, intruder = _udp(), _udp()
    master_address = wire.format_address(master.getsockname())
    try:
        intruder.sendto(wire.encode(wire.PING, 0, time.monotonic()), follower.address)
        got = _receive(intruder, 2.0)
        assert got is not None and got[0].type == wire.PONG  # a ping is answered, binds nothing
        nonce = float(got[0].payload[1])
        session = _handshake(master, follower.address, duration=1.0)
        assert session is not None and session[1] == nonce
        t0, _ = session
        # the intruder, knowing the nonce, tries to start and to steer
        intruder.sendto(wire.encode(wire.START, 0, time.monotonic(), [t0, 1.0, DT, 2.0, nonce]),
                        follower.address)
        intruder.sendto(wire.encode(wire.PING, 1, time.monotonic()), follower.address)
        foreign = 2
        while time.monotonic() < t0 + 0.9:
            k = _period_now(t0)
            master.sendto(_forward(k, x=0.0), follower.address)
            intruder.sendto(_forward(k + 5, x=0.09), follower.address)
            foreign += 1
            time.sleep(0.005)
        answers = []
        while (got := _receive(intruder, 0.05)) is not None:
            answers.append(got[0].type)
        code, result, err = follower.finish()
    finally:
        master.close()
        intruder.close()
    assert code == 0, err
    assert answers == []  # nothing sent to the intruder once the session was bound
    assert result["peer"] == master_address
    assert result["packets"]["foreign"] == foreign
    names, rows = read_log(tmp_path / "follower.csv")
    # it tracked the master's x = 0 (x_e is 0.01: never in contact), never the intruder's 0.09
    assert np.nanmax(rows[:, names.index("r")]) < 0.005


def test_a_numeric_error_in_a_period_stops_the_follower_cleanly(tmp_path, monkeypatch, capsys):
    """A step that raises FloatingPointError ends the session: the JSON says which period, the
    log is finished, the command exits 1 (no traceback)."""
    from huntcrossley.teleop.follower import Follower as Component

    real_step = Component.step
    calls = {"n": 0}

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == 300:  # the warm-up steps once, period 0 is the second call
            raise FloatingPointError("the follower's step diverged (non-finite state)")
        return real_step(self, *args)

    monkeypatch.setattr(Component, "step", failing)
    listening = []

    def fake_master():
        deadline = time.monotonic() + 60
        while not listening and time.monotonic() < deadline:
            time.sleep(0.05)
        sock = _udp()
        try:
            session = _handshake(sock, listening[0], duration=1.0)
            if session is None:
                return
            t0, _ = session
            while time.monotonic() < t0 + 1.0:
                k = _period_now(t0)
                sock.sendto(_forward(k), listening[0])
                time.sleep(0.005)
        finally:
            sock.close()

    import huntcrossley.live.sides as sides

    real_run = sides.run_follower

    def run(*args, on_ready=None, **kwargs):
        def ready(address):
            on_ready(address)
            listening.append(tuple(address))
        return real_run(*args, on_ready=ready, **kwargs)

    monkeypatch.setattr("huntcrossley.live.run_follower", run)
    thread = threading.Thread(target=fake_master, daemon=True)
    thread.start()
    code = main(["follower", "--listen", "127.0.0.1:0", "--out", str(tmp_path), "--json",
                 "--duration", "5"])
    thread.join(10)
    out = capsys.readouterr().out
    result = json.loads(out)
    assert code == 1
    assert result["fault"].startswith("numeric error in period 298") and not result["completed"]
    assert result["periods"] == 298
    _, rows = read_log(tmp_path / "follower.csv")  # finished, not partial
    assert len(rows) == 298


def test_a_killed_master_gives_live_json_and_exit_1(tmp_path):
    from huntcrossley.cli.live import _live_exit
    from huntcrossley.live import run_live

    setup = TELEOP.with_(rtt=0.1, duration=4.0)
    result = run_live(setup, tmp_path, figures=False, fault=("kill", "master", 1.0))
    assert "master" in result["errors"] and "died" in result["errors"]["master"]
    assert not result["completed"]
    saved = json.loads((tmp_path / "live.json").read_text())
    assert saved["errors"] == result["errors"] and saved["completed"] is False
    assert _live_exit(result, "the live run") == 1
    # the survivor's log is finished, the dead master's partial one listed
    assert (tmp_path / "follower.csv").exists()
    assert str(tmp_path / "master.csv.partial") in result["files"]


def test_with_a_shared_key_only_its_holder_gets_a_session(tmp_path):
    """With --key-file, a packet without the key's MAC over the session's nonce is refused as
    malformed (``auth``), pings included; the holder of the key gets its session, and the
    follower's answers carry the MAC."""
    key = b"0123456789abcdef-shared"
    key_file = tmp_path / "key"
    key_file.write_bytes(key + b"\n")
    follower = Follower(tmp_path, "--key-file", str(key_file))
    master, stranger = _udp(), _udp()
    try:
        stranger.sendto(wire.encode(wire.PING, 0, time.monotonic()), follower.address)
        stranger.sendto(wire.encode(wire.PING, 1, time.monotonic(), key=b"not the key at all"),
                        follower.address)
        assert _receive(stranger, 1.0) is None  # nothing answers a stranger
        master.sendto(wire.encode(wire.PING, 0, time.monotonic(), key=key), follower.address)
        ready, _, _ = select.select([master], [], [], 2.0)
        assert ready
        data, _ = master.recvfrom(65536)
        pong, _ = wire.decode(data)
        assert pong.type == wire.PONG and wire.authentic(data, key, 0.0)
        nonce = float(pong.payload[1])
        assert not wire.authentic(data, b"another key, same length", 0.0)
        t0 = time.monotonic() + 0.3
        start = [t0, 0.5, DT, 2.0, nonce]
        # a start whose MAC is not over the session's nonce (here: over 0) is refused
        master.sendto(wire.encode(wire.START, 0, time.monotonic(), start, key=key), follower.address)
        assert _receive(master, 0.5) is None
        master.sendto(wire.encode(wire.START, 0, time.monotonic(), start, key=key, nonce=nonce),
                      follower.address)
        ready, _, _ = select.select([master], [], [], 2.0)
        assert ready
        data, _ = master.recvfrom(65536)
        assert wire.decode(data)[0].type == wire.START_ACK and wire.authentic(data, key, nonce)
        sent = 0
        while time.monotonic() < t0 + 0.45:
            k = _period_now(t0)
            master.sendto(wire.encode(wire.FORWARD, k, k * DT, [0.0, 0.0], key=key, nonce=nonce),
                          follower.address)
            master.sendto(_forward(k), follower.address)  # the same without the MAC: refused
            sent += 1
            time.sleep(0.005)
        code, result, err = follower.finish()
    finally:
        master.close()
        stranger.close()
    assert code == 0, err
    assert "open to any sender" not in err  # a key: no warning that it is open to anyone
    assert result["packets"]["received"] == sent > 20
    # two strangers' pings, the start over 0, one unkeyed copy of every command
    assert result["packets"]["malformed_by_reason"]["auth"] == 3 + sent
    assert result["packets"]["malformed"] == 3 + sent


def test_a_key_file_is_checked_and_never_echoed(tmp_path, capsys):
    short = tmp_path / "short"
    short.write_bytes(b"\x00secret\xff")
    for path, message in ((short, "a key is 16 to 4096 bytes, got 8"), (tmp_path, "not a regular file")):
        assert main(["follower", "--listen", "127.0.0.1:0", "--key-file", str(path)]) == 2
        err = capsys.readouterr().err
        assert message in err and "secret" not in err and err.count("\n") == 1
