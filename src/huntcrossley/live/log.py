"""The per-period logs of the live processes: written as they run, finished atomically, read back.

Each side writes one CSV row per control period: ``k``, the testbed's signal columns
(:data:`~huntcrossley.teleop.signals.SIGNALS`; the other side's columns are ``nan``) and

=============  ==================================================================================
column         meaning
=============  ==================================================================================
held_seq       sequence number of the packet the side holds after this period's receive (-1: none)
rx             data packets received this period (late ones included)
rx_late        of those, the ones older than the packet held (dropped)
t_start        when the period really started, s after period 0 was due
t_end          when its work ended (s, same origin)
miss           1 if the work ended after the next period was due
fade           the master's silent-peer fade, 0 (none) to 1 (zero force); 0 at the follower
model_0...     the follower's estimate after the period, as a model vector (follower only)
=============  ==================================================================================

While the run goes on the rows go to ``NAME.partial``, flushed to the operating system at least
every second (a crash loses at most the last second; the partial file stays readable); at the end
the file is synced and renamed to ``NAME`` (atomic on POSIX), so ``NAME`` is only ever a complete
log. The follower's log is what ``huntcrossley fit`` reads (its contact is ``x_f`` against
``F_e``, rate ``v_f``, surface ``x_e``)::

    huntcrossley fit follower.csv --position-col x_f --force-col F_e --rate-col v_f --contact-offset 10mm

and :func:`read_run` joins the two logs into a :class:`~huntcrossley.teleop.loop.TeleopRun`, which
the teleoperation figures draw, on the channels the run realised (:func:`realised_schedules`: the
held-packet columns as channel schedules, which the offline replay of :mod:`huntcrossley.live.run`
consumes too).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from huntcrossley._validate import InputError
from huntcrossley.teleop.channel import Schedule
from huntcrossley.teleop.signals import SIGNALS

__all__ = ["EXTRA", "LogWriter", "columns", "echoed_held", "held_schedule", "read_log", "read_run",
           "realised_schedules"]

#: columns after the signals (module docstring)
EXTRA = ("held_seq", "rx", "rx_late", "t_start", "t_end", "miss", "fade")
#: how often the rows are handed to the operating system (s)
FLUSH_EVERY = 1.0


def columns(model_length=0):
    """The log's columns: ``k``, the signals, :data:`EXTRA`, ``model_length`` model columns."""
    return ("k", *SIGNALS, *EXTRA, *(f"model_{i}" for i in range(model_length)))


class LogWriter:
    """Rows of a log (module docstring), formatted one at a time (a few microseconds, inside the
    control period) and written every :data:`FLUSH_EVERY` s.

    Parameters
    ----------
    path : Path
        The finished log's name.
    header : tuple of str
        Column names.
    comments : list of str
        Lines written first, each prefixed with ``# ``.
    """

    def __init__(self, path, header, comments=()):
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        try:
            self._fh = open(self.partial, "w", encoding="utf-8", newline="")
        except OSError as exc:
            raise InputError(f"cannot write {self.partial}: {exc.strerror}") from None
        for line in comments:
            self._fh.write(f"# {line}\n")
        self._fh.write(",".join(header) + "\n")
        self._fh.flush()
        self._format = ",".join(["%.12g"] * len(header)) + "\n"
        self._lines = []
        self._flushed = time.monotonic()
        self.rows = 0

    def add(self, values):
        """Format one row (a sequence of as many numbers as columns)."""
        self._lines.append(self._format % tuple(values))
        self.rows += 1

    def maybe_flush(self, now=None):
        """Write the rows formatted so far if :data:`FLUSH_EVERY` s have passed since the last
        write; returns whether it wrote."""
        now = time.monotonic() if now is None else now
        if now - self._flushed < FLUSH_EVERY:
            return False
        self.flush()
        self._flushed = now
        return True

    def flush(self):
        if self._lines:
            self._fh.write("".join(self._lines))
            self._lines.clear()
        self._fh.flush()

    def finish(self):
        """Write the rest, sync and rename onto :attr:`path`; returns it."""
        if self._fh.closed:
            return self.path
        self.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        os.replace(self.partial, self.path)
        return self.path


