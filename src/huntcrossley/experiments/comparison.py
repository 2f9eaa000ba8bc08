"""The section III comparison study: every estimator on the same record, Table I's numbers.

Definitions (the paper gives none; docs/estimators.md repeats them):

convergence
    The reference is the mean of the estimate over the final quarter of the run. The estimate has
    converged at ``t_c``, the earliest time from which its 1 s trailing average stays within
    ``tol`` (default 5 %) of the reference until the end, provided ``t_c`` falls before the final
    quarter: each of K, B, n on its own, or the Chebyshev theta as a vector (Euclidean norm).
mean and variance
    Of each parameter over ``[t_c, end]`` when converged, else over the final quarter.
force MSE
    Mean of ``(F_pred - F_true)^2`` over the second half of the run, where ``F_pred`` is the force
    the estimator predicted for each sample *before* that sample's update and ``F_true`` the
    noise-free environment force.
approximation floor
    For the linear-in-parameters methods: the force MSE of the best fixed fit of the method's
    model (in its own least-squares criterion) to the noise-free record. No online estimate of that
    model can beat it for long, except by tracking.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from huntcrossley import _progress
from huntcrossley._validate import InputError, known_methods
from huntcrossley.estimators import ESTIMATORS, estimator_health
from huntcrossley.experiments.scenarios import COMPARISON, ComparisonSetup, comparison_trajectory

__all__ = [
    "MethodResult",
    "approximation_floor",
    "build_estimator",
    "compare",
    "convergence_time",
    "estimator_health",
    "format_table",
    "paper_row",
]


def paper_row(name):
    """The paper's Table I row for the registered method ``name`` (its base's for a variant), or
    None."""
    cls = ESTIMATORS[name]
    if cls.variant_of:
        cls = ESTIMATORS[cls.variant_of]
    return cls.paper_values()


@dataclass
class MethodResult:
    """One row of Table I, plus the histories behind Figs. 2 and 3."""

    name: str
    converged: bool
    convergence_time: float | None
    stats: dict  # parameter name -> {"mean", "var"}, or None where it ended with no estimate
    force_mse: float
    floor: float | None
    counts: dict
    seconds: float
    history: object = field(repr=False, default=None)
    health: str = ""  # the estimator's own verdict at the end (Estimator.health)
    health_reason: str = ""

    @property
    def healthy(self):
        """Whether the estimator ended ``"converged"`` by its own health verdict."""
        return self.health == "converged"

    def warning(self):
        """``"name: health (reason)"`` when the estimator did not end healthy, else None."""
        return None if self.healthy else f"{self.name}: {self.health} ({self.health_reason})"

    def as_dict(self):
        """JSON-ready form (histories left out)."""
        out = {"converged": self.converged, "convergence_time": self.convergence_time,
               "force_mse": self.force_mse, "approximation_floor": self.floor,
               "samples": self.counts, "seconds": self.seconds, "health": self.health,
               "health_reason": self.health_reason}
        if "theta" in self.stats:
            theta = self.stats["theta"] or {"mean": None, "var": None}  # None: no estimate
            out["theta"] = theta["mean"]
            out["theta_var"] = theta["var"]
        else:
            out.update({k: v for k, v in self.stats.items()})
        return out


def convergence_time(t, values, tol=0.05, smooth=1.0, vector=False):
    """Earliest time from which the (smoothed) estimate stays within ``tol`` of its reference.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times, uniformly spaced.
    values : ndarray, shape (N, p)
        Estimate history.
    tol : float
        Relative band.
    smooth : float
        Length (s) of the trailing moving average applied first, so that steady-state jitter from
        sensor noise does not count as not having converged.
    vector : bool
        Measure the whole vector, ``|x - ref| <= tol |ref|`` (for Chebyshev theta, whose entries
        may be near zero), instead of each entry against its own reference.

    Returns
    -------
    float or None
        ``t_c``, or None if the estimate only settles within the final quarter (or never).
    """
    values = np.asarray(values, dtype=float)
    n = len(t)
    width = max(1, min(n // 8, int(round(smooth / (t[1] - t[0]))))) if n > 1 else 1
    csum = np.cumsum(np.vstack([np.zeros((1, values.shape[1])), values]), axis=0)
    idx = np.arange(1, n + 1)
    lo = np.maximum(idx - width, 0)
    smoothed = (csum[idx] - csum[lo]) / (idx - lo)[:, None]
    ref = values[n - n // 4:].mean(axis=0)
    with np.errstate(invalid="ignore"):
        if vector:
            inside = np.linalg.norm(smoothed - ref, axis=1) <= tol * np.linalg.norm(ref)
        else:
            inside = (np.abs(smoothed - ref) <= tol * np.abs(ref)).all(axis=1)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else outside[-1] + 1
    if k >= n - n // 4:
        return None
    return float(t[k])


def approximation_floor(est, traj):
    """Force MSE of the best fixed fit of ``est``'s model to the noise-free record ``traj`` (None
    for a method without one: see ``Estimator.best_fixed_fit``, or a record never in contact)."""
    if not np.any(traj.d > 0):
        return None
    pred = est.best_fixed_fit(traj.d, traj.dd, traj.force)
    return None if pred is None else float(np.mean((pred - traj.force) ** 2))


def build_estimator(name, setup: ComparisonSetup = COMPARISON):
    """The registered estimator ``name`` with the study's settings (``study_settings``)."""
    if name not in ESTIMATORS:
        raise InputError(f"unknown method {name!r}; choose from {', '.join(ESTIMATORS)}")
    cls = ESTIMATORS[name]
    return cls(**cls.study_settings(setup))


