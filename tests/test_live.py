"""The live teleoperator: the wire format's every refusal, the clock offset, the paced loop over
real processes and UDP on loopback, and its faults.

Timing metrics are checked loosely (CI machines are small and shared); correctness strictly: every
packet accounted for, the logs readable by ``fit``'s reader, and the live run's rendered force the
offline testbed's on the channel the live run realised.
"""

import gc
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.experiments.scenarios import TELEOP
from huntcrossley.io import read_csv
from huntcrossley.live import run_live, wire
from huntcrossley.live.log import read_log, read_run
from huntcrossley.live.realtime import estimate_offset, timing_metrics
from huntcrossley.live.run import echoed_held, held_schedule
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.channel import delivery

# --- the wire format -------------------------------------------------------------------------


def test_round_trip_of_every_type():
    values = np.linspace(-1.0, 1.0, wire.PAYLOAD)
    for kind in wire.TYPES:
        for n in (0, 2, wire.PAYLOAD):
            data = wire.encode(kind, 2**63 + 5, 12.345, values[:n])
            assert len(data) == wire.SIZE == 268
            packet, reason = wire.decode(data)
            assert reason is None
            assert (packet.type, packet.seq, packet.send_time) == (kind, 2**63 + 5, 12.345)
            assert packet.payload.tolist() == values[:n].tolist()
    vec = wire.decode(wire.encode(wire.FORWARD, 3, 0.003, [0.02, -0.1]))[0].vector()
    assert vec.tolist() == [3.0, 0.003, 0.02, -0.1]  # the testbed's forward packet


def test_every_rejection_is_counted_by_its_reason():
    good = wire.encode(wire.BACKWARD, 1, 0.001, [1.0, 2.0])
    wrong_version = bytearray(good)
    wrong_version[4] = 2
    flipped = bytearray(good)
    flipped[40] ^= 0x01
    unknown_type = bytearray(good)
    unknown_type[5] = 99
    import zlib

    unknown_type[-4:] = zlib.crc32(bytes(unknown_type[:-4])).to_bytes(4, "little")
    cases = {"size": [good[:-1], good + b"\0", b""], "magic": [b"XXXX" + good[4:]],
             "version": [bytes(wrong_version)], "crc": [bytes(flipped)], "type": [bytes(unknown_type)]}
    counts = wire.Counts()
    for reason, datagrams in cases.items():
        for data in datagrams:
            packet, why = wire.decode(data)
            assert packet is None and why == reason
            counts.refuse(why)
    assert counts.malformed == 7
    assert counts.reasons == {"size": 3, "magic": 1, "version": 1, "crc": 1, "type": 1}
    with pytest.raises(InputError):
        wire.encode(wire.FORWARD, 0, 0.0, np.zeros(wire.PAYLOAD + 1))


def test_a_data_packet_from_ahead_of_the_receivers_clock_is_refused():
    # period 500's packet (send time 0.5 s) arriving when the receiver's run time is t
    packet = wire.decode(wire.encode(wire.FORWARD, 500, 0.5, [0.01, 0.0]))[0]
    assert wire.forward_problem(packet, 1000, 0.001) is None  # no clock given: not checked
    assert wire.forward_problem(packet, 1000, 0.001, now=0.5 - wire.AHEAD_MAX) is None
    problem = wire.forward_problem(packet, 1000, 0.001, now=0.5 - wire.AHEAD_MAX - 0.001)
    assert problem.startswith("send time 0.5 s is more than 0.25 s ahead of this side's run time")
    model = [1.0, 20.0, 3.0, 2.0, 2.5, 0.7, 0.8, 1.0, 0.3]  # GuAPE's: 3 Chebyshev terms, N_d 20
    back = wire.decode(wire.encode(wire.BACKWARD, 500, 0.5, [np.nan, 1.0, 1.0, 0.03, 0.0, *model]))[0]
    assert wire.backward_problem(back, 1000, 0.001, 14, now=0.6) is None
    assert wire.backward_problem(back, 1000, 0.001, 14, now=0.1)[0] == "bounds"


