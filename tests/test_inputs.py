"""Every number in a spec or a config range-checked before use, the scheduler's scheme checked, and
input files read with a size cap, streamed where they can be large, and refused in one line
without echoing their content: as InputError from Python, one line and exit 2 from the CLI."""

import math
import re

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.experiments.battery import BatteryPoint
from huntcrossley.experiments.scenarios import COMPARISON, GUAPE, TELEOP
from huntcrossley.guape import GuapeGains
from huntcrossley.sweep import parse_spec, run_sweep
from huntcrossley.sweep.run import check_scheduler


def one_line(capsys, needle):
    err = capsys.readouterr().err
    assert err.startswith("huntcrossley: error: ") and err.count("\n") == 1, err
    assert needle in err, err
    return err


@pytest.mark.parametrize("make,needle", [
    (lambda: TELEOP.with_(seed=10**26), "seed must be at most 2^63 - 1"),
    (lambda: TELEOP.with_(seed=2**63), "seed must be at most 2^63 - 1"),
    (lambda: COMPARISON.with_(seed=2**63), "seed must be at most 2^63 - 1"),
    (lambda: BatteryPoint(seed=2**63), "below 2^63"),
    (lambda: TELEOP.with_(packet_rate=1e-300), "packet_rate must be at least one packet per"),
    (lambda: TELEOP.with_(packet_rate=5e-324), "packet_rate must be at least one packet per"),
    (lambda: TELEOP.with_(reference_omega=1e300), "reference_omega must be below 2 / dt = 2000"),
    (lambda: TELEOP.with_(n_delta=1e-300), "gives inf N"),
    (lambda: TELEOP.with_(handover_window=1e300), "handover_window must be at most 1,000,000 samples"),
    (lambda: TELEOP.with_(terms=10**9), "terms must be a whole number from 1 to 499"),
    (lambda: COMPARISON.with_(terms=0), "terms must be a whole number from 1 to 499"),
    (lambda: parse_spec({"experiment": "teleop", "grid": {"seed": [10**26]}}), "at most 2^63 - 1"),
    (lambda: parse_spec({"experiment": "teleop", "grid": {"seed": {"stop": 10**26}}}), "at most 2^63 - 1"),
    (lambda: parse_spec({"experiment": "teleop", "fixed": {"packet_rate": 1e-300}}), "packet_rate"),
    # the section III loop: e'' + kv e' + kp e = 0 by semi-implicit Euler, stable only while
    # kv dt < 2 and kp dt^2 + 2 kv dt < 4: at 20 Hz, 40 * 0.05 = 2 and 400 * 0.0025 + 4 = 5
    (lambda: COMPARISON.with_(dt=0.05, duration=5.0), "kv dt < 2 and kp dt^2 + 2 kv dt < 4, got 2 and 5"),
    (lambda: COMPARISON.with_(kp=-400.0), "kp must be positive, got -400"),
    (lambda: COMPARISON.with_(kv=0.0), "kv must be positive, got 0"),
    (lambda: COMPARISON.with_(omega=1e6), "omega must be below pi / dt = 3141.59 rad/s"),
    (lambda: COMPARISON.with_(stiffness=1e300), "stiffness must be at most 1e+09 N/m"),
    (lambda: parse_spec({"experiment": "compare", "grid": {"dt": [0.001, 0.05]}}), "kv dt < 2"),
    (lambda: GUAPE.with_(x_e=-1.0), "x_e (the surface) must be from 0 to 1 m"),
    (lambda: GUAPE.with_(mass=1e300), "mass must be at most 1e+09 kg"),
    # GuAPE's period factors p x p matrices: 499 terms would run for hours
    (lambda: GUAPE.with_(terms=101), "GuAPE takes at most 100 Chebyshev terms"),
    (lambda: TELEOP.with_(terms=101), "GuAPE takes at most 100 Chebyshev terms"),
    (lambda: parse_spec({"experiment": "teleop", "grid": {"terms": [3, 200]}}), "GuAPE takes at most 100"),
])
def test_numbers_beyond_range_are_refused_by_the_api(make, needle):
    with pytest.raises(InputError) as info:
        make()
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_the_stability_rule_admits_the_stable_loop_just_inside_it():
    """At 25 Hz the rule's sums are 1.6 and 3.84: allowed, and the record stays bounded (the
    trajectory's deepest point is 0.15 m)."""
    from huntcrossley.experiments.scenarios import comparison_trajectory

    record = comparison_trajectory(COMPARISON.with_(dt=0.04, duration=5.0))
    assert np.max(np.abs(record.d)) < 0.16


