"""Reading recorded contact data: instrument CSV exports, plain CSV, Aurora Scientific DMC data
files (``.ddf``, :mod:`huntcrossley.aurora_dmc`), ROS 1 and ROS 2 bags.

Every reader returns a :class:`Record` of time (s), depth (m), depth rate (m/s) and force (N).
Files are only ever opened for reading, and only regular files: a pipe, a device such as
``/dev/zero`` or a socket is refused before it is opened. A CSV file is read line by line, each
line at most :data:`MAX_LINE_CHARS` characters, up to :data:`MAX_FILE_BYTES` and
:data:`MAX_ROWS` data rows, so memory and time stay bounded whatever the file holds. Every
problem with the input raises :class:`~huntcrossley.InputError` with a one-line message naming it.

Depth is ``position - contact_offset``. Lengths given as numbers are in metres; a :class:`Length`
(what the command line parses, ``6mm``, ``0.006m`` or a bare ``6``) carries its own unit, and a
bare one is in the data's unit (the position column's, or ``position_unit``). When no rate column
is given, the rate is derived from the depth by :func:`huntcrossley.rate.estimate_rate`: a local
polynomial derivative with its window chosen by cross-validation, which also says whether the rate
can be trusted to identify B.
"""

from __future__ import annotations

import csv
import itertools
import math
import numbers
import os
import re
import stat
from array import array
from dataclasses import dataclass, field
from io import TextIOWrapper
from pathlib import Path

import numpy as np

from huntcrossley._validate import InputError, finite
from huntcrossley.aurora_dmc import dmc_calibration, dmc_scaled, dmc_unit
from huntcrossley.columns import (
    FORCE_UNITS,
    RATE_NAMES,
    TIME_UNITS,
    UNITS,
    column_scale,
    pick_columns,
    position_unit_of,
    rate_scale,
    unit_of,
)
from huntcrossley.csvtext import (
    DELIMITERS,
    MAX_LINE_CHARS,
    MAX_PREAMBLE_LINES,
    delimiter_of,
    fits,
    not_utf8,
    read_header,
    reader_of,
    refuse_wide_text,
    shown,
    text_lines,
)
from huntcrossley.rate import RateEstimate, derive_rate, estimate_rate
from huntcrossley.timestamps import check_time, nanoseconds_of

__all__ = ["DELIMITERS", "FORCE_UNITS", "Length", "MAX_FILE_BYTES", "MAX_LINE_CHARS", "MAX_ROWS",
           "RATE_NAMES", "Record", "TIME_UNITS", "UNITS", "concatenate", "derive_rate", "is_bag", "load",
           "metres", "parse_length", "read_bag", "read_csv"]

#: the largest file read (1 GiB)
MAX_FILE_BYTES = 1 << 30
#: the most data rows read (about 33 minutes at 1 kHz)
MAX_ROWS = 2_000_000
#: how each kind of bag file begins: others are refused first (the bag reader read zeros whole)
BAG_MAGIC = {".bag": b"#ROSBAG V2.0\n", ".db3": b"SQLite format 3\x00", ".mcap": b"\x89MCAP0\r\n"}
#: the largest ``metadata.yaml`` of a ROS 2 bag folder read (it lists the storage files)
MAX_METADATA_BYTES = 2**20


@dataclass(frozen=True)
class Length:
    """A length as a user gave it: a value and its unit, or ``unit=None`` for the data's unit.

    Examples
    --------
    >>> parse_length("6mm").metres(), parse_length("0.006 m").metres(), parse_length("6").metres("mm")
    (0.006, 0.006, 0.006)
    """

    value: float
    unit: str | None = None

    def __post_init__(self):
        if isinstance(self.value, bool) or not isinstance(self.value, numbers.Real):
            raise InputError(f"a length's value must be a number, got {self.value!r}")
        if self.unit is not None and self.unit not in UNITS:
            raise InputError(f"unknown length unit {self.unit!r}; use {', '.join(UNITS)}")

    def metres(self, data_unit="m"):
        """The length in metres, reading a bare value in ``data_unit``."""
        return self.value * UNITS[self.unit or data_unit]

    def __str__(self):
        return f"{self.value:g}" + (f" {self.unit}" if self.unit else "")


