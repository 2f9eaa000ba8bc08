"""The numbers docs/teleoperation.md quotes about the contact transient of the paper's run, why
GuAPE's accumulation forgets, the no-pull rendering and the channel's effective delay, each from
its own run of the teleoperator (the paper's setup unless a table says otherwise: GuAPE with
sigma 0.8 /s, 2 s round trip, 10 s, the ideal channel, seed 0).

Seven tables:

- transient: for sigma 0.8 and the paper's sigma 0, when the blend completes (alpha > 0.99), the
  force MSE after it (N^2) over the whole run and in each second from 4 s on (the 4-5 s row
  counts only the periods after it), the follower's first touch (s) and speed then (m/s), its
  deepest penetration (mm) and when, its depth range over the last 4 s (mm), and when M becomes
  positive definite (its smallest eigenvalue above 1e-8 from then on, as ``huntcrossley guape``
  counts it);
- accumulation: for the same two runs, the force MSE (N^2) on the follower's states after the
  hand-over of GuAPE's final theta_hat, of the theta that solves its accumulated ``Q theta =
  psi`` at the end, and of least-squares fits of the three-term Chebyshev regression to the
  measured force over the first second of contact and over the last 4 s. The run does not
  record Q and psi: they are rebuilt from its recorded follower states and forces by GuAPE's
  discrete swapping filter and accumulation (``src/huntcrossley/guape.py``), checked against the
  smallest eigenvalue of M the run records;
- rendering: the no-pull rendering (the default) against the paper's raw blend (``no_pull=False``),
  4 significant digits since they differ by about 1 %: the force MSE after the hand-over (N^2),
  the switch (s), the tracking RMSE (m), the final estimate's force MSE (N^2) and the minimum
  rendered force (N), and the force MSE after the hand-over at 0.5 and 0 s round trips, over a
  20 s run and at sigma 0; and when the master is within the taper depth of the surface;
- damping: at sigma 0.5 and 0.8, for the default devices' damping (2 N s/m) and the sweep grid's
  next step (3 N s/m), the force MSE after the hand-over (N^2), the follower's estimated against
  its measured force over the same periods (N^2) and the tracking RMSE over the whole run (m);
- eigenvalues: GuAPE's smallest eigenvalue of M over a 60 s run (its peak, at 2 s and 10 s, when
  it is above 1e-8 and its lowest from then on, its range from 20 s on), M's largest eigenvalue at
  the end, and the force MSE over the last 10 s;
- at the master: the force MSE after the hand-over (N^2) of the rendered force, of the
  "corrected" Smith output (the model force plus the measured force one way back minus the
  model force rendered when that forward packet left, recorded as ``F_corrected``), of the final
  estimate held fixed over the master's states, and of the paper's final theta_hat
  (``huntcrossley.paper``) held fixed over the same states;
- jitter: on 50 ms of normal jitter each way with 5 % loss, the age (s) of the forward packet the
  follower holds (1st, 50th and 99th percentiles), the forward packets that arrive, are kept
  (newer than the one held), dropped as late and lost, and how often the follower's reference
  changes (ms).

Usage: ``python benchmarks/teleop_transient.py``. About 10 s once compiled.
"""

import argparse
from functools import cache

import numpy as np

from huntcrossley import paper
from huntcrossley.estimators import Estimator
from huntcrossley.experiments.simulate import pd_since
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.setup import TELEOP

SIGMAS = (0.8, 0.0)  # the default forgetting and the paper's
#: M counts as positive definite while its smallest eigenvalue is above this (huntcrossley guape's)
PD_TOL = 1e-8
#: (label, changes) of the runs compared with and without the no-pull rendering
RENDER_RUNS = [("0.5 s RTT", {"rtt": 0.5}), ("0 s RTT", {"rtt": 0.0}),
               ("20 s run", {"duration": 20.0}), ("sigma 0", {"forgetting": 0.0})]
DAMPINGS = (2.0, 3.0)
DAMPING_SIGMAS = (0.5, 0.8)
LONG = 60.0
JITTER_AND_LOSS = {"jitter": 0.05, "loss": 0.05}


@cache
def run(monitor=False, **changes):
    """The teleoperator on the paper's setup with ``changes`` (``monitor``: record M's smallest
    eigenvalue each period)."""
    return simulate_teleop(TELEOP.with_(**changes), monitor=monitor)


def _g(x):
    return "-" if x is None else f"{x:.3g}"


def _e(x):
    """3 significant digits in exponent notation (for values spanning many decades)."""
    return f"{x:.2e}"


