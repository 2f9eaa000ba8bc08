"""Fit K, B, n to a recorded contact, and say what the data can identify.

The default fit is nonlinear least squares of ``F = K d^n + B d^n dd`` over every in-contact sample
(``0 < d <= max_depth``), solved by the same Levenberg-Marquardt kernel the online ``lm`` estimator
uses (:func:`huntcrossley.estimators.nonlinear.fit_least_squares`), started from the log-linear fit
``ln F = ln K + n ln d``. ``method`` may instead name any online estimator that estimates K, B, n
(:func:`fit_methods`), run over the record; its final K, B, n are reported with the same
statistics.

Scaling. The fit runs on depth, rate and force divided by their own scales (the deepest depth,
the RMS rate, the RMS force), so that the numbers the solver sees are near 1 whatever the units;
K and B are converted back in logarithms, and a value beyond the float range is an error, not an
infinity.

Confidence intervals are the usual linearised ones: ``cov = s^2 (J^T J)^-1`` with
``s^2 = SSR / (N - p)``, half-width ``t_{0.975, N-p} sqrt(cov_ii)``, carried through the scaling
by its Jacobian. Where ``J^T J`` is singular there is no interval, and the result says so. Where
a contact point ``d0`` was fitted and applied (below) it is a fourth parameter, ``p`` counts it,
and K, B, n's intervals carry its doubt: their covariance gains ``g g^T var(d0)``, ``g`` how the
fit moves per unit of ``d0`` (through its Jacobian column ``-dF/dd = -n F / d``) and ``var(d0)``
from its profile interval.

Identifiability. A parameter's variance inflation factor ``VIF_i = 1 / (1 - R_i^2)``, ``R_i^2`` the
fit of its Jacobian column on the others', measures how collinear it is. When ``VIF_B > 1000`` (the
approach speed barely varies, so ``B d^n dd`` is ``K d^n`` times a constant), B is reported as not
identifiable and the model refitted without it: K then stands for ``K + B mean(dd)``. When
``VIF_n > 1e4``, n is flagged likewise. A narrow depth range shows less in ``VIF_n`` (the scaled
problem's K is the force at the deepest depth, which stays determined) than in n's interval: the
batch fit reports n not identifiable when its 95 % interval is wider than :data:`N_INTERVAL_MAX`, and then
neither are K and B, whose units carry n (the force at the reference depth, below, is what such
data determine). A parameter not identifiable is reported without a number (None), with the
reason; :attr:`FitResult.law` keeps the law fitted. When the rate was derived from
the depth and its estimated error is too large to trust (:mod:`huntcrossley.rate`), B is reported
as not identifiable, with the reason; K and n still come from the fit with the damping term.

What the data must have, else :class:`~huntcrossley.InputError` says what they lack: at least
:data:`MIN_SAMPLES` samples in contact with a positive force, a depth and a force that vary, and
magnitudes within the estimators' plausibility limits (depth at most 100 m and at least
:data:`DEPTH_MIN`, rate at most 1e4 m/s, force at most 1e9 N).

Warnings (:attr:`FitResult.warnings`): up to :data:`OUTLIER_SHARE` of the samples farther from the
fit than :data:`OUTLIER` robust spreads of the residuals (a glitch the fit is pulled toward), a
force RMSE above :data:`POOR_FIT` of the RMS force (one
Hunt-Crossley law does not describe the data), n at the solver's limits (0.01 or 10) or outside
them, a significantly negative B (which no passive material has), or an online estimator that did
not end healthy (its :attr:`~huntcrossley.estimators.Estimator.health` is not ``"converged"``:
``"ekf: unexcited (why)"``; :attr:`FitResult.health` and ``health_reason`` hold its verdict).

Instrument conventions. ``invert_force`` reads a load cell that gives compression as negative,
``invert_position`` a position that decreases into the sample (depth = offset - position). Without
them: a force that is mostly negative in contact is refused, naming ``invert_force``, and so is one
with neither sign clearly dominant (noise around zero: no contact force); a force that
grows as the depth falls (rank correlation below :data:`INVERTED_RHO`) is read as an inverted
position, with a warning naming the flag.

The contact point. With ``find_contact`` (the CLI's default when no ``--contact-offset`` is given)
the depth of first contact ``d0`` is fitted as a fourth parameter by profiling: for each ``d0`` the
law is fitted to the samples deeper than ``d0`` and the shallower ones count as zero force; the
``d0`` of least squared error is reported with its profile interval (``SSR(d0) <= SSR_min (1 +
F_{0.95}(1, N - 4) / (N - 4))``). It is applied (the depths shifted by it) when it cuts the squared
error at the given depths to below :data:`OFFSET_GAIN` of it and its interval excludes 0, or when
the given depths have no contact at all; and warned about, naming ``--contact-offset``, when it is
farther from 0 than :data:`OFFSET_WARN` of the deepest depth (a forgotten offset rather than the
toe of a test) or the given depths had no contact. Without ``find_contact``, the contact point is
looked for too, and a warning names ``--contact-offset`` when it would be applied and either the
fit looks like a forgotten offset (an n above 4, an n at or outside the
solver's limits with R^2 above 0.99, more than 5 % of the samples in contact carrying under
1 % of the peak force, or force before contact: at least :data:`MIN_SAMPLES` samples, and 1 % of
the record, at depths <= 0 carrying more than :data:`EARLY_FORCE` of the peak) or the contact
point is far (:data:`OFFSET_WARN`) or cuts the squared error below :data:`OFFSET_STRONG` of it
(the position to give: the offset the depths were read with, ``contact_offset``, plus the
contact's depth); an odd n the contact point does
not explain, or force before contact it does not place, brings a hint too.

Steadier numbers for repeat tests. K and n trade off across repeats; the force the law gives at a
reference depth (by default half the deepest depth used, rounded down to one significant figure in
the data's unit; where that is shallower than every depth used, a preloaded record, the median
depth rounded to two) at the mean rate in contact varies far less. It is reported with its interval
(linearised through the same covariance), and, for a stated geometry and radius, as an equivalent
modulus ``E* = F_ref / (c depth^n_geo)`` (:func:`huntcrossley.model.hertz.equivalent_modulus`: a
sphere's ``c = (4/3) sqrt(R)``, ``n_geo = 3/2``; a flat punch's ``c = 2 a``, ``n_geo = 1``).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import stdtrit

from huntcrossley._validate import InputError, finite, flag
from huntcrossley.adequacy_events import MIN_BAND
from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.fit_checks import (
    DEPTH_MIN,
    MIN_SAMPLES,
    check_data,
    check_magnitudes,
    depth_noise_warning,
    glitches,
    metres,
    offset_text,
    online_reference,
    online_uncertainty,
    position_inverted,
    reference_depth_of,
    reference_force,
    refuse_negative_force,
    unnamed_units,
)
from huntcrossley.fit_contact import (
    OFFSET_GAIN,
    OFFSET_STRONG,
    OFFSET_WARN,
    PRELOADED,
    PROFILE_SAMPLES,
    contact_doubt,
    contact_hints,
    contact_point,
    initial_guess,
    preload,
    preloaded_text,
    solve,
)
from huntcrossley.io import Length, Record
from huntcrossley.model.contact import hunt_crossley_force, hunt_crossley_jacobian
from huntcrossley.model.vector import N_MAX, N_MIN

__all__ = ["DEPTH_MIN", "FitResult", "MIN_SAMPLES", "OFFSET_GAIN", "OFFSET_STRONG", "OFFSET_WARN", "POOR_FIT",
           "PROFILE_SAMPLES", "VIF_LIMIT", "fit_methods", "fit_record"]

VIF_LIMIT = {"B": 1e3, "n": 1e4}
#: force RMSE, relative to the RMS force, above which a fit is called poor
POOR_FIT = 0.05
#: n is not determined (nor, with it, K and B, whose units carry n) when its 95 % interval is
#: wider than this (chosen: wider than from a linear law, n = 1, to a quadratic one, n = 2)
N_INTERVAL_MAX = 1.0


def fit_methods():
    """The methods :func:`fit_record` accepts: ``batch`` and every registered estimator of K, B, n."""
    return ["batch"] + [name for name, cls in ESTIMATORS.items() if cls.estimates_hc]


@dataclass
class FitResult:
    """What :func:`fit_record` reports. K in N/m^n, B in N s/m^(n+1) (None when not identifiable),
    depths in m; ``ci95`` maps each parameter to its interval, or None where there is none;
    ``health`` and ``health_reason`` are an online estimator's verdict at the end of the record
    (None for ``batch``)."""

    K: float | None  # None where an online method did not identify it (``reasons`` says why)
    B: float | None
    n: float | None
    ci95: dict
    identifiable: dict
    reasons: dict
    force_rmse: float | None  # None where no law was determined (:attr:`determined`)
    r2: float | None
    samples_used: int
    depth_range: tuple
    method: str
    vif: dict
    d: np.ndarray = field(repr=False)
    dd: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)
    warnings: list = field(default_factory=list)
    damping: float = field(default=0.0, repr=False)  # the B in the fitted law, reported or not
    health: str | None = None  # an online estimator's verdict at the end (None for batch)
    health_reason: str | None = None
    #: the force at a reference depth: {"depth", "rate", "force", "ci95"} (m, m/s, N)
    reference_force: dict | None = None
    #: {"geometry", "radius", "depth", "value", "ci95"} (Pa) for a stated geometry, else None
    equivalent_modulus: dict | None = None
    #: the contact point found from the data: {"depth", "ci95", "applied", "ssr_gain"}, the depth
    #: in the given depths' coordinate (m), or None when none was looked for
    contact_point: dict | None = None
    #: which signs were inverted: {"force": bool, "position": bool}
    inverted: dict = field(default_factory=lambda: {"force": False, "position": False})
    #: a Bayesian method's posterior draws of (K, B, n), an array (draws, 3), else None
    posterior: np.ndarray | None = field(default=None, repr=False)
    #: the law fitted, (K, B, n), whatever was identified (the force, the residuals, the figure)
    law: tuple | None = field(default=None, repr=False)
    #: what one law misses (:func:`huntcrossley.adequacy.diagnose`): [{"effect", "evidence",
    #: "suggestion"}], empty when the law fits; ``t`` the samples' times (s)
    adequacy: list = field(default_factory=list)
    t: np.ndarray | None = field(default=None, repr=False)
    #: the force offset subtracted from every sample (N, ``fit_record``'s ``force_offset``)
    force_offset: float = 0.0

    @property
    def determined(self):
        """Whether there is a law: False where an online method determined none of K, B, n."""
        return self.law is not None or self.n is not None

    def predict(self, d, dd):
        """Force of the fitted law at (d, dd) (the raw law, unclipped, as fitted); an
        :class:`~huntcrossley.InputError` where no law was determined (:attr:`determined`)."""
        if not self.determined:
            raise InputError(f"{self.method} determined no law from these data: nothing to predict")
        K, B, n = self.law if self.law is not None else (self.K, self.damping, self.n)
        return hunt_crossley_force(d, dd, K, B, n, clip_tensile=False)

    def units(self):
        """The units of K, B and n for this fit's n (n itself where none was determined)."""
        n = self.law[2] if self.law is not None else self.n
        if n is None or self.K is self.B is self.n is None:  # no law, or none of it determined
            return {"K": "N/m^n", "B": "N s/m^(n+1)", "n": "dimensionless"}
        return {"K": f"N/m^{n:.4g}", "B": f"N s/m^{n + 1:.4g}", "n": "dimensionless"}

    def as_dict(self):
        """JSON-ready form (the data left out)."""
        return {"K": self.K, "B": self.B, "n": self.n, "units": self.units(), "ci95": self.ci95,
                "identifiable": self.identifiable, "reasons": self.reasons,
                "force_rmse": self.force_rmse, "r2": self.r2, "samples_used": self.samples_used,
                "depth_range": list(self.depth_range), "method": self.method, "vif": self.vif,
                "warnings": self.warnings, "health": self.health,
                "health_reason": self.health_reason, "reference_force": self.reference_force,
                "equivalent_modulus": self.equivalent_modulus, "contact_point": self.contact_point,
                "inverted": self.inverted, "force_offset": self.force_offset, "adequacy": self.adequacy}


