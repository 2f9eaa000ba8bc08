"""The contact point found from the data (``huntcrossley.fit``'s module docstring, "The contact
point"): the depth of first contact fitted as a fourth parameter by profiling the squared error of
the law fitted below it, with its profile interval; and the least-squares pieces the profile and
the fit share.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import stdtrit

from huntcrossley.adequacy_zero import force_offset as zero_offset
from huntcrossley.estimators.nonlinear import fit_least_squares
from huntcrossley.fit_checks import EARLY_FORCE, MIN_SAMPLES, early_force, offset_text
from huntcrossley.model.contact import hunt_crossley_force
from huntcrossley.model.vector import N_MAX, N_MIN

__all__ = ["OFFSET_GAIN", "OFFSET_STRONG", "OFFSET_WARN", "PRELOADED", "PROFILE_SAMPLES", "contact_doubt",
           "contact_hints", "contact_point", "contact_points_differ", "find_contact", "initial_guess",
           "preload", "profile_ssr", "solve"]

#: a found contact point is applied when it cuts the squared error at the given depths to below
#: this fraction
OFFSET_GAIN = 0.25
#: an applied contact point farther from the depths' 0 than this fraction of the deepest depth is
#: warned about (a forgotten offset); nearer, it is the usual toe of an indentation test, reported
OFFSET_WARN = 0.1
#: a contact point that cuts the squared error at the given depths below this fraction of it is
#: warned about wherever it is: a given offset that wrong biases the fit beyond its intervals
#: (chosen: a forgotten 0.3 mm on a 5.75 mm indentation cuts it to 1.4 %; the phantoms' toes, to
#: 4 to 21 %)
OFFSET_STRONG = 0.025
#: a record whose shallowest samples press with more than this fraction of its peak force never
#: leaves contact: where the surface lies is not in it (:func:`preload`)
PRELOADED = 0.05
#: the contact point is profiled on at most this many samples (every k-th of a longer record: its
#: interval is then that of the subsample, wider than the whole record's)
PROFILE_SAMPLES = 2000


def initial_guess(d, force):
    """[K, 0, n] of the log-linear fit ``ln F = ln K + n ln d`` to the samples of positive force,
    n kept within the solver's range."""
    pos = force > 0
    n, lnk = np.polyfit(np.log(d[pos]), np.log(force[pos]), 1)
    return np.array([math.exp(min(lnk, 700.0)), 0.0, min(max(n, N_MIN), N_MAX)])


def solve(d, dd, force, with_b, theta0):
    """The least-squares K, B, n (B held at 0 unless ``with_b``) from ``theta0``, by the
    Levenberg-Marquardt kernel the online ``lm`` estimator uses."""
    theta = theta0.copy()
    rate = dd if with_b else np.zeros_like(dd)
    if not with_b:
        theta[1] = 0.0
    return fit_least_squares(theta, d, rate, force, max_iter=500, xtol=1e-13, gtol=0.0)


def profile_ssr(d, dd, force, d0, limit):
    """The least squared error of the law fitted to the samples deeper than ``d0`` (to ``limit``
    below it), the shallower ones counting as zero force: ``(ssr, samples)``, or None when fewer
    than :data:`MIN_SAMPLES` are deeper."""
    depth = d - d0
    inside = depth > 0
    if limit is not None:
        inside &= depth <= limit
    outside = depth <= 0
    if np.count_nonzero(inside) < MIN_SAMPLES or not np.any(force[inside] > 0):
        return None
    di, ddi, fi = depth[inside], dd[inside], force[inside]
    rms_rate = math.sqrt(float(np.mean(ddi**2)))
    scales = (float(np.max(di)), rms_rate if rms_rate > 0 else 1.0, math.sqrt(float(np.mean(fi**2))))
    ds, dds, fs = di / scales[0], ddi / scales[1], fi / scales[2]
    try:
        theta0 = initial_guess(ds, fs)
    except (np.linalg.LinAlgError, ValueError):
        return None
    theta = solve(ds, dds, fs, True, theta0)
    resid = fs - hunt_crossley_force(ds, dds, *theta, clip_tensile=False)
    ssr = float(resid @ resid) * scales[2] ** 2 + float(force[outside] @ force[outside])
    return ssr, int(np.count_nonzero(inside) + np.count_nonzero(outside))


