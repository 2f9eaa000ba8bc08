"""The calibration study: how often each estimator's intervals cover the truth, and how often its
``"converged"`` is wrong (docs/estimators.md, "Uncertainty").

One :class:`CoveragePoint` is one estimator on one seeded record: a sinusoidal indentation of one
of :data:`MATERIALS` at 1 kHz, with white Gaussian noise on the force (a fraction of its peak), the
depth and the rate. Its row says, per parameter, whether the estimator marked it identified,
whether its 95 % interval covered the truth, and whether the truth lay outside its 99.9 % interval;
and, as a fourth quantity ``F``, whether the 95 % interval of the mean force it predicts
(``force_interval``) covered the law's force at one point of the motion, drawn from the seed
(:meth:`CoveragePoint.force_point`). The force regressions (:data:`FORCE_METHODS`), which give
no K, B, n intervals, are judged on ``F`` alone. :func:`coverage_table` gathers rows into the fraction
covered per estimator and quantity, each with its binomial 95 % interval. It is the sweep
experiment ``coverage`` (``examples/coverage.toml``) and a section of the reproduction report.

Where an estimator leaves B unidentified, K's interval is of ``K + B v`` at the rate ``v`` it
weighed (K absorbs B times the rate): that is the truth it is judged against.

>>> point = CoveragePoint(method="lm", material="silicone", seed=0)
>>> row = point.run()
>>> row["K_identified"], row["K_covered"]
(True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from huntcrossley._validate import MAX_INT, InputError, nonnegative, positive
from huntcrossley.model.contact import hunt_crossley_force

__all__ = ["FORCE_METHODS", "HC_METHODS", "MATERIALS", "METHODS", "CoveragePoint", "chance_range",
           "coverage_rows", "coverage_table", "format_coverage", "interval_truth", "judged",
           "standardised_error", "z_rms_text"]

#: the K, B, n estimators whose intervals the study judges
HC_METHODS = ("haddadi", "gradient_descent", "lm", "ekf", "ukf", "bayes")
#: the force regressions, judged on their force intervals alone (they give no K, B, n intervals)
FORCE_METHODS = ("quadpoly", "chebyshev_rls", "chebyshev_kf")
#: every method the study judges
METHODS = HC_METHODS + FORCE_METHODS

#: name -> (K, B, n, centre depth (m), amplitude (m), frequency (Hz)): a soft gel, a damped gel
#: (damping about a fifth of the force), a silicone (0.2 %), a stiff rubber
MATERIALS = {"gel": (40.0, 8.0, 1.2, 0.02, 0.01, 1.5),
             "damped-gel": (100.0, 150.0, 1.4, 0.02, 0.01, 2.0),
             "silicone": (2e4, 800.0, 1.3, 0.005, 0.003, 1.5),
             "rubber": (4e5, 6e3, 1.5, 0.002, 0.001, 1.5)}

PARAMETERS = ("K", "B", "n")
#: the parameters and the mean force at the point :meth:`CoveragePoint.force_point` draws
QUANTITIES = (*PARAMETERS, "F")


@dataclass(frozen=True)
class CoveragePoint:
    """One estimator on one seeded record of the calibration study.

    Attributes
    ----------
    method : str
        A registered estimator (one without K, B, n of its own is judged on its force alone).
    material : str
        A name in :data:`MATERIALS`.
    seed : int
        Seed of the record's noise.
    duration : float
        Record length (s), at 1 kHz.
    noise_force : float
        Force noise's standard deviation as a fraction of the peak force (default 1 %).
    noise_position, noise_velocity : float
        Depth (m) and rate (m/s) noise's standard deviations (default 10 um, 1 mm/s).
    """

    method: str = "lm"
    material: str = "silicone"
    seed: int = 0
    duration: float = 5.0
    noise_force: float = 0.01
    noise_position: float = 1e-5
    noise_velocity: float = 1e-3

    def __post_init__(self):
        from huntcrossley.estimators import ESTIMATORS

        if self.method not in ESTIMATORS:
            raise InputError(f"method must be a registered estimator ({', '.join(ESTIMATORS)}), "
                             f"got {self.method!r}")
        if self.material not in MATERIALS:
            raise InputError(f"unknown material {self.material!r}; materials are "
                             f"{', '.join(MATERIALS)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed <= MAX_INT:
            raise InputError(f"seed must be a non-negative whole number, got {self.seed!r}")
        positive("duration", self.duration)
        if not 0.1 <= self.duration <= 600.0:
            raise InputError(f"duration must be from 0.1 to 600 s, got {self.duration:g} s")
        for name in ("noise_force", "noise_position", "noise_velocity"):
            nonnegative(name, getattr(self, name))
        if self.noise_force > 1.0:
            raise InputError(f"noise_force is a fraction of the peak force, at most 1, got "
                             f"{self.noise_force:g}")

    def with_(self, **changes):
        """A copy with some fields changed, validated again."""
        return replace(self, **changes)

    def _motion(self, phase):
        """Depth, rate and the law's force of the material's sinusoid at ``phase`` (rad)."""
        K, B, n, centre, amplitude, hz = MATERIALS[self.material]
        d = centre + amplitude * np.sin(phase)
        dd = amplitude * (2 * np.pi * hz) * np.cos(phase)
        return d, dd, hunt_crossley_force(d, dd, K, B, n, clip_tensile=False)

    def record(self):
        """``(d, dd, force, (K, B, n))``: the noisy record and the truth."""
        K, B, n, _, _, hz = MATERIALS[self.material]
        # each material its own noise: a seed shared across materials would repeat the runs' errors
        rng = np.random.default_rng((self.seed, list(MATERIALS).index(self.material)))
        t = np.arange(int(round(self.duration * 1000))) * 1e-3
        d, dd, f = self._motion(2 * np.pi * hz * t)
        return (d + self.noise_position * rng.standard_normal(t.size),
                dd + self.noise_velocity * rng.standard_normal(t.size),
                f + self.noise_force * np.abs(f).max() * rng.standard_normal(t.size), (K, B, n))

    def force_point(self):
        """``(d, dd, force)``: the point of the motion at which the mean force's interval is
        judged, at a phase drawn uniformly from the seed (apart from the record's noise), and the
        law's force there."""
        rng = np.random.default_rng((self.seed, list(MATERIALS).index(self.material), 1))
        return tuple(float(x) for x in self._motion(rng.uniform(0.0, 2.0 * np.pi)))

    def run(self):
        """Run the estimator over the record; its row (see the module docstring)."""
        from huntcrossley.estimators import make

        d, dd, f, truth = self.record()
        est = make(self.method)
        est.run(d, dd, f)
        xq, vq, fq = self.force_point()
        f95 = est.force_interval(xq, vq, 0.95)
        i95, i999 = est.interval(0.95), est.interval(0.999)
        target = interval_truth(est, i95, truth)
        row = {"method": self.method, "material": self.material, "health": est.health,
               "health_reason": est.health_reason}
        outside = False
        for k in PARAMETERS:
            lo, hi = i95[k] if i95[k] is not None else (None, None)
            row[f"{k}_true"] = target[k]
            row[f"{k}_identified"] = i95[k] is not None
            row[f"{k}_lo"], row[f"{k}_hi"] = lo, hi
            row[f"{k}_covered"] = None if lo is None else bool(lo <= target[k] <= hi)
            row[f"{k}_z"] = None if lo is None else standardised_error(lo, hi, target[k])
            out = i999[k] is not None and not i999[k][0] <= target[k] <= i999[k][1]
            row[f"{k}_outside_999"] = bool(out) if i999[k] is not None else None
            outside |= out
        row["converged_wrong"] = est.health == "converged" and bool(outside)
        lo, hi = f95 if f95 is not None else (None, None)
        row.update({"F_true": fq, "F_identified": f95 is not None, "F_lo": lo, "F_hi": hi,
                    "F_covered": None if lo is None else bool(lo <= fq <= hi),
                    "F_z": None if lo is None else standardised_error(
                        lo, hi, fq, centre=est.predict_force(xq, vq))})
        return row


def standardised_error(lo, hi, truth, level=0.95, centre=None):
    """``(centre - truth) / sd`` of an interval ``[lo, hi]`` read as ``centre +- z sd`` at
    ``level``: over many runs its RMS is 1 where the intervals have the right width, below 1
    where they are too wide, above where too narrow (what coverage alone shows only over hundreds
    of runs: 40 of 40 covered is as likely from right intervals as from ones twice too wide).
    With ``centre`` (the estimate, for an interval not centred on it), ``sd`` is the half-width on
    the truth's side of it over ``z``."""
    from scipy.stats import norm

    z = norm.ppf(0.5 + level / 2)
    if centre is None:
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    else:
        half = hi - centre if truth > centre else centre - lo
    return float((centre - truth) / (half / z)) if half > 0 else None


def interval_truth(est, interval, truth):
    """The truth each of ``est``'s intervals (``est.interval()``) is of, ``{"K", "B", "n"}``, for
    the material ``truth = (K, B, n)``: where B is not identified, K's is of ``K + B v`` at the rate
    ``v`` the estimator weighed (module docstring)."""
    target = dict(zip(PARAMETERS, truth, strict=True))
    rate = est.absorbed_rate
    if interval["B"] is None and interval["K"] is not None and rate is not None:
        given = (getattr(est, "B_prior", None) or (0.0,))[0]  # bayes's K is given B at its prior mean
        target["K"] = truth[0] + rate * (truth[1] - given)
    return target


def coverage_rows(methods=METHODS, materials=tuple(MATERIALS), seeds=10, **settings):
    """The study's rows: every method on every material for seeds ``0 .. seeds - 1``."""
    return [CoveragePoint(method=m, material=mat, seed=s, **settings).run()
            for m in methods for mat in materials for s in range(seeds)]


def _binomial_interval(hits, count, level=0.95):
    """Wilson's score interval of a fraction ``hits / count`` (None for no runs)."""
    from scipy.stats import binomtest

    if count == 0:
        return None
    ci = binomtest(hits, count).proportion_ci(confidence_level=level, method="wilson")
    return (float(ci.low), float(ci.high))


def coverage_table(rows):
    """Per method and quantity (K, B, n and the mean force F): runs, identified (for F: with a
    force interval), covered (95 % interval), the fraction covered with its Wilson 95 % interval
    (None where nothing was identified) and the RMS of the :func:`standardised_error`
    (``z_rms``); per method: whether it reports intervals of K, B, n (``identifies``), runs ended
    ``"converged"`` and of those, how many with a truth outside the 99.9 % interval.

    Rows with an ``error`` (a sweep point that failed) are counted in ``failed`` only; rows
    without F (stored before it was judged) leave its cell empty.
    """
    from huntcrossley.estimators import ESTIMATORS

    table = {}
    for row in rows:
        method = row["method"]
        entry = table.setdefault(method, {"runs": 0, "failed": 0, "converged": 0,
                                          "converged_wrong": 0,
                                          "identifies": method not in ESTIMATORS
                                          or bool(ESTIMATORS[method].identifies),
                                          **{k: {"identified": 0, "covered": 0, "z": []}
                                             for k in QUANTITIES}})
        if _given(row.get("error")):
            entry["failed"] += 1
            continue
        entry["runs"] += 1
        entry["converged"] += row["health"] == "converged"
        entry["converged_wrong"] += _given(row["converged_wrong"])
        for k in QUANTITIES:
            entry[k]["identified"] += _given(row.get(f"{k}_identified"))
            entry[k]["covered"] += _given(row.get(f"{k}_covered"))
            if _given(row.get(f"{k}_z"), numbers=True):
                entry[k]["z"].append(float(row[f"{k}_z"]))
    for entry in table.values():
        for k in QUANTITIES:
            c = entry[k]
            c["fraction"] = c["covered"] / c["identified"] if c["identified"] else None
            c["fraction_interval"] = _binomial_interval(c["covered"], c["identified"])
            z = c.pop("z")
            c["z_rms"] = float(np.sqrt(np.mean(np.square(z)))) if z else None
            c["z_rms_chance"] = chance_range(len(z))
    return table


def chance_range(runs, level=0.95):
    """Where the RMS of ``runs`` standardised errors falls with probability ``level`` when the
    intervals have the right width: the sum of their squares is then chi-squared with ``runs``
    degrees of freedom. Over 40 runs it is about 0.78 to 1.22, so an RMS of 1.2 there is chance,
    not a narrow interval. None for no runs."""
    from scipy.stats import chi2

    if runs == 0:
        return None
    tail = (1 - level) / 2
    return (math.sqrt(chi2.ppf(tail, runs) / runs), math.sqrt(chi2.ppf(1 - tail, runs) / runs))


def z_rms_text(cell):
    """A :func:`coverage_table` cell's RMS standardised error with the range right widths give by
    chance over as many runs, ``"1.02 [0.90-1.10]"``, or ``"-"`` where it was never identified."""
    if cell.get("z_rms") is None:
        return "-"
    lo, hi = cell["z_rms_chance"]
    return f"{cell['z_rms']:.2f} [{lo:.2f}-{hi:.2f}]"


def judged(entry, quantity):
    """Whether a :func:`coverage_table` entry's ``quantity`` ("K", "B", "n" or "F") is judged:
    the mean force always, K, B and n for a method that reports their intervals."""
    return quantity == "F" or entry.get("identifies", True)


def _given(value, numbers=False):
    """Whether a row's entry holds something: not None, not NaN (rows read back from a sweep's
    Parquet files through pandas have NaN where a value is missing), and, unless ``numbers``,
    true or a non-empty error."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return False
    return True if numbers else bool(value)


def format_coverage(table):
    """:func:`coverage_table` as text: per K, B, n method, each parameter's covered / identified
    and the fraction with its Wilson 95 % interval, and how often ``"converged"`` was wrong; the
    same for every method's mean force; then the RMS standardised errors."""

    def cell(c):
        if c["fraction"] is None:
            return "not identified"
        lo, hi = c["fraction_interval"]
        return f"{c['covered']}/{c['identified']} {100 * c['fraction']:.0f}% [{100 * lo:.0f}-{100 * hi:.0f}]"

    def z_cell(e, k):
        return z_rms_text(e[k]) if judged(e, k) else "no interval"

    lines = [f"{'method':17s}{'K covered':>22s}{'B covered':>22s}{'n covered':>22s}"
             f"{'converged (wrong)':>19s}{'F covered':>24s}"]
    for m, e in table.items():
        hc = ("".join(f"{cell(e[k]):>22s}" for k in PARAMETERS)
              + f"{e['converged']:>13d} ({e['converged_wrong']})" if judged(e, "K")
              else f"{'no K, B, n intervals':>66s}{e['converged']:>13d} (-)")
        lines.append(f"{m:17s}" + hc + f"{cell(e['F']):>24s}")
    lines.append("RMS of (centre - truth) / sd, sd = half-width / 1.96 (for F: the estimate's force "
                 "for the centre, the half-width on the truth's side of it; 1: intervals of the right "
                 "width; below 1 too wide, above too narrow), and in brackets the range 95 % of "
                 "such RMSs over as many runs fall in where the widths are right")
    lines.append(f"{'method':17s}" + "".join(f"{k:>19s}" for k in QUANTITIES))
    for m, e in table.items():
        lines.append(f"{m:17s}" + "".join(f"{z_cell(e, k):>19s}" for k in QUANTITIES))
    return "\n".join(lines)