def _record_settings(method, t):
    """The settings an online method takes from the record: a filter's sample step ``dt`` (its
    motion model predicts the depth ``dt`` ahead), the median step between the samples it runs on
    (the default, 1 ms, would be a 1 kHz loop's)."""
    steps = np.diff(np.asarray(t, dtype=float))
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if "dt" not in inspect.signature(ESTIMATORS[method]).parameters or not steps.size:
        return {}
    return {"dt": float(np.median(steps))}


def _undetermined(record, keep, d, dd, force, method, est, health, health_reason, warnings,
                  contact, inverted, unit, reference_depth):
    """The result of an online method that determined none of K, B, n: no law, so no force RMSE,
    no reference force and no check of the law's adequacy (each would judge a placeholder)."""
    why = (est.identification if est.has_estimate else
           dict.fromkeys(("K", "B", "n"), f"{method} holds no estimate: {health_reason}"))
    warnings.append(f"{method} determined none of K, B, n from these data, so there is no law to "
                    "judge (no force RMSE, no reference force or modulus, no adequacy check); the batch fit "
                    "(method 'batch') fits the whole record at once")
    depth = reference_depth_of(d, unit, reference_depth)
    none = dict.fromkeys(("K", "B", "n"))
    return FitResult(
        K=None, B=None, n=None, ci95=dict(none), identifiable=dict.fromkeys(none, False),
        reasons=dict(why), force_rmse=None, r2=None, samples_used=int(len(d)),
        depth_range=(float(d.min()), float(d.max())), method=method, vif={}, d=d, dd=dd,
        force=force, warnings=warnings, health=health, health_reason=health_reason,
        reference_force={"depth": depth, "rate": float(np.mean(dd)), "force": None, "ci95": None},
        contact_point=contact, inverted=inverted, t=record.t[keep])


