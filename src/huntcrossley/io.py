"""Reading recorded contact data: instrument CSV exports, plain CSV, ROS 1 and ROS 2 bags.

Every reader returns a :class:`Record` of time (s), depth (m), depth rate (m/s) and force (N).
Files are only ever opened for reading. Every problem with the input raises
:class:`~huntcrossley.InputError` with a one-line message naming it.

Depth is ``position - contact_offset`` (both in metres after unit conversion). When no rate column
is given, the rate is the derivative of a cubic smoothing spline through the depth, its smoothing
chosen by generalised cross-validation (``scipy.interpolate.make_smoothing_spline``): a smoothing
differentiator, where a raw finite difference would amplify the position noise by ``1/dt``.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import make_smoothing_spline

from huntcrossley._validate import InputError

__all__ = ["Record", "derive_rate", "load", "read_bag", "read_csv"]

UNITS = {"m": 1.0, "mm": 1e-3}
_TIME_NAMES = ("time", "t", "timestamp", "stamp")
_POSITION_NAMES = ("compression", "depth", "penetration", "position", "displacement", "extension", "x")
_FORCE_NAMES = ("load", "force", "fz", "f")
_RATE_NAMES = ("rate", "velocity", "speed", "depth rate")


@dataclass
class Record:
    """A contact record in SI units."""

    t: np.ndarray
    d: np.ndarray
    dd: np.ndarray
    force: np.ndarray
    source: str = ""
    columns: dict = field(default_factory=dict)
    rate_derived: bool = False


def derive_rate(t, d):
    """Depth rate by differentiating a GCV-smoothed cubic spline through ``d(t)`` (module docstring)."""
    t = np.asarray(t, dtype=float)
    d = np.asarray(d, dtype=float)
    if len(t) < 5:
        raise InputError(f"need at least 5 samples to derive the depth rate, got {len(t)}")
    tau = t - t[0]  # in seconds from the start (GCV misbehaves when time is rescaled)
    spline = make_smoothing_spline(tau, d)
    return spline.derivative()(tau)


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _find_header(rows):
    """Index of the column-header line: the first line of two or more fields, none of them a
    number, followed by a line with as many fields (free-text lines before it are skipped)."""
    for i in range(len(rows) - 1):
        here, nxt = rows[i], rows[i + 1]
        if len(here) >= 2 and len(nxt) == len(here) and not any(_is_number(c) for c in here):
            return i
    return None


def _unit_of(name):
    m = re.search(r"[\(\[]\s*([a-zA-Z]+)\s*[\)\]]", name)
    return m.group(1).lower() if m else None


def _bare(name):
    return re.sub(r"[\(\[].*?[\)\]]", "", name).strip().lower()


def _pick(header, wanted, candidates, what, required=True):
    """Column index for ``wanted`` (a name given by the user) or the first matching candidate."""
    if wanted is not None:
        for i, name in enumerate(header):
            if name.strip() == wanted or _bare(name) == wanted.strip().lower():
                return i
        raise InputError(f"no column {wanted!r}; the columns are: {', '.join(h.strip() for h in header)}")
    for cand in candidates:
        for i, name in enumerate(header):
            if _bare(name) == cand:
                return i
    for cand in candidates:
        for i, name in enumerate(header):
            if len(cand) > 2 and _bare(name).startswith(cand):
                return i
    if required:
        raise InputError(
            f"no {what} column found (give --{what}-col); the columns are: "
            f"{', '.join(h.strip() for h in header)}"
        )
    return None


def _check_time(t):
    step = np.diff(t)
    if np.any(step < 0):
        i = int(np.argmax(step < 0)) + 1
        raise InputError(f"time goes backwards at sample {i} ({t[i - 1]:g} s then {t[i]:g} s)")
    if np.any(step == 0):
        i = int(np.argmax(step == 0)) + 1
        raise InputError(f"time stamp repeats at sample {i} ({t[i]:g} s)")


def _position_scale(name, position_unit):
    header_unit = _unit_of(name)
    if position_unit is None:
        position_unit = header_unit if header_unit in UNITS else "m"
    if position_unit not in UNITS:
        raise InputError(f"position unit must be m or mm, got {position_unit!r}")
    if header_unit in UNITS and header_unit != position_unit:
        raise InputError(f"column {name.strip()!r} is in {header_unit} but the position unit given is "
                         f"{position_unit}")
    return UNITS[position_unit]


def read_csv(path, *, time_col=None, position_col=None, force_col=None, rate_col=None,
             position_unit=None, contact_offset=0.0):
    """Read a CSV export, skipping any free-text lines before the column header.

    Parameters
    ----------
    path : str or Path
    time_col, position_col, force_col, rate_col : str, optional
        Column names (with or without their unit in brackets). By default the first column called
        time, compression/depth/position/displacement, load/force, and (optional) rate/velocity.
    position_unit : {"m", "mm"}, optional
        Unit of the position (and rate, per second) column; default the unit in its header, else m.
    contact_offset : float
        Position of the surface, in metres: depth = position - contact_offset.

    Returns
    -------
    Record
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"no such file: {path}")
    if path.is_dir():
        raise InputError(f"{path} is a directory, not a CSV file")
    with path.open(newline="", encoding="utf-8-sig", errors="replace") as fh:
        rows = [row for row in csv.reader(fh)]
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{path} is empty")
    h = _find_header(rows)
    if h is None:
        raise InputError(f"{path}: no column header followed by numeric rows found")
    header = rows[h]
    it = _pick(header, time_col, _TIME_NAMES, "time")
    ip = _pick(header, position_col, _POSITION_NAMES, "position")
    ifo = _pick(header, force_col, _FORCE_NAMES, "force")
    ir = _pick(header, rate_col, _RATE_NAMES, "rate", required=rate_col is not None)
    cols = [c for c in (it, ip, ifo, ir) if c is not None]
    data = np.empty((len(rows) - h - 1, len(cols)))
    for r, row in enumerate(rows[h + 1:]):
        line = h + r + 2  # 1-based line number among non-blank lines
        if len(row) < len(header):
            raise InputError(f"{path}: line {line} has {len(row)} fields, the header has {len(header)}")
        for j, c in enumerate(cols):
            cell = row[c].strip()
            try:
                v = float(cell)
            except ValueError:
                raise InputError(f"{path}: line {line}, column {header[c].strip()!r}: not a number: "
                                 f"{cell!r}") from None
            if not math.isfinite(v):
                raise InputError(f"{path}: line {line}, column {header[c].strip()!r}: {cell or 'empty'}")
            data[r, j] = v
    if len(data) == 0:
        raise InputError(f"{path}: no data rows after the header")
    scale = _position_scale(header[ip], position_unit)
    t = data[:, 0]
    _check_time(t)
    d = data[:, 1] * scale - float(contact_offset)
    force = data[:, 2]
    names = {"time": header[it].strip(), "position": header[ip].strip(), "force": header[ifo].strip()}
    if ir is not None:
        dd = data[:, 3] * scale
        names["rate"] = header[ir].strip()
        derived = False
    else:
        dd = derive_rate(t, d)
        derived = True
    return Record(t=t, d=d, dd=dd, force=force, source=str(path), columns=names, rate_derived=derived)