def _g4(x):
    """4 significant digits, in exponent notation below 0.01 (so that trailing zeros show)."""
    return f"{x:.3e}" if x != 0 and abs(x) < 0.01 else f"{x:.4g}"


def _mse(err):
    return float(np.mean(err**2))


def _after(r):
    """Periods after the hand-over, as the run's summary counts them (the blend complete)."""
    return r.alpha > 0.99


def _periods(r, seconds):
    return round(seconds / r.setup.dt)


def _depth(r):
    return r.x_f - r.setup.x_e


def _first_touch(r):
    return int(np.flatnonzero(_depth(r) > 0)[0])


def _regressor(r):
    """The follower's Chebyshev regressor at each period's state."""
    return r.setup.basis.regressor(_depth(r), r.v_f)


def _follower_mse(r, theta):
    """Force MSE of ``theta``'s regression on the follower's states after the hand-over."""
    done = _after(r)
    return _mse(_regressor(r)[done] @ theta - r.F_e[done])


def accumulation(r, check_every=100):
    """GuAPE's ``Q`` and ``psi`` after the last period of ``r``, and ``w`` (the second row of the
    swapping filter's W; the first stays 0), rebuilt from the recorded follower states and
    measured forces by GuAPE's discrete steps (``y`` is the measured ``W theta``, the filtered
    force, ``y' = lambda_x y - k_x b F_e``); and the largest difference between the rebuilt M's
    smallest eigenvalue and the one the run recorded, every ``check_every`` periods. Exact for
    the paper's noise-free sensors (GuAPE then sees the recorded states)."""
    s = r.setup
    g = r.gains.diagonals(s.basis.size)
    b, dt, sigma = s.devices.plant().b, s.dt, r.gains.forgetting
    lx, kx, rx, gx = g["lambda_x"][1], g["k_x"][1], g["r_x"][1], g["gamma_x"][1]
    phi = _regressor(r)
    p = phi.shape[1]
    w, y = np.zeros(p), 0.0
    Q, psi = np.zeros((p, p)), np.zeros(p)
    worst = 0.0
    for k in range(len(phi)):
        if k % check_every == 0 and np.isfinite(r.lambda_min[k]):
            M = gx * np.outer(w, w) + Q.T @ (g["gamma_psi"][:, None] * Q)
            worst = max(worst, abs(np.linalg.eigvalsh(M)[0] - r.lambda_min[k]))
        T = rx * (g["q_r"] * w - Q @ w)  # (Q_r - Q) W^T R_x, W's one nonzero row
        Q = Q + dt * (g["gamma_r"][:, None] * np.outer(T, w) - sigma * Q)
        psi = psi + dt * (g["gamma_r"] * T * y - sigma * psi)
        w = w + dt * (lx * w - kx * b * phi[k])
        y = y + dt * (lx * y - kx * b * r.F_e[k])
    return Q, psi, w, worst


def _fit(r, mask):
    """Least-squares theta of the regression to the measured force over ``mask``'s periods."""
    theta, *_ = np.linalg.lstsq(_regressor(r)[mask], r.F_e[mask], rcond=None)
    return theta


def _table(title, columns, rows, width=58, cell=13):
    lines = [title, f"  {'':{width}s}" + "".join(f"{c:>{cell}s}" for c in columns)]
    lines += [f"  {label:{width}s}" + "".join(f"{v:>{cell}s}" for v in values)
              for label, values in rows]
    return lines


def transient():
    runs = [run(monitor=True, forgetting=sigma) for sigma in SIGMAS]
    rows = [("blend complete (alpha > 0.99) at (s)", [_g(r.t[_after(r)][0]) for r in runs]),
            ("force MSE after the hand-over (N^2)", [_g(r.summary()["force_mse"]) for r in runs])]
    err = [r.F_render - r.F_env_master for r in runs]
    for second in range(4, int(round(TELEOP.duration))):
        cells = []
        for r, e in zip(runs, err, strict=True):
            span = np.zeros(len(r.t), bool)
            span[_periods(r, second):_periods(r, second + 1)] = True
            cells.append(_g(_mse(e[span & _after(r)])))
        rows.append((f"  in {second}-{second + 1} s", cells))
    touch = [_first_touch(r) for r in runs]
    depth = [1e3 * _depth(r) for r in runs]
    last4 = [d[-_periods(r, 4.0):] for r, d in zip(runs, depth, strict=True)]
    rows += [("follower's first touch (s)", [_g(r.t[k]) for r, k in zip(runs, touch, strict=True)]),
             ("  at speed (m/s)", [_g(r.v_f[k]) for r, k in zip(runs, touch, strict=True)]),
             ("deepest (mm)", [_g(d.max()) for d in depth]),
             ("  at (s)", [_g(r.t[np.argmax(d)]) for r, d in zip(runs, depth, strict=True)]),
             ("depth over the last 4 s (mm)", [f"{_g(d.min())} to {_g(d.max())}" for d in last4])]
    since = [pd_since(r.t, r.lambda_min, PD_TOL) for r in runs]
    rows += [(f"M positive definite from (s; smallest eigenvalue > {PD_TOL:g})", [_g(t) for t in since]),
             ("  after the first touch (s)",
              [_g(None if t is None else t - r.t[k]) for r, k, t in zip(runs, touch, since, strict=True)])]
    return _table("Transient (2 s RTT, 10 s; the force MSE per second counts only periods after the "
                  "hand-over):",
                  [f"sigma {s:g}" for s in SIGMAS], rows)