def _vif(J):
    """Variance inflation factor of each column of J (after centring-free scaling)."""
    norms = np.linalg.norm(J, axis=0)
    if np.any(norms == 0):  # a column that is zero throughout (no rate at all) identifies nothing
        return [math.inf if norm == 0 else 1.0 for norm in norms]
    Js = J / norms
    out = []
    for i in range(J.shape[1]):
        others = np.delete(Js, i, axis=1)
        coef, *_ = np.linalg.lstsq(others, Js[:, i], rcond=None)
        resid = Js[:, i] - others @ coef
        r2 = 1.0 - resid @ resid  # columns have unit norm
        out.append(math.inf if r2 >= 1.0 else 1.0 / (1.0 - r2))
    return out


def _to_scaled(theta, scales):
    """[K, B, n] in SI units -> the scaled problem's (module docstring)."""
    D, V, F = scales
    K, B, n = theta
    return np.array([K * D**n / F, B * D**n * V / F, n])


def _from_scaled(theta_s, scales):
    """The scaled problem's [K', B', n] -> SI units, refusing values beyond the float range."""
    D, V, F = scales
    Ks, Bs, n = theta_s
    out = [n]
    for name, value, extra in (("K", Ks, 1.0), ("B", Bs, V)):
        if value == 0:
            out.insert(-1, 0.0)
            continue
        log = math.log(abs(value)) + math.log(F) - n * math.log(D) - math.log(extra)
        if log > 709.0:
            raise InputError(f"the fitted {name} is about e^{log:.4g}, beyond the float range: check "
                             "the units of the data")
        out.insert(-1, math.copysign(math.exp(log), value))
    return np.array(out)


