"""The material battery: every estimator, with its defaults, on materials, depth ranges, motions
and events that are not the paper's, judged against fixed criteria.

Each :class:`Case` is a prescribed contact (no controller in the loop, so that the record is the
same for every estimator): a Hunt-Crossley material, a depth range, a motion of one or more tones,
optionally sensor noise, a hold at constant depth, a single force spike, or a step change of the
material. The force is the law of eq. (1) at the true depth and rate (chosen so that it never
pulls, ``K + B dd > 0`` throughout). Every case runs 20 s of motion at 1 kHz (a hold adds its own
length).

Criteria (:func:`judge`), on the estimate at the end of the record (after a material change: the
new material, 10 s after the change):

* noise-free: gradient descent, LM, EKF and UKF recover K and B within 2 % and n within 1 %;
  Haddadi within 5 % (K, B) and 2 % (n) where its log-linearisation holds (``|B dd / K|`` within
  its validity gate, 0.2, on 95 % of the record), and where it does not, its gate must say so (its
  health is not "converged"); the Chebyshev estimators and Quad Poly reach a force error (RMS over
  the last 2 s, against the noise-free law) within 3x that of the least-squares optimum of their
  regressor over the observed depth range (plus 1e-4 of the RMS force, the round-off scale): the
  fixed fit, by ``numpy.linalg.lstsq`` here and not by the estimator's code, of the noise-free
  force of the final material (a hold left out) on the method's regressor family (polynomials
  of degree below ``terms`` in the depth, and the same times the rate, for Chebyshev, whatever
  its range; ``[d, d^2, d dd, d^2 dd]`` for Quad Poly);
* with noise (force: 0.5 % of the RMS force; rate: 1 % of the RMS rate, white, seeded): K within
  5 %, n within 2 %, and B within 10 % where the damping force is at least 5 % of the total, else
  B's force contribution ``|B_est - B| RMS(d^n dd)`` within the force noise; the linear methods
  within 3x their optimum plus the noise's share;
* after a 200 s hold, at most 200 samples rejected once motion resumes;
* a spike of 1000x the RMS force does not move the estimate (the estimate one sample later equals
  the one before it within 1e-6 relative) and the end-of-record criteria still hold.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from huntcrossley._validate import InputError, known_methods, listed

__all__ = ["CASES", "LABELS", "BatteryPoint", "Case", "CaseResult", "battery_methods", "format_table",
           "generate", "judge", "linear_optimum", "run_battery", "run_case", "select_cases"]

#: short names of the judged quantities (:meth:`CaseResult.worst`), for tables and figures
LABELS = {"K": "K", "B": "B", "n": "n", "force_rel": "F", "B_force_rel": "B F"}

RATE_HZ = 1000.0
#: a noisy case's sensor noise: standard deviations relative to the RMS force and the RMS rate
NOISE_FORCE, NOISE_RATE = 0.005, 0.01
#: a spike's size relative to the RMS force
SPIKE = 1000.0
MOTION_S = 20.0
HOLD_S = 200.0


@dataclass(frozen=True)
class Case:
    """One contact of the battery.

    Attributes
    ----------
    name : str
        Unique name.
    K, B, n : float
        The material (N/m^n, N s/m^(n+1)).
    depth : tuple of 2 floats
        Shallowest and deepest penetration (m).
    tones : tuple of (frequency Hz, weight)
        The depth follows the sum of these sines, scaled to the depth range.
    noisy : bool
        Add sensor noise (module docstring).
    hold : bool
        Hold the depth constant for 200 s after the first 10 s of motion.
    spike : bool
        One sample at 10 s carries 1000x the RMS force.
    change : float
        If not 1, K and B change by this factor at 10 s (the material under the tool changes).
    seed : int
        Noise seed.
    """

    name: str
    K: float
    B: float
    n: float
    depth: tuple
    tones: tuple
    noisy: bool = False
    hold: bool = False
    spike: bool = False
    change: float = 1.0
    seed: int = 0

    @property
    def event_time(self):
        """When the hold, spike or change happens (s)."""
        return 10.0

    @property
    def duration(self):
        return MOTION_S + (HOLD_S if self.hold else 0.0)


#: the materials and motions: the paper's, soft tissue, stiff rubber, the OpenSim and Drake
#: records' materials, exponents 1 to 2.5, depths 0.1 mm to 15 cm, motion 0.2 to 25 Hz
BASE = [
    Case("paper", 300.0, 122.0, 1.5, (0.05, 0.15), ((0.318, 1.0),)),
    Case("firm-13", 800.0, 50.0, 1.3, (0.005, 0.025), ((1.0, 1.0),)),
    Case("opensim-like", 3.8e5, 1.4e6, 1.5, (0.001, 0.003), ((4.0, 0.7), (17.0, 0.3))),
    Case("drake-like", 1.4e4, 6.9e4, 1.0, (0.0001, 0.001), ((4.0, 0.7), (17.0, 0.3))),
    Case("soft-tissue", 10.0, 3.0, 1.0, (0.02, 0.08), ((0.2, 0.7), (0.7, 0.3))),
    Case("stiff-25", 1e6, 2e4, 2.5, (0.0005, 0.003), ((25.0, 1.0),)),
    Case("quadratic", 1e4, 400.0, 2.0, (0.001, 0.01), ((2.0, 0.6), (5.3, 0.4))),
    Case("damped", 50.0, 60.0, 1.8, (0.01, 0.06), ((5.0, 1.0),)),
    Case("light-damping", 2e5, 2e3, 1.2, (0.0005, 0.005), ((10.0, 1.0),)),
    Case("deep-slow", 100.0, 40.0, 2.2, (0.03, 0.1), ((0.25, 1.0),)),
    Case("shallow-fast", 5e3, 30.0, 1.1, (0.0002, 0.002), ((12.0, 0.5), (21.0, 0.5))),
    Case("mid", 2e3, 150.0, 1.6, (0.002, 0.02), ((1.5, 0.5), (3.7, 0.5))),
]

#: every base case noise-free and noisy, and the events on a spread of them
CASES = (
    BASE
    + [replace(c, name=c.name + "+noise", noisy=True, seed=i) for i, c in enumerate(BASE)]
    + [replace(BASE[i], name=BASE[i].name + "+hold", hold=True) for i in (0, 2, 3, 5, 9, 11)]
    + [replace(BASE[i], name=BASE[i].name + "+spike", spike=True) for i in (0, 1, 3, 6, 8, 10)]
    + [replace(BASE[i], name=BASE[i].name + "+change", change=10.0) for i in (0, 1, 2, 4, 7, 11)]
)


def _motion(case, t):
    """Normalised motion ``m(t)`` in [-1, 1] and its time derivative."""
    m = np.zeros_like(t)
    dm = np.zeros_like(t)
    for k, (freq, weight) in enumerate(case.tones):
        w = 2.0 * math.pi * freq
        phase = 0.7 * k
        m += weight * np.sin(w * t + phase)
        dm += weight * w * np.cos(w * t + phase)
    scale = float(sum(w for _, w in case.tones))
    return m / scale, dm / scale


@dataclass
class Record:
    """A generated battery record (arrays per sample)."""

    t: np.ndarray
    d: np.ndarray
    dd: np.ndarray
    force: np.ndarray  # measured (noise, spike)
    force_true: np.ndarray
    dd_meas: np.ndarray
    K: np.ndarray  # the material in force at each sample
    B: np.ndarray
    n: float
    noise_force: float
    hold: slice | None = None
    spike_index: int | None = None


def generate(case: Case) -> Record:
    """The record of ``case`` (module docstring), deterministic for its seed."""
    steps = int(round(case.duration * RATE_HZ))
    t = np.arange(steps) / RATE_HZ
    lo, hi = case.depth
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    if case.hold:
        # 10 s of motion, a hold at the depth reached, then the motion resumes where it was
        start, stop = int(case.event_time * RATE_HZ), int((case.event_time + HOLD_S) * RATE_HZ)
        tm = np.where(t < case.event_time, t, np.where(t < case.event_time + HOLD_S, case.event_time,
                                                       t - HOLD_S))
        m, dm = _motion(case, tm)
        dm[start:stop] = 0.0
        hold = slice(start, stop)
    else:
        m, dm = _motion(case, t)
        hold = None
    d = mid + half * m
    dd = half * dm
    K = np.full(steps, case.K)
    B = np.full(steps, case.B)
    if case.change != 1.0:
        after = t >= case.event_time
        K[after] *= case.change
        B[after] *= case.change
    f_true = d**case.n * (K + B * dd)
    if np.any(K + B * dd <= 0):
        raise InputError(f"case {case.name}: the law would pull (K + B dd <= 0)")
    rng = np.random.default_rng(case.seed)
    noise_f = NOISE_FORCE * float(np.sqrt(np.mean(f_true**2))) if case.noisy else 0.0
    noise_v = NOISE_RATE * float(np.sqrt(np.mean(dd**2))) if case.noisy else 0.0
    force = f_true + noise_f * rng.standard_normal(steps)
    dd_meas = dd + noise_v * rng.standard_normal(steps)
    spike = None
    if case.spike:
        spike = int(case.event_time * RATE_HZ)
        force[spike] = SPIKE * float(np.sqrt(np.mean(f_true**2)))
    return Record(t, d, dd, force, f_true, dd_meas, K, B, case.n, noise_f, hold, spike)


@dataclass
class CaseResult:
    """One estimator on one case.

    Attributes
    ----------
    case, method : str
        The case's and the estimator's names.
    passed : bool
        Whether every criterion held (module docstring).
    why : str
        The criteria that failed, in words ("" when it passed).
    estimate, truth : dict
        K, B, n at the end of the record, estimated (for the methods that estimate them) and true
        (the final material).
    errors : dict
        Relative errors of K, B, n; ``force_rms``, the RMS force error over the last 2 s (N), and
        ``force_rel``, the same over the RMS force.
    health, health_reason : str
        The estimator's own verdict at the end (:attr:`~huntcrossley.estimators.Estimator.health`).
    counts : dict
        Samples by status.
    seconds : float
        Time the estimator took over the record.
    checks : dict
        What the criteria measured besides the errors, and ``limits``: each judged quantity's
        relative limit (K, B, n against the truth, ``force_rel`` and ``B_force_rel`` against the
        RMS force).
    """

    case: str
    method: str
    passed: bool
    why: str
    estimate: dict
    truth: dict
    errors: dict
    health: str
    counts: dict
    seconds: float
    checks: dict = field(default_factory=dict)
    health_reason: str = ""

    def worst(self):
        """The judged error nearest its limit (or furthest beyond it): ``(quantity, error,
        limit)``, relative errors (module docstring), or None when no error was judged (Haddadi
        where its linearisation does not hold)."""
        limits = self.checks.get("limits", {})
        judged = [(k, self.errors[k], lim) for k, lim in limits.items() if k in self.errors]
        if not judged:
            return None
        return max(judged, key=lambda x: x[1] / x[2] if math.isfinite(x[1]) else math.inf)

    def as_dict(self):
        """JSON-ready form."""
        return {"case": self.case, "method": self.method, "passed": self.passed, "why": self.why,
                "estimate": self.estimate, "truth": self.truth, "errors": self.errors,
                "health": self.health, "health_reason": self.health_reason, "counts": self.counts,
                "seconds": self.seconds, "checks": self.checks}


def linear_optimum(est, rec, last):
    """RMS force error over the ``last`` samples of the least-squares optimum of ``est``'s
    regressor family (module docstring), fitted here with ``numpy.linalg.lstsq`` to the noise-free
    force of the record's final material, a hold left out (one point would dominate the fit).

    The Chebyshev basis ``T_k(N_d d - 1)``, ``k < terms``, spans the polynomials of degree below
    ``terms`` in ``d`` whatever ``N_d``, so the optimum does not depend on the range the estimator
    chose; it is computed on Chebyshev polynomials over the observed depth range, for conditioning.
    The family is the method's own (its ``regressor_family``: Chebyshev polynomials over the
    observed depth range for the Chebyshev estimators, ``[d, d^2, d dd, d^2 dd]`` scaled for Quad
    Poly); a method without one is fitted by its own ``best_fixed_fit``.
    """
    keep = (rec.K == rec.K[-1]) & (rec.B == rec.B[-1])
    if rec.hold is not None:
        keep[rec.hold] = False
    d, dd, f = rec.d[keep], rec.dd[keep], rec.force_true[keep]
    A = est.regressor_family(d, dd)
    if A is None:
        fit = est.best_fixed_fit(d, dd, f)
        if fit is None:
            return math.nan
        return float(np.sqrt(np.mean((fit - f)[-last:] ** 2)))
    coef = np.linalg.lstsq(A, f, rcond=None)[0]
    err = (A @ coef - f)[-last:]
    return float(np.sqrt(np.mean(err**2)))


def judge(est, case, rec, hist):
    """Apply the module docstring's criteria to ``est`` after it ran over ``rec``.

    Parameters
    ----------
    est : Estimator
        The estimator, as the record left it.
    case : Case
        The case ``rec`` was generated from.
    rec : Record
        From :func:`generate`.
    hist : History
        What ``est.run`` returned over ``rec``.

    Returns
    -------
    passed : bool
    why : str
        The failed criteria, in words.
    estimate, errors, checks : dict
        As :class:`CaseResult` holds them.
    """
    n_last = int(2.0 * RATE_HZ)
    f_rms = float(np.sqrt(np.mean(rec.force_true**2)))
    checks = {}
    limits = {}
    truth = {"K": float(rec.K[-1]), "B": float(rec.B[-1]), "n": rec.n}
    estimate, errors = {}, {}
    reasons = []
    if est.estimates_hc:
        estimate = {"K": est.K, "B": est.B, "n": est.n}
        for k in ("K", "B", "n"):
            errors[k] = abs(estimate[k] / truth[k] - 1.0) if math.isfinite(estimate[k]) else math.inf
    # the force error over the last 2 s, at the true state, against the noise-free law
    pred = np.array([est.predict_force(a, b) for a, b in zip(rec.d[-n_last:], rec.dd[-n_last:], strict=True)])
    err_rms = float(np.sqrt(np.mean((pred - rec.force_true[-n_last:]) ** 2)))
    errors["force_rms"] = err_rms
    errors["force_rel"] = err_rms / f_rms
    if _judged_on(est) == "parameters":
        tol = {"K": 0.05, "B": 0.10, "n": 0.02} if case.noisy else {"K": 0.02, "B": 0.02, "n": 0.01}
        if est.noise_free_tolerance and not case.noisy:  # the method's own (Haddadi's)
            tol = dict(est.noise_free_tolerance)
        holds = est.validity_holds(rec.d, rec.dd, rec.K, rec.B, rec.n)  # None: valid everywhere
        if holds is not None:
            checks["linearisation_holds"] = holds
            if not holds and est.health == "converged":
                reasons.append("linearisation does not hold, yet health says converged")
        holds = holds is not False
        if holds and case.noisy:
            tail = slice(-n_last * 5, None)
            damping = rec.d[tail] ** rec.n * rec.B[tail] * rec.dd[tail]
            share = float(np.sqrt(np.mean(damping**2)) / np.sqrt(np.mean(rec.force_true[tail] ** 2)))
            checks["damping_share"] = share
            if share < 0.05:  # B barely shows: its force contribution must be within the noise
                contribution = abs(estimate["B"] - truth["B"]) * float(
                    np.sqrt(np.mean((rec.d[tail] ** rec.n * rec.dd[tail]) ** 2)))
                checks["B_force_error"] = contribution
                errors["B_force_rel"] = contribution / f_rms
                limits["B_force_rel"] = rec.noise_force / f_rms
                del tol["B"]
                if not contribution <= rec.noise_force:
                    reasons.append(f"B's force error {contribution:.2g} N above the noise "
                                   f"{rec.noise_force:.2g} N")
        if holds:
            limits.update(tol)
            for k, limit in tol.items():
                if not errors[k] <= limit:
                    reasons.append(f"{k} off by {100 * errors[k]:.3g} % (limit {100 * limit:g} %)")
    else:
        optimum = linear_optimum(est, rec, n_last)
        allowance = 3.0 * optimum + 1e-4 * f_rms + (rec.noise_force * 0.3 if case.noisy else 0.0)
        checks["optimum_rms"] = optimum
        limits["force_rel"] = allowance / f_rms
        if not err_rms <= allowance:
            reasons.append(f"force error {err_rms:.3g} N above 3x the optimum {optimum:.3g} N")
    if rec.hold is not None:
        after = hist.status[rec.hold.stop:]
        rejected = int(np.count_nonzero(after == 4))
        checks["rejected_after_hold"] = rejected
        if rejected > 200:
            reasons.append(f"{rejected} samples rejected after the hold (limit 200)")
    if rec.spike_index is not None:
        k = rec.spike_index
        before, after = hist.theta[k - 1], hist.theta[k]
        moved = float(np.max(np.abs(after - before) / np.maximum(np.abs(before), 1e-12)))
        checks["spike_move"] = moved
        if not moved <= 1e-6:
            reasons.append(f"the spike moved the estimate by {moved:.2g} (relative)")
    checks["limits"] = limits
    return not reasons, "; ".join(reasons), estimate, errors, checks


def _judged_on(est):
    """What the battery judges of ``est``: its ``judged_on``, or by default "parameters" where it
    estimates K, B, n, else "force"."""
    return est.judged_on or ("parameters" if est.estimates_hc else "force")


def run_case(method, case):
    """Run the registered estimator ``method`` with its defaults on ``case``."""
    from huntcrossley.estimators import estimator_health, make

    rec = generate(case)
    est = make(method)
    start = time.perf_counter()
    hist = est.run(rec.d, rec.dd_meas, rec.force)
    seconds = time.perf_counter() - start
    passed, why, estimate, errors, checks = judge(est, case, rec, hist)
    health, health_reason = estimator_health(est)
    return CaseResult(case=case.name, method=method, passed=passed, why=why, estimate=estimate,
                      truth={"K": float(rec.K[-1]), "B": float(rec.B[-1]), "n": rec.n},
                      errors=errors, health=health, counts=est.counts, seconds=seconds,
                      checks=checks, health_reason=health_reason)


def select_cases(spec):
    """The cases ``spec`` names: a comma-separated list (or a sequence) of case names and shell
    patterns (``paper*``, ``*+hold``), in :data:`CASES`' order, each once.

    Raises
    ------
    InputError
        If an entry names no case, or none is given.

    Examples
    --------
    >>> [c.name for c in select_cases("paper,*+spike")][:3]
    ['paper', 'paper+spike', 'firm-13+spike']
    """
    import fnmatch

    entries = listed("the case list", spec, "case", "case names or patterns such as 'paper*' or '*+hold'")
    names = [c.name for c in CASES]
    chosen = set()
    for entry in entries:
        matched = fnmatch.filter(names, entry)
        if not matched:
            raise InputError(f"no case matches {entry!r}; cases are {', '.join(names)}")
        chosen.update(matched)
    return [c for c in CASES if c.name in chosen]


@dataclass(frozen=True)
class BatteryPoint:
    """One estimator on one case of the battery, with a noise seed: a point of the sweep
    experiment ``materials`` (docs/sweeps.md).

    Attributes
    ----------
    case : str
        A name in :data:`CASES`.
    method : str
        A registered estimator (:data:`huntcrossley.estimators.ESTIMATORS`).
    seed : int, optional
        The noise seed, replacing the case's own (None: the case's); it changes nothing in a
        noise-free case.
    """

    case: str = "paper"
    method: str = "lm"
    seed: int | None = None

    def __post_init__(self):
        from huntcrossley.estimators import ESTIMATORS

        names = [c.name for c in CASES]
        if self.case not in names:
            raise InputError(f"unknown case {self.case!r}; cases are {', '.join(names)}")
        if self.method not in ESTIMATORS:
            raise InputError(f"unknown method {self.method!r}; choose from {', '.join(ESTIMATORS)}")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)
                                      or not 0 <= self.seed < 2**63):
            raise InputError(f"seed must be a non-negative whole number below 2^63, got {self.seed!r}")

    def with_(self, **changes):
        """A copy with some fields changed, validated again."""
        return replace(self, **changes)

    def resolved(self):
        """The :class:`Case` this point runs (its seed replaced when one is given)."""
        case = next(c for c in CASES if c.name == self.case)
        return case if self.seed is None else replace(case, seed=self.seed)

    def run(self):
        """:func:`run_case` of this point."""
        return run_case(self.method, self.resolved())


def _run_pair(args):
    return run_case(*args)


def battery_methods(methods=None):
    """The methods a battery runs: ``methods`` (registered estimators' names, each once), or by
    default every registered estimator but the paper-form variants; InputError otherwise."""
    from huntcrossley.estimators import ESTIMATORS

    return known_methods(methods or [n for n, c in ESTIMATORS.items() if not c.variant_of], ESTIMATORS)


def run_battery(methods=None, cases=None, *, jobs=1, progress=None):
    """Every case for every method (default: all registered estimators but the paper-form
    variants, all of :data:`CASES`; :func:`battery_methods`); ``jobs`` worker processes. Returns a
    list of CaseResult."""
    methods = battery_methods(methods)
    cases = list(cases or CASES)
    pairs = [(m, c) for m in methods for c in cases]
    results = []
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(jobs) as pool:
            for i, r in enumerate(pool.map(_run_pair, pairs, chunksize=4), 1):
                results.append(r)
                _report(progress, i, len(pairs), r)
    else:
        for i, pair in enumerate(pairs, 1):
            r = run_case(*pair)
            results.append(r)
            _report(progress, i, len(pairs), r)
    return results


def _report(progress, i, total, r):
    if progress is not None and (i == total or i % 25 == 0 or not r.passed):
        status = "ok" if r.passed else f"FAIL ({r.why})"
        print(f"[{i}/{total}] {r.method} on {r.case}: {status}", file=progress, flush=True)


def format_table(results):
    """Pass/fail per estimator and case, as text: one row per case, one column per method (as
    wide as its name), and the cases passed per method."""
    methods = list(dict.fromkeys(r.method for r in results))
    cases = list(dict.fromkeys(r.case for r in results))
    grid = {(r.method, r.case): r for r in results}
    width = max(len(c) for c in cases + ["passed"]) + 2
    totals = [sum(grid[(m, c)].passed for c in cases if (m, c) in grid) for m in methods]
    counts = [sum((m, c) in grid for c in cases) for m in methods]
    widths = [max(len(m), len(f"{t}/{n}"), 4) for m, t, n in zip(methods, totals, counts, strict=True)]
    lines = [" " * width + " ".join(f"{m:>{w}s}" for m, w in zip(methods, widths, strict=True))]
    for c in cases:
        cells = []
        for m, w in zip(methods, widths, strict=True):
            r = grid.get((m, c))
            cells.append(f"{'-' if r is None else ('pass' if r.passed else 'FAIL'):>{w}s}")
        lines.append(f"{c:{width}s}" + " ".join(cells))
    lines.append(f"{'passed':{width}s}" + " ".join(
        f"{f'{t}/{n}':>{w}s}" for t, n, w in zip(totals, counts, widths, strict=True)))
    return "\n".join(lines)
