"""How a teleoperation run ended, in one word and in words: :func:`outcome`.

=================  ================================================================================
status             meaning
=================  ================================================================================
``ok``             the run completed and the hand-over to the received estimate completed
                   (the blend above 0.99 before the end), and the rendered force then met the
                   environment's (RMS error within :data:`ACCURACY` of its RMS, over the last
                   2 s of the run, after the hand-over)
``inaccurate``     the hand-over completed, but the rendered force then missed the environment's
                   by more than that: the follower's estimate met its tolerance on the states it
                   visited, not on the master's (which parameter is off, and by how much)
``diverged``       the follower's step stopped being finite: the record is cut short (what ran
                   away, and when, is in the reason)
``no hand-over``   the run completed, but the follower's estimate never met the hand-over
                   tolerance (why: how close the force error came and when, whether it was still
                   coming down at the end, which parameter is off and by how much)
``incomplete``     the run completed, but too soon for the hand-over: no estimate reached the
                   master, or the tolerance was met but the blend had not completed by the end
=================  ================================================================================

``environment_force_rms`` is the RMS of the environment's force at the master over the last 2 s,
the scale to judge ``force_mse_last_2s`` by. Plain NumPy on a run's record; the hand-over
criterion is recomputed from the record as the follower evaluates it
(:mod:`huntcrossley.teleop.follower`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STATUSES", "delay_words", "outcome"]

STATUSES = ("ok", "inaccurate", "diverged", "no hand-over", "incomplete")

#: the largest RMS error of the rendered force after the hand-over, over the last 2 s, as a
#: fraction of the environment's RMS force there, for a run to be ``ok``
ACCURACY = 0.05


def outcome(run):
    """``{"status", "status_reason", "environment_force_rms"}`` of a
    :class:`~huntcrossley.teleop.loop.TeleopRun` (module docstring)."""
    status, reason = _status(run)
    return {"status": status, "status_reason": reason,
            "environment_force_rms": _last2_rms(run)}


def _last2_rms(run):
    t = run.t
    if not len(t):
        return None
    f = run.F_env_master[t >= t[-1] - 2.0]
    return float(math.sqrt(np.mean(f**2))) if f.size else None


def _status(run):
    s = run.setup
    if not run.completed or not len(run.t) or not np.all(np.isfinite(run.signals[-1, :3])):
        return "diverged", _diverged(run)
    done = run.alpha > 0.99
    if done.any():
        at = f"hand-over completed at {float(run.t[np.argmax(done)]):.2f} s"
        judged = done & (run.t >= run.t[-1] - 2.0)
        if not judged.any():
            judged = done
        env = run.F_env_master[judged]
        err = float(np.sqrt(np.mean((run.F_render[judged] - env) ** 2)))
        scale = float(np.sqrt(np.mean(env**2)))
        if not err <= ACCURACY * scale:  # NaN too
            off = _parameter_error(run)
            return "inaccurate", (
                f"the {at}, but over the last {_span(run, judged):.2g} s the rendered force missed "
                f"the environment's by {err:.3g} N RMS, {100 * err / scale:.3g} % of its "
                f"{scale:.3g} N RMS (more than {100 * ACCURACY:g} %): the follower's estimate met "
                "its tolerance on the states it visited, not on the master's"
                + (f"; at the end {off}" if off and not off.startswith("every") else ""))
        return "ok", at
    start = run.handover_start
    if start is not None:
        return "incomplete", (f"the hand-over began at {start:.2f} s but the blend had not "
                              f"completed by the end of the {s.duration:g} s run")
    ready = ready_time(run)
    if run.received is not None and run.received[1, 0] == 0:
        return "incomplete", (f"no estimate reached the master in {s.duration:g} s "
                              f"({delay_words(run, 1)})")
    if ready is not None:
        return "incomplete", (f"the estimate met the tolerance at the follower at {ready:.2f} s, "
                              f"too late for the hand-over to reach the master and complete "
                              f"within the {s.duration:g} s run")
    return "no hand-over", _never_met(run)


def delay_words(run, direction):
    """Why no packet arrived in one direction (0 forward, 1 backward) of ``run``, in words: the
    delays its channel realised (a constant delay, or their range where jitter or reordering made
    them differ; a delay trace's shortest), or that every packet was lost."""
    s = run.setup
    nominal = s.delays[direction] * s.dt
    schedules = getattr(run, "schedules", ()) or ()
    if len(schedules) <= direction:
        return f"one-way delay {nominal:g} s"
    delays = schedules[direction].arrival_time - schedules[direction].send_time
    delays = delays[np.isfinite(delays)]
    if s.delay_trace:  # its delays replace the round trip, which is not to be quoted
        if not delays.size:
            return "the delay trace delivered no packet: every packet was lost"
        return f"the delay trace's shortest delay is {delays.min():g} s"
    if not delays.size:
        return f"every one of the {len(schedules[direction])} packets was lost"
    if np.ptp(delays) < 0.5 * s.dt:
        return f"one-way delay {delays.min():g} s"
    return f"one-way delays {delays.min():g} to {delays.max():g} s (nominal {nominal:g} s)"


def _span(run, mask):
    """Seconds covered by ``mask``'s samples."""
    return float(np.count_nonzero(mask)) * run.setup.dt


def _diverged(run):
    s = run.setup
    t_end = float(run.t[-1]) if len(run.t) else 0.0
    if not len(run.t):
        return "the follower's first step was not finite"
    depth = 1e3 * (float(run.x_f[-1]) - s.x_e)
    what = [f"follower {depth:.4g} mm past the surface" if depth > 0 else
            f"follower {-depth:.4g} mm off the surface",
            f"at {float(run.v_f[-1]):.3g} m/s"]
    fe = run.F_e[-1]
    if np.isfinite(fe):
        what.append(f"contact force {fe:.4g} N")
    u = run.u_f[-1]
    if np.isfinite(u):
        what.append(f"control force {u:.4g} N")
    basis = 2.0 / s.n_delta
    if depth > 1e3 * basis:
        what.append(f"beyond the Chebyshev basis's {1e3 * basis:g} mm range")
    who = "GuAPE's" if s.estimator == "guape" else f"the {s.estimator} follower's"
    return (f"the follower ran away: {', '.join(what)} at {t_end:.3f} s, where {who} next step was "
            f"no longer finite (record cut short, {t_end + s.dt:.3f} of {s.duration:g} s)")


def _window_rms(run):
    """The follower's hand-over criterion per period: the RMS of the estimated minus the measured
    force over the last ``handover_window`` s, NaN where the window is not all in contact."""
    s = run.setup
    w = max(int(round(s.handover_window / s.dt)), 1)
    e2 = np.nan_to_num((run.F_hat_follower - run.F_e) ** 2, nan=np.inf)
    contact = (run.x_f > s.x_e).astype(float)
    if len(e2) < w:
        return np.full(len(e2), np.nan)
    c2 = np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(e2), e2, 0.0))])
    cc = np.concatenate([[0.0], np.cumsum(contact)])
    ci = np.concatenate([[0], np.cumsum(~np.isfinite(e2))])
    out = np.full(len(e2), np.nan)
    idx = np.arange(w - 1, len(e2))
    ok = (cc[idx + 1] - cc[idx + 1 - w] == w) & (ci[idx + 1] - ci[idx + 1 - w] == 0)
    out[idx[ok]] = np.sqrt(np.maximum(c2[idx + 1][ok] - c2[idx + 1 - w][ok], 0.0) / w)
    return out


