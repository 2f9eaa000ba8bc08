"""Running the live teleoperator: ``live`` (follower, link and master on one host), the metrics,
and the offline replay of what the live channel did.

:func:`run_live` starts the follower, then the master (which starts the link), each a separate OS
process (``fork``) holding a key drawn for the run (every packet carries its MAC,
:mod:`huntcrossley.live.wire`), waits for their results, and tears everything down: when one of them ends or
dies the others are stopped (SIGINT, then SIGKILL if they do not end) and their logs finished;
Ctrl-C stops all of them the same way. Then it computes the metrics (:func:`metrics`), among them
``offline_force_mse``: the offline testbed (:func:`~huntcrossley.teleop.simulate_teleop`) run on
the same setup with the channel schedules the live run realised (:func:`realised_schedules`), so
that what the live system adds to the channel's delays shows as the difference between the two.
"""

from __future__ import annotations

import contextlib
import gc
import multiprocessing
import os
import secrets
import signal
import time
from pathlib import Path

import numpy as np

from huntcrossley._json import dumps
from huntcrossley._validate import InputError
from huntcrossley.live.log import echoed_held, held_schedule, realised_schedules
from huntcrossley.teleop.channel import Schedule

__all__ = ["echoed_held", "force_mse", "held_schedule", "metrics", "realised_schedules", "run_live"]

#: how long ``live`` waits for a side to start (s): the first run loads the compiled kernels
START_TIMEOUT = 120.0
#: how long a side is given to end by itself once the other has ended, then to end after SIGINT (s)
GRACE = 3.0


def force_mse(render, env_master, alpha):
    """The testbed's ``force_mse``: rendered minus the environment's force at the master, once
    the hand-over is complete (``alpha > 0.99``); None before."""
    done = np.asarray(alpha) > 0.99
    err = (np.asarray(render) - np.asarray(env_master))[done]
    return float(np.mean(err ** 2)) if err.size else None


def _overhead(delays, schedule):
    """Measured one-way delays beyond the emulated ones (s), per packet measured."""
    seq = delays[:, 0].astype(int)
    ok = seq < len(schedule)
    return delays[ok, 1] - schedule.delay[seq[ok]]


def _emulated(setup, emulated):
    from huntcrossley.teleop.loop import channels_for

    steps = int(round(setup.duration / setup.dt)) + 1
    if emulated:
        return channels_for(setup, steps)
    zero = Schedule(np.arange(steps) * setup.dt, np.arange(steps) * setup.dt)
    return zero, zero


def metrics(setup, master, follower=None):
    """The live run's metrics (docs/live.md) from the master's result (and the follower's, when
    known): timing, packets, one-way delays and their overhead beyond the emulated channel, the
    force error, and the offline replay's."""
    from huntcrossley.live.log import read_log
    from huntcrossley.teleop import simulate_teleop

    fwd_emulated, bwd_emulated = _emulated(setup, master.get("emulated", True))
    out = {"completed": bool(master.get("completed")) and (follower is None
                                                           or bool(follower.get("completed"))),
           "stop_reason": master.get("stop_reason")}
    timing = dict(master.get("timing") or {})
    out.update({k: timing.get(k) for k in ("deadline_miss_fraction", "period_jitter_p99_ms")})
    overhead = [_overhead(master["_delays"], bwd_emulated)] if "_delays" in master else []
    delays = [master["_delays"][:, 1]] if "_delays" in master else []
    if follower is not None and "_delays" in follower:
        overhead.append(_overhead(follower["_delays"], fwd_emulated))
        delays.append(follower["_delays"][:, 1])
        ft = follower.get("timing") or {}
        for key in ("deadline_miss_fraction", "period_jitter_p99_ms"):
            if ft.get(key) is not None and out[key] is not None:
                out[key] = max(out[key], ft[key])
    over = np.concatenate(overhead) if overhead else np.zeros(0)
    out["one_way_overhead_ms_p50"] = 1e3 * float(np.median(over)) if over.size else None
    out["one_way_overhead_ms_p99"] = 1e3 * float(np.percentile(over, 99)) if over.size else None
    out["packets"] = dict(master.get("packets") or {})
    out["render_limit"] = master.get("render_limit")
    out["fault"] = master.get("fault") or (follower or {}).get("fault")
    if "log" not in master:
        out.update(force_mse=None, offline_force_mse=None)
        return out
    names, rows = read_log(master["log"])
    col = {n: i for i, n in enumerate(names)}
    out["force_mse"] = force_mse(rows[:, col["F_render"]], rows[:, col["F_env_master"]],
                                 rows[:, col["alpha"]])
    fwd, bwd, periods, dt = realised_schedules(
        master["log"], follower.get("log") if follower else None, master.get("_echoes"))
    out["offline_force_mse"] = None
    out["render_max_difference_N"] = None
    if periods > 1:
        run = simulate_teleop(setup.with_(duration=periods * dt), schedules=(fwd, bwd),
                              monitor=False)
        n = min(len(run.t), periods)
        out["offline_force_mse"] = force_mse(run.F_render[:n], run.F_env_master[:n], run.alpha[:n])
        out["render_max_difference_N"] = float(np.max(np.abs(run.F_render[:n]
                                                             - rows[:n, col["F_render"]])))
        out["_offline"] = run
        from huntcrossley.teleop.outcome import outcome

        verdict = outcome(run)  # the replay's: the live run's own hand-over is in its log
        out["offline_status"], out["offline_status_reason"] = verdict["status"], verdict["status_reason"]
    out["periods"] = periods
    out["master"] = _public(master)
    if follower is not None:
        out["follower"] = _public(follower)
    return out


