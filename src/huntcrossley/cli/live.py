"""``huntcrossley live``: follower, link and master as three processes on 127.0.0.1
(docs/live.md); what the live commands (``follower``, ``master``, ``live``) share."""

from __future__ import annotations

import argparse
import sys

from huntcrossley._validate import InputError
from huntcrossley.cli.common import (
    PROG,
    _g,
    _number,
    _whole,
    emit_json,
    nonnegative,
    positive,
)


def _address(what, allow_any_port=False):
    """argparse type: ``HOST:PORT``, resolved (a bad port or host is refused at once)."""

    def parse(text):
        from huntcrossley.live.wire import parse_address

        try:
            return parse_address(text, what=what, allow_any_port=allow_any_port)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = "HOST:PORT"
    return parse


def _live_setup(args):
    """The TeleopSetup of ``master``'s and ``live``'s channel flags (the paper's otherwise)."""
    from huntcrossley.teleop.setup import TELEOP

    changes = {k: getattr(args, k) for k in ("rtt", "jitter", "loss", "duration", "seed",
                                             "force_limit", "force_rate_limit")
               if getattr(args, k, None) is not None}
    return TELEOP.with_(**changes) if changes else TELEOP


def _live_exit(result, what):
    """Exit status of a live command: 0 if it ran its course, 1 (with one line on stderr) if it
    ended early because of its peer or a side failed or died, 130 if interrupted (and nothing
    failed: a side stopped because the other died is that failure, not an interrupt). A warning
    line on stderr names packets refused from the peer, whatever the status."""
    _warn_refused(result, "the follower" if what == "the follower" else "the master")
    reasons = [f"{side}: {msg}" for side, msg in (result.get("errors") or {}).items()
               if msg != "interrupted"]
    stop = result.get("stop_reason")
    if not reasons and (result.get("interrupted") or stop == "interrupted"):
        print(f"{PROG}: interrupted: the logs are written", file=sys.stderr)
        return 130
    if not result.get("completed") and stop != "interrupted":
        reasons.insert(0, stop or "stopped early")
    if reasons:
        print(f"{PROG}: error: {what} ended early: {'; '.join(reasons)} (the logs are written)",
              file=sys.stderr)
        return 1
    return 0


def _warn_refused(result, own):
    """One stderr line per side whose socket refused packets (malformed, or a field out of its
    bounds), and one where the master clamped its rendered force: a peer that sends such things
    is broken or hostile, which a completed run would hide. ``own`` names the side whose counts
    ``result["packets"]`` are."""
    sides = [(own, result.get("packets"))]
    if isinstance(result.get("follower"), dict):  # live: the follower's beside the master's
        sides.append(("the follower", result["follower"].get("packets")))
    for who, packets in sides:
        if packets and packets.get("malformed"):
            why = ", ".join(f"{n} {reason}" for reason, n in packets["malformed_by_reason"].items() if n)
            last = packets.get("last_refused")
            print(f"{PROG}: warning: {who} refused {packets['malformed']} packets ({why})"
                  + (f"; the last: {last}" if last else ""), file=sys.stderr)
    limit = result.get("render_limit") or {}
    clamped = [(limit.get(key) or 0, what) for key, what in (
        ("force_limited", "at the force limit"), ("rate_limited", "by the rate limit"),
        ("not_a_number", "holding the last force for a NaN demand"))]
    if any(n for n, _ in clamped):  # the limits held, but the model asked for what no device gives
        print(f"{PROG}: warning: the master clamped its rendered force in "
              + ", ".join(f"{n} periods {what}" for n, what in clamped if n)
              + f" ({limit['force_limit']:g} N, {limit['force_rate_limit']:g} N/s): the model it held "
              "asked for more than the device renders", file=sys.stderr)


