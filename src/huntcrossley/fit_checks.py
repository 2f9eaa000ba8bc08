"""What a fit checks and reports beside K, B and n (:mod:`huntcrossley.fit`): the instrument's
conventions (a force or a position read with the wrong sign), the warning that the depths look
offset, the force at a reference depth and the equivalent modulus of a stated geometry (with their
intervals), and an online estimator's own intervals and identification."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import stdtrit

from huntcrossley._validate import InputError
from huntcrossley.io import metres
from huntcrossley.model.contact import hunt_crossley_force, hunt_crossley_jacobian
from huntcrossley.model.vector import D_MAX, D_MIN, FORCE_MAX, RATE_MAX

__all__ = ["DEEP_UNNAMED", "DEPTH_MIN", "EARLY_FORCE", "INVERTED_RHO", "MIN_SAMPLES", "NOISE_SHIFT",
           "OUTLIER", "OUTLIER_SHARE", "SLOW_UNNAMED", "check_data", "check_magnitudes",
           "default_reference_depth", "depth_noise_bias", "depth_noise_warning", "early_force", "glitches",
           "metres", "offset_text", "online_reference", "online_uncertainty", "position_inverted",
           "reference_depth_of", "reference_force", "refuse_negative_force", "unnamed_units"]

#: the fewest samples in contact a fit takes
MIN_SAMPLES = 10
#: the shallowest deepest-contact accepted, m (a picometre: below any measured contact)
DEPTH_MIN = D_MIN
#: samples at depths <= 0 carrying more than this fraction of the peak force, and five times the
#: force's noise there, are force before contact: the surface lies shallower than the depths' 0
#: (a contact offset given too deep), or the force is offset
EARLY_FORCE = 0.01
#: rank correlation of force with depth (over the samples above a tenth of the peak force) below
#: which the position is read as inverted
INVERTED_RHO = -0.5


def offset_text(contact, unit, inverted, what, offset=0.0):
    """The warning that the depths look offset, naming ``--contact-offset`` with the surface's
    position: the depths count from the position ``offset`` (m; the offset they were read with),
    and a contact found at depth ``c`` lies at ``offset + c``, or ``offset - c`` where the position
    decreases into the sample. ``offset`` None (files read with different offsets): the shift to
    make to each."""
    from huntcrossley.io import UNITS

    scale = UNITS.get(unit, 1.0)
    sign = -1.0 if inverted else 1.0
    base = 0.0 if offset is None else offset / scale
    at = base + sign * contact["depth"] / scale
    ci = contact["ci95"]
    interval = ""
    if ci is not None:
        lo, hi = sorted((base + sign * ci[0] / scale, base + sign * ci[1] / scale))
        interval = f" (95% CI [{lo:.6g}, {hi:.6g}] {unit})"
    gain = contact["ssr_gain"]
    cut = (f"; that cuts the squared error to {100 * gain:.2g} % of that at the depths as given"
           if gain is not None else "; the depths as given hold no contact")
    if offset is None:
        return (f"the depths look offset: the force sets in {at:+.6g} {unit}{interval} from each "
                f"file's contact offset, not at the depths' 0 ({what}){cut}: add {at:+.6g}{unit} to "
                "each --contact-offset to set it")
    return (f"the depths look offset: the force sets in at the position {at:.6g} {unit}{interval}, not "
            f"at the depths' 0 ({what}){cut}: give --contact-offset {at:.6g}{unit} to set it")


def default_reference_depth(deepest, unit):
    """Half the deepest depth, rounded down to one significant figure in the data's unit (m)."""
    from huntcrossley.io import UNITS

    scale = UNITS.get(unit, 1.0)
    half = 0.5 * deepest / scale
    if not half > 0:
        return deepest
    step = 10.0 ** math.floor(math.log10(half))
    return math.floor(half / step + 1e-9) * step * scale


