"""Whether one Hunt-Crossley law describes a record, and if not, what it misses.

:func:`diagnose` takes a fit (:class:`huntcrossley.fit.FitResult`, through the arrays it holds:
time, depth, rate, measured force, and the fitted law's force) and returns a list of findings
``{"effect", "evidence", "suggestion"}``, empty when the law fits. Each check compares the one law
with a law given more freedom where an effect would show, and names the effect only when the
difference is both significant and material:

- significant: an F test (or a z test) at :data:`ALPHA`, taking the errors as independent;
- material: the force the extra freedom explains is at least :data:`EFFECT` of the RMS force.

The second guards the first: where the errors are correlated (a derived rate, a filtered load
cell) the tests are optimistic, but an effect of noise alone stays far below 2 % of the force
in a record of hundreds of samples. (Counting the residuals' autocorrelation as fewer independent
samples was tried, and withdrawn: on a misfit the residuals are smooth because of the misfit, and
the correction hid the very effects it should name.)

The checks:

- **rate dependence**: K and B refitted (n held) in a slow and a fast band: of whole loading
  cycles when their RMS rates differ at least twofold, else of samples by |rate| (split at the
  geometric mean of its 10th and 90th percentiles, when they differ at least twofold);
- **hysteresis beyond the law**: the mean residual on loading against unloading, with the loop
  area (``sum F dd`` over the record: the energy the loops dissipate) measured and modelled;
- **relaxation or creep**: the residual's drift during holds (the depth steady: relaxation; the
  force steady: creep, judged steady on the even samples and its drift tested on the odd ones, so
  that the noise that picked a window is not the noise tested; the holds tested together at
  :data:`ALPHA`, Bonferroni);
- **relaxation or rate-independent hysteresis** (:data:`TURNAROUND`): the residual's step at
  turnarounds from loading to unloading, where the law's damping term makes the force jump and the
  measured force jumps less (at least a fifth less) or not at all, as a relaxing material's or a
  rate-independent hysteresis's does (at one speed the two, and B, are not told apart);
- **strain stiffening or softening** (or **depth dependence** where n goes up and down across the
  bands; where a viscoelastic effect is found too, the finding says it may follow from it): K and
  n (and B where the band identifies it) refitted in
  three bands of depth of equal width (those with at least :data:`MIN_BAND` samples and a tenth's
  spread of depth);
- **non-white residuals**: the von Neumann ratio of the residuals in time order, and the RMS of
  their structured part (the residual's variance less half the mean squared difference);
- **damping not scaled by depth**: a damper ``c dd`` (a Kelvin-Voigt model's, or a simulator's
  spring-damper contact's) fitted beside the law at its n, K and B refitted with it: named when
  ``c > 0`` cuts the squared error significantly (F-test at :data:`ALPHA`) and by
  :data:`EFFECT` of the RMS force;
- **adhesion** or a **force offset** (:mod:`huntcrossley.adequacy_zero`): samples in contact
  pulling (below zero and below the law, even with a damper beside it, by ``TENSILE_SIGMAS``
  robust deviations of the residuals and :data:`EFFECT` of the RMS force): at least
  :data:`MIN_BAND` of them, ``TENSILE_ASYMMETRY`` times as many as rise as far above the law at
  those depths (errors of either sign give as many each way), a sign test at :data:`ALPHA`; the
  force out of contact tells the two apart (an offset reads away from zero there, by three
  deviations of its spread and :data:`EFFECT` of the RMS force or, smaller, by enough to move the
  refitted law beyond half its intervals; below zero it is named whether or not the samples in
  contact pull, above zero where it is flat, not rising toward the surface as force before it
  does), and without samples out of contact the finding names both;
- **contact offset or sign**: the fit's own findings (a contact point applied far from the depths'
  zero, a position read inverted, a B below zero beyond its interval) restated as findings.

For an online estimator's fit (``method`` other than ``batch``) the checks judge the law by its
least-squares fit to the same samples, not by the estimator's final estimate. The refits are least
squares of ``F = d^n (K + B dd)``: K and B linear for each n, n by a bounded
scalar search (variable projection), the intervals from the Jacobian with normalised columns.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.stats import f as f_dist
from scipy.stats import norm

from huntcrossley.adequacy_events import ALPHA, EFFECT, MIN_BAND, TURNAROUND, holds, turnarounds
from huntcrossley.adequacy_events import finding as _finding
from huntcrossley.adequacy_events import p_text as _p
from huntcrossley.adequacy_zero import adhesion, force_offset
from huntcrossley.model.contact import hunt_crossley_force, hunt_crossley_jacobian

__all__ = ["ALPHA", "EFFECT", "RESTATED", "TURNAROUND", "diagnose", "warning_text"]

#: the findings that restate the fit's own warnings (not warned about twice)
RESTATED = ("contact offset", "position sign", "wrong sign")
#: the effect named where a damper not scaled by depth fits what the law's B d^n dd misses, and the
#: share of the law's squared error it may leave to be named first, as the likely cause of the rest
UNSCALED, DOMINANT = "damping not scaled by depth", 0.25


def _rho1(r):
    """Lag-1 autocorrelation of ``r``, in [0, 0.999]."""
    r = r - r.mean()
    den = float(r @ r)
    if len(r) < 3 or den <= 0:
        return 0.0
    return min(max(float(r[1:] @ r[:-1]) / den, 0.0), 0.999)


def _design(d, dd, n):
    """The law's columns for K and B at exponent n, ``[d^n, d^n dd]`` (its Jacobian's first two,
    which do not depend on K and B)."""
    return hunt_crossley_jacobian(d, dd, 1.0, 0.0, n)[:, :2]


def _linear(d, dd, f, n, B=None):
    """K, B (or K alone with B given) by least squares at exponent n: (coef, ssr)."""
    X = _design(d, dd, n)
    if B is not None:
        y, X = f - B * X[:, 1], X[:, :1]
    else:
        y = f
    norms = np.linalg.norm(X, axis=0)
    norms[norms == 0] = 1.0
    coef, *_ = np.linalg.lstsq(X / norms, y, rcond=None)
    coef = coef / norms
    r = y - X @ coef
    return (np.array([coef[0], B]) if B is not None else coef), float(r @ r)


def _collinear(d, dd, n):
    """Whether the rate term is (nearly) a multiple of the elastic one in these samples."""
    X = _design(d, dd, n)
    norms = np.linalg.norm(X, axis=0)
    if np.any(norms == 0):
        return True
    c = float(X[:, 0] @ X[:, 1]) / (norms[0] * norms[1])
    return 1.0 - c * c < 2e-3  # VIF above 500


def _refit(d, dd, f, n=None, B=None):
    """``F = d^n (K + B dd)`` fitted to the samples: n searched unless given, B fitted unless given
    (or held when the samples do not separate it from K). Returns {"K", "B", "n", "ci", "ssr",
    "pred", "p"}, ``ci`` the 95 % half-widths of the fitted parameters."""
    free_n = n is None
    if B is None and _collinear(d, dd, 1.5 if free_n else n):
        B = 0.0  # K stands for K + B dd, as in the fit
    if free_n:
        def ssr(x):
            return _linear(d, dd, f, x, B)[1]

        n = float(minimize_scalar(ssr, bounds=(0.2, 6.0), method="bounded",
                                  options={"xatol": 1e-7}).x)
    coef, ssr_value = _linear(d, dd, f, n, B)
    K, Bv = float(coef[0]), float(coef[1])
    pred = hunt_crossley_force(d, dd, K, Bv, n, clip_tensile=False)
    names = ["K", *(["B"] if B is None else []), *(["n"] if free_n else [])]
    J = hunt_crossley_jacobian(d, dd, K, Bv, n)[:, ["KBn".index(name) for name in names]]
    dof = max(len(f) - len(names), 1)
    ci = {}
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0] = 1.0
    try:
        cov = np.linalg.inv((J / norms).T @ (J / norms)) / np.outer(norms, norms) * ssr_value / dof
        half = 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0))
        ci = {name: float(h) for name, h in zip(names, half, strict=True)}
    except np.linalg.LinAlgError:
        pass
    return {"K": K, "B": Bv, "n": float(n), "ci": ci, "ssr": ssr_value, "pred": pred, "p": len(names)}


def _zeroed_moves(d, dd, f, c):
    """What subtracting a force offset ``c`` does to the law refitted to the samples: the text
    naming the first of n, K, B to move by more than half its 95 % interval, or None."""
    base, zeroed = _refit(d, dd, f), _refit(d, dd, f - c)
    for name in ("n", "K", "B"):
        half = base["ci"].get(name)
        if half is not None and abs(zeroed[name] - base[name]) > 0.5 * half:
            return f"zeroed, the law's {name} moves from {_value(base, name)} to {zeroed[name]:.4g}"
    return None


def _value(fit, name):
    h = fit["ci"].get(name)
    return f"{fit[name]:.4g}" + (f" +/- {h:.2g}" if h is not None and math.isfinite(h) else " (held)")


def _compare(r_global, bands, fits, extra_shared, rms):
    """The F test of the bands' own fits (``extra_shared`` parameters held in common besides
    theirs) against the one law's three, on the samples in the bands: (p, effect, RMSE of the one
    law, RMSE of the bands' fits), the effect the force the bands' fits explain relative to
    ``rms``."""
    idx = np.concatenate(bands)
    ssr_c = float(r_global[idx] @ r_global[idx])
    ssr_s = sum(fit["ssr"] for fit in fits)
    N = len(idx)
    p_aug = sum(fit["p"] for fit in fits) + extra_shared
    q = max(p_aug - 3, 1)
    dof = N - p_aug
    if dof <= 0 or ssr_s <= 0 or ssr_c <= ssr_s:
        return 1.0, 0.0, math.sqrt(ssr_c / max(N, 1)), math.sqrt(ssr_s / max(N, 1))
    F = (ssr_c - ssr_s) / q / (ssr_s / dof)
    p = float(f_dist.sf(F, q, dof))
    effect = math.sqrt((ssr_c - ssr_s) / N) / rms
    return p, effect, math.sqrt(ssr_c / N), math.sqrt(ssr_s / N)


def _band_fits(d, dd, f, bands, **kw):
    fits = []
    for band in bands:
        fit = _refit(d[band], dd[band], f[band], **kw)
        fit["resid"] = f[band] - fit["pred"]
        fits.append(fit)
    return fits


def _cycles(dd, segments, moving):
    """Index arrays of the loading cycles (split where unloading turns to loading) of the moving
    samples."""
    out = []
    for seg in segments:
        sign = np.sign(dd[seg]) * moving[seg]
        nz = np.flatnonzero(sign)
        turns = nz[1:][(sign[nz[:-1]] < 0) & (sign[nz[1:]] > 0)]
        starts = [0] + [int(j) for j in turns] + [len(seg)]
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            cycle = seg[a:b][moving[seg[a:b]]]
            if len(cycle) >= MIN_BAND:
                out.append(cycle)
    return out


def _rate_bands(dd, segments):
    """A slow and a fast band of samples: of whole loading cycles when the cycles' RMS rates differ
    at least twofold, else of samples by |rate| when its 10th and 90th percentiles do; or None."""
    speed = np.abs(dd)
    moving = speed > 0.1 * np.percentile(speed, 95)
    if np.count_nonzero(moving) < 2 * MIN_BAND:
        return None
    cycles = _cycles(dd, segments, moving)
    if len(cycles) >= 2:
        rates = np.array([math.sqrt(float(np.mean(dd[c] ** 2))) for c in cycles])
        if rates.max() >= 2.0 * rates.min():
            cut = math.sqrt(rates.max() * rates.min())
            bands = [np.concatenate([c for c, v in zip(cycles, rates, strict=True) if v < cut]),
                     np.concatenate([c for c, v in zip(cycles, rates, strict=True) if v >= cut])]
            return bands if min(len(b) for b in bands) >= MIN_BAND else None
    lo, hi = np.percentile(speed[moving], [10, 90])
    if not hi >= 2.0 * lo > 0:
        return None
    cut = math.sqrt(lo * hi)
    idx = np.flatnonzero(moving)
    bands = [idx[speed[idx] < cut], idx[speed[idx] >= cut]]
    return bands if min(len(b) for b in bands) >= MIN_BAND else None


def _rate_dependence(d, dd, f, r, n, rms, unit_scale, unit, segments):
    bands = _rate_bands(dd, segments)
    if bands is None:
        return None
    speed = np.abs(dd)
    fits = _band_fits(d, dd, f, bands, n=n)
    p, effect, one, sep = _compare(r, bands, fits, 1, rms)
    if p >= ALPHA or effect < EFFECT:
        return None
    parts = [f"at |rate| {np.median(speed[b]) / unit_scale:.3g} {unit}/s: K = {_value(fit, 'K')}, "
             f"B = {_value(fit, 'B')}" for b, fit in zip(bands, fits, strict=True)]
    return _finding(
        "rate dependence",
        f"K and B refitted per rate band (n = {n:.4g} held): " + "; ".join(parts)
        + f" (95 % half-widths); over those samples the separate fits cut the force RMSE from "
        f"{one:.3g} N to {sep:.3g} N ({_p(p)})",
        "fit each rate separately (a record per speed), or use a viscoelastic model (a standard "
        "linear solid, a Maxwell arm beside the law)")


def _hysteresis(d, dd, f, model, r, rms, segments):
    speed = np.abs(dd)
    moving = speed > 0.1 * np.percentile(speed, 95)
    load, unload = moving & (dd > 0), moving & (dd < 0)
    nl, nu = int(np.count_nonzero(load)), int(np.count_nonzero(unload))
    if min(nl, nu) < MIN_BAND:
        return None
    bias = float(r[load].mean() - r[unload].mean())
    se = math.sqrt(float(np.var(r[moving])) * (1.0 / nl + 1.0 / nu))
    if not se > 0 or abs(bias) / se < norm.isf(ALPHA / 2) or abs(bias) < EFFECT * rms:
        return None
    measured = modelled = 0.0
    for seg in segments:
        step = np.diff(d[seg])
        measured += float(np.sum(0.5 * (f[seg][1:] + f[seg][:-1]) * step))
        modelled += float(np.sum(0.5 * (model[seg][1:] + model[seg][:-1]) * step))
    ratio = (f" ({100 * modelled / measured:.3g} % of it)" if measured > 0 else "")
    return _finding(
        "hysteresis beyond the law",
        f"the residual averages {r[load].mean():+.3g} N on loading and {r[unload].mean():+.3g} N on "
        f"unloading ({nl} and {nu} samples); the loops dissipate {1e3 * measured:.3g} mJ measured, "
        f"{1e3 * modelled:.3g} mJ modelled{ratio}",
        "fit loading and unloading separately, or use a viscoelastic model (a standard linear solid)")


def _strain(d, dd, f, r, B, rms, unit_scale, unit):
    N = len(d)
    if N < 3 * MIN_BAND * 2:
        return None
    edges = np.linspace(float(d.min()), float(d.max()), 4)
    which = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, 2)
    bands = [np.flatnonzero(which == k) for k in range(3)]
    bands = [b for b in bands if len(b) >= MIN_BAND and d[b].max() > 1.1 * d[b].min()]
    if len(bands) < 2:
        return None
    fits = []
    for band in bands:
        free_b = not _collinear(d[band], dd[band], 1.5)
        fit = _refit(d[band], dd[band], f[band], B=None if free_b else B)
        fit["resid"] = f[band] - fit["pred"]
        fits.append(fit)
    p, effect, one, sep = _compare(r, bands, fits, 0, rms)
    if p >= ALPHA or effect < EFFECT:
        return None
    ns = [fit["n"] for fit in fits]
    if any(fit["K"] <= 0 or not 0.21 < fit["n"] < 5.99 for fit in fits):
        return None  # a band the law cannot fit at all: not a change of stiffness (the other checks)
    steps = np.diff(ns)
    # a trend named only where every band continues it; bands that go up and down are a law
    # that does not hold across depths, not a stiffening
    effect_name = ("strain stiffening" if np.all(steps > 0) else "strain softening"
                   if np.all(steps < 0) else "depth dependence")
    parts = [f"{d[b].min() / unit_scale:.3g}-{d[b].max() / unit_scale:.3g} {unit}: n = {_value(fit, 'n')}, "
             f"K = {_value(fit, 'K')}" for b, fit in zip(bands, fits, strict=True)]
    return _finding(
        effect_name,
        "n and K refitted per depth band: " + "; ".join(parts)
        + f" (95 % half-widths); over those samples the separate fits cut the force RMSE from "
        f"{one:.3g} N to {sep:.3g} N ({_p(p)})",
        "fit a narrower depth band where one law holds (--max-depth), or a law whose stiffness "
        "changes with depth")


def _whiteness(r, rms):
    N = len(r)
    if N < 2 * MIN_BAND:
        return None
    var = float(np.var(r))
    if not var > 0:
        return None
    msd = float(np.mean(np.diff(r) ** 2))
    vn = msd / var
    z = (2.0 - vn) * math.sqrt(N) / 2.0
    structured = math.sqrt(max(var - msd / 2.0, 0.0))
    if z < norm.isf(ALPHA) or structured < EFFECT * rms:
        return None
    return _finding(
        "non-white residuals",
        f"the residuals follow each other (von Neumann ratio {vn:.3g}, 2 for independent errors; "
        f"lag-1 autocorrelation {_rho1(r):.3g}); their structured part is {structured:.3g} N RMS, "
        f"{100 * structured / rms:.2g} % of the RMS force: the intervals are optimistic",
        "look at the residuals against time (fit --out); a narrower depth band, separate fits per "
        "rate, or a viscoelastic model may describe the data")


def _with_damper(d, dd, f, n):
    """The law at exponent ``n`` with a damper ``c dd`` beside it, ``F = d^n (K + B dd) + c dd``, K,
    B and c by least squares: (c, its force), or None where the columns do not separate (a rate
    that does not vary among them)."""
    if not np.std(dd) > 0:
        return None
    X = np.column_stack([_design(d, dd, n), dd])
    norms = np.linalg.norm(X, axis=0)
    if not np.all(norms > 0):
        return None
    coef, *_ = np.linalg.lstsq(X / norms, f, rcond=None)
    return float(coef[2] / norms[2]), (X / norms) @ coef


def _unscaled_damping(d, f, r, damper, rms):
    """A damper ``c dd`` not scaled by depth, fitted beside the law at its n (K and B refitted
    with it): a Kelvin-Voigt material's force (``K d + c dd``), or a simulator's spring-damper
    contact, jumps with the rate at contact, where the law's damping ``B d^n dd`` is zero. Named
    when ``c > 0`` cuts the squared error significantly (F-test at :data:`ALPHA`) by at least
    :data:`EFFECT` of the RMS force. ``damper()`` gives that fit (:func:`_with_damper`)."""
    N = len(d)
    if N < 2 * MIN_BAND:
        return None
    fitted = damper()
    if fitted is None:
        return None
    c, model = fitted
    resid = f - model
    ssr0, ssr1 = float(r @ r), float(resid @ resid)
    gain = ssr0 - ssr1
    if not (c > 0 and gain > 0 and ssr1 > 0):
        return None
    p = float(f_dist.sf(gain / (ssr1 / (N - 4)), 1, N - 4))
    if p > ALPHA or math.sqrt(gain / N) < EFFECT * rms:
        return None
    return {**_finding(
        UNSCALED,
        f"a damper c dd beside the law, not scaled by d^n (a Kelvin-Voigt model's damper), takes "
        f"c = {c:.3g} N s/m and cuts the force RMSE from {math.sqrt(ssr0 / N):.3g} N to "
        f"{math.sqrt(ssr1 / N):.3g} N ({_p(p)}): the force jumps with the rate at contact, where the "
        "law's damping B d^n dd is zero",
        "a Kelvin-Voigt (spring and damper) model, or the law with a damper beside it: the material, "
        "or the simulator that recorded it, damps by the rate alone"),
        "dominant": ssr1 <= DOMINANT * ssr0}  # read and dropped by _damper_first


def _conventions(result):
    """The fit's own findings about the contact offset and the signs, restated."""
    out = []
    for warning in result.warnings:
        if "--contact-offset" in warning:
            out.append(_finding("contact offset", warning,
                                "give --contact-offset (the surface's position)"))
            break
    if result.inverted.get("position") and any("--invert-position" in w for w in result.warnings):
        out.append(_finding("position sign", "the force grows as the depth falls: the position was "
                            "read inverted", "give --invert-position to say so"))
    ci = result.ci95.get("B")
    if result.B is not None and ci is not None and ci[1] < 0:
        out.append(_finding("wrong sign", f"B = {result.B:.4g} {result.units()['B']} is below zero "
                            f"beyond its interval [{ci[0]:.4g}, {ci[1]:.4g}]: no passive material "
                            "dissipates negatively", "check the sign of the rate and of the depth"))
    return out