def preload(d, force):
    """The median force of a record's shallowest samples (those within 2 % of its depth range of
    the shallowest, at least five) over its peak force: near zero where the record reaches out of
    contact, or starts at the surface (a ramp and a hold: by depth, not by count, so that the long
    hold does not count the ramp's middle as its shallowest), above :data:`PRELOADED` where it
    never leaves contact (a sine about a preload: its surface lies shallower than every sample, by
    as much as the law's extrapolation says, which is no measurement)."""
    peak = float(np.max(force))
    if not peak > 0 or len(d) == 0:
        return 0.0
    low = float(np.min(d))
    shallowest = np.flatnonzero(d <= low + 0.02 * (float(np.max(d)) - low))
    if shallowest.size < 5:
        shallowest = np.argpartition(d, min(4, len(d) - 1))[:5]
    return float(np.median(force[shallowest])) / peak


def find_contact(d, dd, force, limit):
    """The depth of first contact as a fourth parameter, by profiling (module docstring):
    ``{"depth", "ci95", "ssr", "ssr_at_zero", "samples"}``, or None when the data do not bound it
    (a record that never leaves contact among them: :func:`preload`)."""
    from scipy.stats import f as f_dist

    if preload(d, force) > PRELOADED:
        return None

    stride = -(-len(d) // PROFILE_SAMPLES)  # a longer record is profiled on every stride-th sample
    d, dd, force = d[::stride], dd[::stride], force[::stride]
    peak = float(np.max(force))
    if not peak > 0:
        return None
    loaded = d[force > 0.2 * peak]
    lo_d, hi = float(np.min(d)), float(np.min(loaded))
    lo = lo_d - 0.25 * max(hi - lo_d, 0.0)
    if not hi > lo:
        return None

    def ssr(x):
        out = profile_ssr(d, dd, force, x, limit)
        return math.inf if out is None else out[0]

    grid = np.linspace(lo, hi, 41)
    values = np.array([ssr(x) for x in grid])
    if not np.any(np.isfinite(values)):
        return None
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - golden * (b - a), a + golden * (b - a)
    f1, f2 = ssr(x1), ssr(x2)
    for _ in range(60):  # golden-section search within the best grid cell's neighbours
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - golden * (b - a)
            f1 = ssr(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + golden * (b - a)
            f2 = ssr(x2)
        if b - a <= 1e-9 * max(abs(hi - lo), 1e-300):
            break
    best = min(((values[i], grid[i]), (f1, x1), (f2, x2)))
    ssr_min, d0 = best
    samples = profile_ssr(d, dd, force, d0, limit)[1]
    dof = max(samples - 4, 1)
    threshold = ssr_min * (1.0 + f_dist.ppf(0.95, 1, dof) / dof)

    def edge(outer):
        """Where the profile crosses the threshold between d0 and ``outer`` (None if it does not)."""
        if not ssr(outer) > threshold:
            return None
        inner = d0
        for _ in range(40):
            mid = 0.5 * (inner + outer)
            if ssr(mid) > threshold:
                outer = mid
            else:
                inner = mid
        return 0.5 * (inner + outer)

    lower = edge(grid[0] if d0 > grid[0] else lo - (hi - lo))
    upper = edge(grid[-1])
    at_zero = ssr(0.0) if 0.0 <= float(np.max(d)) else math.inf  # every depth > 0 is in contact
    return {"depth": float(d0), "ci95": None if lower is None or upper is None else [lower, upper],
            "ssr": float(ssr_min), "ssr_at_zero": at_zero, "samples": samples}


def contact_point(d, dd, force, limit):
    """The contact point found from the data and whether the data call for it (module docstring):
    ``{"depth", "ci95", "applied", "ssr_gain"}`` or None."""
    found = find_contact(d, dd, force, limit)
    if found is None:
        return None
    ci, at_zero = found["ci95"], found["ssr_at_zero"]
    gain = found["ssr"] / at_zero if math.isfinite(at_zero) and at_zero > 0 else None
    applied = gain is None or (gain < OFFSET_GAIN and ci is not None and not ci[0] <= 0 <= ci[1])
    return {"depth": found["depth"], "ci95": None if ci is None else [float(ci[0]), float(ci[1])],
            "applied": bool(applied), "ssr_gain": gain}


def contact_doubt(J, column, contact, depth_scale, dof, s2):
    """The scaled K, B, n's covariance with a fitted contact point's doubt (module docstring of
    :mod:`huntcrossley.fit`): ``s^2 (J^T J)^-1 + g g^T var(c)``, ``g = -(J^T J)^-1 J^T j`` how the
    fit moves per unit of the scaled contact point ``c = d0 / D`` (``j`` its column), ``var(c)``
    from its profile interval (the linearised one, from the samples in contact alone, is narrower
    than the contact's scatter: the profile counts the samples out of contact too); the four
    parameters' linearised block where the profile gave no interval."""
    ci = contact["ci95"]
    if ci is None:
        J4 = np.column_stack([J, column])
        return (s2 * np.linalg.inv(J4.T @ J4))[:-1, :-1]
    g = -np.linalg.solve(J.T @ J, J.T @ column)
    var_c = ((ci[1] - ci[0]) / 2.0 / stdtrit(dof, 0.975) / depth_scale) ** 2
    return s2 * np.linalg.inv(J.T @ J) + np.outer(g, g) * var_c


def contact_points_differ(records, limit=None, invert_force=False, invert_position=False):
    """The warning that several records, fitted as one with one contact point, hold contact points
    of their own that differ (two whose 95 % intervals do not overlap), naming each file's and the
    ``--contact-offset`` that sets them; None where they agree or are not found."""
    from huntcrossley.io import UNITS

    found = []
    for r in records:
        d, dd, force = r.d, r.dd, -r.force if invert_force else r.force
        if invert_position:
            d, dd = -d, -dd
        point = contact_point(d, dd, force, limit)
        if point is None or point["ci95"] is None:
            return None
        scale, sign = UNITS.get(r.position_unit, 1.0), -1.0 if invert_position else 1.0
        low, high = sorted(sign * c / scale for c in point["ci95"])
        found.append((r.source, sign * point["depth"] / scale, low, high, r.position_unit))
    if not any(a[3] < b[2] or b[3] < a[2] for i, a in enumerate(found) for b in found[i + 1:]):
        return None
    where = "; ".join(f"{source} at {at:.6g} {unit} (95% CI [{low:.6g}, {high:.6g}] {unit})"
                      for source, at, low, high, unit in found)
    given = ",".join(f"{at:.6g}{unit}" for _, at, _, _, unit in found)
    return (f"the files' contact points differ: {where}; one contact point for all does not fit them: "
            f"give one per file, --contact-offset {given}")


def contact_hints(record_data, contact_data, free, limit, unit, inverted, contact_offset, contact,
                  found_first, odd):
    """The fit's warnings that its depths or force look offset (module docstring of
    :mod:`huntcrossley.fit`): ``record_data`` the whole record's depths, rates and forces,
    ``contact_data`` the used samples' depths and forces, ``free`` the forces out of contact (None
    where too few) and their depths, ``contact`` the contact point found (with ``found_first``) or
    None, ``odd`` ``(whether n looks like a forgotten offset, n)``. Where the force out of contact
    reads a positive offset (the adequacy check's "force offset"), the depths are not blamed for
    it."""
    d_all, dd_all, f_all = record_data
    d, force = contact_data
    odd_n, n_fit = odd
    placed = contact is not None and contact["applied"]
    warnings = []
    offset = zero_offset(*free, math.sqrt(float(np.mean(force**2))))
    early = early_force(d_all, f_all, limit)
    # a flat force above zero out of contact is the load cell's, not force before the surface; one
    # below zero says nothing of where the surface is
    hinted = offset is not None and float(np.median(free[0])) > 0
    toe = float(np.mean(force < 0.01 * float(np.max(force))))  # samples in contact carrying ~no force
    if not found_first and not hinted:  # a given offset is checked against the one the data hold
        found = contact_point(d_all, dd_all, f_all, limit)
        hint = odd_n or toe > 0.05 or early is not None
        if found is not None and found["applied"] and (
                hint or found["ssr_gain"] is None or found["ssr_gain"] < OFFSET_STRONG
                or abs(found["depth"]) > OFFSET_WARN * float(np.max(d))):
            warnings.append(offset_text(found, unit, inverted, "not fitted from there", contact_offset)
                            + ", or leave it out for fit to find it")
            hinted = True
    if early is not None and not hinted and not placed:
        warnings.append(f"{early[0]} samples at depths <= 0 (out of contact as the depths are given) "
                        f"carry up to {early[1]:.3g} N, more than {100 * EARLY_FORCE:g} % of the peak "
                        "force and the noise: the surface lies shallower than the depths' 0, or the "
                        "force is offset (the load cell's zero); check --contact-offset"
                        + (", or leave it out for fit to find the contact point" if not found_first
                           else ""))
    if odd_n and not hinted and not placed:
        warnings.append(f"n = {n_fit:.4g} is how a forgotten contact offset looks (depths counted from "
                        "before or after the surface): give --contact-offset (the surface's position)"
                        + (", or leave it out for fit to find the contact point" if not found_first else
                           f"; {preloaded_text(d_all, f_all)}" if preload(d_all, f_all) > PRELOADED else
                           "; the contact point found from the data did not improve the fit"))
    return warnings


def preloaded_text(d, force):
    """Why a record that never leaves contact (:func:`preload`) holds no contact point."""
    share = 100 * preload(d, force)
    return (f"the record never leaves contact (its shallowest samples press with {share:.2g} % of the "
            "peak force), so where the surface lies is not in it: give --contact-offset (the surface's "
            "position)")