def _format_live(result, setup, title):
    pk = result["packets"]
    channel = (f"delays from {setup.delay_trace}" if setup.delay_trace else f"RTT {setup.rtt:g} s")
    lines = [f"{title}, {channel}" + (f", jitter {1e3 * setup.jitter:g} ms" if setup.jitter else "")
             + (f", loss {100 * setup.loss:g} %" if setup.loss else "")
             + f", {result.get('periods', 0) * setup.dt:g} s at {1 / setup.dt:g} Hz: "
             + ("completed" if result.get("completed") else f"stopped ({result.get('stop_reason')})")]
    lines.append(f"  deadline misses {_pct(result.get('deadline_miss_fraction'))}, period jitter p99 "
                 f"{_ms(result.get('period_jitter_p99_ms'))}, one-way overhead p50 "
                 f"{_ms(result.get('one_way_overhead_ms_p50'))}")
    lines.append(f"  packets: {pk.get('sent')} sent, {pk.get('received')} received, {pk.get('lost')} lost, "
                 f"{pk.get('late')} late, {pk.get('malformed')} malformed, {pk.get('foreign')} foreign")
    if result.get("force_mse") is None:
        why = result.get("offline_status_reason")
        lines.append(f"  no hand-over in the live run's {result.get('periods', 0) * setup.dt:g} s, so no "
                     "force MSE after it" + (f"; the offline replay of its channel: "
                                             f"{result.get('offline_status')}: {why}" if why else ""))
    else:
        lines.append(f"  force MSE after the hand-over = {_g(result.get('force_mse'))} N^2; offline "
                     f"replay of the realised channel: {_g(result.get('offline_force_mse'))} N^2"
                     + ("" if result.get("completed") else " (up to the early stop: the periods after "
                        "a peer fell silent or died, the force fading, count in both)"))
    from huntcrossley.experiments.teleop_report import render_limit_line

    limits = render_limit_line(result.get("render_limit"))
    return lines + ([limits] if limits else [])


def _pct(v):
    return "-" if v is None else f"{100 * v:.2f} %"


def _ms(v):
    return "-" if v is None else f"{v:.3f} ms"


#: ``live`` flags beyond the channel's -> the TeleopSetup field each sets (as ``teleop``'s)
LIVE_FLAGS = ("estimator", "material_step", "noise_force", "noise_position", "noise_velocity",
              "peak_force")


def _live_run_setup(args):
    """The TeleopSetup of ``live``: the paper's, then ``--config``, then the flags (as
    ``teleop``)."""
    from huntcrossley.cli.teleop import _read_config
    from huntcrossley.teleop.setup import TELEOP

    config = {} if args.config is None else _read_config(args.config)
    changes = {k: getattr(args, k) for k in ("rtt", "jitter", "loss", "duration", "seed",
                                             "force_limit", "force_rate_limit", *LIVE_FLAGS)
               if getattr(args, k, None) is not None}
    if args.material is not None:
        changes.update(zip(("K", "B", "n"), args.material, strict=True))
    given = {**config, **changes}  # one change: the setup's rules judge file and flags together
    return TELEOP.with_mapping(given, where=f"config {args.config}") if given else TELEOP


def cmd_live(args):
    from huntcrossley.live import run_live

    setup = _live_run_setup(args)
    result = run_live(setup, args.out)
    if args.json:
        emit_json(result)
    else:
        print("\n".join(_format_live(result, setup, "live teleoperation (follower, link, master)")))
        for path in result["files"]:
            print(path)
    return _live_exit(result, "the live run")


def _channel_flags(p):
    """The emulated channel's options of the live subcommands."""
    from huntcrossley.teleop.channel import MAX_DELAY
    from huntcrossley.teleop.setup import TELEOP as T

    p.add_argument("--rtt", type=nonnegative, default=None,
                   help="emulated round-trip delay, s, a whole number of 1 ms samples, at most "
                        f"{2 * MAX_DELAY:g} (default {T.rtt:g}, the paper's; master: 0 with no "
                        "jitter or loss talks to the follower directly)")
    p.add_argument("--jitter", type=nonnegative, default=None,
                   help="emulated standard deviation of each one-way delay, s, at most "
                        f"{MAX_DELAY:g} (default 0)")
    p.add_argument("--loss", type=_number("finite"), default=None,
                   help="emulated fraction of packets lost each way, 0 <= P < 1 (default 0)")
    p.add_argument("--duration", type=positive, default=None,
                   help=f"seconds of teleoperation (default {T.duration:g})")
    p.add_argument("--seed", type=_whole(0), default=None,
                   help="seed of the emulated jitter and loss (default 0)")
    p.add_argument("--force-limit", type=positive, default=None, metavar="N",
                   help=f"the most force the master renders, N (default {T.force_limit:g})")
    p.add_argument("--force-rate-limit", type=positive, default=None, metavar="N_PER_S",
                   help=f"the fastest change of the rendered force, N/s (default {T.force_rate_limit:g})")


def _live_arguments(p):
    from huntcrossley.cli.teleop import setup_flags

    _channel_flags(p)
    setup_flags(p)
    p.add_argument("--out", default="out",
                   help="directory of the logs, live.json and the figures (default ./out)")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=cmd_live)