def read_log(path):
    """A log as ``(names, rows)``: its column names and a float array of its rows (a finished log
    or a ``.partial`` one; a last line cut short by a crash is skipped)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such log: {path}")
    names, rows = None, []
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            if line.startswith("#") or not line.strip():
                continue
            if names is None:
                names = line.strip().split(",")
                continue
            if not line.endswith("\n"):
                break  # the write a crash cut short
            cells = line.split(",")
            if len(cells) != len(names):
                raise InputError(f"{path}: a row of {len(cells)} fields, the header has {len(names)}")
            rows.append([float(c) for c in cells])
    if names is None:
        raise InputError(f"{path}: no header")
    return tuple(names), np.array(rows, dtype=float).reshape(len(rows), len(names))


def read_run(master_log, follower_log, setup, schedules=()):
    """The two logs of a live run joined period by period (on ``k``) into a
    :class:`~huntcrossley.teleop.loop.TeleopRun` (master columns from the master's log, follower
    columns and the estimates from the follower's, the channels as realised,
    :func:`realised_schedules`, unless ``schedules`` are given), for the
    teleoperation figures and metrics."""
    from huntcrossley.model.contact import HuntCrossley
    from huntcrossley.teleop.loop import TeleopRun
    from huntcrossley.teleop.signals import COL

    m_names, m_rows = read_log(master_log)
    f_names, f_rows = read_log(follower_log)
    m_col = {n: i for i, n in enumerate(m_names)}
    f_col = {n: i for i, n in enumerate(f_names)}
    steps = min(len(m_rows), len(f_rows))
    for rows, col, name in ((m_rows, m_col, master_log), (f_rows, f_col, follower_log)):
        if not np.array_equal(rows[:steps, col["k"]], np.arange(steps)):
            raise InputError(f"{name}: periods are not 0, 1, 2, ...")
    follower_signals = ("x_f", "v_f", "r", "F_e", "F_hat_follower", "lambda_min", "u_f", "surface",
                        "age_fwd")
    sig = m_rows[:steps, [m_col[n] for n in SIGNALS]].copy()
    for n in follower_signals:
        sig[:, COL[n]] = f_rows[:steps, f_col[n]]
    model_cols = [i for n, i in f_col.items() if n.startswith("model_")]
    models = f_rows[:steps][:, model_cols]
    theta_true = setup.basis.project(HuntCrossley(setup.K, setup.B, setup.n))
    gains = setup.gains
    if not schedules:
        schedules = realised_schedules(master_log, follower_log)[:2]
    received = np.zeros((2, 2), dtype=np.int64)
    for i, (rows, col) in enumerate(((f_rows, f_col), (m_rows, m_col))):
        held = rows[:steps, col["held_seq"]]
        received[i] = (np.count_nonzero(np.diff(np.concatenate([[-1.0], held])) > 0),
                       int(np.sum(rows[:steps, col["rx_late"]])))
    return TeleopRun(setup=setup.with_(duration=max(steps, 1) * setup.dt), gains=gains, signals=sig,
                     models=models, theta_true=theta_true, theta_prior=setup.prior_scale * theta_true,
                     completed=steps == int(round(setup.duration / setup.dt)),
                     schedules=tuple(schedules), received=received)


def held_schedule(held, periods, dt):
    """The :class:`~huntcrossley.teleop.channel.Schedule` that makes a receiver hold, after each
    period ``k``, the packet ``held[k]`` (-1: none) as the live receiver did: packet ``j`` arrives
    in the first period it was held, and every packet never held is lost (a packet the receiver
    never held changed nothing there). Packets are sent one per period."""
    held = np.asarray(held, dtype=float)[:periods]
    arrival = np.full(periods, np.inf)
    previous = -1.0
    for k, h in enumerate(held):
        if h >= 0 and h != previous and h < periods and not math.isfinite(arrival[int(h)]):
            arrival[int(h)] = max(k, int(h)) * dt
        previous = h
    return Schedule(np.arange(periods) * dt, arrival)


def echoed_held(echoes, periods, dt):
    """The follower's held forward packet per period, as the master sees it in the echoes of the
    backward packets it received (``(seq, echo_time)`` pairs): exact for every period whose
    backward packet arrived; for one that was lost, the held packet is taken to have advanced one
    per period from the last known, up to the next known."""
    held = np.full(periods, np.nan)
    for seq, echo in np.asarray(echoes).reshape(-1, 2):
        j = int(seq)
        if 0 <= j < periods:
            held[j] = round(echo / dt) if math.isfinite(echo) else -1.0
    known = np.flatnonzero(np.isfinite(held))
    last, last_k = -1.0, -1
    for k in range(periods):
        if np.isfinite(held[k]):
            last, last_k = held[k], k
            continue
        nxt = known[np.searchsorted(known, k)] if np.searchsorted(known, k) < known.size else None
        guess = last + (k - last_k) if last >= 0 else -1.0
        held[k] = min(guess, held[nxt]) if nxt is not None else guess
    return held


def realised_schedules(master_log, follower_log=None, echoes=None):
    """The forward and backward schedules of a live run, from the held-packet columns of its logs
    (:func:`held_schedule`); without the follower's log the forward one comes from the master's
    ``echoes`` (:func:`echoed_held`). Returns ``(forward, backward, periods, dt)``."""
    names, rows = read_log(master_log)
    col = {n: i for i, n in enumerate(names)}
    t = rows[:, col["t"]]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1e-3
    periods = len(rows)
    if follower_log is not None:
        f_names, f_rows = read_log(follower_log)
        periods = min(periods, len(f_rows))
        f_held = f_rows[:periods, f_names.index("held_seq")]
    else:
        f_held = echoed_held(echoes if echoes is not None else np.zeros((0, 2)), periods, dt)
    forward = held_schedule(f_held, periods, dt)
    backward = held_schedule(rows[:periods, col["held_seq"]], periods, dt)
    return forward, backward, periods, dt