def _median_depth(d, unit):
    """The median of ``d`` rounded to two significant figures in the data's unit (m), or the
    median itself where the rounded one falls outside the depths."""
    from huntcrossley.io import UNITS

    scale = UNITS.get(unit, 1.0)
    median = float(np.median(d))
    rounded = float(f"{median / scale:.2g}") * scale
    return rounded if float(np.min(d)) <= rounded <= float(np.max(d)) else median


def online_reference(est, identified, reference, modulus):
    """The force at the reference depth as the estimator predicts it, with its own interval
    (``est.force_interval``; none where it identified nothing), and the modulus likewise."""
    force = est.predict_force(reference["depth"], reference["rate"])
    ci = est.force_interval(reference["depth"], reference["rate"]) if any(identified.values()) else None
    ci = None if ci is None else [ci[0], ci[1]]
    if modulus is not None and modulus["value"] != 0.0:
        c = reference["force"] / modulus["value"]
        modulus = {**modulus, "value": force / c, "ci95": None if ci is None else [ci[0] / c, ci[1] / c]}
    return {**reference, "force": force, "ci95": ci}, modulus


def online_uncertainty(est, reasons):
    """An online estimator's own intervals and identification (``huntcrossley.estimators.
    uncertainty``): the values the intervals are centred on (K + B v where B is not identified),
    None where a parameter is not identified, with the estimator's reason."""
    interval = est.interval(0.95)
    identified = est.identified
    why = est.identification
    values, ci95 = {}, {}
    for name in ("K", "B", "n"):
        ci = interval[name]
        ci95[name] = None if ci is None else [ci[0], ci[1]]
        values[name] = None if ci is None else 0.5 * (ci[0] + ci[1])
        if not identified[name]:
            reasons = {**reasons, name: why[name]}
        else:
            reasons = {k: v for k, v in reasons.items() if k != name and k != f"ci95_{name}"}
    return values, ci95, dict(identified), reasons


def reference_depth_of(d, unit, reference_depth):
    """The reference depth (m): the one given, or :func:`default_reference_depth` of the deepest
    depth used, unless that lies shallower than every depth used (a preloaded record): then the
    median depth, rounded to two significant figures in the data's unit where that stays within
    the depths, so that the force reported there is the data's, not an extrapolation. An
    :class:`~huntcrossley.InputError` unless it is a positive length."""
    if reference_depth is None:
        depth = default_reference_depth(float(np.max(d)), unit)
        if depth < float(np.min(d)):
            depth = _median_depth(d, unit)
    else:
        depth = metres(reference_depth, unit, "the reference depth")
    if not (D_MIN <= depth <= D_MAX):
        raise InputError(f"the reference depth must be a length from {D_MIN:g} to {D_MAX:g} m, got "
                         f"{reference_depth}")
    return depth


def reference_force(values, with_b, names, cov, dof, d, dd, unit, reference_depth, geometry, radius):
    """The force at the reference depth at the mean rate in contact, with its linearised interval,
    and the equivalent modulus of a stated geometry (module docstring)."""
    depth = reference_depth_of(d, unit, reference_depth)
    K, n = values["K"], values["n"]
    B = values["B"] if with_b else 0.0
    rate = float(np.mean(dd))
    force = hunt_crossley_force(depth, rate, K, B, n, clip_tensile=False)
    grad = dict(zip("KBn", hunt_crossley_jacobian([depth], [rate], K, B, n)[0], strict=True))
    ci = None
    if cov is not None:
        g = np.array([grad[name] for name in names])
        half = float(stdtrit(dof, 0.975) * math.sqrt(max(float(g @ cov @ g), 0.0)))
        if math.isfinite(half):
            ci = [force - half, force + half]
    reference = {"depth": depth, "rate": rate, "force": force, "ci95": ci}
    modulus = None
    if geometry is not None:
        from huntcrossley.model.hertz import GEOMETRIES, stiffness

        a = metres(radius, unit, "radius")
        c = stiffness(1.0, a, geometry) * depth ** GEOMETRIES[geometry]
        modulus = {"geometry": geometry, "radius": a, "depth": depth, "value": force / c,
                   "ci95": None if ci is None else [ci[0] / c, ci[1] / c]}
    return reference, modulus


