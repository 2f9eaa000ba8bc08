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
- **contact offset or sign**: the fit's own findings (a contact point applied far from the depths'
  zero, a position read inverted, a B below zero beyond its interval) restated as findings.

For an online estimator's fit (``method`` other than ``batch``) the checks judge the law by its
least-squares fit to the same samples, not by the estimator's final estimate. The refits are least
squares of ``F = d^n (K + B dd)``: K and B linear for each n, n by a bounded
scalar search (variable projection), the intervals from the Jacobian with normalised columns.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.stats import f as f_dist
from scipy.stats import norm

from huntcrossley.model.contact import hunt_crossley_force, hunt_crossley_jacobian

__all__ = ["ALPHA", "EFFECT", "RESTATED", "TURNAROUND", "diagnose", "warning_text"]

#: significance level of each check
ALPHA = 1e-3
#: the least force, relative to the RMS force, an effect must explain to be named
EFFECT = 0.02
#: fewest samples in a band or hold
MIN_BAND = 20
#: the findings that restate the fit's own warnings (not warned about twice)
RESTATED = ("contact offset", "position sign", "wrong sign")


def _p(p):
    return "p < 1e-300" if p < 1e-300 else f"p = {p:.2g}"


def _finding(effect, evidence, suggestion):
    return {"effect": effect, "evidence": evidence, "suggestion": suggestion}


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


def _window(t0, t1):
    """``t0-t1 s``, with as many digits as tell the two apart (at least 3)."""
    digits = 3
    while digits < 9 and f"{t0:.{digits}g}" == f"{t1:.{digits}g}":
        digits += 1
    return f"{t0:.{digits}g}-{t1:.{digits}g} s"