_LENGTH = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z]*)\s*")


def parse_length(text):
    """A :class:`Length` from text such as ``6mm``, ``0.006 m``, ``-1e-3`` or ``6``."""
    m = _LENGTH.fullmatch(str(text))
    if m is None:
        raise InputError(f"not a length: {text!r} (a number, optionally followed by "
                         f"{', '.join(UNITS)})")
    unit = m.group(2).lower() or None
    if unit is not None and unit not in UNITS:
        raise InputError(f"unknown length unit {m.group(2)!r} in {text!r}; use {', '.join(UNITS)}")
    return Length(finite(f"the length {text!r}", float(m.group(1))), unit)  # the pattern matched


def metres(length, data_unit, name="length"):
    """A length in metres: a :class:`Length`, text such as ``5mm`` (a bare number in
    ``data_unit``), or a number already in metres; an :class:`InputError` naming ``name`` for
    anything else or a length that is not finite."""
    if isinstance(length, str):
        try:
            length = parse_length(length)
        except InputError as exc:
            raise InputError(f"{name}: {exc}") from None
    if isinstance(length, Length):
        return finite(name, length.metres(data_unit))
    try:
        if isinstance(length, (bytes, bool, np.bool_)):
            raise TypeError
        value = float(length)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number (m), a Length or text such as 5mm, got "
                         f"{length!r}") from None
    return finite(name, value)


@dataclass
class Record:
    """A contact record in SI units.

    ``position_unit`` is the unit the position was recorded in (lengths a user gives without a
    unit are read in it); ``rate_estimate`` says how a derived rate was made and how good it is
    (None when a column gave the rate); ``unnamed`` lists the columns (``"time"``, ``"position"``,
    ``"force"``) whose unit neither the file nor the reader's options named, read as SI.
    """

    t: np.ndarray
    d: np.ndarray
    dd: np.ndarray
    force: np.ndarray
    source: str = ""
    columns: dict = field(default_factory=dict)
    rate_derived: bool = False
    position_unit: str = "m"
    rate_estimate: RateEstimate | None = None
    unnamed: tuple = ()

    def __post_init__(self):
        """The four series as 1-D float arrays of one length, every value finite; else an
        :class:`~huntcrossley.InputError` naming the series (a record built in Python is checked
        as a file's is)."""
        for name in ("t", "d", "dd", "force"):
            try:
                raw = np.asarray(getattr(self, name))
                values = None if np.iscomplexobj(raw) else raw.astype(float)
            except (TypeError, ValueError):
                raise InputError(f"record {name} must be an array of numbers") from None
            if values is None:  # float() of it would drop the imaginary part with only a warning
                raise InputError(f"record {name} must be real numbers, not complex")
            if values.ndim != 1 or not values.size:
                raise InputError(f"record {name} must be a 1-D array of samples, got shape {values.shape}")
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                raise InputError(self._not_finite(name, int(bad[0])))
            setattr(self, name, values)
        if len({len(self.t), len(self.d), len(self.dd), len(self.force)}) != 1:
            raise InputError(f"record t, d, dd, force differ in length ({len(self.t)}, {len(self.d)}, "
                             f"{len(self.dd)}, {len(self.force)})")
        if self.position_unit not in UNITS:
            raise InputError(f"record position unit must be one of {', '.join(UNITS)}, "
                             f"got {self.position_unit!r}")
        check_time(self.t, "record")

    def _not_finite(self, name, k):
        """The error for series ``name`` not finite at sample ``k``: a record read from a file (a
        bag, whose series are interpolated onto the force's stamps) names the file, the column or
        topic, and the sample's time (``t``, checked first, is finite by then)."""
        if not self.source:
            return f"record {name} is not finite at sample {k}"
        column = self.columns.get({"d": "position", "dd": "rate"}.get(name, name))
        what = {"t": "time", "d": "depth", "dd": "rate"}.get(name, name)
        what += f" ({column!r})" if column else ""
        when = "" if name == "t" else f", t = {float(self.t[k]):.6g} s"
        return f"{self.source}: {what} is not finite at sample {k}{when}"