def fit_record(record: Record, *, method="batch", max_depth=None, invert_force=False,
               invert_position=False, find_contact=False, reference_depth=None, geometry=None,
               radius=None, contact_offset=0.0, force_offset=0.0):
    """Fit K, B, n to ``record`` (module docstring).

    Parameters
    ----------
    record : Record
    method : str
        One of :func:`fit_methods`: ``"batch"`` (default) or an online estimator of K, B, n.
    max_depth : float or Length, optional
        Use only samples with depth at most this (a number in m, or a
        :class:`~huntcrossley.io.Length`, a bare one in the record's position unit).
    invert_force : bool
        The force reads compression as negative: use its negative.
    invert_position : bool
        The position decreases into the sample: depth = offset - position (the record's depth
        negated).
    find_contact : bool
        Fit the contact point as a fourth parameter and apply it when the data call for it
        (module docstring); default False, the record's depths as they are.
    reference_depth : float or Length, optional
        The depth of :attr:`FitResult.reference_force` (default: half the deepest depth used,
        rounded down to one significant figure in the data's unit; in a preloaded record the
        median depth, module docstring).
    geometry : {"sphere", "flat-punch"}, optional
        With ``radius`` (m or a Length; a sphere's R*, a punch's a): report the equivalent modulus.
    contact_offset : float, Length or None
        The position (m, or a :class:`~huntcrossley.io.Length`) the record's depths count from
        (its reader's ``contact_offset``), so that a contact point found is named as the position
        to give; None where the depths of several files count from different ones (the hint then
        names the shift).
    force_offset : float
        The force the load cell reads at no load (N, compression positive, as after
        ``invert_force``), subtracted from every sample: a zero that is off (module docstring).

    Returns
    -------
    FitResult
    """
    methods = fit_methods()
    if method not in methods:
        if method in ESTIMATORS:
            raise InputError(f"{method} estimates Chebyshev coefficients, not K, B, n; choose one of "
                             f"{', '.join(methods)}")
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(methods)}")
    if geometry is not None:
        from huntcrossley.model.hertz import GEOMETRIES

        if geometry not in GEOMETRIES:
            raise InputError(f"unknown geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")
        if radius is None:
            raise InputError(f"the equivalent modulus of a {geometry} needs its radius (--radius)")
    elif radius is not None:
        raise InputError("a radius needs a geometry (--geometry sphere or flat-punch)")
    unit = record.position_unit
    if contact_offset is not None:
        contact_offset = metres(contact_offset, unit, "contact offset")
    warnings = []
    invert_force, find_contact = flag("invert_force", invert_force), flag("find_contact", find_contact)
    invert_position = flag("invert_position", invert_position)
    inverted = {"force": invert_force, "position": invert_position}
    d_all, dd_all, f_all = record.d, record.dd, record.force
    if invert_force:
        f_all = -f_all
    force_offset = finite("force offset", force_offset)
    if force_offset:
        f_all = f_all - force_offset
    check_magnitudes(d_all, dd_all, f_all)
    refuse_negative_force(d_all, f_all, invert_force)
    if invert_position:
        d_all, dd_all = -d_all, -dd_all
    elif position_inverted(d_all, f_all):
        d_all, dd_all = -d_all, -dd_all
        inverted["position"] = True
        warnings.append("the force grows as the depth falls: the position decreases into the sample, "
                        "so it is read inverted (depth = offset - position); give --invert-position "
                        "(invert_position=True) to say so")
    limit = None
    if max_depth is not None:
        limit = metres(max_depth, unit, "max depth")
        if not (limit > 0 and math.isfinite(limit)):
            raise InputError(f"max depth must be a positive number, got {max_depth}")
    contact = None
    if find_contact:
        contact = contact_point(d_all, dd_all, f_all, limit)
        if contact is not None and contact["applied"]:
            d_all = d_all - contact["depth"]
            deepest = float(np.max(d_all if limit is None else np.minimum(d_all, limit)))
            if contact["ssr_gain"] is None or abs(contact["depth"]) > OFFSET_WARN * deepest:
                warnings.append(offset_text(contact, unit, inverted["position"], "fitted from there",
                                            contact_offset))
    keep = d_all > 0
    if limit is not None:
        keep &= d_all <= limit
        if not keep.any() and np.any(d_all > 0):
            bare = isinstance(max_depth, Length) and max_depth.unit is None
            raise InputError(f"no sample in contact is at most {limit:g} m deep (the shallowest is "
                             f"{np.min(d_all[d_all > 0]):.3g} m)"
                             + (f"; a length without a unit is in the data's unit, "
                                f"{record.position_unit}" if bare else ""))
    if not keep.any():
        raise InputError("no sample is in contact (depth > 0)" + (
            f" at the depths as given, and {preloaded_text(d_all, f_all)}" if find_contact
            and preload(d_all, f_all) > PRELOADED else ": check the contact offset and units"))
    d, dd, force = d_all[keep], dd_all[keep], f_all[keep]
    warnings += unnamed_units(record, d)
    if len(d) < MIN_SAMPLES:
        raise InputError(f"only {len(d)} samples in contact; the fit needs at least {MIN_SAMPLES}")
    check_data(d, dd, force)

    rms_rate = math.sqrt(float(np.mean(dd**2)))
    scales = (float(np.max(d)), rms_rate if rms_rate > 0 else 1.0, math.sqrt(float(np.mean(force**2))))
    ds, dds, fs = d / scales[0], dd / scales[1], force / scales[2]
    theta0 = initial_guess(ds, fs)
    reasons = {}
    health = health_reason = est = None
    if method == "batch":
        theta_s = solve(ds, dds, fs, True, theta0)
    else:
        est = make(method, **_record_settings(method, record.t[keep]))
        est.run(d, dd, force)
        theta_s = _to_scaled((est.K, est.B, est.n), scales)
        from huntcrossley.estimators import estimator_health

        health, health_reason = estimator_health(est)
        if health != "converged":
            warnings.append(f"{method}: {health} ({health_reason})")
        if not (est.has_estimate and any(est.identified.values())):
            undetermined = _undetermined(record, keep, d, dd, force, method, est, health, health_reason,
                                         warnings, contact, inverted, unit, reference_depth)
            undetermined.force_offset = force_offset
            return undetermined
    J = hunt_crossley_jacobian(ds, dds, *theta_s)
    vif = dict(zip(("K", "B", "n"), _vif(J), strict=True))
    with_b = True
    if vif["B"] > VIF_LIMIT["B"]:
        with_b = False
        if not np.any(dd):
            reasons["B"] = ("the rate is 0 in every sample in contact: B d^n dd carries no force to "
                            "fit B from")
        else:
            v, spread = float(np.mean(dd)), np.std(dd) / max(abs(np.mean(dd)), 1e-300)
            reasons["B"] = (f"B d^n dd is collinear with K d^n (VIF {vif['B']:.3g}): the rate barely varies "
                            f"(std/mean {spread:.3g}); K includes B times the mean rate {v:.3g} m/s")
            reasons["K"] = f"K is K + B v: it takes in B times the mean rate {v:.3g} m/s (B unidentified)"
        if method == "batch":
            theta_s = solve(ds, dds, fs, False, theta0)
        else:
            theta_s = np.array([theta_s[0] + theta_s[1] * np.mean(dds), 0.0, theta_s[2]])
    estimate = record.rate_estimate
    trusted = not (record.rate_derived and estimate is not None and not estimate.trusted)
    if with_b and not trusted:
        reasons["B"] = f"the derived rate cannot be trusted: {estimate.reason}"

    J = hunt_crossley_jacobian(ds, dds, *theta_s)
    F_s = hunt_crossley_force(ds, dds, *theta_s, clip_tensile=False)
    cols = [0, 1, 2] if with_b else [0, 2]
    J = J[:, cols]
    names = [("K", "B", "n")[c] for c in cols]
    # a contact point fitted and applied is a fourth parameter (module docstring): its column is
    # d/d(d0) of F(d - d0) = -dF/dd = -n F / d (the law's depth derivative)
    fitted_d0 = contact is not None and contact["applied"]
    d0_column = -theta_s[2] * F_s / ds if fitted_d0 else None
    resid_s = fs - F_s
    dof = max(len(d) - len(names) - fitted_d0, 1)
    s2 = resid_s @ resid_s / dof
    theta = _from_scaled(theta_s, scales)
    # d(theta)/d(theta_s): K = K' F D^-n, B = B' F D^-n / V, n = n
    log_d = math.log(scales[0])
    gain = [math.exp(min(math.log(scales[2]) - theta[2] * log_d - math.log(extra), 709.0))
            for extra in (1.0, scales[1])]  # dK/dK', dB/dB'
    T = np.array([[gain[0], 0.0, -theta[0] * log_d],
                  [0.0, gain[1], -theta[1] * log_d],
                  [0.0, 0.0, 1.0]])[np.ix_(cols, cols)]
    ci95 = dict.fromkeys(("K", "B", "n"))
    try:
        cov_s = (contact_doubt(J, d0_column, contact, scales[0], dof, s2) if fitted_d0
                 else s2 * np.linalg.inv(J.T @ J))
        cov = T @ cov_s @ T.T
        half = stdtrit(dof, 0.975) * np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        cov = None
        half = np.full(len(names), math.nan)
    values = {"K": float(theta[0]), "B": float(theta[1]), "n": float(theta[2])}
    for name, h in zip(names, half, strict=True):
        if math.isfinite(h):
            ci95[name] = [values[name] - h, values[name] + h]
        else:
            reasons.setdefault(f"ci95_{name}", "no interval: J^T J is singular at the solution")
    if method == "batch" and record.rate_derived and estimate is not None and estimate.noise > 0 \
            and np.all(np.isfinite(half)):
        noisy = depth_noise_warning(estimate.noise, (d_all, dd_all, f_all, limit, scales, theta_s, with_b,
                                                     solve), lambda shift: T @ shift[cols], half, names)
        warnings += [noisy] if noisy else []
    identifiable = {"K": True, "B": with_b and trusted, "n": True}
    vif_final = dict(zip(names, _vif(J), strict=True))
    if not with_b:
        vif_final["B"] = vif["B"]
    if vif_final["n"] > VIF_LIMIT["n"]:
        identifiable["n"] = False
        reasons["n"] = f"n is collinear with K (VIF {vif_final['n']:.3g}): the depth range is too narrow"
    elif method == "batch" and (ci95["n"] is None or not ci95["n"][1] - ci95["n"][0] <= N_INTERVAL_MAX):
        # (the batch fit's intervals are at its optimum; an online method's final estimate is
        # judged by its own identification)
        identifiable["n"] = False
        spread = ("no interval" if ci95["n"] is None else
                  f"its 95 % interval, [{ci95['n'][0]:.3g}, {ci95['n'][1]:.3g}], is wider than "
                  f"{N_INTERVAL_MAX:g}")
        reasons["n"] = (f"n is not determined: {spread}; the depths, {float(d.min()):.6g} to "
                        f"{float(d.max()):.6g} m, span too little to tell how the force grows with depth")
    if not identifiable["n"]:  # K's unit is N/m^n and B's N s/m^(n+1): neither is without n
        for name in ("K", "B"):
            if identifiable[name]:
                identifiable[name] = False
                reasons[name] = (f"{name}'s unit carries n, which these data do not determine; the force "
                                 "at the reference depth is what they do")
        ci95 = dict.fromkeys(ci95)
    if not identifiable["B"]:
        ci95["B"] = None

    resid = resid_s * scales[2]
    rmse = math.sqrt(float(np.mean(resid**2)))
    rms_force = scales[2]
    ss_tot = float(np.sum((force - force.mean()) ** 2))
    glitch = glitches(resid, force, record.t[keep])
    if glitch:
        warnings.append(glitch)
    if rmse > POOR_FIT * rms_force:
        why = ("one Hunt-Crossley law does not describe these data (a narrower depth range may)"
               if method == "batch" else
               f"{method}'s final estimate does not describe these data (the batch fit may)")
        if glitch:
            why = "the samples far off the rest may be why"
        warnings.append(f"poor fit: the force RMSE, {rmse:.3g} N, is {100 * rmse / rms_force:.2g} % of "
                        f"the RMS force; {why}")
    r2 = 1.0 - float(resid @ resid) / ss_tot
    n_fit = values["n"]
    if identifiable["n"]:  # else its reason says why: the data do not determine n, whatever it is
        if not N_MIN <= n_fit <= N_MAX:
            warnings.append(f"n = {n_fit:.4g} is outside the solver's range ({N_MIN:g} to {N_MAX:g}): the "
                            "law does not fit these data")
        elif not N_MIN * 1.001 < n_fit < N_MAX * 0.999:
            bound = N_MIN if n_fit <= N_MIN * 1.001 else N_MAX
            warnings.append(f"n = {n_fit:.4g} is at the solver's limit ({bound:g}; its range is {N_MIN:g} "
                            f"to {N_MAX:g}): the law does not fit these data")
    odd_n = identifiable["n"] and (n_fit > 4.0 or (r2 > 0.99 and not N_MIN * 1.001 < n_fit < N_MAX * 0.999))
    out = d_all <= 0  # out of contact: what tells a force offset from adhesion and from early force
    free = (f_all[out] if np.count_nonzero(out) >= MIN_BAND else None, d_all[out])
    warnings += contact_hints((d_all, dd_all, f_all), (d, force), free, limit, unit, inverted["position"],
                              contact_offset, contact, find_contact, (odd_n, n_fit))
    # an estimator with its own uncertainty (every Estimator) reports it; else the fit's stands
    online = online_uncertainty(est, reasons) if hasattr(est, "interval") else None
    if online is not None:  # the estimator's own intervals and identification replace the fit's
        ci95, identifiable, reasons = online[1:]
    if identifiable["B"] and ci95["B"] is not None and ci95["B"][1] < 0:
        warnings.append(f"B = {values['B']:.4g} is negative, beyond its interval's doubt: no passive "
                        "material dissipates negatively; the rate or the law is wrong for these data")
    reference, modulus = reference_force(values, with_b, names, cov, dof, d, dd, unit, reference_depth,
                                    geometry, radius)
    law = (values["K"], values["B"] if with_b else 0.0, values["n"])
    if online is not None:
        values = online[0]
        reference, modulus = online_reference(est, online[2], reference, modulus)
    # a Bayesian method (bayes) also hands over its posterior's draws, for the figure
    posterior = (est.posterior_samples(4000, seed=0, as_reported=True)
                 if method != "batch" and hasattr(est, "posterior_samples") else None)
    result = FitResult(
        K=values["K"] if identifiable["K"] else None, B=values["B"] if identifiable["B"] else None,
        n=values["n"] if identifiable["n"] else None, ci95=ci95,
        identifiable=identifiable, reasons=reasons, force_rmse=rmse,
        r2=r2, samples_used=int(len(d)),
        depth_range=(float(d.min()), float(d.max())), method=method,
        vif={k: float(v) for k, v in vif_final.items()}, d=d, dd=dd, force=force, warnings=warnings,
        damping=values["B"] if with_b else 0.0, health=health, health_reason=health_reason,
        reference_force=reference, equivalent_modulus=modulus, contact_point=contact, inverted=inverted,
        law=law, posterior=posterior, t=record.t[keep], force_offset=force_offset,
    )
    from huntcrossley.adequacy import RESTATED, diagnose, warning_text

    result.adequacy = diagnose(result, result.t, unit, rate_trusted=trusted, free_force=free[0],
                               free_depth=free[1])
    named = [a for a in result.adequacy if a["effect"] not in RESTATED]
    if named:  # the poor-fit warning's generic hint gives way to what the checks found
        effects = ", ".join(dict.fromkeys(a["effect"] for a in named))
        result.warnings = [w.replace("(a narrower depth range may)", f"(it misses {effects}: below)")
                           for w in result.warnings]
    result.warnings += [warning_text(a) for a in named]
    return result