def _runs(mask, min_len):
    """(start, stop) of the runs of True at least ``min_len`` long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= min_len]


def _holds(t, d, dd, f, model, r, rms, unit_scale, unit, segments):
    """Residual drift during holds of depth (relaxation) or of force (creep)."""
    speed = np.abs(dd)
    top = np.percentile(speed, 95)
    found = []
    peak = float(np.max(np.abs(f)))
    tested = 0
    for seg in segments:
        ts, ds, fs, ms, rs = t[seg], d[seg], f[seg], model[seg], r[seg]
        still = speed[seg] < 0.02 * top
        # a force hold: over 2w samples the force's spread is no more than its noise and 1 % of
        # the peak force together, at a tenth of the peak force or more. It is judged on the even
        # samples and the drift tested on the odd ones, so that windows chosen where the noise
        # happens to flatten a trend do not carry that noise into the test
        w = 50
        steady_force = np.zeros(len(seg), dtype=bool)
        even = fs[0::2]
        if len(even) > w:
            box = np.ones(w) / w
            mean = np.convolve(even, box, mode="valid")  # mean[i] over even[i:i + w]
            spread = np.sqrt(np.maximum(np.convolve(even**2, box, mode="valid") - mean**2, 0.0))
            noise2 = (1.4826 * float(np.median(np.abs(np.diff(even))))) ** 2 / 2.0  # robust to jumps
            steady = (spread < np.sqrt(noise2 + (0.01 * peak) ** 2)) & (mean > 0.1 * peak)
            for i in np.flatnonzero(steady):
                steady_force[2 * i:2 * (i + w)] = True
        for kind, mask in (("relaxation", still), ("creep", steady_force & ~still)):
            for a, b in _runs(mask, MIN_BAND):
                use = np.arange(a, b) if kind == "relaxation" else np.arange(a + (a % 2 == 0), b, 2)
                x = ts[use] - ts[use].mean()
                if len(use) < MIN_BAND // 2 or not np.ptp(x) > 0:
                    continue
                slope, icpt = np.polyfit(x, rs[use], 1)
                fitted = icpt + slope * x
                s2 = float(np.sum((rs[use] - fitted) ** 2)) / max(len(use) - 2, 1)
                drift = slope * (ts[b - 1] - ts[a])
                se = math.sqrt(s2 / float(x @ x)) * (ts[b - 1] - ts[a])
                if kind == "creep" and np.ptp(ds[a:b]) < 0.01 * np.ptp(d):
                    continue
                tested += 1
                if se > 0 and abs(drift) >= EFFECT * rms:
                    found.append((kind, a, b, drift, ts, ds, fs, ms, abs(drift) / se))
    # each hold is a test: at ALPHA over them all (Bonferroni)
    found = [item[:-1] for item in found if item[-1] > norm.isf(ALPHA / 2 / max(tested, 1))]
    if not found:
        return None
    kind, a, b, drift, ts, ds, fs, ms = max(found, key=lambda item: abs(item[3]))
    # the hold's ends read off a line through it, not off single noisy samples
    line = np.polyval(np.polyfit(ts[a:b] - ts[a], fs[a:b], 1), [0.0, ts[b - 1] - ts[a]])
    fs = fs.copy()
    fs[a], fs[b - 1] = line
    kinds = sorted({item[0] for item in found})
    if kind == "relaxation":
        what = (f"during the hold at {np.mean(ds[a:b]) / unit_scale:.3g} {unit} "
                f"({_window(ts[a], ts[b - 1])}) the force goes {fs[a]:.4g} -> {fs[b - 1]:.4g} N while "
                f"the law's goes {ms[a]:.4g} -> {ms[b - 1]:.4g} N")
    else:
        what = (f"at a steady force of about {np.mean(fs[a:b]):.4g} N ({_window(ts[a], ts[b - 1])}) "
                f"the depth creeps {ds[a] / unit_scale:.4g} -> {ds[b - 1] / unit_scale:.4g} {unit} while "
                f"the law's force goes {ms[a]:.4g} -> {ms[b - 1]:.4g} N")
    return _finding(
        " and ".join(kinds),
        f"{what}: a residual drift of {drift:+.3g} N ({len(found)} hold(s) drift beyond the noise)",
        "use a viscoelastic model (a standard linear solid, a Maxwell arm beside the law), or fit "
        "only the moving parts of the record")


def _edge_value(y, x, at):
    """The value at ``at`` of the line fitted to (x, y)."""
    slope, icpt = np.polyfit(x, y, 1)
    return float(slope * at + icpt)


#: the turnaround check's effect: the force continuous where the law's jumps, which relaxation
#: and a rate-independent hysteresis both give
TURNAROUND = "relaxation or rate-independent hysteresis"


def _turnarounds(d, dd, f, model, r, rms, segments, w=10):
    """The residual's step where loading turns to unloading: lines fitted to the ``w`` samples
    each side, met at the turnaround. A damped law's force jumps there (B d^n dd reverses with the
    rate); a relaxing material's is continuous, so the residual steps against the law's jump."""
    speed = np.abs(dd)
    top = np.percentile(speed, 95)
    steps, jumps = [], []
    for seg in segments:
        sign = np.where(dd[seg] > 0.05 * top, 1, np.where(dd[seg] < -0.05 * top, -1, 0))
        nz = np.flatnonzero(sign)
        turn = (sign[nz[:-1]] == 1) & (sign[nz[1:]] == -1) & (nz[1:] - nz[:-1] <= 3)
        for i, j in zip(nz[:-1][turn], nz[1:][turn], strict=True):
            whole = i - w + 1 >= 0 and j + w <= len(seg)
            if not whole or np.any(sign[i - w + 1:i + 1] != 1) or np.any(sign[j:j + w] != -1):
                continue  # too short a stroke each side
            before, after = np.arange(i - w + 1, i + 1), np.arange(j, j + w)
            at = 0.5 * (i + j)
            jump = (_edge_value(model[seg[after]], after, at)
                    - _edge_value(model[seg[before]], before, at))
            step = _edge_value(r[seg[after]], after, at) - _edge_value(r[seg[before]], before, at)
            jumps.append(jump)
            steps.append(step)
    if not steps:
        return None
    steps, jumps = np.array(steps), np.array(jumps)
    mean_jump, mean_step = float(jumps.mean()), float(steps.mean())
    sigma = math.sqrt(float(np.mean(np.diff(r) ** 2)) / 2.0)
    se = sigma * math.sqrt(8.0 / w / len(steps))
    if not (abs(mean_jump) >= EFFECT * rms and mean_step * mean_jump < 0
            and abs(mean_step) >= max(0.2 * abs(mean_jump), EFFECT * rms) and se > 0
            and abs(mean_step) / se > norm.isf(ALPHA / 2)):
        return None
    measured = mean_jump + mean_step
    return _finding(
        TURNAROUND,
        f"at {len(steps)} turnaround(s) from loading to unloading the law's force jumps by "
        f"{mean_jump:+.3g} N on average (B d^n dd reversing with the rate) while the measured force "
        f"changes by {measured:+.3g} N (lines through {w} samples each side): what B stands for is "
        "not viscous damping",
        "a relaxing material's force (a viscoelastic model: a standard linear solid, a Maxwell arm "
        "beside the law) or a rate-independent hysteresis (a loading and an unloading law) would do "
        "this; records at two or more speeds tell them apart, and at one speed B is not told from "
        "either")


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
        out.append(_finding("wrong sign", f"B = {result.B:.4g} N s/m^{result.n + 1:.4g} is below zero "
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


def diagnose(result, t, unit="m", rate_trusted=True):
    """The findings on ``result`` (a :class:`~huntcrossley.fit.FitResult`; ``t`` the times of its
    samples, s; ``unit`` the data's position unit, for the evidence's depths): a list of
    ``{"effect", "evidence", "suggestion"}``, empty when the law fits (module docstring).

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
            model, n, B = result.predict(d, dd), result.n, result.damping
        else:
            try:
                law = _refit(d, dd, f)
            except (np.linalg.LinAlgError, ValueError):
                return findings
            model, n, B = law["pred"], law["n"], law["B"]
        r = f - model
        checks = [
            lambda: _rate_dependence(d, dd, f, r, n, rms, scale, unit, segments),
            lambda: _hysteresis(d, dd, f, model, r, rms, segments),
            lambda: _holds(t, d, dd, f, model, r, rms, scale, unit, segments),
            lambda: _turnarounds(d, dd, f, model, r, rms, segments),
            lambda: _strain(d, dd, f, r, B, rms, scale, unit),
            lambda: _whiteness(r, rms),
        ]
        if not rate_trusted:
            checks = [checks[2], checks[4]]
        for check in checks:
            try:
                found = check()
            except (np.linalg.LinAlgError, ValueError, FloatingPointError):
                found = None
            if found is not None:
                findings.append(found)
    return _qualify_depth_bands(findings)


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


def warning_text(finding):
    """The one-line warning ``fit`` prints for a finding."""
    return f"the law does not fit: {finding['effect']}: {finding['evidence']}; try: {finding['suggestion']}"
