"""``huntcrossley teleop``: sections V-VI, time-delayed teleoperation (Figs. 5-6)."""

from __future__ import annotations

import argparse
import math

from huntcrossley._validate import InputError
from huntcrossley.cli.common import (
    _longest,
    _method_names,
    _number,
    _whole,
    emit_json,
    nonnegative,
    positive,
    sensor_noise_flags,
)


def _material(text):
    """argparse type: ``K,B,n``, a valid Hunt-Crossley material."""
    from huntcrossley.model.contact import HuntCrossley

    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected K,B,n (three numbers), got {text!r}")
    try:
        HuntCrossley(*values)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return values


def _material_step(text):
    """argparse type: ``K,B,n@T``: the material from time T (s) on."""
    material, sep, when = text.partition("@")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected K,B,n@T (the material from T seconds on), got {text!r}")
    values = _material(material)
    try:
        at = float(when)
    except ValueError:
        raise argparse.ArgumentTypeError(f"the time after '@' must be a number, got {when!r}") from None
    if not (math.isfinite(at) and at >= 0):
        raise argparse.ArgumentTypeError(f"the time after '@' must be a finite time >= 0 s, got {when!r}")
    return (*values, at)


#: the largest ``--config`` file read (a table of settings is a few hundred bytes)
CONFIG_MAX_BYTES = 2**20
#: settings of a ``--config`` file that name a file: resolved relative to the config file
CONFIG_PATHS = ("delay_trace", "operator_trace")


