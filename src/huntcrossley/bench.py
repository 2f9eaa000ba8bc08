"""Benchmarks: every estimator's latency and throughput, the simulations against real time, and
our kernels side by side with the libraries a user would reach for, measured in one run.

Each case reports medians (latency also its 99th percentile). Where there is a peer (filterpy's
EKF and UKF on the same augmented model, scipy's ``least_squares(method="lm")`` on the same
500-sample windows) both are timed in the same run on the same data and their results are checked
equal. Targets are the ones the project set itself (README); ``meets`` says whether this run met
each.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.experiments.comparison import build_estimator
from huntcrossley.experiments.scenarios import COMPARISON, comparison_trajectory
from huntcrossley.model.contact import hunt_crossley_force, hunt_crossley_jacobian
from huntcrossley.model.law import hc_force, hc_gradient_ln, hc_motion_gradient

__all__ = ["Case", "filterpy_model", "run_benchmarks"]


@dataclass
class Case:
    """One benchmark row."""

    case: str
    ours: float
    unit: str
    peer: float | None = None
    peer_name: str | None = None
    p99: float | None = None
    target: str | None = None
    meets: bool | None = None
    note: str = ""

    @property
    def ratio(self):
        """Peer time over ours (how many times faster we are), where there is a peer."""
        return None if self.peer is None else self.peer / self.ours

    def as_dict(self):
        d = dict(vars(self))
        d["ratio"] = self.ratio
        return d


def _record(n):
    tr = comparison_trajectory(COMPARISON.with_(duration=max(n * COMPARISON.dt, 0.02)))
    return tr.d_meas[:n].copy(), tr.dd_meas[:n].copy(), tr.force_meas[:n].copy()


def _median_seconds(fn, repeats):
    """Median wall time of ``repeats`` calls of ``fn()``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _latency(est, d, dd, f):
    """Per-call latency (us) of ``update`` from Python, one sample at a time."""
    update = est.update
    clock = time.perf_counter_ns
    out = np.empty(len(d))
    xs = list(zip(d.tolist(), dd.tolist(), f.tolist(), strict=True))
    for k, (a, b, c) in enumerate(xs):
        t0 = clock()
        update(a, b, c)
        out[k] = clock() - t0
    return out / 1e3


def _health_cost(est, d, dd, f, count=200):
    """Median cost (us) of reading :attr:`health` once after each new sample, once the record's
    first part is in (health, its reason and the intervals share the work done on a new sample;
    bayes's reason, where its exact quantiles give way to its full posterior draws, costs more
    when read)."""
    est.reset()
    start = len(d) - count
    est.run(d[:start], dd[:start], f[:start])
    times = []
    for k in range(start, len(d)):
        est.update(d[k], dd[k], f[k])
        t0 = time.perf_counter_ns()
        est.health  # noqa: B018  (timed)
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times)) / 1e3


def bench_estimators(n, repeats):
    """Latency and batch throughput of every registered estimator (variants aside) on the
    section III record, against the targets each class declares."""
    d, dd, f = _record(n)
    rows = []
    for name, cls in ESTIMATORS.items():
        if cls.variant_of:
            continue
        est = build_estimator(name)
        est.run(d[:50], dd[:50], f[:50])  # compile / load the cache before timing
        est.reset()
        lat = _latency(est, d, dd, f)
        def batch_run(est=est):
            est.reset()
            est.run(d, dd, f)

        # short runs get more repeats (up to ~0.3 s in all), so a burst of load cannot set the median
        one = _median_seconds(batch_run, 1)
        bmed = _median_seconds(batch_run, int(min(25, max(repeats, 0.3 / one)))) / n * 1e6
        note = ""
        if est.estimates_hc:  # the history's K, B, n are derived when first read, timed apart
            est.reset()
            hist = est.run(d, dd, f)
            derive = _median_seconds(hist.derive, repeats) / n * 1e6
            note = f"; K, B, n rows on first read +{derive:.3f} us/sample"
        med = float(np.median(lat))
        latency, batch = cls.targets.get("latency_us"), cls.targets.get("batch_us")
        rows.append(Case(f"{name}: update latency", med, "us", p99=float(np.percentile(lat, 99)),
                         target=None if latency is None else f"<= {latency:g} us",
                         meets=None if latency is None else med <= latency))
        rows.append(Case(f"{name}: batch", bmed, "us/sample",
                         target=None if batch is None else f"<= {batch:g} us/sample",
                         meets=None if batch is None else bmed <= batch,
                         note=f"{1e6 / bmed:,.0f} samples/s{note}"))
        rows.append(Case(f"{name}: health after a new sample", _health_cost(est, d, dd, f), "us",
                         note="median of 200 reads, one after each update"))
    # the paper's gradient-descent setting: one sample, 1000 iterations per step
    est = make("gradient_descent", window=1, iterations=1000)
    est.run(d[:50], dd[:50], f[:50])
    est.reset()
    lat = _latency(est, d[: min(n, 5000)], dd[: min(n, 5000)], f[: min(n, 5000)])
    med = float(np.median(lat))
    rows.append(Case("gradient_descent (window 1, 1000 iterations): update", med, "us",
                     p99=float(np.percentile(lat, 99)), target="<= 100 us", meets=med <= 100.0,
                     note="descent stops once a step no longer changes theta beyond round-off"))
    return rows