def _public(result):
    return {k: v for k, v in result.items() if not k.startswith("_")}


def _entry(fn, conn, kwargs, parent_ends):
    """A side's process: run ``fn`` and send its result (or its error) up the pipe.

    It first closes the parent's ends of every pipe it inherited through the fork, its own
    among them: holding its own pipe's other end, a side whose parent had died would block
    forever sending its result (the pipe would still have a reader, itself) instead of being
    told the pipe is broken."""
    from huntcrossley.live.sides import PeerError

    for end in parent_ends:
        end.close()
    try:
        result = fn(conn=conn, **kwargs)
        message = ("result", result)
    except (InputError, PeerError) as exc:
        message = ("error", str(exc))
    except KeyboardInterrupt:
        message = ("error", "interrupted")
    except Exception as exc:  # reported, not lost: the parent prints it  # noqa: BLE001
        message = ("error", f"{type(exc).__name__}: {exc}")
    with contextlib.suppress(OSError):  # the parent is gone: nobody to tell, the logs are written
        conn.send(message)


def run_live(setup=None, out="out", *, figures=True, follower_clock_offset=0.0, fault=None):
    """Follower, link and master on 127.0.0.1 as three processes (module docstring).

    Parameters
    ----------
    setup : TeleopSetup, optional
        The run (the channel to emulate: ``rtt``, ``jitter``, ``loss``, ``seed``; its
        ``duration``); the paper's by default.
    out : path
        Directory of the logs (``master.csv``, ``follower.csv``), ``live.json`` and the figures.
    figures : bool
        Draw Fig. 5 of the live run and of its offline replay.
    follower_clock_offset : float
        Added to the follower's clock, as if it ran on another host (the master estimates it).
    fault : (action, side, at), optional
        Fault injection for tests: ``action`` ``"kill"`` (SIGKILL) or ``"freeze"`` (SIGSTOP, then
        SIGCONT once the master has ended) applied to ``side`` (``"follower"`` or ``"master"``)
        ``at`` s after the session started.

    Returns
    -------
    dict
        The metrics (:func:`metrics`), with ``errors`` (side -> message) for a side that failed
        or died, and ``files``.
    """
    from huntcrossley._files import output_dir, write_text
    from huntcrossley.live.process import live_setup, warm
    from huntcrossley.live.sides import run_follower, run_master
    from huntcrossley.teleop.scale import for_material
    from huntcrossley.teleop.setup import TELEOP

    setup = live_setup(TELEOP.with_(rtt=0.4, duration=6.0) if setup is None else setup)
    setup = for_material(setup)  # both sides and the offline replay: the operator of its material
    out = output_dir(out)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C stops it, however started
    for name in ("master.csv", "follower.csv"):
        (out / name).unlink(missing_ok=True)
    # the sides' compiled code, compiled (or loaded from the cache) here once: the forked
    # processes inherit it instead of each compiling it beside the other's real-time loop
    warm(setup)
    ctx = multiprocessing.get_context("fork")
    sides = {}

    def start(name, fn, kwargs):
        mine, theirs = ctx.Pipe()
        parent_ends = [mine, *(side["conn"] for side in sides.values())]
        process = ctx.Process(target=_entry, args=(fn, theirs, kwargs, parent_ends),
                              name=f"huntcrossley-{name}")
        # frozen across the fork: a side's garbage collections then never walk the heap it
        # inherits (in a large process, a notebook or a test session, walking it copies it page
        # by page and costs the side's real-time loop seconds)
        gc.freeze()
        try:
            process.start()
        finally:
            gc.unfreeze()
        theirs.close()  # the side's end is the side's: its death then reads as the pipe's end here
        sides[name] = {"process": process, "conn": mine, "ready": None, "result": None}
        return sides[name]

    key = secrets.token_bytes(32)  # the session's own shared key: no other local process gets in
    follower = start("follower", run_follower, {"listen": ("127.0.0.1", 0), "setup": setup, "out": out,
                                                 "clock_offset": follower_clock_offset, "key": key})
    errors = {}
    interrupted = False
    try:
        address = _await_ready(follower, "follower")
        start("master", run_master, {"follower": address, "setup": setup, "out": out, "key": key})
        interrupted = _supervise(sides, errors, fault, setup)
    except KeyboardInterrupt:
        interrupted = True
        _collect(sides, errors, interrupt=True)
    finally:
        for side in sides.values():
            _reap(side["process"])
    master = sides.get("master", {}).get("result")
    f_result = sides["follower"]["result"]
    if master is None:  # killed, stopped or failed: what the survivors left, and why
        result = _without_master(f_result, errors)
        offline = None
    else:
        result = metrics(setup, master, f_result)
        offline = result.pop("_offline", None)
    result["errors"] = errors
    result["interrupted"] = interrupted
    files = []
    for name, side in (("master", master), ("follower", f_result)):
        partial = out / f"{name}.csv.partial"
        if side and side.get("log"):
            files.append(side["log"])
        elif partial.exists():
            files.append(str(partial))
    if figures and offline is not None and f_result and f_result.get("log"):
        from huntcrossley.live.log import read_run
        from huntcrossley.report import figures as figs

        run = read_run(master["log"], f_result["log"], setup)
        files += [str(p) for p in figs.save(figs.figure_5(run, "live"), out, "live_figure5")]
        files += [str(p) for p in figs.save(figs.figure_5(offline, "offline replay of the live "
                                                          "channel"), out, "offline_figure5")]
    result["files"] = files + [str(out / "live.json")]
    write_text(out / "live.json", dumps(result))
    return result