def _read_config(path, max_bytes=None):
    """The settings of a TOML file (a table of TeleopSetup fields): a regular file of at most
    ``max_bytes`` (default :data:`CONFIG_MAX_BYTES`), refused in one line otherwise. File names
    in it (:data:`CONFIG_PATHS`) are taken relative to the file's directory."""
    import tomllib
    from pathlib import Path

    from huntcrossley._files import read_capped

    path = Path(path)
    data = read_capped(path, CONFIG_MAX_BYTES if max_bytes is None else max_bytes, "config")
    try:
        config = tomllib.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise InputError(f"config {str(path)!r}: not UTF-8 text; a config is a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"config {str(path)!r}: not valid TOML: {exc}") from None
    for key in CONFIG_PATHS:
        value = config.get(key)
        if isinstance(value, str) and value and not Path(value).is_absolute():
            config[key] = str(path.absolute().parent / value)
    return config


#: teleop flags -> the TeleopSetup field each sets
TELEOP_FLAGS = {"rtt": "rtt", "duration": "duration", "handover_tol": "handover_tol",
                "gamma": "gamma", "beta_offset": "beta_offset", "forgetting": "forgetting",
                "jitter": "jitter", "jitter_dist": "jitter_dist", "loss": "loss", "burst": "burst",
                "delay_trace": "delay_trace", "estimator": "estimator",
                "material_step": "material_step", "seed": "seed", "noise_force": "noise_force",
                "noise_position": "noise_position", "noise_velocity": "noise_velocity",
                "peak_force": "peak_force"}


def teleop_setup(args):
    """The TeleopSetup of ``teleop``'s arguments: the defaults, then ``--config``, then flags, in
    one change, so that the setup's own rules (:mod:`huntcrossley.teleop.settings`) judge what
    the file and the flags give together."""
    from huntcrossley.teleop.setup import TELEOP

    config = {} if args.config is None else _read_config(args.config)
    changes = {field: getattr(args, flag) for flag, field in TELEOP_FLAGS.items()
               if getattr(args, flag) is not None}
    if args.material is not None:
        changes.update(zip(("K", "B", "n"), args.material, strict=True))
    given = {**config, **changes}
    return TELEOP.with_mapping(given, where=f"config {args.config}") if given else TELEOP


def cmd_teleop(args):
    from huntcrossley.experiments.teleop_report import format_teleop, teleop_result
    from huntcrossley.report import figures
    from huntcrossley.teleop import simulate_teleop

    setup = teleop_setup(args)
    run = simulate_teleop(setup)
    result = teleop_result(run)
    comparable = result["paper"] is not None
    if args.out:
        paths = figures.save(figures.figure_5(run), args.out, "figure5_teleoperation")
        paths += figures.save(figures.figure_6(run), args.out, "figure6_parameters")
        result["figures"] = [str(p) for p in paths]
    status = 0 if result["status"] == "ok" else 1  # a run that is not ok says so in its exit status
    if args.json:
        emit_json(result)
        return status
    print("\n".join(format_teleop(run, result, comparable)))
    for p in result.get("figures", []):
        print(p)
    return status



def setup_flags(p):
    """The follower's estimator, the environment, the operator's force, the sensor noise and a
    TOML file of setup fields: the options ``teleop`` and ``live`` share."""
    from huntcrossley.teleop.setup import TELEOP as T

    p.add_argument("--estimator", default=None, metavar="NAME",
                   help="the follower's estimator: guape (default) or " + ", ".join(_method_names()))
    p.add_argument("--material", type=_material, default=None, metavar="K,B,n",
                   help=f"the environment's Hunt-Crossley material (default {T.K:g},{T.B:g},{T.n:g})")
    p.add_argument("--peak-force", type=positive, default=None, metavar="N",
                   help="the contact force (N) the default operator presses with on a material other "
                        "than the paper's (default 3); the operator's force and the basis range are "
                        "chosen from the material for it")
    p.add_argument("--material-step", type=_material_step, default=None, metavar="K,B,n@T",
                   help="the material becomes K,B,n at T seconds")
    sensor_noise_flags(p)
    p.add_argument("--config", default=None, metavar="FILE.toml",
                   help="TOML file of setup fields (any of TeleopSetup's); flags override it")

def _teleop_arguments(p):
    from huntcrossley.teleop.channel import JITTER_DISTRIBUTIONS, MAX_DELAY
    from huntcrossley.teleop.setup import TELEOP as T

    p.add_argument("--rtt", type=nonnegative, default=None,
                   help=f"round-trip delay, s, a whole number of 1 ms samples, at most "
                        f"{2 * MAX_DELAY:g} (default {T.rtt:g})")
    p.add_argument("--duration", type=positive, default=None,
                   help=f"simulated seconds (default {T.duration:g}; {_longest()})")
    p.add_argument("--handover-tol", type=positive, default=None,
                   help=f"RMS force error (N) under which the hand-over starts (default {T.handover_tol:g})")
    p.add_argument("--gamma", type=positive, default=None,
                   help=f"sigmoid slope, 1/s (default {T.gamma:g})")
    p.add_argument("--beta-offset", type=nonnegative, default=None,
                   help="seconds from the ready signal's arrival to the sigmoid midpoint "
                        f"({T.beta_offset:g})")
    p.add_argument("--forgetting", type=nonnegative, default=None,
                   help=f"forgetting rate of GuAPE's data accumulation, 1/s (default {T.forgetting:g}; "
                        "the paper's is 0)")
    p.add_argument("--jitter", type=nonnegative, default=None,
                   help=f"standard deviation of each one-way delay, s, at most {MAX_DELAY:g} "
                        "(default 0)")
    p.add_argument("--jitter-dist", choices=JITTER_DISTRIBUTIONS, default=None,
                   help="distribution of the jitter (default normal; pareto: heavy-tailed)")
    p.add_argument("--loss", type=_number("finite"), default=None,
                   help="fraction of packets lost in each direction, 0 <= P < 1 (default 0)")
    p.add_argument("--burst", type=_number("finite"), default=None,
                   help="mean loss-burst length in packets (default 1: independent losses)")
    p.add_argument("--delay-trace", default=None, metavar="FILE",
                   help="CSV of recorded one-way delays per packet (a 'delay' column, s, or "
                        f"'forward' and 'backward'), each from 0 to {MAX_DELAY:g} s; replaces "
                        "--rtt and --jitter (not given with them)")
    p.add_argument("--seed", type=_whole(0), default=None,
                   help="seed of the channels' jitter, loss and reordering and of the sensor noise "
                        "(default 0)")
    setup_flags(p)
    p.add_argument("--out", default=None, help="directory for Figs. 5 and 6 (PNG and SVG)")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=cmd_teleop)