def filterpy_model(est):
    """filterpy's transition and measurement functions for the same augmented model as ``est``
    (an EKF or UKF), built on the same contact-law kernels: ``(fx, hx, jacobian, m)``."""
    dt, log_params, m = est.dt, est.log_params, 3 if est.use_rate else 2

    def params(x):
        return (math.exp(x[2]), math.exp(x[3]), x[4]) if log_params else (x[2], x[3], x[4])

    def fx(x, _dt):
        y = x.copy()
        y[0] += dt * x[1]
        return y

    def hx(x):
        K, B, n = params(x)
        return np.array([hc_force(x[0], x[1], K, B, n), x[0], x[1]][:m])

    def jac(x):
        K, B, n = params(x)
        H = np.zeros((m, 5))
        if x[0] > 0:
            F, dF_dK, dF_dB, dF_dn = hc_gradient_ln(math.log(x[0]), x[1], K, B, n)
            dF_dd, dF_drate = hc_motion_gradient(x[0], x[1], B, n, dF_dK, F)
            H[0] = [dF_dd, dF_drate, dF_dK * (K if log_params else 1.0),
                    dF_dB * (B if log_params else 1.0), dF_dn]
        H[1, 0] = 1.0
        if m == 3:
            H[2, 1] = 1.0
        return H

    return fx, hx, jac, m


#: how many times faster than filterpy's step each filter's step is to be
FILTERPY_TARGET = {"ekf": 30.0, "ukf": 40.0}


def bench_kalman_peers(n):
    """Our EKF and UKF against filterpy's on the same model, data and tuning."""
    try:
        from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
    except ImportError:
        return [Case("ekf/ukf vs filterpy", math.nan, "us", note="filterpy not installed: "
                     "pip install 'huntcrossley[bench]'")]
    d, dd, f = _record(n)
    rows = []
    for name in ("ekf", "ukf"):
        # the plain filter (no held samples, no centre: the same filter filterpy runs), started
        # near the truth so that no step leaves the plausibility box
        ours = make(name, scale_free=False, theta0=(280.0, 110.0, 1.45))
        ours.run(d[:50], dd[:50], f[:50])  # compile / load the cache
        ours.reset()
        fx, hx, jac, m = filterpy_model(ours)
        if name == "ukf":
            points = MerweScaledSigmaPoints(5, alpha=ours.alpha, beta=2.0, kappa=0.0)
            peer = UnscentedKalmanFilter(5, m, ours.dt, hx, fx, points)
        else:
            peer = ExtendedKalmanFilter(5, m)
            peer.F = np.eye(5)
            peer.F[0, 1] = ours.dt
        peer.x = ours.x.copy()
        peer.x[:2] = [d[0], dd[0]]  # ours starts its state from the first sample
        peer.P = ours.P.copy()
        peer.Q = np.diag(ours.q)
        peer.R = np.diag(ours.r[:m])
        ours.update(d[0], dd[0], f[0])
        # interleaved, so that the machine's noise falls on both alike
        clock = time.perf_counter_ns
        lat, times, agree_early = np.empty(n - 1), np.empty(n - 1), None
        xs = list(zip(d.tolist(), dd.tolist(), f.tolist(), strict=True))
        for k in range(1, n):
            a, b, c = xs[k]
            t0 = clock()
            ours.update(a, b, c)
            lat[k - 1] = clock() - t0
            z = np.array([c, a, b][:m])
            t0 = clock()
            peer.predict()
            if name == "ukf":
                peer.update(z)
            else:
                peer.update(z, jac, hx)
            times[k - 1] = clock() - t0
            if k == 2:
                agree_early = _rel(peer.x, ours.x)
        lat /= 1e3
        med, peer_med = float(np.median(lat)), float(np.median(times) / 1e3)
        rows.append(Case(f"{name}: step vs filterpy", med, "us", peer=peer_med, peer_name="filterpy",
                         p99=float(np.percentile(lat, 99)), target=f">= {FILTERPY_TARGET[name]:g}x faster",
                         meets=peer_med / med >= FILTERPY_TARGET[name],
                         note=f"states agree to {agree_early:.1e} after 2 steps, {_rel(peer.x, ours.x):.1e} "
                              f"after {n} (round-off, amplified by the ill-conditioned start)"))
    return rows


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b) / np.maximum(np.abs(b), 1e-3)))