def test_a_side_whose_parent_died_does_not_block_sending_its_result():
    """A side's process closes the parent's end of its pipe: with its parent gone (the end
    closed, nothing reading), sending a result larger than the pipe holds ends at once instead
    of blocking forever on a reader that is itself."""
    import multiprocessing

    from huntcrossley.live.run import _entry

    ctx = multiprocessing.get_context("fork")
    mine, theirs = ctx.Pipe()
    big = {"_delays": np.zeros((30_000, 2))}  # 480 kB, beyond a pipe's buffer

    def side(conn):
        time.sleep(0.3)  # the parent's end is closed by then
        return big

    process = ctx.Process(target=_entry, args=(side, theirs, {}, [mine]))
    process.start()
    theirs.close()
    mine.close()
    process.join(20)
    alive = process.is_alive()
    if alive:
        process.kill()
        process.join()
    assert not alive and process.exitcode == 0


@pytest.mark.parametrize(("result", "status"), [
    # the follower died: the master was stopped for it (its stop reason "interrupted")
    ({"completed": False, "stop_reason": "interrupted", "interrupted": False,
      "errors": {"follower": "the follower process died (exit code -9)"}}, 1),
    ({"completed": False, "stop_reason": "interrupted", "interrupted": True,
      "errors": {"master": "interrupted", "follower": "interrupted"}}, 130),
    ({"completed": True, "stop_reason": "duration reached", "interrupted": False, "errors": {}}, 0),
])
def test_a_live_run_whose_side_died_exits_1_not_as_interrupted(result, status, capsys):
    from huntcrossley.cli.live import _live_exit

    assert _live_exit(result, "the live run") == status
    err = capsys.readouterr().err
    assert ("follower process died" in err) == (status == 1)
    assert ("interrupted" in err) == (status == 130)


def test_refused_packets_are_warned_of_on_a_completed_run(capsys):
    from huntcrossley.cli.live import _live_exit

    packets = {"malformed": 3, "malformed_by_reason": {"crc": 1, "model": 2},
               "last_refused": "terms 1e+09 beyond 499"}
    result = {"completed": True, "stop_reason": "duration reached", "packets": packets,
              "follower": {"packets": {"malformed": 0, "malformed_by_reason": {}}}}
    assert _live_exit(result, "the live run") == 0
    err = capsys.readouterr().err.splitlines()
    assert err == ["huntcrossley: warning: the master refused 3 packets (1 crc, 2 model); the last: "
                   "terms 1e+09 beyond 499"]


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=0, max_size=600))
def test_fuzz_garbage_is_refused(data):
    packet, reason = wire.decode(data)
    assert packet is None and reason in wire.REASONS


@settings(max_examples=200, deadline=None)
@given(st.integers(0, wire.SIZE - 1), st.integers(1, 255))
def test_fuzz_any_corrupted_byte_is_refused(position, flip):
    data = bytearray(wire.encode(wire.BACKWARD, 9, 0.5, np.arange(16.0)))
    data[position] ^= flip
    packet, reason = wire.decode(bytes(data))
    assert packet is None and reason in ("magic", "version", "crc")


def test_foreign_address_is_counted_at_the_socket():
    from huntcrossley.live.realtime import Clock
    from huntcrossley.live.sides import _Socket

    me = wire.bind(("127.0.0.1", 0))
    friend = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    friend.bind(("127.0.0.1", 0))
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    side = _Socket(me, Clock(), peer=friend.getsockname())
    target = me.getsockname()
    friend.sendto(wire.encode(wire.FORWARD, 0, 0.0, [1.0, 0.0]), target)
    stranger.sendto(wire.encode(wire.FORWARD, 1, 0.0, [1.0, 0.0]), target)
    stranger.sendto(b"garbage", target)
    time.sleep(0.05)
    got = side.packets()
    assert [p.seq for p, _ in got] == [0]
    assert side.counts.foreign == 1 and side.counts.malformed == 1
    for s in (me, friend, stranger):
        s.close()


@pytest.mark.parametrize("text,message", [
    ("127.0.0.1:70000", "port must be in"), ("127.0.0.1", "HOST:PORT"),
    ("no-such-host.invalid:9000", "cannot resolve"), ("127.0.0.1:http", "not a whole number")])