def accumulated():
    runs = [run(monitor=True, forgetting=sigma) for sigma in SIGMAS]
    built = [accumulation(r) for r in runs]
    first, last4 = [], []
    for r in runs:
        k, n = _first_touch(r), len(r.t)
        idx = np.arange(n)
        contact = _depth(r) > 0
        first.append(_fit(r, contact & (idx >= k) & (idx < k + _periods(r, 1.0))))
        last4.append(_fit(r, contact & (idx >= n - _periods(r, 4.0))))
    rows = [("GuAPE's final theta_hat", [_g(_follower_mse(r, r.theta_hat[-1])) for r in runs]),
            ("theta solving the accumulated Q theta = psi at the end",
             [_g(_follower_mse(r, np.linalg.solve(Q, psi))) for r, (Q, psi, _, _) in
              zip(runs, built, strict=True)]),
            ("least-squares fit to the first second of contact",
             [_g(_follower_mse(r, th)) for r, th in zip(runs, first, strict=True)]),
            ("least-squares fit to the last 4 s",
             [_g(_follower_mse(r, th)) for r, th in zip(runs, last4, strict=True)])]
    check = max(b[3] for b in built)
    return _table("Accumulation (force MSE on the follower's states after the hand-over, N^2):",
                  [f"sigma {s:g}" for s in SIGMAS], rows) + [
        f"  (Q, psi rebuilt from the record; the rebuilt M's smallest eigenvalue is the run's to "
        f"{check:.1g})"]


def _change(old, new):
    """The relative change in %, or "-" across 0 (where it means nothing)."""
    return "-" if old * new <= 0 else f"{100 * (new - old) / abs(old):+.2g} %"


def rendering():
    rows = []
    raw, pull = run(no_pull=False).summary(), run().summary()
    for label, key in [("force MSE after the hand-over (N^2)", "force_mse"),
                       ("switch (s)", "switch_time"), ("tracking RMSE (m)", "tracking_rmse"),
                       ("final estimate's force MSE (N^2)", "final_estimate_force_mse"),
                       ("minimum rendered force (N)", "min_rendered_force")]:
        rows.append((label, [_g4(raw[key]), _g4(pull[key]), _change(raw[key], pull[key])]))
    for label, changes in RENDER_RUNS:
        old = run(no_pull=False, **changes).summary()["force_mse"]
        new = run(**changes).summary()["force_mse"]
        rows.append((f"force MSE after the hand-over, {label} (N^2)",
                     [_g4(old), _g4(new), _change(old, new)]))
    r = run()
    d = r.x_m - r.setup.x_e
    near = (d > 0) & (d < r.setup.taper_depth)
    crossings = int(np.count_nonzero(np.diff(near.astype(int)) == 1) + near[0])
    times = r.t[near]
    return _table("Rendering (2 s RTT, 10 s): the paper's raw blend and the no-pull rendering:",
                  ["raw blend", "no pull", "change"], rows, width=52) + [
        f"  master within {1e3 * r.setup.taper_depth:g} mm of the surface (no pull): "
        f"{_g(times.min())} to {_g(times.max())} s, {near.sum()} periods, {crossings} crossing(s)"]