def _without_master(follower, errors):
    """The result of a live run whose master gave none (it died, was stopped or failed): not
    completed, the follower's result if it has one, the errors; no metrics."""
    out = {"completed": False, "stop_reason": errors.get("master") or "the master gave no result",
           "deadline_miss_fraction": None, "period_jitter_p99_ms": None,
           "one_way_overhead_ms_p50": None, "one_way_overhead_ms_p99": None, "packets": {},
           "force_mse": None, "offline_force_mse": None, "render_max_difference_N": None}
    if follower is not None:
        out["follower"] = _public(follower)
    return out


def _await_ready(side, name):
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        if side["conn"].poll(0.05):
            kind, payload = side["conn"].recv()
            if kind == "ready":
                side["ready"] = time.monotonic()
                return payload
            raise InputError(f"{name}: {payload}")
        if not side["process"].is_alive():
            raise InputError(f"the {name} process died on start (exit code {side['process'].exitcode})")
    raise InputError(f"the {name} did not start in {START_TIMEOUT:g} s")


def _poll(side, name, errors):
    """Read what ``side`` sent; True once it has ended (with a result, an error, or dead)."""
    conn, process = side["conn"], side["process"]
    try:
        while conn.poll():
            kind, payload = conn.recv()
            if kind == "ready":
                side["ready"] = time.monotonic()
            elif kind == "result":
                side["result"] = payload
                return True
            else:
                errors[name] = payload
                return True
    except (EOFError, OSError):
        pass
    if not process.is_alive():
        if side["result"] is None and name not in errors:
            errors[name] = f"the {name} process died (exit code {process.exitcode})"
        return True
    return False


def _supervise(sides, errors, fault, setup):
    """Wait for both sides; when one ends, give the other :data:`GRACE` s, then stop it."""
    ended, first_end, frozen, faulted = set(), None, None, fault is None
    deadline = time.monotonic() + START_TIMEOUT + setup.duration + 30.0
    while len(ended) < len(sides):
        for name, side in sides.items():
            if name not in ended and _poll(side, name, errors):
                ended.add(name)
                first_end = first_end or time.monotonic()
        master = sides.get("master")
        if not faulted and master and master["ready"] is not None:
            action, who, at = fault
            if time.monotonic() - master["ready"] >= at:
                pid = sides[who]["process"].pid
                os.kill(pid, signal.SIGKILL if action == "kill" else signal.SIGSTOP)
                frozen = pid if action == "freeze" else None
                faulted = True
        if first_end is not None and len(ended) < len(sides):
            if frozen is not None:
                os.kill(frozen, signal.SIGCONT)
                frozen = None
            waited = time.monotonic() - first_end
            for name, side in sides.items():
                if name in ended:
                    continue
                if waited > GRACE and not side.get("interrupted"):
                    os.kill(side["process"].pid, signal.SIGINT)
                    side["interrupted"] = time.monotonic()
                elif side.get("interrupted") and time.monotonic() - side["interrupted"] > GRACE:
                    side["process"].kill()
        if time.monotonic() > deadline:
            _collect(sides, errors, interrupt=True)
            return True
        time.sleep(0.02)
    return False


def _collect(sides, errors, interrupt):
    """Stop every side still running and read what they send: a Ctrl-C at the terminal has
    reached them already, so each is given :data:`GRACE` s to end, then SIGINT, then SIGKILL."""
    began = time.monotonic()
    pending = set(sides)
    signalled = not interrupt
    while pending and time.monotonic() < began + 3 * GRACE:
        try:
            for name in list(pending):
                if _poll(sides[name], name, errors):
                    pending.discard(name)
            if not signalled and time.monotonic() > began + GRACE:
                for name in pending:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(sides[name]["process"].pid, signal.SIGCONT)
                        os.kill(sides[name]["process"].pid, signal.SIGINT)
                signalled = True
            time.sleep(0.02)
        except KeyboardInterrupt:
            continue


def _reap(process):
    process.join(GRACE)
    if process.is_alive():
        process.kill()
        process.join()


def live_paths(out):
    """The files a live run writes into ``out``."""
    out = Path(out)
    return [out / "master.csv", out / "follower.csv", out / "live.json"]