def refuse_negative_force(d, force, inverted=False):
    """Refuse a force with no contact force in it: neither sign has 3 times the other's samples
    beyond a tenth of the force's 99th percentile of magnitude (a glitch does not set it), and the
    force in contact does not follow the depth (Spearman's rank correlation within +-0.3): noise
    around zero. Or, read as given (not ``inverted``), a force mostly negative (a load cell reading
    compression as negative), naming the flag that reads it. Adhesion or an offset pulls samples
    below zero, but the force still grows with the depth."""
    if not force.size or not np.any(force):
        return
    # over every sample: the depth's sign may be wrong too
    threshold = 0.1 * float(np.quantile(np.abs(force), 0.99))
    negative = int(np.count_nonzero(force < -threshold))
    positive = int(np.count_nonzero(force > threshold))
    if max(negative, positive) < 3 * min(negative, positive):
        from scipy.stats import spearmanr

        inside = d > 0
        rho = float(spearmanr(d[inside], force[inside])[0]) if np.count_nonzero(inside) >= MIN_SAMPLES \
            else 0.0
        if not abs(rho) > 0.3:
            raise InputError(f"no contact force: of the samples beyond a tenth of the force's 99th "
                             f"percentile ({threshold:.3g} N), {positive} are positive and {negative} "
                             f"negative, and the force does not follow the depth (rank correlation "
                             f"{rho:.2g}), as noise around zero gives; check the force column")
    if not inverted and negative > positive:
        inside = d > 0 if np.any(d > 0) else np.ones(len(d), dtype=bool)
        pushing, total = int(np.count_nonzero(force[inside] > 0)), int(np.count_nonzero(inside))
        raise InputError(f"only {pushing} of the {total} samples in contact have a positive "
                         f"(compressive) force and {negative} of all {force.size} a clearly negative "
                         "one: the load cell reads compression as negative; give --invert-force "
                         "(invert_force=True)")


def position_inverted(d, force):
    """Whether the force grows as the depth falls: Spearman's rank correlation below
    :data:`INVERTED_RHO` between depth and the median force in ten equal bins of depth over the
    samples above a tenth of the peak force (binned, so that a long hold at one depth, where the
    force relaxes, weighs as one bin)."""
    from scipy.stats import spearmanr

    loaded = force > 0.1 * float(np.max(force)) if np.max(force) > 0 else np.zeros(len(d), dtype=bool)
    if np.count_nonzero(loaded) < MIN_SAMPLES or np.ptp(d[loaded]) == 0:
        return False
    dl, fl = d[loaded], force[loaded]
    edges = np.linspace(dl.min(), dl.max(), 11)
    which = np.clip(np.searchsorted(edges, dl, side="right") - 1, 0, 9)
    bins = [k for k in range(10) if np.any(which == k)]
    medians = [float(np.median(fl[which == k])) for k in bins]
    if len(bins) < 4 or np.ptp(medians) == 0:
        return False
    return bool(spearmanr(bins, medians)[0] < INVERTED_RHO)


def check_magnitudes(d, dd, force):
    """Refuse a record whose depths, rates or forces lie beyond any contact's (the estimators'
    plausibility limits), before any work on it: ``d`` may hold samples out of contact."""
    farthest, strongest = float(np.max(np.abs(d))), float(np.max(np.abs(force)))
    if farthest > D_MAX:
        raise InputError(f"depths reach {float(np.max(d)) if farthest == np.max(d) else -farthest:.3g} "
                         f"m, beyond the {D_MAX:g} m of any contact: check the position unit and the "
                         "contact offset")
    if strongest > FORCE_MAX:
        raise InputError(f"forces reach {strongest:.3g} N, beyond the {FORCE_MAX:g} N of any contact: "
                         "check the force column and its unit")
    if np.max(np.abs(dd)) > RATE_MAX:
        raise InputError(f"rates reach {np.max(np.abs(dd)):.3g} m/s, beyond the {RATE_MAX:g} m/s of "
                         "any contact: check the rate column or the time unit")