def damping():
    rows = []
    for d in DAMPINGS:
        for sigma in DAMPING_SIGMAS:
            r = run(damping=d, forgetting=sigma).summary()
            label = f"{d:g}{' (default)' if d == TELEOP.damping else ''}, sigma {sigma:g}"
            rows.append((label, [_g(r["force_mse"]), _g(r["follower_force_mse"]),
                                 _e(r["tracking_rmse"])]))
    return _table("Damping (N s/m) and forgetting (1/s), 2 s RTT; MSEs after the hand-over:",
                  ["force (N^2)", "follower (N^2)", "tracking (m)"], rows, width=26, cell=16) + [
        "  (force MSE at the master; the follower's estimate against its measured force; the "
        "tracking", "  RMSE over the whole run)"]


def eigenvalues():
    r = run(monitor=True, duration=LONG)
    lam, t = r.lambda_min, r.t
    late = lam[t >= 20.0]
    pd = int(np.flatnonzero(lam > PD_TOL)[0])  # M positive definite (PD_TOL) from here on...
    below = np.flatnonzero(lam[pd:] <= PD_TOL)  # ...until it first falls back below PD_TOL
    Q, _, w, _ = accumulation(r, check_every=len(t))  # for M at the end; no check
    g = r.gains.diagonals(r.setup.basis.size)
    M = g["gamma_x"][1] * np.outer(w, w) + Q.T @ (g["gamma_psi"][:, None] * Q)
    err = r.F_render - r.F_env_master
    return [f"Smallest eigenvalue of GuAPE's M ({LONG:g} s run, 2 s RTT, sigma 0.8):",
            f"  peak {_e(lam.max())} at {_g(t[np.argmax(lam)])} s; at 2 s {_e(lam[_periods(r, 2.0)])}; "
            f"at 10 s {_e(lam[_periods(r, 10.0)])}",
            f"  above {PD_TOL:g} from {_g(t[pd])} s to {_g(t[pd + below[0]]) if below.size else 'the end'}"
            f" s; lowest from {_g(t[pd])} s on {_e(lam[pd:].min())}",
            f"  from 20 s on: {_e(late.min())} to {_e(late.max())}; "
            f"M's largest eigenvalue at {LONG:g} s: {_e(np.linalg.eigvalsh(M)[-1])}",
            f"  force MSE over the last 10 s: {_g(_mse(err[-_periods(r, 10.0):]))} N^2"]


def at_master():
    r = run()
    s = r.summary()
    done = _after(r)
    theta = paper.TELEOP["theta_hat"]
    model = np.concatenate([r.models[-1][:3], theta])
    forces = Estimator.model_forces(model, r.x_m[done] - r.setup.x_e, r.v_m[done])
    rows = [("rendered force", s["force_mse"]),
            ("corrected Smith output (model + delayed measured - delayed model)",
             s["force_mse_corrected"]),
            ("final theta_hat, held fixed", s["final_estimate_force_mse"]),
            ("the paper's final theta_hat, held fixed", _mse(forces - r.F_env_master[done]))]
    return (["At the master after the hand-over (2 s RTT, 10 s; force MSE, N^2):"]
            + [f"  {label:68s} {_g(v):>9s}" for label, v in rows]
            + ["  (the paper's theta_hat, as printed: [" + ", ".join(f"{v:.3f}" for v in theta) + "];",
               f"  the force MSE it reports: {paper.TELEOP['force_mse']:g})"])


def jitter():
    r = run(**JITTER_AND_LOSS)
    fwd = r.summary()["channel"]["forward"]
    age = r.age_fwd[np.isfinite(r.age_fwd)]
    lo, mid, hi = np.percentile(age, [1, 50, 99])
    # periods where the follower takes a newer packet: its packet's age stops growing by dt
    held = np.isfinite(r.age_fwd)
    new = np.flatnonzero(held[1:] & (~held[:-1] | (np.diff(r.age_fwd) < r.setup.dt / 2))) + 1
    gaps = 1e3 * np.diff(r.t[new])
    return ["50 ms normal jitter each way, 5 % loss (seed 0), forward channel:",
            f"  age of the packet the follower holds: {_g(lo)} s (1st percentile), {_g(mid)} s "
            f"(median), {_g(hi)} s (99th)",
            f"  arrived {fwd['delivered'] + fwd['late_dropped']}: kept (newer than the one held) "
            f"{fwd['delivered']}, dropped as late {fwd['late_dropped']}; lost {fwd['lost']}",
            f"  reference updated in {len(new)} periods: every {_g(gaps.mean())} ms on average "
            f"(median {_g(np.median(gaps))} ms)"]


TABLES = (transient, accumulated, rendering, damping, eigenvalues, at_master, jitter)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args(argv)
    for i, table in enumerate(TABLES):
        if i:
            print()
        print("\n".join(table()))


if __name__ == "__main__":
    main()