def compare(setup: ComparisonSetup = COMPARISON, methods=None, *, tol=0.05, progress=None,
            keep_history=True):
    """Run the section III study: each method over the same simulated record.

    Parameters
    ----------
    setup : ComparisonSetup
        Scenario, noise and seed.
    methods : sequence of str, optional
        Estimator names, each once (default, None: every registered one, in Table I's order, then
        the paper-form variants; an empty sequence is refused).
    tol : float
        Convergence band (see module docstring).
    progress : file-like, optional
        Where to report progress (one line per method); None for silence.
    keep_history : bool
        Keep each method's :class:`~huntcrossley.estimators.History` (for the figures).

    Returns
    -------
    traj : Trajectory
    results : dict of name -> MethodResult
    """
    methods = list(ESTIMATORS) if methods is None else list(methods)
    if not methods:
        raise InputError(f"no method given; choose from {', '.join(ESTIMATORS)}")
    known_methods(methods, ESTIMATORS)
    traj = comparison_trajectory(setup)
    noise_free = setup.with_(noise_force=0.0, noise_position=0.0, noise_velocity=0.0)
    clean = traj if setup == noise_free else comparison_trajectory(noise_free)
    half = len(traj.t) // 2
    results = {}
    for i, name in enumerate(methods, 1):
        if progress is not None:
            _progress.start(progress, f"[{i}/{len(methods)}] {name} ...")
        try:
            est = build_estimator(name, setup)
            start = time.perf_counter()
            hist = est.run(traj.d_meas, traj.dd_meas, traj.force_meas)
        except BaseException:
            if progress is not None:  # end the progress line, so that what follows starts a line
                _progress.finish(progress)
            raise
        seconds = time.perf_counter() - start
        if est.estimates_hc:
            series = {"K": hist.K, "B": hist.B, "n": hist.n}
            values = np.stack([hist.K, hist.B, hist.n], axis=1)
        else:
            series = {"theta": hist.theta}
            values = hist.theta
        t_c = convergence_time(traj.t, values, tol, vector=not est.estimates_hc)
        if not hist.counts.get("used", 0):  # an estimate no sample moved has not converged
            t_c = None
        window = slice(int(round(t_c / setup.dt)) if t_c is not None else len(traj.t) * 3 // 4, None)
        stats = {k: {"mean": np.mean(v[window], axis=0), "var": np.var(v[window], axis=0)}
                 for k, v in series.items()}
        for k in stats:
            for s in ("mean", "var"):
                if np.ndim(stats[k][s]) == 0:
                    stats[k][s] = float(stats[k][s])
                else:
                    stats[k][s] = stats[k][s].tolist()
        if not est.has_estimate:  # its state holds a placeholder (a run too short): no numbers
            t_c, stats = None, dict.fromkeys(series)
        err = hist.predicted[half:] - traj.force[half:]
        health, health_reason = estimator_health(est)
        results[name] = MethodResult(
            name=name, converged=t_c is not None, convergence_time=t_c, stats=stats,
            force_mse=float(np.mean(err**2)), floor=approximation_floor(est, clean),
            counts=hist.counts, seconds=seconds, history=hist if keep_history else None,
            health=health, health_reason=health_reason,
        )
        if progress is not None:
            _progress.finish(progress, f" {seconds:.2f} s")
    return traj, results


def format_table(results, setup: ComparisonSetup):
    """Table I as text: ours and, below each row, the paper's."""
    lines = [
        f"Table I: {setup.duration:g} s at {1 / setup.dt:g} Hz, noise sigma F={setup.noise_force:g} N, "
        f"x={setup.noise_position:g} m, v={setup.noise_velocity:g} m/s, seed {setup.seed}; "
        f"truth K={setup.K:g}, B={setup.B:g}, n={setup.n:g}",
        f"{'method':18s} {'conv.':>5s} {'t_c(s)':>7s} {'K mean (var)':>22s} {'B mean (var)':>22s} "
        f"{'n mean (var)':>20s} {'force MSE':>10s} {'floor':>9s}",
    ]

    def cell(entry, width, digits):
        if entry is None:
            return " " * (width - 1) + "-"
        mean, var = entry
        return f"{mean:.{digits}f} ({var:.3g})".rjust(width)

    def ours(name, r):
        entry = r.stats.get(name)
        return None if entry is None else (entry["mean"], entry["var"])

    for name, r in results.items():
        mse = f"{r.force_mse:10.3e}" if math.isfinite(r.force_mse) else f"{'-':>10s}"
        lines.append(
            f"{name:18s} {'yes' if r.converged else 'no':>5s} "
            f"{(f'{r.convergence_time:.2f}' if r.converged else '-'):>7s} "
            f"{cell(ours('K', r), 22, 3)} {cell(ours('B', r), 22, 3)} {cell(ours('n', r), 20, 4)} "
            f"{mse} {(f'{r.floor:9.2e}' if r.floor is not None else '-'):>9s}"
        )
        if "theta" in r.stats:
            theta = r.stats["theta"]
            lines.append(" " * 19 + ("no estimate: the run ended before its first one" if theta is None else
                                     "theta = [" + ", ".join(f"{v:.4f}" for v in theta["mean"]) + "]"))
        p = paper_row(name)
        if p:
            lines.append(
                f"{'  paper':18s} {'yes' if p['converged'] else 'no':>5s} {'':>7s} "
                f"{cell(p.get('K'), 22, 3)} {cell(p.get('B'), 22, 3)} {cell(p.get('n'), 20, 4)} "
                f"{p['force_mse']:10.3e}"
            )
    return "\n".join(lines)