def test_bad_addresses_are_refused(text, message):
    with pytest.raises(InputError, match=message):
        wire.parse_address(text)


def test_bad_command_lines_exit_2_at_once(capsys):
    held = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    held.bind(("127.0.0.1", 0))
    busy = f"127.0.0.1:{held.getsockname()[1]}"
    for argv, message in ((["follower", "--listen", "127.0.0.1:65536"], "port must be in"),
                          (["follower", "--listen", busy], "in use"),
                          (["master", "--follower", "nohost.invalid:1"], "cannot resolve"),
                          (["master", "--follower", "127.0.0.1:9", "--jitter", "-0.01"], "non-negative"),
                          (["live", "--loss", "1"], "loss must be in [0, 1)"),
                          (["live", "--loss", "-0.5"], "loss must be in [0, 1)")):
        began = time.monotonic()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("huntcrossley: error: ") and err.count("\n") == 1 and message in err
        assert time.monotonic() - began < 5
    held.close()


# --- clocks, schedules ------------------------------------------------------------------------


def test_offset_estimate_takes_the_shortest_round_trip():
    rng = np.random.default_rng(1)
    true = 123.456
    samples = []
    for i in range(20):
        up, down = rng.uniform(1e-4, 5e-3, 2)
        t0 = float(i)
        samples.append((t0, t0 + up + true, t0 + up + down))
    offset, rtt = estimate_offset(samples)
    best = min(samples, key=lambda s: s[2] - s[0])
    assert rtt == pytest.approx(best[2] - best[0])
    assert abs(offset - true) <= rtt / 2


def test_timing_metrics_count_misses_and_jitter():
    dt = 1e-3
    starts = np.arange(10) * dt
    ends = starts + 2e-4
    starts[5] += 3e-4
    ends[7] = 8 * dt + 1e-4  # work ran past the next period's start
    m = timing_metrics(starts, ends, 0.0, dt)
    assert m["deadline_misses"] == 1 and m["deadline_miss_fraction"] == 0.1
    assert m["period_jitter_p99_ms"] == pytest.approx(0.3, abs=0.01)


def test_a_held_schedule_replays_what_the_receiver_held():
    held = [-1, -1, 0, 0, 2, 3, 3, 5]
    s = held_schedule(held, 8, 1e-3)
    _, arrival, status = delivery(s, 1e-3, 8)
    assert np.isinf(s.arrival_time[[1, 4, 6, 7]]).all()
    assert (arrival[[0, 2, 3, 5]] == [2, 4, 5, 7]).all()
    echoes = np.array([[2, 0.0], [3, 0.0], [5, 0.003], [7, 0.005]])
    assert echoed_held(echoes, 8, 1e-3).tolist() == [-1, -1, 0, 0, 1, 3, 4, 5]


# --- live runs over loopback ------------------------------------------------------------------


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("live")
    setup = TELEOP.with_(rtt=0.2, duration=2.5, loss=0.05, jitter=0.002, seed=4)
    return setup, out, run_live(setup, out, figures=False, follower_clock_offset=1000.0)


def test_live_run_accounts_for_every_packet(live_run):
    setup, out, result = live_run
    assert result["completed"] and not result["errors"]
    steps = int(round(setup.duration / setup.dt))
    master, follower = result["master"], result["follower"]
    link = master["link"]["counts"]
    assert master["packets"]["sent"] == follower["packets"]["sent"] == steps
    for name, sender, receiver in (("forward", master, follower), ("backward", follower, master)):
        c = link[name]
        assert c["in"] == sender["packets"]["sent"]
        assert c["in"] == c["forwarded"] + c["dropped"] + c["pending"] + c["beyond_schedule"]
        # the link drops exactly what the seeded schedule says
        from huntcrossley.teleop.loop import channels_for

        schedule = channels_for(setup, steps + 1)[0 if name == "forward" else 1]
        assert c["dropped"] == int(np.count_nonzero(schedule.lost[:steps]))
        # what was forwarded arrived, but for the last few still in flight when the run ended
        assert 0 <= c["forwarded"] - receiver["packets"]["received"] <= 20
        assert receiver["packets"]["malformed"] == receiver["packets"]["foreign"] == 0
    assert result["packets"]["lost"] == link["backward"]["dropped"]


