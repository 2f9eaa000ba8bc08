"""What every command shares: the program's name, the parser with one-line errors, the
argument types, JSON on stdout and the short number formats."""

from __future__ import annotations

import argparse
import math
import re

from huntcrossley._json import emit
from huntcrossley._text import coef as _coef  # noqa: F401  (the commands' names for them)
from huntcrossley._text import sci as _g  # noqa: F401
from huntcrossley._validate import InputError

PROG = "huntcrossley"


#: an argument that is a negative number, with an exponent or a length unit (``-1e-3``, ``-2mm``),
#: or a list that starts with one (``--material -300,122,1.5``, ``--material-step -1,2,3@4``): a
#: value, not an option (no option's name starts with a digit)
_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?([a-zA-Z]+)?([,@]\S*)?$")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit status 2, which reads ``-1e-3``
    as a number."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE

    def error(self, message):
        raise _UsageError(f"{message} (see '{self.prog} --help')")


class _UsageError(Exception):
    pass


def _number(kind):
    """argparse type: a finite float, optionally positive / non-negative."""

    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if kind == "positive" and v <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        if kind == "nonnegative" and v < 0:
            raise argparse.ArgumentTypeError(f"must be non-negative, got {text}")
        return v

    parse.__name__ = f"{kind} number"
    return parse


def _whole(low, high=None):
    """argparse type: a whole number in ``[low, high]``."""

    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {v}")
        if high is not None and v > high:
            raise argparse.ArgumentTypeError(f"must be at most {high}, got {v}")
        return v

    parse.__name__ = "whole number"
    return parse


def _bounded(kind, limit):
    """argparse type: a finite ``kind`` number at most ``limit``."""
    base = _number(kind)

    def parse(text):
        v = base(text)
        if v > limit:
            raise argparse.ArgumentTypeError(f"must be at most {limit:g}, got {text}")
        return v

    parse.__name__ = f"{kind} number"
    return parse


def _length(kind):
    """argparse type: a length, ``6``, ``6mm`` or ``0.006m`` (a bare number in the data's unit)."""

    def parse(text):
        from huntcrossley.io import parse_length

        try:
            length = parse_length(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        if kind == "positive" and length.value <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return length

    parse.__name__ = "length"
    return parse


positive = _number("positive")


nonnegative = _number("nonnegative")


def emit_json(obj):
    """Print ``obj`` as JSON on stdout (NaN and infinities become null)."""
    emit(obj)




def _longest():
    """The help text's limit on a simulation's length."""
    from huntcrossley.experiments.scenarios import MAX_SAMPLES

    return f"at most {MAX_SAMPLES:,} samples, {MAX_SAMPLES / 1000:g} s at 1 kHz"


def _method_names():
    from huntcrossley.estimators import ESTIMATORS

    return list(ESTIMATORS)


def _key(args):
    """The shared key of ``--key-file``, or None."""
    from huntcrossley.live.wire import read_key

    return None if args.key_file is None else read_key(args.key_file)


def _key_flag(p):
    p.add_argument("--key-file", default=None, metavar="FILE",
                   help="a file holding a key shared with the other side (16 to 4096 bytes): every "
                        "packet carries its MAC, and one without is refused")


def method_list(text):
    """The estimators named by ``--methods`` (a comma-separated list), or None when not given."""
    if text is None:
        return None
    from huntcrossley._validate import listed

    return listed("--methods", text, "method")


def sensor_noise_flags(p):
    """``--noise-force``, ``--noise-position``, ``--noise-velocity``: the follower's sensor noise
    (``teleop`` and ``live``)."""
    from huntcrossley.teleop.setup import NOISE_LIMITS

    for flag, name, what, unit in (("--noise-force", "noise_force", "force", "N"),
                                   ("--noise-position", "noise_position", "position", "m"),
                                   ("--noise-velocity", "noise_velocity", "velocity", "m/s")):
        p.add_argument(flag, dest=name, type=nonnegative, default=None, metavar="SIGMA",
                       help=f"noise on the follower's measured {what}, standard deviation in {unit} "
                            f"(default 0; at most {NOISE_LIMITS[name][0]:g})")
