"""A record's time stamps: the checks every reader makes of them, and ROS's stamps logged as two
columns, whole seconds and nanoseconds (``header.stamp.sec`` and ``header.stamp.nanosec`` in ROS 2,
``secs`` and ``nsecs`` in ROS 1), which are one time together.
"""

from __future__ import annotations

import re

import numpy as np

from huntcrossley._validate import InputError

__all__ = ["MAX_SPAN", "check_time", "nanoseconds_of"]

#: the longest time span read, s (32 years: a longer one is a time column not in seconds)
MAX_SPAN = 1e9
#: the whole-second field of a ROS stamp and its nanosecond field's names
_SECONDS = {"sec": ("nanosec", "nsec"), "secs": ("nsecs", "nanosecs")}


def check_time(t, path):
    """Refuse time stamps that go backwards, repeat, or span more than :data:`MAX_SPAN`."""
    step = np.diff(t)
    if np.any(step < 0):
        i = int(np.argmax(step < 0)) + 1
        raise InputError(f"{path}: time goes backwards at sample {i} ({t[i - 1]:g} s then {t[i]:g} s)")
    if np.any(step == 0):
        i = int(np.argmax(step == 0)) + 1
        raise InputError(f"{path}: time stamp repeats at sample {i} ({t[i]:g} s)"
                         + (" (time stamps this large cannot resolve the steps between samples)"
                            if abs(t[i]) > 1e15 else ""))
    with np.errstate(over="ignore"):
        span = float(t[-1] - t[0])
    if not span <= MAX_SPAN:
        raise InputError(f"{path}: the time stamps span {span:.3g} s, more than {MAX_SPAN:g} s (32 years): "
                         "give time in seconds (--time-unit ns reads nanoseconds since the epoch, ROS's)")


def nanoseconds_of(header, i):
    """The column holding the nanoseconds of column ``i``'s whole seconds (a ROS stamp's
    ``...stamp.sec`` beside ``...stamp.nanosec``, or ``secs`` beside ``nsecs``), or None."""
    m = re.fullmatch(r"(.*?)(secs?)", header[i].strip(), flags=re.IGNORECASE)
    if m is None or not m.group(1) or m.group(1)[-1] not in "._/":
        return None
    wanted = {(m.group(1) + name).casefold() for name in _SECONDS[m.group(2).lower()]}
    return next((j for j, name in enumerate(header) if name.strip().casefold() in wanted), None)