def _segments(t, gap=5.0):
    """Index arrays of the runs of samples without a gap of more than ``gap`` median steps."""
    if len(t) < 2:
        return [np.arange(len(t))]
    step = np.diff(t)
    typical = float(np.median(step)) if np.median(step) > 0 else 1.0
    cuts = np.flatnonzero(step > gap * typical) + 1
    return [s for s in np.split(np.arange(len(t)), cuts) if len(s) >= 2]


def diagnose(result, t, unit="m", rate_trusted=True, free_force=None, free_depth=None):
    """The findings on ``result`` (a :class:`~huntcrossley.fit.FitResult`; ``t`` the times of its
    samples, s; ``unit`` the data's position unit, for the evidence's depths): a list of
    ``{"effect", "evidence", "suggestion"}``, empty when the law fits (module docstring).
    ``free_force``: the forces of the record's samples out of contact (None where it has too few),
    which tell adhesion from a force offset; ``free_depth`` their depths (<= 0), which tell a
    positive offset from force before the surface.

    With ``rate_trusted`` False (a derived rate whose estimated error is too large,
    :mod:`huntcrossley.rate`) the checks that read the rate (rate dependence, hysteresis,
    turnarounds, whiteness) are left out: they would blame the law for the rate's error."""
    from huntcrossley.io import UNITS

    scale = UNITS.get(unit, 1.0)
    d, dd, f = result.d, result.dd, result.force
    t = np.asarray(t, dtype=float)
    rms = math.sqrt(float(np.mean(f**2)))
    findings = _conventions(result)
    if not rms > 0 or len(d) < 2 * MIN_BAND or not np.all(d > 0):
        return findings
    segments = _segments(t)
    with np.errstate(all="ignore"):
        # an online estimator's final estimate is not the law's best fit: judge the law by its own
        if result.method == "batch":
            model, (_, B, n) = result.predict(d, dd), result.law  # n: reported or not
        else:
            try:
                law = _refit(d, dd, f)
            except (np.linalg.LinAlgError, ValueError):
                return findings
            model, n, B = law["pred"], law["n"], law["B"]
        r = f - model
        damper = functools.cache(lambda: _with_damper(d, dd, f, n))  # two checks fit it
        # an offset pulls in contact too: it is named, not adhesion
        offset = force_offset(free_force, free_depth, rms, scale, unit, result.force_offset,
                              moves=lambda c: _zeroed_moves(d, dd, f, c))
        checks = [
            lambda: _rate_dependence(d, dd, f, r, n, rms, scale, unit, segments),
            lambda: _hysteresis(d, dd, f, model, r, rms, segments),
            lambda: holds(t, d, dd, f, model, r, rms, scale, unit, segments),
            lambda: turnarounds(d, dd, f, model, r, rms, segments),
            lambda: _strain(d, dd, f, r, B, rms, scale, unit),
            lambda: _whiteness(r, rms),
            lambda: _unscaled_damping(d, f, r, damper, rms),
            lambda: offset,
            lambda: None if offset is not None else adhesion(d, dd, f, r, model, damper, rms, scale,
                                                             unit, free_force),
        ]
        if not rate_trusted:  # the force alone: holds, depth bands, its zero
            checks = [checks[2], checks[4], checks[7]]
        for check in checks:
            try:
                found = check()
            except (np.linalg.LinAlgError, ValueError, FloatingPointError):
                found = None
            if found is not None:
                findings.append(found)
    return _offset_first(_damper_first(findings))