def ready_time(run):
    """When the follower's estimate first met the hand-over tolerance (s), None if never."""
    rms = _window_rms(run)
    hit = np.flatnonzero(rms < run.setup.handover_tol)
    return float(run.t[hit[0]]) if hit.size else None


def _never_met(run):
    s = run.setup
    rms = _window_rms(run)
    tol = f"the {s.handover_tol:g} N tolerance"
    if not np.isfinite(rms).any():
        inside = float(np.mean(run.x_f > s.x_e)) * s.duration
        return (f"the estimate never met {tol}: the follower was never in contact for a whole "
                f"{s.handover_window:g} s window ({inside:.2g} s in contact in all)")
    at = int(np.nanargmin(rms))
    best = float(rms[at])
    contact = run.F_e[run.x_f > s.x_e]
    scale = float(np.sqrt(np.mean(contact**2))) if contact.size else math.nan
    text = (f"the estimate never met {tol}: the follower's force error (RMS over "
            f"{s.handover_window:g} s in contact) came down to {best:.3g} N at best, at "
            f"{run.t[at]:.2f} s, {best / s.handover_tol:.3g} times the tolerance")
    if np.isfinite(scale) and scale > 0:
        text += f" ({100 * best / scale:.2g} % of the {scale:.3g} N RMS contact force)"
    # still coming down: its best came in the last tenth, 10 % below all before, and it ended below
    # the ninth tenth's best (it swings with the operator's motion, so a trend, not its last value)
    earlier, ninth = rms[:int(0.9 * len(rms))], rms[int(0.8 * len(rms)):int(0.9 * len(rms))]
    if (at >= len(earlier) and np.isfinite(ninth).any() and best < 0.9 * float(np.nanmin(earlier))
            and rms[np.isfinite(rms)][-1] <= float(np.nanmin(ninth))):
        text += f"; it was still coming down at the end of the {s.duration:g} s run"
        if best <= 2.0 * s.handover_tol:
            text += " (a longer one may meet it)"
    off = _parameter_error(run)
    if off:
        text += "; at the end " + off
    return text


def _truth(run):
    """The material the estimate should reach (the final one), or None if the environment is not
    one Hunt-Crossley material."""
    s = run.setup
    if s.environment is not None or s.layer is not None or s.surface_motion is not None:
        return None
    return tuple(s.material_step[:3]) if s.material_step is not None else (s.K, s.B, s.n)


def _parameter_error(run):
    """Which parameter of the final estimate is furthest from the truth, and by how much."""
    truth = _truth(run)
    if truth is None or not len(run.models):
        return ""
    hat = run.theta_hat[-1]
    if run.model_kind == "hunt-crossley":
        names, true = ("K", "B", "n"), np.asarray(truth, dtype=float)
        hat = hat[:3]
    else:
        from huntcrossley.model.chebyshev import ChebyshevBasis
        from huntcrossley.model.contact import HuntCrossley

        s = run.setup
        true = ChebyshevBasis(terms=s.terms, n_delta=s.n_delta).project(HuntCrossley(*truth))
        names = [f"theta_{i + 1}" for i in range(len(true))]
    if not np.all(np.isfinite(hat)):
        return "the estimate is not finite"
    floor = 1e-3 * float(np.max(np.abs(true))) if len(true) else 0.0
    rel = np.abs(hat - true) / np.maximum(np.abs(true), floor)
    i = int(np.argmax(rel))
    if rel[i] < 1e-3:
        return (f"every parameter is within {100 * rel[i]:.2g} % of the truth: the tolerance is "
                "too tight for this material's forces (raise --handover-tol)")
    return f"{names[i]} is off by {100 * rel[i]:.3g} % ({hat[i]:.4g} against {true[i]:.4g})"