def bench_lm_peer(windows):
    """Our LM solve against scipy's least_squares(method='lm') on the same 500-sample windows."""
    from scipy.optimize import least_squares

    from huntcrossley.estimators.nonlinear import window_solver

    size = 500
    d, dd, f = _record(size + windows + 1)
    ln_d = np.log(d)
    solve = window_solver(max_iter=50, xtol=1e-10, gtol=1e-14)  # the lm estimator's settings
    ours_t, peer_t, worst = [], [], 0.0
    theta = np.array([300.0, 122.0, 1.5])
    solve(theta, ln_d[:size], dd[:size], f[:size])  # compile and warm start
    peer_theta = theta.copy()
    for k in range(1, windows + 1):
        sl = slice(k, k + size)
        a, b, c = ln_d[sl].copy(), dd[sl].copy(), f[sl].copy()
        depth = d[sl].copy()
        t0 = time.perf_counter_ns()
        solve(theta, a, b, c)
        ours_t.append(time.perf_counter_ns() - t0)

        def residual(p, depth=depth, b=b, c=c):
            return hunt_crossley_force(depth, b, *p, clip_tensile=False) - c

        def jacobian(p, depth=depth, b=b):
            return hunt_crossley_jacobian(depth, b, *p)

        t0 = time.perf_counter_ns()
        res = least_squares(residual, peer_theta, jac=jacobian, method="lm")
        peer_t.append(time.perf_counter_ns() - t0)
        peer_theta = res.x
        worst = max(worst, float(np.max(np.abs(theta - res.x) / np.abs(res.x))))
    med, peer_med = float(np.median(ours_t)) / 1e3, float(np.median(peer_t)) / 1e3
    return [Case("lm: 500-sample window vs scipy least_squares", med, "us", peer=peer_med,
                 peer_name="scipy lm", target=">= 10x faster, results equal to 1e-6",
                 meets=peer_med / med >= 10.0 and worst <= 1e-6,
                 note=f"largest relative difference {worst:.1e}")]