@pytest.mark.parametrize("settings,needle", [
    ({"mass": 1e-300, "duration": 2.0}, "the section III record runs beyond the float range at t = 0.001 s"),
])
def test_a_record_that_runs_beyond_the_float_range_is_refused(settings, needle):
    from huntcrossley.experiments.scenarios import comparison_trajectory

    with pytest.raises(InputError, match=re.escape(needle)):
        comparison_trajectory(COMPARISON.with_(**settings))


@pytest.mark.parametrize("settings,kwargs,needle", [
    ({"dt": 0.1, "duration": 20.0}, {}, "dt = 0.1 s steps the reference model (omega 20 rad/s, zeta 1) "
                                        "unstably by explicit Euler"),
    # zeta 0.5: eigenvalues -10 +- 17.3j, |1 + dt lambda| = 1.32 at dt = 0.075 although omega dt < 2
    ({"dt": 0.075, "duration": 2.0}, {"gains": GuapeGains(zeta=0.5)}, "zeta 0.5) unstably"),
    ({"prior_scale": 1e300}, {}, "theta0 has a coefficient of 4.83e+300, beyond 1e+15"),
    ({}, {"theta0": "abc"}, "theta0 must be numbers, got 'abc'"),
    ({}, {"theta0": [math.nan] * 6}, "theta0 has 6 non-finite value(s)"),
    ({}, {"gains": "x"}, "gains must be a GuapeGains, got str"),
    ({}, {"environment": "x"}, "environment must have a force(d, dd) method, got str"),
    ({}, {"implicit": "no"}, "implicit must be true or false, got 'no'"),
])
def test_the_follower_alone_refuses_what_it_cannot_run(settings, kwargs, needle):
    from huntcrossley.experiments.simulate import simulate_guape

    with pytest.raises(InputError, match=re.escape(needle)):
        simulate_guape(GUAPE.with_(**{"duration": 0.5, **settings}), monitor=False, **kwargs)


def test_the_limits_hold_at_their_edges():
    # one packet per 10^6 periods is the slowest rate; 2 / dt the fastest reference model
    assert TELEOP.with_(packet_rate=1e-3, duration=1000.0).packet_every == 1_000_000
    assert TELEOP.with_(reference_omega=1999.0).reference_omega == 1999.0
    assert TELEOP.with_(seed=2**63 - 1).seed == 2**63 - 1
    with pytest.raises(InputError, match="reference_omega must be below"):
        TELEOP.with_(reference_omega=2000.0)


@pytest.mark.parametrize("text,needle", [
    ("packet_rate = 1e-300\n", "packet_rate must be at least one packet per"),
    ("seed = 100000000000000000000000000\n", "seed must be at most 2^63 - 1"),
    ("seed = 1e26\n", "seed must be a whole number"),
    ("reference_omega = 1e300\n", "reference_omega must be below"),
    ("handover_window = 1e300\n", "handover_window must be at most"),
    ("n_delta = 1e-300\n", "gives inf N"),
    ("terms = 1000000000\n", "terms must be a whole number from 1 to 499"),
])
def test_a_config_number_beyond_range_is_one_line_and_exit_2(tmp_path, capsys, text, needle):
    config = tmp_path / "setup.toml"
    config.write_text(text)
    assert main(["teleop", "--config", str(config)]) == 2
    one_line(capsys, needle)


@pytest.mark.parametrize("address", ["ucx://127.0.0.1:8786", "tls://127.0.0.1:8786", "ws://host:1",
                                     "inproc://x", "", "tcp://", "tcp://host:0", "tcp://host:99999",
                                     "tcp://host:port", "tcp://a b:1"])
def test_unsupported_scheduler_addresses_are_refused_in_one_line(tmp_path, capsys, address):
    spec = tmp_path / "spec.toml"
    spec.write_text('experiment = "teleop"\n[grid]\nseed = [0]\n')
    with pytest.raises(InputError) as info:
        run_sweep(spec, tmp_path / "store", scheduler=address)
    assert "\n" not in str(info.value) and "scheduler address" in str(info.value)
    assert main(["sweep", str(spec), "--store", str(tmp_path / "store"), "--scheduler", address]) == 2
    one_line(capsys, "scheduler address")
    assert not (tmp_path / "store").exists()


