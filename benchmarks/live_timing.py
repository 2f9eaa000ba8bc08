"""How well do the live master and follower keep their 1 kHz deadlines on this machine?

Runs ``huntcrossley live --rtt 0.4 --duration 6`` (the follower, the emulated link and the master
as three processes on one host, over UDP on the loopback) and prints, from its JSON:

- per side: the deadline misses, the period jitter and the start lateness at the 99th percentile,
  and the work per period (99th percentile and largest), in ms;
- the one-way overhead beyond the emulated delay (median, 99th percentile), the packets each way,
  the clock offset and ping round trip the master measured;
- the force MSE after the hand-over against the offline testbed's replay of the channel the run
  realised, and the largest difference of their rendered forces;
- the machine's load average when the run started and whether the processes got the real-time
  scheduling class they ask for (SCHED_FIFO): the deadline numbers depend on both.

Usage: ``python benchmarks/live_timing.py [--rtt 0.4] [--duration 6]``; the run's duration plus
a few seconds once the kernels are compiled. Ports 9000 and 9001 on the loopback must be free.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def live(rtt, duration):
    """The JSON of one ``huntcrossley live`` run, into a temporary directory."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "huntcrossley.cli", "live", "--rtt", str(rtt), "--duration",
               str(duration), "--out", out, "--json"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"live run failed ({done.returncode}): {done.stderr.strip()}")
        return json.loads(Path(out, "live.json").read_text())


def _ms(x):
    return f"{x:.2g} ms" if x >= 0.01 else f"{x:.1g} ms"


def report(run, rtt, duration, load):
    master, follower = run["master"], run["follower"]
    lines = [f"huntcrossley live --rtt {rtt:g} --duration {duration:g}: {run['stop_reason']}",
             f"  load average {load:.1f} at the start; SCHED_FIFO: master "
             f"{'yes' if master['realtime_priority'] else 'no'}, follower "
             f"{'yes' if follower['realtime_priority'] else 'no'}",
             f"  {'':28s} {'master':>20s} {'follower':>20s}"]

    def row(label, fn):
        lines.append(f"  {label:28s} {fn(master['timing']):>20s} {fn(follower['timing']):>20s}")

    row("deadline misses", lambda t: f"{100 * t['deadline_miss_fraction']:.2f} % "
                                     f"({t['deadline_misses']} of {t['periods']})")
    row("period jitter, p99", lambda t: _ms(t["period_jitter_p99_ms"]))
    row("start lateness, p99", lambda t: _ms(t["start_lateness_p99_ms"]))
    row("work per period, p99 / max", lambda t: f"{t['work_p99_ms']:.2g} / {t['work_max_ms']:.2g} ms")
    packets = run["packets"]
    lines += [f"  one-way overhead beyond the emulated {rtt / 2:g} s: median "
              f"{run['one_way_overhead_ms_p50']:.2g} ms, p99 {run['one_way_overhead_ms_p99']:.2g} ms",
              f"  packets each way: {packets['sent']} sent, {packets['received']} received, "
              f"{packets['lost']} lost, {packets['late']} late, {packets['malformed']} malformed, "
              f"{packets['foreign']} foreign",
              f"  clock offset {master['clock_offset_s']:.1g} s, ping round trip "
              f"{master['ping_rtt_ms']:.2g} ms",
              f"  force MSE after the hand-over {run['force_mse']:.4g} N^2; the offline replay of "
              f"its channel {run['offline_force_mse']:.4g} N^2",
              f"  (their rendered forces differ by at most {run['render_max_difference_N']:.1g} N)"]
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rtt", type=float, default=0.4, help="emulated round trip, s")
    parser.add_argument("--duration", type=float, default=6.0, help="seconds of teleoperation")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    print("\n".join(report(live(args.rtt, args.duration), args.rtt, args.duration, load)))


if __name__ == "__main__":
    main()