def bench_simulations(repeats):
    """GuAPE alone and the teleoperator: 10 simulated seconds at 1 kHz, against real time, over the
    paper's channel, over one with jitter and loss, and with a registered estimator in the loop."""
    from huntcrossley.experiments.scenarios import GUAPE, TELEOP
    from huntcrossley.experiments.simulate import simulate_guape
    from huntcrossley.teleop import simulate_teleop

    rows = []
    cases = [("teleoperation 10 s at 1 kHz", TELEOP, 500.0, 6),
             ("teleoperation 10 s, 50 ms jitter, 5 % loss", TELEOP.with_(jitter=0.05, loss=0.05),
              300.0, 6),
             ("teleoperation 10 s, chebyshev_kf in the loop", TELEOP.with_(estimator="chebyshev_kf"),
              None, 3),
             ("teleoperation 10 s, lm in the loop", TELEOP.with_(estimator="lm"), None, 1)]
    for label, setup, target, factor in cases:
        simulate_teleop(setup.with_(duration=0.1), monitor=False)  # compile / load the cache
        # a run takes ~10 ms, so a burst of machine load can hit several of a few: take more
        times = [_median_seconds(lambda setup=setup: simulate_teleop(setup, monitor=False), 1)
                 for _ in range(factor * repeats)]
        med = float(np.median(times))
        speed = setup.duration / med
        rows.append(Case(label, speed, "x real time",
                         target=None if target is None else f">= {target:g}x real time",
                         meets=None if target is None else speed >= target,
                         note=f"{med * 1e3:.1f} ms, runs {min(times) * 1e3:.1f}-{max(times) * 1e3:.1f} ms"))
    simulate_guape(GUAPE.with_(duration=0.1), monitor=False)
    med = _median_seconds(lambda: simulate_guape(GUAPE, monitor=False), repeats)
    rows.append(Case("GuAPE alone 10 s at 1 kHz (stepped from Python)", GUAPE.duration / med,
                     "x real time", note=f"{med * 1e3:.1f} ms"))
    return rows


def _cli(*args, env=None):
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "huntcrossley.cli", *args], capture_output=True,
                          text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed")
    return time.perf_counter() - t0


def bench_compare_wall():
    """``huntcrossley compare`` over all methods, start-up included, compiled code cached."""
    _cli("compare", "--duration", "0.1")  # fill the cache
    seconds = _cli("compare")
    return [Case("huntcrossley compare (all methods, 20 s), wall", seconds, "s", target="< 10 s",
                 meets=seconds < 10.0)]


def bench_compile():
    """First-call compile time of every estimator with an empty cache (fresh process each)."""
    rows = []
    # timed from the estimator's construction: a filter compiles (or loads) its step there
    code = ("import time, huntcrossley.estimators as e; t0 = time.perf_counter(); est = e.make({name!r});"
            "est.update(0.05, 0.01, 1.0); est.run([0.05], [0.01], [1.0]); print(time.perf_counter() - t0)")
    for name in ESTIMATORS:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            proc = subprocess.run([sys.executable, "-c", code.format(name=name)], capture_output=True,
                                  text=True, env=env)
            seconds = float(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0 else math.nan
        rows.append(Case(f"{name}: first-call compile", seconds, "s", note="empty cache"))
    return rows


def run_benchmarks(quick=False, progress=None):
    """All cases; ``quick`` uses shorter records and skips the compile and CLI wall-time cases."""
    n = 3000 if quick else 20000
    stages = [("estimators", lambda: bench_estimators(n, 3 if quick else 5)),
              ("filterpy peers", lambda: bench_kalman_peers(1000 if quick else 5000)),
              ("scipy peer", lambda: bench_lm_peer(100 if quick else 500)),
              ("simulations", lambda: bench_simulations(3 if quick else 5))]
    if not quick:
        stages += [("compare wall time", bench_compare_wall), ("compile times", bench_compile)]
    rows = []
    for i, (label, fn) in enumerate(stages, 1):
        if progress is not None:
            print(f"[{i}/{len(stages)}] {label} ...", file=progress, flush=True)
        rows += fn()
    return rows


def format_rows(rows):
    """The benchmark table as text."""
    out = [f"{'case':58s} {'ours':>10s} {'unit':11s} {'p99':>8s} {'peer':>9s} {'ratio':>7s}  target"]
    for r in rows:
        p99 = f"{r.p99:8.2f}" if r.p99 is not None else " " * 8
        peer = f"{r.peer:9.2f}" if r.peer is not None else " " * 9
        ratio = f"{r.ratio:6.1f}x" if r.ratio is not None else " " * 7
        verdict = "" if r.meets is None else (" met" if r.meets else " MISSED")
        target = (r.target or "") + verdict
        out.append(f"{r.case:58s} {r.ours:10.3f} {r.unit:11s} {p99} {peer} {ratio}  {target}"
                   + (f"  [{r.note}]" if r.note else ""))
    return "\n".join(out)

