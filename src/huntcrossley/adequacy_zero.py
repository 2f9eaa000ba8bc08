"""The force's zero in :func:`huntcrossley.adequacy.diagnose`: a force offset (the load cell's
zero off, read from the force out of contact) and adhesion (samples in contact pulling), which an
offset below zero resembles."""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import binom, median_abs_deviation, spearmanr

from huntcrossley.adequacy_events import ALPHA, EFFECT, MIN_BAND
from huntcrossley.adequacy_events import finding as _finding
from huntcrossley.adequacy_events import p_text as _p

__all__ = ["FLAT_OFFSET", "FLAT_TREND", "TENSILE_ASYMMETRY", "TENSILE_SIGMAS", "adhesion", "force_offset",
           "spread"]

#: how far below zero, in robust standard deviations of the residuals, a sample in contact must
#: pull to count as tensile (a Gaussian error reaches it in about 3 samples in 10 million)
TENSILE_SIGMAS = 5.0
#: how many times more samples must fall below the law by that much than rise above it in the same
#: depths: an error of either sign (white or filtered noise, a misfit) gives about as many each way,
#: adhesion or an offset only pulls
TENSILE_ASYMMETRY = 4.0
#: a positive force out of contact is an offset, not force before the surface, when the half of
#: those samples farthest from the surface reads at least this fraction of the nearer half
FLAT_OFFSET = 0.5
#: ... and when the force out of contact does not follow the depth: a rank correlation under this
FLAT_TREND = 0.3


def spread(r):
    """The residuals' robust standard deviation, their median absolute deviation scaled to a
    normal's (scipy's ``median_abs_deviation``): the noise's whole spread whatever its colour (a
    filtered load cell's), the few tensile samples barely moving it, a misfit only widening it."""
    return float(median_abs_deviation(r, scale="normal"))


def _median_error(x):
    """The standard error of the median of ``x``: ``1.2533`` robust deviations (:func:`spread`)
    over the root of its count, deflated by its lag-1 autocorrelation ``rho`` to ``N (1 - rho) /
    (1 + rho)`` independent samples (a filtered load cell's noise, correlated, is no offset)."""
    c = x - np.median(x)
    den = float(c @ c)
    rho = min(max(float(c[1:] @ c[:-1]) / den, 0.0), 0.999) if den > 0 and len(x) > 2 else 0.0
    return 1.2533 * spread(x) / math.sqrt(max(len(x) * (1.0 - rho) / (1.0 + rho), 1.0))


def force_offset(free_force, free_depth, rms, unit_scale=1.0, unit="m", subtracted=0.0, moves=None):
    """A force offset, the load cell's zero off: the force out of contact (``free_force``, N, at
    depths ``free_depth`` <= 0; None where the record has too few such samples) whose median is
    away from zero by three of its standard errors (:func:`_median_error`) and by :data:`EFFECT`
    of the RMS force in contact ``rms``, or, smaller, by enough that zeroing it moves the law
    beyond half its intervals (``moves(offset)``: the text saying how, or None). One below zero is
    an offset whatever its course; one above it only where it is flat: the half of the samples
    farthest from the surface reads at least :data:`FLAT_OFFSET` of the nearer half, and the force
    does not follow the depth (Spearman's rank correlation under :data:`FLAT_TREND`), since force
    rising toward the surface is force before the surface, a contact shallower than the depths'
    0. ``unit_scale`` and ``unit``: the data's position unit, for the evidence; ``subtracted``:
    the force offset already subtracted (N), which the suggestion adds to."""
    if free_force is None or len(free_force) < 3:
        return None
    median = float(np.median(free_force))
    if not abs(median) > 3.0 * _median_error(free_force):
        return None
    if median > 0:
        if free_depth is None or len(free_depth) < 2 * MIN_BAND:
            return None
        order = np.argsort(free_depth)
        far, near = (float(np.median(free_force[half])) for half in np.array_split(order, 2))
        if not (far >= FLAT_OFFSET * near and spearmanr(free_depth, free_force).statistic < FLAT_TREND):
            return None
    moved = None
    if not abs(median) > EFFECT * rms and (moves is None or (moved := moves(median)) is None):
        return None
    reading = subtracted + median
    course = (f", as much far from the surface as near it, over {np.ptp(free_depth) / unit_scale:.3g} "
              f"{unit} of depths" if median > 0 else "")
    return _finding(
        "force offset",
        f"out of contact the force reads {median:.3g} N (the median of {free_force.size} samples, "
        f"{100 * abs(median) / rms:.2g} % of the RMS force in contact{course}): the force's zero is off, "
        "and the law, fitted to the offset force, is biased" + (f" ({moved})" if moved else ""),
        f"zero the force: --force-offset {reading:.4g}N (force_offset={reading:.4g} from Python); fit "
        "again")