def test_live_run_is_the_offline_testbed_on_its_realised_channel(live_run):
    setup, out, result = live_run
    assert result["force_mse"] is not None
    assert result["force_mse"] == pytest.approx(result["offline_force_mse"], rel=1e-6)
    assert result["render_max_difference_N"] < 1e-9
    # the master measured the follower's clock 1000 s ahead (ping-pong), within a millisecond
    assert abs(result["master"]["clock_offset_s"] - 1000.0) < 1e-3
    # measured one-way delays: the emulated 0.1 s plus a little
    assert 0 <= result["one_way_overhead_ms_p50"] < 5
    assert result["deadline_miss_fraction"] < 0.2  # loose: shared CI machines


def test_live_logs_are_readable_by_fit_and_the_figures(live_run):
    setup, out, _ = live_run
    record = read_csv(out / "follower.csv", position_col="x_f", force_col="F_e", rate_col="v_f",
                      contact_offset=setup.x_e)
    assert len(record.t) == int(round(setup.duration / setup.dt))
    assert np.any(record.d > 0)
    from huntcrossley.fit import fit_record

    fit = fit_record(record)
    assert fit.as_dict()["K"] == pytest.approx(setup.K, rel=1e-3)
    run = read_run(out / "master.csv", out / "follower.csv", setup)
    assert run.summary()["force_mse"] == pytest.approx(live_run[2]["force_mse"], rel=1e-9)
    assert not list(out.glob("*.partial"))


def test_a_killed_follower_stops_the_master_and_the_logs_are_written(tmp_path):
    setup = TELEOP.with_(rtt=0.1, duration=4.0)
    began = time.monotonic()
    result = run_live(setup, tmp_path, figures=False, fault=("kill", "follower", 1.2))
    assert time.monotonic() - began < 30
    assert "follower" in result["errors"] and "died" in result["errors"]["follower"]
    assert not result["completed"]
    names, rows = read_log(tmp_path / "master.csv")  # finished, not partial
    assert 1000 < len(rows) < 4000
    # the follower's partial log holds all but at most its last second
    _, f_rows = read_log(tmp_path / "follower.csv.partial")
    assert len(f_rows) >= 1200 - 1000 - 100


def test_a_silent_follower_fades_the_force_to_zero(tmp_path):
    from huntcrossley.live.sides import FADE, HOLD

    setup = TELEOP.with_(rtt=0.1, duration=2.6)
    result = run_live(setup, tmp_path, figures=False, fault=("freeze", "follower", 1.0))
    names, rows = read_log(tmp_path / "master.csv")
    col = {n: i for i, n in enumerate(names)}
    t, render, fade, held = (rows[:, col[n]] for n in ("t", "F_render", "fade", "held_seq"))
    last = np.flatnonzero(np.diff(held) > 0)[-1] + 1  # the last new packet
    silent_from = t[last]
    assert 0.6 < silent_from < 1.4
    before = t < silent_from + HOLD - 0.01
    assert np.all(fade[before] == 0) and np.all(render[before & (t > 0.5)] > 0.5)
    gone = t > silent_from + HOLD + FADE + 0.01
    assert gone.any() and np.all(fade[gone] == 1) and np.all(render[gone] == 0)
    assert np.max(np.abs(np.diff(render))) < 0.05  # faded, not stepped
    assert result["master"]["periods"] == 2600  # its silence timeout (2.1 s) not reached