def read_bag(path, *, force_topic, position_topic, axis="z", position_unit="m", contact_offset=0.0,
             sign=1.0):
    """Read a ROS 1 (``.bag``) or ROS 2 (folder or ``.db3``/``.mcap``) bag with the ``rosbags`` package.

    The force is the ``axis`` component of ``geometry_msgs/WrenchStamped.wrench.force`` times
    ``sign``; the position is the ``axis`` component of a ``geometry_msgs/PointStamped`` (``point``)
    or ``PoseStamped`` (``pose.position``) topic, linearly interpolated at the force time stamps
    (the header stamps, not the recording times). Samples outside the position topic's time span
    are dropped.
    """
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise InputError("reading bags needs the optional 'rosbags' package: pip install "
                         "'huntcrossley[ros]'") from None
    path = Path(path)
    if not path.exists():
        raise InputError(f"no such bag: {path}")
    if axis not in ("x", "y", "z"):
        raise InputError(f"axis must be x, y or z, got {axis!r}")
    if position_unit not in UNITS:
        raise InputError(f"position unit must be m or mm, got {position_unit!r}")
    target = path.parent if path.suffix in (".db3", ".mcap") else path
    series = {force_topic: ([], []), position_topic: ([], [])}
    try:
        with AnyReader([target]) as reader:
            present = {c.topic for c in reader.connections}
            for topic in (force_topic, position_topic):
                if topic not in present:
                    topics = ", ".join(sorted(present))
                    raise InputError(f"{path}: no topic {topic!r}; the topics are: {topics}")
            conns = [c for c in reader.connections if c.topic in series]
            for conn, _, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                if conn.topic == force_topic:
                    value = getattr(msg.wrench.force, axis)
                elif hasattr(msg, "point"):
                    value = getattr(msg.point, axis)
                elif hasattr(msg, "pose"):
                    value = getattr(msg.pose.position, axis)
                else:
                    raise InputError(f"{path}: topic {conn.topic!r} ({conn.msgtype}) has no point or pose")
                series[conn.topic][0].append(stamp)
                series[conn.topic][1].append(value)
    except InputError:
        raise
    except Exception as exc:  # rosbags raises its own types for unreadable bags
        raise InputError(f"{path}: cannot read bag: {exc}") from None
    tf, f = (np.asarray(v, dtype=float) for v in series[force_topic])
    tp, p = (np.asarray(v, dtype=float) for v in series[position_topic])
    for name, tt in ((force_topic, tf), (position_topic, tp)):
        if len(tt) == 0:
            raise InputError(f"{path}: topic {name!r} has no messages")
        _check_time(tt)
    keep = (tf >= tp[0]) & (tf <= tp[-1])
    if keep.sum() < 5:
        raise InputError(f"{path}: the force and position topics overlap in fewer than 5 samples")
    t = tf[keep]
    pos = np.interp(t, tp, p) * UNITS[position_unit]
    d = pos - float(contact_offset)
    return Record(t=t - t[0], d=d, dd=derive_rate(t, d), force=sign * f[keep], source=str(path),
                  columns={"force": force_topic, "position": position_topic}, rate_derived=True)


def load(path, **options):
    """Read ``path`` as a bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag folder) or as CSV."""
    p = Path(path)
    is_bag = p.suffix in (".bag", ".db3", ".mcap") or (p.is_dir() and (p / "metadata.yaml").exists())
    if is_bag:
        bag_keys = {"force_topic", "position_topic", "axis", "position_unit", "contact_offset", "sign"}
        missing = [k for k in ("force_topic", "position_topic") if not options.get(k)]
        if missing:
            raise InputError(f"{p} is a bag: give --{missing[0].replace('_', '-')}")
        return read_bag(p, **{k: v for k, v in options.items() if k in bag_keys and v is not None})
    csv_keys = {"time_col", "position_col", "force_col", "rate_col", "position_unit", "contact_offset"}
    return read_csv(p, **{k: v for k, v in options.items() if k in csv_keys and v is not None})