def adhesion(d, dd, f, r, model, damper, rms, unit_scale, unit, free_force):
    """Adhesion: samples in contact pulling (a tensile force), which the law, a compression spring
    and a damper, gives only where its damping outweighs its spring (``B dd < -K``), and the law
    with a damper beside it only where ``c dd`` does. A sample counts as tensile below ``-T`` and
    ``T`` below both laws' force, ``T`` :data:`TENSILE_SIGMAS` robust deviations of the residuals
    (:func:`spread`) or :data:`EFFECT` of the RMS force, whichever is larger. Named when
    :data:`MIN_BAND` samples do, :data:`TENSILE_ASYMMETRY` times as many as rise ``T`` above the
    law at the same depths, and a sign test of the two counts is significant at :data:`ALPHA`.
    ``damper()`` gives the law with the damper (``huntcrossley.adequacy._with_damper``).
    ``free_force`` (the forces of the record's samples out of contact, or None where it has too
    few) tells adhesion from a force offset (:func:`force_offset`, which
    :func:`huntcrossley.adequacy.diagnose` runs first: where it names one, this check does not
    run); without it the finding names both."""
    floor = max(TENSILE_SIGMAS * spread(r), EFFECT * rms)
    explained = model
    damped = damper()
    if damped is not None:
        explained = np.minimum(model, damped[1])
    tensile = (f < -floor) & (f < explained - floor)
    below = int(np.count_nonzero(tensile))
    if below < MIN_BAND:
        return None
    deepest = float(np.max(d[tensile]))
    above = int(np.count_nonzero((r > floor) & (d <= deepest)))
    p = float(binom.sf(below - 1, below + above, 0.5))
    if below < TENSILE_ASYMMETRY * above or p > ALPHA:
        return None
    unloading = int(np.count_nonzero(tensile & (dd < 0)))
    least = float(np.min(f[tensile]))
    evidence = (f"{below} samples in contact pull, {unloading} of them as the depth falls, at depths up "
                f"to {deepest / unit_scale:.4g} {unit}: the force reaches {least:.4g} N "
                f"({100 * -least / rms:.2g} % of the RMS force), at least {floor:.2g} N below zero and "
                f"below the law, even with a damper beside it, where {above} samples rise as far above "
                f"it ({_p(p)}, a sign test)")
    if free_force is not None:
        return _finding(
            "adhesion", evidence + f"; out of contact the force reads {float(np.median(free_force)):.2g} N "
            f"(the median of {free_force.size} samples): no offset",
            "an adhesive contact model (a tensile term as the surface leaves, such as JKR's or DMT's "
            "for a sphere), or fit the loading alone: the law describes compression only")
    return _finding(
        "adhesion or a force offset", evidence + "; the record has no samples out of contact to tell "
        "the two apart",
        "check the force's zero (an offset reads below zero out of contact too); if it reads zero, an "
        "adhesive contact model (a tensile term as the surface leaves, such as JKR's or DMT's for a "
        "sphere), or fit the loading alone")