def check_data(d, dd, force):
    """Refuse, saying what they lack, data no Hunt-Crossley fit can use."""
    check_magnitudes(d, dd, force)
    deepest, strongest = float(np.max(d)), float(np.max(np.abs(force)))
    if deepest < DEPTH_MIN:
        raise InputError(f"the deepest contact is {deepest:.3g} m, below {DEPTH_MIN:g} m: check the "
                         "position unit and the contact offset")
    positive = int(np.count_nonzero(force > 0))
    if strongest == 0:
        raise InputError(f"every force in contact is 0 N ({len(force)} samples): nothing to fit; "
                         "check the force column")
    if positive < MIN_SAMPLES:
        raise InputError(f"only {positive} of the {len(force)} samples in contact have a positive "
                         f"(compressive) force; the fit needs at least {MIN_SAMPLES}: check the force "
                         "column, its sign and the contact offset")
    if float(np.min(d)) >= deepest * (1.0 - 1e-9):
        raise InputError(f"the depth does not vary (every sample in contact at {deepest:.6g} m): K "
                         "and n cannot be told apart without a range of depths")
    pushed = d[force > 0]
    if float(np.min(pushed)) >= float(np.max(pushed)) * (1.0 - 1e-9):
        raise InputError(f"the depth does not vary where the force is positive (every such sample at "
                         f"{float(np.max(pushed)):.6g} m): K and n cannot be told apart without a "
                         "range of depths")
    if float(np.max(force) - np.min(force)) <= 1e-12 * strongest:
        raise InputError(f"the force does not vary ({force[0]:.6g} N at every depth in contact): no "
                         "Hunt-Crossley law fits it; check the force column")


def early_force(d, force, limit):
    """``(count, largest force)`` of the samples at depths <= 0 carrying more than
    :data:`EARLY_FORCE` of the peak force in contact and five times the force's noise out of
    contact (from successive differences, robust to the force's own course), or None where there
    are too few to say so (fewer than :data:`MIN_SAMPLES`, or under 1 % of the record)."""
    inside = d > 0 if limit is None else (d > 0) & (d <= limit)
    if not inside.any():
        return None
    peak = float(np.max(force[inside]))
    out = d <= 0
    pairs = out[1:] & out[:-1]
    noise = (1.4826 * float(np.median(np.abs(np.diff(force)[pairs]))) / math.sqrt(2.0)
             if np.count_nonzero(pairs) >= MIN_SAMPLES else 0.0)
    early = out & (force > max(EARLY_FORCE * peak, 5.0 * noise))
    count = int(np.count_nonzero(early))
    if count < max(MIN_SAMPLES, 0.01 * len(d)):
        return None
    return count, float(np.max(force[early]))


#: refits with the depths' noise added once more, and the seed of that noise
NOISE_REFITS, NOISE_SEED = 4, 0
#: a shift of the refits beyond this fraction of a 95 % interval's half-width is warned of
NOISE_SHIFT = 0.5


def depth_noise_warning(noise, fit, to_values, half, names):
    """The warning that the depths' noise (``noise``, m, from the derived rate's residuals) biases
    a batch fit beyond :data:`NOISE_SHIFT` of an interval's half-width, or None. ``fit`` is
    :func:`depth_noise_bias`'s other arguments, ``to_values`` maps a scaled shift to the fitted
    ``names``' and ``half`` their 95 % half-widths."""
    shift = to_values(depth_noise_bias(noise, *fit)) / half
    if not np.max(np.abs(shift)) > NOISE_SHIFT:
        return None
    return (f"the depths' noise (about {noise:.3g} m, from the derived rate's residuals) biases the "
            "fit, which takes them as exact: refitted with that noise added once more, "
            + ", ".join(f"{name} moves {s:+.2g} times its 95 % half-width"
                        for name, s in zip(names, shift, strict=True))
            + " (about the bias the noise has caused; the intervals do not carry it)")