def _regular_file(path, what="file"):
    """``path`` as a Path after checking, without opening it, that it is a readable regular file
    of at most :data:`MAX_FILE_BYTES`."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputError(f"no such {what}: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{path} is a directory, not a CSV file")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{path} is not a regular file (a pipe, device or socket); only files are read")
    if info.st_size > MAX_FILE_BYTES:
        raise InputError(f"{path} is {info.st_size / 2**20:,.0f} MiB; files of at most "
                         f"{MAX_FILE_BYTES >> 20:,} MiB are read")
    return path


def _with_rate(t, d, rate=None):
    """``(rate, derived, estimate)``: the given rate, or one derived from the depth."""
    if rate is not None:
        return rate, False, None
    if not np.any(d > 0):
        lo, hi = float(np.min(d)), float(np.max(d))
        raise InputError(f"no sample is in contact (depth > 0): the depth runs from {lo:.6g} to "
                         f"{hi:.6g} m; check the contact offset and units (a position that falls into "
                         "the sample needs --invert-position)")
    estimate = estimate_rate(t, d)
    return estimate.rate, True, estimate


def read_csv(path, *, time_col=None, position_col=None, force_col=None, rate_col=None,
             position_unit=None, time_unit=None, force_unit=None, contact_offset=0.0):
    """Read a CSV export, skipping any free-text lines before the column header, or an Aurora
    Scientific DMC data file (:mod:`huntcrossley.aurora_dmc`: its volts scaled by its own
    calibration, its time the sample number over its sample frequency).

    The fields may be separated by any of :data:`DELIMITERS`; with ";" or tabs, a number may have a
    comma for its decimal point.

    Parameters
    ----------
    path : str or Path
        A regular file of UTF-8 text (module docstring for the limits on its size).
    time_col, position_col, force_col, rate_col : str, optional
        Column names (with or without their unit in brackets). By default the first column not
        named for another role called time, compression/depth/position/displacement, load/force,
        and (optional) one of :data:`RATE_NAMES` (:func:`huntcrossley.columns.pick_columns`: one
        column for two roles, or a used one whose name the header repeats, is refused).
    position_unit : {"m", "cm", "mm", "um", "nm"}, optional
        Unit of the position (and rate, per second) column; default the unit in its header, else m.
    time_unit : {"s", "ms", "us", "ns", "min", "h"}, optional
        Unit of the time column; default the unit in its header, else s.
    force_unit : {"N", "kN", "mN", "uN"}, optional
        Unit of the force column (case ignored but for ``MN``, refused); default its header's, else N.
        A unit given that contradicts the header's is refused, as is a header's unit this does not
        read when none is given.
    contact_offset : float or Length
        Position of the surface, in metres (or a :class:`Length`): depth = position - offset.

    Returns
    -------
    Record
    """
    path = _regular_file(path)
    try:
        raw = path.open("rb")
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    with raw:
        refuse_wide_text(path, raw.read(4096))
        raw.seek(0)
        # bytes that are not UTF-8 read as lone surrogates: a free-text line may hold them (an
        # operator's name in Latin-1), the header and the data may not (not_utf8)
        fh = TextIOWrapper(raw, newline="", encoding="utf-8-sig", errors="surrogateescape")
        lines = text_lines(path, fh)
        opening = list(itertools.islice(lines, MAX_PREAMBLE_LINES + 2))
        dmc = dmc_calibration(path, [shown(line) for line in opening], UNITS, FORCE_UNITS)
        if dmc is not None:
            if time_col is not None or time_unit is not None or rate_col is not None:
                raise InputError(f"{path} is an Aurora DMC data file: its time is the sample number "
                                 "over the sample frequency and it has no rate channel")
            for name, role in ((position_col, "position"), (force_col, "force")):
                if name in dmc["channels"]:  # the other role's default channel: say its unit is wrong
                    dmc_unit(path, dmc, name, role)
            time_col, position_col, force_col = ("Sample", position_col or dmc["position"],
                                                 force_col or dmc["force"])
            # the data's header follows this line; blank the preamble (its calibration rows would
            # read as a header), keeping the line numbers
            opening = ["\n"] * dmc["data_line"] + opening[dmc["data_line"]:]
        delimiter = delimiter_of(opening)
        reader = reader_of(itertools.chain(opening, lines), delimiter)
        header, first, columns = read_header(path, reader)
        roles = pick_columns(header, {"time": time_col, "position": position_col, "force": force_col,
                                      "rate": rate_col})
        it, ip, ifo, ir = (roles.get(role) for role in ("time", "position", "force", "rate"))
        ins = nanoseconds_of(header, it)  # a ROS stamp's nanoseconds, beside its whole seconds
        cols = [c for c in (it, ip, ifo, ir, ins) if c is not None]
        data = _read_rows(path, reader, header, cols, first, decimal_comma=delimiter != ",")
    if dmc is not None:  # volts to the channels' units, and the sample number to seconds
        data, header = dmc_scaled(path, dmc, data, [header[c].strip() for c in cols])
        it, ip, ifo = 0, 1, 2
    unit = position_unit_of(header[ip], position_unit)
    scale = UNITS[unit]
    t = (data[0] + 1e-9 * data[-1] if ins is not None else data[0]) * column_scale(header[it], TIME_UNITS,
                                                                                  "time", time_unit)
    check_time(t, path)
    d = data[1] * scale - metres(contact_offset, unit, "contact offset")
    force = data[2] * column_scale(header[ifo], FORCE_UNITS, "force", force_unit)
    unnamed = tuple(role for role, c, units, given in (("time", it, TIME_UNITS, time_unit),
                                                       ("position", ip, UNITS, position_unit),
                                                       ("force", ifo, FORCE_UNITS, force_unit))
                    if given is None and unit_of(header[c], units) is None)
    names = {"time": header[it].strip(), "position": header[ip].strip(), "force": header[ifo].strip()}
    if ir is not None:
        names["rate"] = header[ir].strip()
    rate = data[3] * rate_scale(header[ir], unit) if ir is not None else None
    dd, derived, estimate = _with_rate(t, d, rate)
    return Record(t=t, d=d, dd=dd, force=force, source=str(path), columns=names, rate_derived=derived,
                  position_unit=unit, rate_estimate=estimate, unnamed=() if dmc is not None else unnamed)


def _read_rows(path, reader, header, cols, first, decimal_comma=False):
    """The numeric columns ``cols`` of every data row, as arrays (``decimal_comma``: a number may
    have a comma for its decimal point)."""
    out = [array("d") for _ in cols]
    names = [header[c].strip() for c in cols]

    def take(line, row):
        if not fits(row, header):
            raise InputError(f"{path}: line {line} has {len(row)} fields, the header has {len(header)}")
        for j, c in enumerate(cols):
            cell = row[c].strip()
            try:
                v = float(cell.replace(",", ".") if decimal_comma else cell)
            except ValueError:
                if not_utf8(cell):
                    raise InputError(f"{path}: line {line} is not UTF-8 text; save the file as "
                                     "UTF-8") from None
                raise InputError(f"{path}: line {line}, column {names[j]!r}: " + (
                    f"not a number: {cell[:40]!r}" if cell else "empty (a log merged from streams "
                    "sampled apart leaves cells empty: resample them onto one time base)")) from None
            if not math.isfinite(v):
                raise InputError(f"{path}: line {line}, column {names[j]!r}: {cell or 'empty'}")
            out[j].append(v)

    take(*first)
    rows = 1
    try:
        for row in reader:
            if not any(c.strip() for c in row):
                continue
            rows += 1
            if rows > MAX_ROWS:
                raise InputError(f"{path} has more than {MAX_ROWS:,} data rows; split the record")
            take(reader.line_num, row)
    except csv.Error as exc:
        raise InputError(f"{path}: line {reader.line_num}: {exc}") from None
    return [np.frombuffer(a, dtype=float) if len(a) else np.empty(0) for a in out]


def read_bag(path, *, force_topic, position_topic, axis="z", position_unit="m", contact_offset=0.0,
             sign=1.0):
    """Read a ROS 1 (``.bag``) or ROS 2 (folder or ``.db3``/``.mcap``) bag with the ``rosbags`` package.

    The force is the ``axis`` component of ``geometry_msgs/WrenchStamped.wrench.force`` times
    ``sign``; the position is the ``axis`` component of a ``geometry_msgs/PointStamped`` (``point``)
    or ``PoseStamped`` (``pose.position``) topic, on the header stamps (not the recording times)
    of the slower of the two (the position's when it is sampled more than 1.5 times less often,
    else the force's), the other linearly interpolated there. Samples outside the other topic's
    time span are dropped. ``contact_offset`` is in metres, or a :class:`Length`. The two topics must differ;
    a ``.db3`` or ``.mcap`` file is read with the ``metadata.yaml`` of its folder.
    """
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise InputError("reading bags needs the optional 'rosbags' package: pip install "
                         "'huntcrossley[ros]'") from None
    path = Path(path)
    if not path.exists():
        raise InputError(f"no such file: {path}")
    if force_topic == position_topic:  # else every message would be read as both force and position
        raise InputError(f"{path}: {force_topic!r} is given as both the force and the position topic; "
                         "each needs a topic of its own")
    _check_bag(path)
    if axis not in ("x", "y", "z"):
        raise InputError(f"axis must be x, y or z, got {axis!r}")
    if position_unit not in UNITS:
        raise InputError(f"position unit must be one of {', '.join(UNITS)}, got {position_unit!r}")
    target = path.parent if path.suffix in (".db3", ".mcap") else path
    series = {force_topic: (array("d"), array("d")), position_topic: (array("d"), array("d"))}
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
                    if not hasattr(msg, "wrench"):
                        raise InputError(f"{path}: force topic {conn.topic!r} ({conn.msgtype}) has no "
                                         "wrench; it must be a geometry_msgs/WrenchStamped topic")
                    value = getattr(msg.wrench.force, axis)
                elif hasattr(msg, "point"):
                    value = getattr(msg.point, axis)
                elif hasattr(msg, "pose"):
                    value = getattr(msg.pose.position, axis)
                else:
                    raise InputError(f"{path}: topic {conn.topic!r} ({conn.msgtype}) has no point or pose")
                series[conn.topic][0].append(stamp)
                series[conn.topic][1].append(value)
                if len(series[conn.topic][0]) > MAX_ROWS:
                    raise InputError(f"{path}: topic {conn.topic!r} has more than {MAX_ROWS:,} "
                                     "messages; split the record")
    except InputError:
        raise
    except Exception as exc:  # rosbags raises its own types for unreadable bags
        raise InputError(f"{path}: cannot read bag: {_first_line(exc)}") from None
    tf, f = (np.frombuffer(v, dtype=float) for v in series[force_topic])
    tp, p = (np.frombuffer(v, dtype=float) for v in series[position_topic])
    for name, tt in ((force_topic, tf), (position_topic, tp)):
        if len(tt) == 0:
            raise InputError(f"{path}: topic {name!r} has no messages")
        check_time(tt, path)
    # on the slower stream's stamps, the faster interpolated there: a position interpolated between
    # slower samples is piecewise linear, its rate a staircase, and it biased K, B and n
    if min(len(tp), len(tf)) > 1 and float(np.median(np.diff(tp))) > 1.5 * float(np.median(np.diff(tf))):
        keep = (tp >= tf[0]) & (tp <= tf[-1])
        t, f = tp[keep], np.interp(tp[keep], tf, f)
        pos = p[keep] * UNITS[position_unit]
    else:
        keep = (tf >= tp[0]) & (tf <= tp[-1])
        t, f = tf[keep], f[keep]
        pos = np.interp(t, tp, p) * UNITS[position_unit]
    if len(t) < 5:
        raise InputError(f"{path}: the force and position topics overlap in fewer than 5 samples")
    d = pos - metres(contact_offset, position_unit, "contact offset")
    t = t - t[0]
    check_time(t, path)
    dd, _, estimate = _with_rate(t, d)
    return Record(t=t, d=d, dd=dd, force=sign * f, source=str(path),
                  columns={"force": force_topic, "position": position_topic}, rate_derived=True,
                  position_unit=position_unit, rate_estimate=estimate)


def _first_line(exc):
    """The first line of ``exc``'s message, with the line and column of a YAML parser's error
    (whose message goes on to quote the file over several lines)."""
    text = str(exc).strip() or type(exc).__name__
    first = text.splitlines()[0]
    where = re.search(r"line (\d+), column (\d+)", text)
    return first + (f" (line {where[1]}, column {where[2]})" if where and where[0] not in first else "")


def _check_bag(path):
    """Refuse, before the bag reader opens it, a bag that is not a regular file of at most
    :data:`MAX_FILE_BYTES` beginning as its kind does (:data:`BAG_MAGIC`), or a ROS 2 bag folder
    whose ``metadata.yaml`` or storage files are not."""
    if path.is_dir():
        meta = path / "metadata.yaml"
        if not meta.is_file():
            raise InputError(f"{path}: a bag folder needs a metadata.yaml file")
        if meta.stat().st_size > MAX_METADATA_BYTES:
            raise InputError(f"{meta} is larger than {MAX_METADATA_BYTES >> 20} MiB; not a bag's metadata")
        storage = [p for p in sorted(path.iterdir()) if p.suffix in (".db3", ".mcap")]
        total = 0
        for p in storage:
            total += _check_bag_file(p)
        if total > MAX_FILE_BYTES:
            raise InputError(f"{path}: its storage files hold {total / 2**20:,.0f} MiB; bags of at most "
                             f"{MAX_FILE_BYTES >> 20:,} MiB are read")
        return
    _check_bag_file(path)
    if path.suffix in (".db3", ".mcap"):  # read as its folder, with the folder's metadata.yaml
        if not (path.parent / "metadata.yaml").is_file():
            raise InputError(f"{path}: a ROS 2 storage file is read with the metadata.yaml of the bag "
                             f"folder holding it, and {path.parent} has none; give the bag folder")
        _check_bag(path.parent)


def _check_bag_file(path):
    """The size of the bag file ``path``, after checking its kind and its first bytes."""
    from huntcrossley._files import open_regular

    _regular_file(path, "bag")
    magic = BAG_MAGIC.get(path.suffix)
    if magic is None:
        raise InputError(f"{path}: a bag is a .bag, .db3 or .mcap file, or a ROS 2 bag folder")
    with open_regular(path, "bag") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size > MAX_FILE_BYTES:
            raise InputError(f"{path} is {size / 2**20:,.0f} MiB; files of at most "
                             f"{MAX_FILE_BYTES >> 20:,} MiB are read")
        head = fh.read(len(magic))
    if head != magic:
        kind = {".bag": "ROS 1 bag", ".db3": "ROS 2 SQLite bag", ".mcap": "MCAP bag"}[path.suffix]
        raise InputError(f"{path}: not a {kind} (it does not begin as one)")
    return size


def concatenate(records):
    """Several records as one, each its own segment in time: every record's times shifted to begin
    100 median sample steps (the largest of the records') after the previous one ends, a gap at
    which :func:`huntcrossley.adequacy.diagnose` sees a new segment, so that no check runs across
    two records. Each keeps its own rate; the rate estimate reported is the least accurate one.
    Records sampled at rates more than twofold apart are refused (the segments would not show)."""
    if not records:
        raise InputError("no record to concatenate")
    if not all(isinstance(r, Record) for r in records):
        raise InputError("concatenate takes Records (huntcrossley.io.Record), as load returns them")
    steps = [float(np.median(np.diff(r.t))) for r in records if len(r.t) > 1]
    if steps and max(steps) > 2.0 * min(steps):
        # the adequacy checks split a record where a step exceeds 5 of its median steps: a slower
        # record's every step would read as a gap
        raise InputError(f"the records are sampled at different rates (every {min(steps):.3g} s to "
                         f"every {max(steps):.3g} s): fit them separately, or resample them alike")
    gap = 100.0 * max(steps, default=1.0)
    times, start = [], 0.0
    for r in records:
        times.append(r.t - r.t[0] + start)
        start = float(times[-1][-1]) + gap
    estimates = [r.rate_estimate for r in records if r.rate_estimate is not None]
    worst = min(estimates, key=lambda e: (e.trusted, -e.error if math.isfinite(e.error) else -math.inf),
                default=None)
    units = {r.position_unit for r in records}
    return Record(t=np.concatenate(times), d=np.concatenate([r.d for r in records]),
                  dd=np.concatenate([r.dd for r in records]),
                  force=np.concatenate([r.force for r in records]),
                  source=" + ".join(r.source for r in records),
                  columns={k: v for k, v in records[0].columns.items()  # the names all the files share
                           if all(r.columns.get(k) == v for r in records)},
                  rate_derived=any(r.rate_derived for r in records),
                  position_unit=units.pop() if len(units) == 1 else "m", rate_estimate=worst,
                  unnamed=tuple(sorted({role for r in records for role in r.unnamed})))


def load(path, **options):
    """Read ``path`` as a bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag folder) or as CSV; an
    option of the other kind (a topic for a CSV file, a column for a bag) is refused, not ignored."""
    if not isinstance(path, str | os.PathLike):
        raise InputError(f"a path must be a file name, got {path!r}")
    bag_keys = {"force_topic", "position_topic", "axis", "position_unit", "contact_offset", "sign"}
    csv_keys = {"time_col", "position_col", "force_col", "rate_col", "position_unit", "time_unit",
                "force_unit", "contact_offset"}
    unknown = sorted(set(options) - csv_keys - bag_keys)
    if unknown:
        raise InputError(f"load has no option {unknown[0]!r}; it takes "
                         f"{', '.join(sorted(csv_keys | bag_keys))}")
    p = Path(path)
    bag = is_bag(p)
    own = bag_keys if bag else csv_keys
    other = sorted(k for k, v in options.items() if v is not None and k not in own)
    if other:  # an option of the other kind of file would be ignored
        flags = ", ".join("--" + k.replace("_", "-") for k in other)
        flags = " and ".join(flags.rsplit(", ", 1))
        raise InputError(f"{p}: {flags} appl{'ies' if len(other) == 1 else 'y'} to "
                         f"{'CSV files' if bag else 'bags'} only")
    if bag:
        if not p.exists():
            raise InputError(f"no such file: {p}")
        missing = [k for k in ("force_topic", "position_topic") if not options.get(k)]
        if missing:
            raise InputError(f"{p} is a bag: give --{missing[0].replace('_', '-')}")
        return read_bag(p, **{k: v for k, v in options.items() if v is not None})
    return read_csv(p, **{k: v for k, v in options.items() if v is not None})


def is_bag(path):
    """Whether :func:`load` reads ``path`` as a bag: a ``.bag``, ``.db3`` or ``.mcap`` file, or a
    folder with a ``metadata.yaml`` (a ROS 2 bag)."""
    path = Path(path)
    return path.suffix in (".bag", ".db3", ".mcap") or (path.is_dir() and (path / "metadata.yaml").exists())
