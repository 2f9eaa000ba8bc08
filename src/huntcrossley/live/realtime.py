"""Clocks and the paced 1 kHz loop of the live processes.

Clock. Each process reads ``time.monotonic()`` (Linux: CLOCK_MONOTONIC), shared by every
process on one host; :class:`Clock` adds an offset, which is how a test makes a follower behave
as if it ran on another host. Across hosts the master estimates the offset of the follower's
clock by ping-pong (:func:`estimate_offset`, NTP's estimator): it sends its time ``t0``, the
follower answers with its own time ``t_f``, the answer arrives at ``t1``; the offset is
``t_f - (t0 + t1) / 2``, taken from the exchange with the shortest round trip, and is right to
within half that round trip if the two directions take equally long. The master then starts both
sides at one instant (its ``T0`` and the follower's ``T0 + offset``), so that both sides' run
times, which every data packet carries as its send time, are one time base: a receiver measures
each packet's one-way delay as its arrival run time minus its send time, and the Smith predictor's
model age and the master's fade use that measurement, not an assumed delay.

Pacing. Period ``k`` starts at ``T0 + k dt``. :class:`Pacer` sleeps until ``spin`` s before it
and busy-waits the rest (a sleep alone overshoots by 50-100 us or more on a loaded machine), then
records when the period really started; the caller records when its work ended. A period whose
work ends after the next period's start missed its deadline; the loop never skips a period (the
components integrate one fixed ``dt`` per call), it runs late ones at once until it has caught up.
"""

from __future__ import annotations

import os
import time

import numpy as np

__all__ = ["Clock", "Pacer", "estimate_offset", "realtime_priority", "restore_scheduling", "scheduling",
           "timing_metrics"]

#: the SCHED_FIFO priority a live process asks for (1-99; low, so that the kernel's own real-time
#: threads come first)
PRIORITY = 10


def realtime_priority(priority=PRIORITY):
    """Ask for the real-time scheduling class SCHED_FIFO, as a 1 kHz device loop is run on a lab
    machine, so that other work on the machine does not preempt the loop; True if granted (it
    needs CAP_SYS_NICE or an rtprio limit), False otherwise, and the loop runs as it is. The
    loop sleeps most of each period, and Linux keeps 5 % of every second for other tasks
    (``sched_rt_runtime_us``), so the machine stays responsive."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return True
    except (AttributeError, OSError):
        return False


def scheduling():
    """The calling process's scheduling policy and parameters (None where the OS has none), so
    that a side run in-process can leave the process as it found it."""
    try:
        return os.sched_getscheduler(0), os.sched_getparam(0)
    except (AttributeError, OSError):
        return None


def restore_scheduling(saved):
    """Undo :func:`realtime_priority`: back to what :func:`scheduling` saved."""
    if saved is not None:
        try:
            os.sched_setscheduler(0, *saved)
        except OSError:
            pass


class Clock:
    """``time.monotonic()`` plus ``offset`` s (a test's stand-in for another host's clock); with
    ``realtime_minus_monotonic``, the difference to CLOCK_REALTIME (kernel receive stamps are
    in it), sampled once."""

    def __init__(self, offset=0.0):
        self.offset = float(offset)
        self.realtime_minus_monotonic = time.time() - time.monotonic()

    def __call__(self):
        return time.monotonic() + self.offset

    def from_realtime(self, stamp):
        """A kernel (CLOCK_REALTIME) time stamp on this clock."""
        return stamp - self.realtime_minus_monotonic + self.offset


def estimate_offset(samples):
    """The offset of a peer's clock and its uncertainty from ping-pong ``samples`` of
    ``(t0, t_peer, t1)`` (module docstring): ``(offset, round_trip)`` of the exchange with the
    shortest round trip ``t1 - t0``.

    Examples
    --------
    >>> estimate_offset([(0.0, 5.0006, 0.001), (1.0, 6.0002, 1.0004)])
    (5.0, 0.0004)
    """
    if not samples:
        raise ValueError("no ping-pong exchange completed")
    t0, tp, t1 = min(samples, key=lambda s: s[2] - s[0])
    return round(tp - (t0 + t1) / 2, 12), round(t1 - t0, 12)


class Pacer:
    """Start of each control period at ``start + k dt`` on ``clock`` (module docstring).

    Parameters
    ----------
    clock : callable
        Time in seconds.
    start : float
        When period 0 starts, on ``clock``.
    dt : float
        The control period (s).
    spin : float
        The last part of the wait spent busy-waiting (s).
    """

    def __init__(self, clock, start, dt, spin=3e-4):
        self.clock, self.start, self.dt, self.spin = clock, float(start), float(dt), float(spin)

    def wait(self, k):
        """Wait for period ``k``; returns the time it really starts (never before its due time)."""
        due = self.start + k * self.dt
        now = self.clock()
        if due - now > self.spin:
            time.sleep(due - now - self.spin)
        now = self.clock()
        while now < due:
            now = self.clock()
        return now


def timing_metrics(starts, ends, start, dt):
    """The timing of ``len(starts)`` periods that started at ``starts`` and ended their work at
    ``ends`` (same clock, period 0 due at ``start``): ``deadline_miss_fraction`` (work ending
    after the next period's due time), ``period_jitter_p99_ms`` (99th percentile of
    ``|start_k - start_(k-1) - dt|``), ``start_lateness_p99_ms`` (of ``start_k - due_k``),
    ``work_p99_ms`` and ``work_max_ms``."""
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    n = len(starts)
    if n == 0:
        return {"periods": 0, "deadline_miss_fraction": None, "deadline_misses": 0,
                "period_jitter_p99_ms": None, "start_lateness_p99_ms": None, "work_p99_ms": None,
                "work_max_ms": None}
    due = start + dt * np.arange(n)
    misses = int(np.count_nonzero(ends > due + dt))
    jitter = np.abs(np.diff(starts) - dt)
    work = ends - starts
    return {"periods": n, "deadline_miss_fraction": misses / n, "deadline_misses": misses,
            "period_jitter_p99_ms": float(1e3 * np.percentile(jitter, 99)) if jitter.size else 0.0,
            "start_lateness_p99_ms": float(1e3 * np.percentile(starts - due, 99)),
            "work_p99_ms": float(1e3 * np.percentile(work, 99)),
            "work_max_ms": float(1e3 * work.max())}