def depth_noise_bias(noise, d, dd, force, limit, scales, theta_s, with_b, solve):
    """How far the depths' own noise moves a batch fit that takes them as exact: the mean shift
    (scaled, (3,)) of :data:`NOISE_REFITS` refits with that noise (``noise``, m) added once more to
    every sample's depth ``d`` (in contact or not, m), seeded, and contact (``0 < d <= limit``)
    chosen again. An error in the regressor biases a least-squares fit, and its intervals do not
    carry it; doubling the noise's variance moves the fit about as far as the noise already has
    (the first step of simulation-extrapolation), so the shift estimates the bias."""
    rng = np.random.default_rng(NOISE_SEED)
    shifts = []
    for _ in range(NOISE_REFITS):
        noisy = d + rng.normal(0.0, noise, d.size)
        inside = (noisy > 0) & (noisy <= (np.inf if limit is None else limit))
        theta = solve(noisy[inside] / scales[0], dd[inside] / scales[1], force[inside] / scales[2], with_b,
                      theta_s)
        shifts.append(theta - theta_s)
    return np.mean(shifts, axis=0)


#: a deepest depth beyond this (m), read from a position column that names no unit, is warned of
#: (chosen: beyond any indentation a haptic or tissue test makes; a column in mm read as m)
DEEP_UNNAMED = 0.1
#: a median sample interval at least this (s), read from a time column that names no unit, is
#: warned of (chosen: 2 Hz, slower than a contact record is sampled, the phantoms' 10 Hz among them;
#: 1 kHz in ms reads 1 s apart)
SLOW_UNNAMED = 0.5


def unnamed_units(record, d):
    """Warnings for a position or time column that names no unit (read as SI) whose values look
    like another unit's: the deepest depth ``d`` beyond :data:`DEEP_UNNAMED`, samples
    :data:`SLOW_UNNAMED` apart or more."""
    out = []

    def column(role):  # its name, where the record's files share one
        return f"the {role} column" + (f" {record.columns[role]!r}" if role in record.columns else "")

    if "position" in record.unnamed and float(np.max(d)) > DEEP_UNNAMED:
        out.append(f"the deepest depth is {float(np.max(d)):.3g} m: {column('position')} names no unit, "
                   "so it is read in metres; if it is in mm (or another unit), give --position-unit")
    step = float(np.median(np.diff(record.t))) if len(record.t) > 1 else 0.0
    if "time" in record.unnamed and step >= SLOW_UNNAMED:
        guess = "ns" if step >= 1e5 else "us" if step >= 1e2 else "ms"  # at a loop's kHz or so
        out.append(f"the samples are {step:.3g} s apart ({1 / step:.3g} Hz): {column('time')} names no "
                   f"unit, so it is read in seconds; if it is in {guess} (or another unit), give --time-unit "
                   f"{guess}")
    return out


#: a residual beyond this many robust spreads (scaled median absolute deviation) is far off the
#: rest; up to OUTLIER_SHARE of the samples so are called glitches (more: the law's misfit)
OUTLIER, OUTLIER_SHARE = 20.0, 0.01


def glitches(resid, force, t):
    """The warning for up to :data:`OUTLIER_SHARE` of the samples whose residual lies beyond
    :data:`OUTLIER` robust spreads, naming the farthest (its time and force), or None."""
    from scipy.stats import median_abs_deviation

    spread = float(median_abs_deviation(resid, scale="normal"))  # as the adequacy checks' spread
    wild = np.flatnonzero(np.abs(resid) > OUTLIER * spread) if spread > 0 else np.empty(0, dtype=int)
    if not 0 < wild.size <= max(1, OUTLIER_SHARE * len(resid)):
        return None
    k = int(wild[np.argmax(np.abs(resid[wild]))])
    which = f"{wild.size} samples far off the rest: the farthest," if wild.size > 1 else \
        "1 sample far off the rest:"
    return (f"{which} at t = {float(t[k]):.6g} s, reads {float(force[k]):.4g} N, "
            f"{abs(float(resid[k])) / spread:.3g} times the residuals' robust spread ({spread:.3g} N) "
            "from the fit, which it pulls toward itself: a glitch in the recording? remove it")