#: the effects that make depth bands differ without any change of stiffness with depth: the
#: bands also differ in rate and in how long the material has been held
_VISCOUS = ("rate dependence", "relaxation", "creep", TURNAROUND)


def _qualify_depth_bands(findings):
    """Where a viscoelastic effect was found, a depth-band finding says that it may follow from it
    (deeper bands are reached at other rates and held longer), and suggests the viscoelastic
    model first."""
    viscous = [f["effect"] for f in findings if f["effect"] in _VISCOUS]
    if not viscous:
        return findings
    for f in findings:
        if f["effect"] in ("strain stiffening", "strain softening", "depth dependence"):
            f["evidence"] += (f"; the bands also differ in rate and hold time, so this may follow from "
                              f"the {' and '.join(viscous)} found")
            f["suggestion"] = ("model the viscoelasticity first (a standard linear solid, a Maxwell arm "
                               "beside the law), then refit the depth bands")
    return findings


def _damper_first(findings):
    """A damper not scaled by depth that leaves at most :data:`DOMINANT` of the law's squared error
    is named first, the law's other misses (its B d^n dd, zero at contact, misses the force at
    every turn, in every band and hold) saying they may follow from it; else the depth bands are
    qualified by the viscoelastic effects found."""
    damper = [f for f in findings if f["effect"] == UNSCALED]  # (an offset found is named first)
    if not (damper and damper[0].pop("dominant")) or any(f["effect"] == "force offset" for f in findings):
        return _qualify_depth_bands(findings)
    return _first(findings, UNSCALED, "damper not scaled by depth")


def _offset_first(findings):
    """A force offset found comes first, and the law's other misses say they may follow from it
    (the law fitted to an offset force misses at every depth): zeroing the force comes first."""
    if not any(f["effect"] == "force offset" for f in findings):
        return findings
    return _first(findings, "force offset", "force offset")


def _first(findings, effect, cause):
    """The finding ``effect`` first, the law's other misses saying they may follow from ``cause``."""
    rest = [f for f in findings if f["effect"] != effect]
    for f in rest:
        if f["effect"] not in RESTATED:
            f["evidence"] += f"; this may follow from the {cause} found"
    return [f for f in findings if f["effect"] == effect] + rest


def warning_text(finding):
    """The one-line warning ``fit`` prints for a finding."""
    return f"the law does not fit: {finding['effect']}: {finding['evidence']}; try: {finding['suggestion']}"