def test_garbage_is_counted_and_the_follower_serves_a_master_afterwards(tmp_path, monkeypatch):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    follower = subprocess.Popen([sys.executable, "-m", "huntcrossley.cli", "follower", "--listen",
                                 "127.0.0.1:0", "--out", str(tmp_path), "--json"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = follower.stderr.readline()  # "huntcrossley: follower listening on HOST:PORT"
        assert "listening on 127.0.0.1:" in line, line
        port = int(line.rsplit(":", 1)[1])
        rng = np.random.default_rng(0)
        bomber = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        bomber.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        for i in range(2000):
            bomber.sendto(rng.bytes(int(rng.integers(1, 60_000))), ("127.0.0.1", port))
            if i % 50 == 0:
                time.sleep(0.002)  # let the follower drain its socket
        bomber.close()
        before = (os.sched_getscheduler(0), os.sched_getparam(0),
                  signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
        # a full collection over a large heap (this test session's) takes up to seconds: it must
        # happen before the start is agreed, not between the agreed start and period 0
        real_collect = gc.collect
        monkeypatch.setattr(gc, "collect", lambda *a: (time.sleep(1.5), real_collect(*a))[1])
        code = main(["master", "--follower", f"127.0.0.1:{port}", "--rtt", "0", "--duration", "1",
                     "--out", str(tmp_path), "--json"])
        assert code == 0
        monkeypatch.undo()
        # run in this process, the master leaves its scheduling and its signal handling as it
        # found them (a real-time class left behind would starve whatever this process runs
        # next, an ignored Ctrl-C would be inherited by every program it starts)
        assert (os.sched_getscheduler(0), os.sched_getparam(0), signal.getsignal(signal.SIGINT),
                signal.getsignal(signal.SIGTERM)) == before
        out, _ = follower.communicate(timeout=30)
    finally:
        if follower.poll() is None:
            follower.kill()
    import json

    got = json.loads(out)
    assert got["packets"]["malformed"] == 2000 and got["packets"]["foreign"] == 0
    assert got["packets"]["received"] > 900 and got["stop_reason"] in ("master stopped",
                                                                        "duration reached")
    master = json.loads((tmp_path / "master.json").read_text())
    assert master["completed"] and master["periods"] == 1000
    # no link: the forward channel comes from the echoes, exact when no backward packet is lost
    assert master["render_max_difference_N"] < 1e-9


def test_a_follower_failing_before_it_is_ready_leaves_the_process_as_it_found_it():
    """Run in-process, a follower whose announcement raises leaves no frozen heap (the garbage
    collector would never again reclaim what this process allocated before) and no open socket."""
    from huntcrossley.live.sides import run_follower

    bound = []

    def announce(address):
        bound.append(address)
        raise RuntimeError("the caller's callback failed")

    frozen = gc.get_freeze_count()
    with pytest.raises(RuntimeError, match="callback failed"):
        run_follower(("127.0.0.1", 0), on_ready=announce, duration=0.1)
    assert gc.get_freeze_count() == frozen == 0
    again = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the follower's port is free again
    again.bind(bound[0])
    again.close()


def test_ctrl_c_stops_the_live_run_and_writes_the_logs(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    live = subprocess.Popen([sys.executable, "-m", "huntcrossley.cli", "live", "--rtt", "0.1",
                             "--duration", "30", "--out", str(tmp_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "master.csv.partial").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.5)
        os.killpg(live.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group
        _, err = live.communicate(timeout=60)
    finally:
        if live.poll() is None:
            os.killpg(live.pid, signal.SIGKILL)
    assert live.returncode == 130, err
    for name in ("master.csv", "follower.csv", "live.json"):
        assert (tmp_path / name).exists(), err
    _, rows = read_log(tmp_path / "master.csv")
    assert 1000 <= len(rows) < 30000
    simulate_teleop  # noqa: B018  (the offline replay ran: live.json holds it)
    assert '"offline_force_mse"' in (tmp_path / "live.json").read_text()


def test_a_master_that_clamped_its_force_says_so_on_a_completed_run(capsys):
    from huntcrossley.cli.live import _live_exit

    limit = {"force_limit": 8.0, "force_rate_limit": 2000.0, "max_abs_rendered_force": 8.0,
             "force_limited": 980, "rate_limited": 0, "not_a_number": 2}
    result = {"completed": True, "stop_reason": "duration reached", "render_limit": limit}
    assert _live_exit(result, "the master") == 0
    assert capsys.readouterr().err.splitlines() == [
        "huntcrossley: warning: the master clamped its rendered force in 980 periods at the force "
        "limit, 2 periods holding the last force for a NaN demand (8 N, 2000 N/s): the model it held "
        "asked for more than the device renders"]
    limit.update(force_limited=0, not_a_number=0)
    assert _live_exit(result, "the master") == 0 and capsys.readouterr().err == ""