def test_supported_scheduler_addresses_are_tcp():
    assert check_scheduler("tcp://10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    assert check_scheduler("TCP://host:1") == "tcp://host:1"
    assert check_scheduler("10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    assert check_scheduler("tcp://[::1]:8786") == "tcp://[::1]:8786"


# --- input files: size caps, streaming, encodings, rows --------------------------------------

import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402

from huntcrossley.sweep.spec import read_spec  # noqa: E402
from huntcrossley.teleop.channel import read_delay_trace  # noqa: E402


def refused(call, needle):
    with pytest.raises(InputError) as info:
        call()
    message = str(info.value)
    assert "\n" not in message and needle in message, message
    return message


def test_a_delay_trace_with_a_byte_order_mark_is_read(tmp_path):
    trace = tmp_path / "trace.csv"
    trace.write_bytes(b"\xef\xbb\xbfforward_ms,backward_ms\r\n100,150\r\n# a comment\r\n120,lost\r\n")
    fwd, bwd = read_delay_trace(trace)
    np.testing.assert_allclose(fwd, [0.1, 0.12])
    np.testing.assert_allclose(bwd, [0.15, np.nan])


def test_a_blank_line_in_a_one_column_trace_is_a_lost_packet_not_a_shift(tmp_path):
    """The docs: an empty cell marks a lost packet; in a one-column trace that cell is a blank
    line (skipped, it shifted every later delay by a packet); blank lines at the end are none."""
    trace = tmp_path / "trace.csv"
    trace.write_text("delay\n\n0.1\n\n0.3\n  \n0.5\n\n\n")  # none before the first row either
    fwd, bwd = read_delay_trace(trace)
    np.testing.assert_array_equal(fwd, [0.1, np.nan, 0.3, np.nan, 0.5])
    np.testing.assert_array_equal(bwd, fwd)
    two = tmp_path / "two.csv"
    two.write_text("time,delay\n0,0.1\n\n1,0.2\n")  # with two columns a blank line is no row
    np.testing.assert_array_equal(read_delay_trace(two)[0], [0.1, 0.2])


@pytest.mark.parametrize("header,needle", [
    ("forward,backward,delay", "has a 'delay' column for both directions and 'forward' too"),
    ("delay,backward", "has a 'delay' column for both directions and 'backward' too"),
    ("delay,delay", "names its delay column 2 times"),
    ("delay_ms,delay", "names its delay column 2 times (or in two units)"),
    ("forward,forward_s,backward", "names its forward column 2 times"),
])
def test_a_trace_whose_columns_contradict_is_refused(tmp_path, header, needle):
    trace = tmp_path / "trace.csv"
    trace.write_text(header + "\n" + ",".join(["0.1"] * len(header.split(","))) + "\n")
    refused(lambda: read_delay_trace(trace), needle)


@pytest.mark.parametrize("text,needle", [
    ("time,delay\n0,0.1\n0.1\n", "line 3 has 1 field, the header 2"),
    ("time,delay\n0,0.1\n\n# gap\n1,0.2,9\n", "line 5 has 3 fields, the header 2"),
    ("delay\n0.1\n0.2,0.3\n", "line 3 has 2 fields, the header 1"),
])
def test_a_trace_row_with_the_wrong_number_of_fields_is_refused_naming_its_line(tmp_path, text, needle):
    trace = tmp_path / "trace.csv"
    trace.write_text(text)
    refused(lambda: read_delay_trace(trace), needle)


@pytest.mark.parametrize("content,needle", [
    (b"alice:x:1000:1000:alice:/home/alice:/bin/bash\nsecret-token-1234567890abcdef:x\n",
     "names no such columns"),
    (b"delay\n\x89PNG\x1a\n", "is not UTF-8 text"),
    (b"\x7fELF\x02\x01\x01\x00\x00\x00", "holds NUL bytes"),
    (b"delay\n<script>alert('x')</script>\n", "(a value not shown) is not a number"),
])
def test_a_file_that_is_not_a_trace_is_refused_without_echoing_it(tmp_path, capsys, content, needle):
    trace = tmp_path / "trace.csv"
    trace.write_bytes(content)
    message = refused(lambda: read_delay_trace(trace), needle)
    for secret in (b"alice", b"secret", b"PNG", b"ELF", b"script"):
        if secret in content:
            assert secret.decode() not in message
    assert main(["teleop", "--duration", "1", "--delay-trace", str(trace)]) == 2
    err = one_line(capsys, needle)
    assert "secret" not in err and "script" not in err and "\x89" not in err


def test_trace_caps_on_bytes_and_rows(tmp_path, monkeypatch):
    from huntcrossley.teleop import tables as _tables

    trace = tmp_path / "trace.csv"
    trace.write_text("delay\n" + "0.1\n" * 20)
    refused(lambda: read_delay_trace(trace, max_bytes=50), "is larger than 50 bytes")
    assert read_delay_trace(trace, max_bytes=86)[0].size == 20  # 6 + 20 * 4 bytes
    monkeypatch.setattr(_tables, "MAX_ROWS", 19)
    refused(lambda: read_delay_trace(trace), "has more than 19 rows")
    long = tmp_path / "long.csv"
    long.write_text("delay\n" + "1" * 70_000 + "\n")
    refused(lambda: read_delay_trace(long), "line 2 is longer than 65,536 characters")


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="measures VmHWM (Linux)")
def test_a_trace_is_streamed_in_memory_that_follows_its_rows_not_its_text(tmp_path):
    # 200,000 rows of two delays and a time stamp, 4.6 MB of text; what is kept is two arrays of
    # 200,000 floats (3.2 MB). Reading all rows as lists of strings first took about 60 MB.
    trace = tmp_path / "trace.csv"
    with trace.open("w") as fh:
        fh.write("time,forward,backward\n")
        fh.writelines(f"{i * 1e-3:.3f},0.0{i % 90 + 10},0.0{i % 70 + 20}\n" for i in range(200_000))
    code = textwrap.dedent(f"""
        import re
        from huntcrossley.teleop.channel import read_delay_trace
        import numpy as np
        np.zeros(10)
        def peak():  # this process's own peak (ru_maxrss would include the parent's, at fork)
            with open("/proc/self/status") as fh:
                return int(re.search(r"VmHWM:\\s+(\\d+)", fh.read()).group(1))
        before = peak()
        fwd, bwd = read_delay_trace({str(trace)!r})
        after = peak()
        print(fwd.size, bwd.size, fwd[1], bwd[1], (after - before) / 1024)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ}).stdout.split()
    assert out[:4] == ["200000", "200000", "0.011", "0.021"]
    assert float(out[4]) < 20  # MB above what the interpreter held before


def test_a_spec_or_config_larger_than_its_cap_is_refused_unread(tmp_path, capsys):
    from huntcrossley.cli.teleop import _read_config

    spec = tmp_path / "spec.toml"
    spec.write_text('experiment = "teleop"\n[grid]\nseed = [0, 1]\n# padding' + "x" * 200 + "\n")
    refused(lambda: read_spec(spec, max_bytes=100), "is larger than 100 bytes")
    assert read_spec(spec, max_bytes=1000).points == 2
    config = tmp_path / "setup.toml"
    config.write_text("rtt = 0.5\n# " + "x" * 200 + "\n")
    refused(lambda: _read_config(config, max_bytes=100), "is larger than 100 bytes")
    assert _read_config(config, max_bytes=1000) == {"rtt": 0.5}
    big = tmp_path / "big.toml"
    with big.open("wb") as fh:  # sparse: no disk used, and never read
        fh.truncate(17 * 2**20)
    assert main(["sweep", str(big), "--store", str(tmp_path / "store")]) == 2
    one_line(capsys, "is larger than 16 MB")
    assert main(["teleop", "--config", str(big)]) == 2
    one_line(capsys, "is larger than 1 MB")
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b'\xef\xbb\xbfexperiment = "teleop"\n[grid]\nseed = [0]\n')
    assert read_spec(bom).points == 1


@pytest.mark.parametrize("name,needle", [("zeros.bag", "not a ROS 1 bag"),
                                         ("zeros.mcap", "not a MCAP bag")])
def test_a_bag_that_does_not_begin_as_one_is_refused_before_it_is_read(tmp_path, name, needle):
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    from huntcrossley.io import read_bag

    if name.endswith(".mcap"):
        (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    bag = tmp_path / name
    with bag.open("wb") as fh:  # sparse zeros: the bag reader read such a file whole
        fh.truncate(64 * 2**20)
    refused(lambda: read_bag(bag, force_topic="/f", position_topic="/p"), needle)


# --- file names in specs and configs ---------------------------------------------------------

TRACE = "delay\n0.05\n0.06\nlost\n"


def test_a_specs_trace_is_taken_relative_to_the_spec_and_read_on_the_client(tmp_path, monkeypatch):
    here, elsewhere = tmp_path / "study", tmp_path / "elsewhere"
    (here / "traces").mkdir(parents=True)
    elsewhere.mkdir()
    (here / "traces" / "a.csv").write_text(TRACE)
    (here / "traces" / "b.csv").write_text("delay_ms\n70\n")
    spec = here / "spec.toml"
    spec.write_text('experiment = "teleop"\n[grid]\ndelay_trace = ["traces/a.csv", "./traces/b.csv"]\n'
                    "[fixed]\nduration = 0.05\n")  # (the trace replaces the round trip)
    monkeypatch.chdir(elsewhere)
    s = read_spec(spec)
    assert dict(s.grid)["delay_trace"] == (str(here / "traces" / "a.csv"), str(here / "traces" / "b.csv"))
    # the same spec read from another directory is the same spec (its hash names absolute files)
    monkeypatch.chdir(here)
    assert read_spec("spec.toml").hash == s.hash
    monkeypatch.chdir(elsewhere)
    # a point's run reads the file the spec names, wherever the worker's directory is
    summary = run_sweep(spec, tmp_path / "store", workers=1, processes=False)
    assert (summary["computed"], summary["failed"]) == (2, 0)
    from huntcrossley.sweep import load

    (here / "traces" / "a.csv").unlink()
    assert load(tmp_path / "store").sizes["delay_trace"] == 2  # load reads no trace
    refused(lambda: run_sweep(spec, tmp_path / "store", workers=1, processes=False),
            "grid.delay_trace[0]: delay trace")


@pytest.mark.parametrize("kind", ["binary", "passwd", "directory", "fifo", "device", "missing"])
def test_a_bad_file_named_by_a_spec_is_refused_on_the_client_in_one_line(tmp_path, capsys, kind):
    target = tmp_path / "trace.csv"
    needle = "no such regular file"
    if kind == "binary":
        target.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR secret")
        needle = "not UTF-8 text"
    elif kind == "passwd":
        target.write_text("alice:x:1000:1000:alice:/home/alice:/bin/bash\n")
        needle = "names no such columns"
    elif kind == "directory":
        target.mkdir()
        needle = "is a directory; only regular files are read"
    elif kind == "fifo":
        os.mkfifo(target)
        needle = "is not a regular file (a pipe, device or socket)"
    elif kind == "device":
        target = "/dev/zero"
        needle = "is not a regular file (a pipe, device or socket)"
    spec = tmp_path / "spec.toml"
    spec.write_text(f'experiment = "teleop"\n[fixed]\ndelay_trace = "{target}"\nrtt = 0.0\nduration = 0.05\n'
                    "[grid]\nseed = [0, 1]\n")
    message = refused(lambda: read_spec(spec), needle)
    assert "fixed.delay_trace" in message and "alice" not in message and "secret" not in message
    # with a scheduler the file is read here first: the one line is the file's, not the network's
    refused(lambda: run_sweep(spec, tmp_path / "store", scheduler="tcp://127.0.0.1:9"), needle)
    assert main(["sweep", str(spec), "--store", str(tmp_path / "store")]) == 2
    err = one_line(capsys, needle)
    assert "alice" not in err and "secret" not in err and "PNG" not in err
    assert not (tmp_path / "store").exists()


def test_a_configs_trace_is_taken_relative_to_the_config(tmp_path, monkeypatch, capsys):
    here, elsewhere = tmp_path / "setup", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    (here / "delays.csv").write_text(TRACE)
    config = here / "setup.toml"
    config.write_text('delay_trace = "delays.csv"\nduration = 0.05\n')
    monkeypatch.chdir(elsewhere)
    assert main(["teleop", "--config", str(config), "--json"]) == 1  # 0.05 s: no hand-over, not ok
    out = capsys.readouterr().out
    assert str(here / "delays.csv") in out
    (here / "delays.csv").write_bytes(b"\x7fELF\x02\x01\x01\x00 secret")
    assert main(["teleop", "--config", str(config)]) == 2
    err = one_line(capsys, "holds NUL bytes")
    assert "secret" not in err


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="measures VmHWM (Linux)")
def test_a_force_trace_is_streamed_and_checked_row_by_row(tmp_path):
    from huntcrossley.teleop.operator import read_force_trace

    trace = tmp_path / "force.csv"
    trace.write_bytes(b"\xef\xbb\xbftime,force\n0,2.5\n0.5,3.0\n1.0,2.0\n")
    np.testing.assert_array_equal(read_force_trace(trace), [[0, 0.5, 1.0], [2.5, 3.0, 2.0]])
    for text, needle in (("t,force\n0,1\n1\n", "line 3 has 1 field, the header 2"),
                         ("t,force\n0,1\n1,x\n", "line 3: every row needs a time and a force"),
                         ("t,force\n0,1\n", "at least two rows"),
                         ("t,force\n0,1\n0,2\n", "times must increase")):
        trace.write_text(text)
        refused(lambda: read_force_trace(trace), needle)
    # 200,000 rows: what is kept is two arrays (3.2 MB); rows kept as lists of strings took 80 MB
    with trace.open("w") as fh:
        fh.write("t,force\n")
        fh.writelines(f"{i * 1e-3:.6f},{2.5 + (i % 97) * 1e-3:.6f}\n" for i in range(200_000))
    code = textwrap.dedent(f"""
        import re
        from huntcrossley.teleop.operator import read_force_trace
        def peak():  # this process's own peak (ru_maxrss would include the parent's, at fork)
            with open("/proc/self/status") as fh:
                return int(re.search(r"VmHWM:\\s+(\\d+)", fh.read()).group(1))
        before = peak()
        table = read_force_trace({str(trace)!r})
        after = peak()
        print(table.shape[1], table[1, 1], (after - before) / 1024)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[:2] == ["200000", "2.501"]
    assert float(out[2]) < 20


def test_a_specs_operator_trace_is_read_on_the_client(tmp_path):
    spec = tmp_path / "spec.toml"
    (tmp_path / "force.csv").write_text("t,force\n0,1\n")
    spec.write_text('experiment = "teleop"\n[fixed]\noperator_trace = "force.csv"\n')
    refused(lambda: read_spec(spec), "fixed.operator_trace: force trace")


def test_a_spec_that_is_not_a_regular_utf8_file_is_refused_in_one_line(tmp_path, capsys):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # opened without waiting for a writer, then refused
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00secret")
    for path, needle in ((fifo, "is not a regular file"), (binary, "not UTF-8 text"),
                         (tmp_path, "is a directory")):
        assert main(["sweep", str(path), "--store", str(tmp_path / "store")]) == 2
        assert "secret" not in one_line(capsys, needle)
    assert not (tmp_path / "store").exists()


@pytest.mark.parametrize("setting,value,needle", [
    ("max_depth", math.inf, "max depth must be finite, got inf"),
    ("max_depth", [0.005], "max depth must be a number (m), a Length or text such as 5mm, got [0.005]"),
    ("reference_depth", math.nan, "the reference depth must be finite, got nan"),
    ("reference_depth", True, "the reference depth must be a number (m)"),
    ("max_depth", "5 furlongs", "max depth: unknown length unit 'furlongs'"),
    ("max_depth", "abc", "max depth: not a length: 'abc'"),
    ("max_depth", "1e400", "max depth: the length '1e400' must be finite, got inf"),
])
def test_fit_lengths_are_read_by_one_rule_that_names_them(setting, value, needle):
    """Every length ``fit`` and the readers take (a number in m, a Length, text such as 5mm) goes
    through ``io.metres``; what is no finite length is refused naming the setting."""
    import numpy as np

    from huntcrossley.fit import fit_record
    from huntcrossley.io import Record

    d = np.linspace(1e-4, 5e-3, 200)
    rec = Record(t=np.arange(200) * 0.1, d=d, dd=np.full(200, 5e-4), force=300.0 * d**1.5)
    with pytest.raises(InputError, match=re.escape(needle)):
        fit_record(rec, **{setting: value})


@pytest.mark.parametrize("value", ["5", None, True, [1.0]])
def test_a_length_refuses_a_value_that_is_no_number(value):
    from huntcrossley.io import Length

    with pytest.raises(InputError, match="a length's value must be a number"):
        Length(value, "mm")


def test_a_material_whose_chosen_operator_is_out_of_bounds_is_named():
    """n = 0.01: 3 N is reached at (3 / 300)^100 = 1e-200 m, a contact slope n F / d that would
    need a device of 2.5e192 kg; the refusal names the material, not only the mass."""
    from huntcrossley.teleop import simulate_teleop

    with pytest.raises(InputError) as info:
        simulate_teleop(TELEOP.with_(n=0.01, duration=0.5), monitor=False)
    text = str(info.value)
    assert text.startswith("the material K=300, n=0.01 pressed with 3 N (a depth of 1e-200 m)")
    assert "mass must be at most 1e+09 kg" in text and "\n" not in text
