"""The depth rate of a record that has no rate column: a local polynomial derivative whose window
is chosen by cross-validation, with an estimate of its own error.

Method. Around each sample a polynomial of degree 5 is fitted by least squares to the ``2h + 1``
samples centred on it (a Savitzky-Golay filter); the rate is the derivative of that polynomial at
the sample. Near the ends the window stops at the record's edge and the fit is evaluated off
centre. The half-width ``h`` is chosen from a log-spaced grid (4 samples to a quarter of the
record, at most :data:`MAX_HALF_WIDTH`) by exact leave-one-out cross-validation of the same local
fit: for a linear smoother with weights ``c`` the leave-one-out residual is
``(d_i - s_i) / (1 - c_0)``, so the score of each window costs one convolution. With no noise the
smallest window wins and the derivative is exact to degree 6 in the Taylor expansion (for a
25 Hz sine at 1 kHz, 1e-6 of its amplitude); with noise, larger windows win as far as the motion
allows. (A cubic smoothing spline with its smoothing chosen by generalised cross-validation,
``scipy.interpolate.make_smoothing_spline``, over-smooths motion of about 4 Hz and faster at 1 kHz
to a rate near zero; tests/test_rate.py checks this method to 40 Hz.)

Uneven sampling. When the time steps differ by more than 0.1 % the depth is first interpolated
(cubic spline) onto an even grid at the median step, and the rate interpolated back.

Error estimate and trust. The noise of the depth is estimated from the residuals of the chosen
fit, ``sigma^2 = mean(r^2) / (1 - 2 c_0 + |c|^2)``; the rate's random error is
``sigma |g|`` (``g`` the derivative weights) and its bias is estimated by the difference from a
degree-7 fit over the same window, less that difference's own noise. Their root sum of squares,
relative to the rate's RMS, is :attr:`RateEstimate.error`. The rate is not trusted (and ``fit``
reports B unidentifiable, saying why) when that exceeds :data:`TRUST_LIMIT`. Across a gap of more
than :data:`MAX_GAP` median steps no derivative can be known: each stretch between gaps is derived
on its own, and the rate is not trusted only when more than :data:`SHORT_SHARE` of the samples lie
in stretches too short for one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._validate import InputError

__all__ = ["DEGREE", "MAX_GAP", "MAX_HALF_WIDTH", "MIN_SAMPLES", "SHORT_SHARE", "TRUST_LIMIT",
           "RateEstimate", "derive_rate", "estimate_rate"]

#: degree of the local polynomial
DEGREE = 5
#: the fewest samples a rate is derived from (the smallest window, 9 samples, plus the check)
MIN_SAMPLES = 9
#: the largest half-width tried (a window of 4001 samples, 4 s at 1 kHz)
MAX_HALF_WIDTH = 2000
#: the largest estimated error, relative to the rate's RMS, at which the rate is trusted: a
#: random error of 10 % attenuates a fitted B by about 1 %, a bias of 10 % biases it by as much
TRUST_LIMIT = 0.1
#: the largest gap between samples, in median steps, over which the rate is trusted
MAX_GAP = 5.0
#: relative spread of the time steps up to which the sampling counts as even
_EVEN = 1e-3


@dataclass(frozen=True)
class RateEstimate:
    """A derived depth rate and what is known of its accuracy.

    Attributes
    ----------
    rate : ndarray
        The rate (the depth's unit per second), one value per sample.
    half_width : int
        Half-width ``h`` of the chosen window (``2 h + 1`` samples).
    step : float
        The (median) sample interval, s.
    noise : float
        Estimated standard deviation of the depth's noise (the depth's unit).
    error : float
        Estimated RMS error of the rate relative to its RMS (NaN if the rate is zero throughout).
    trusted : bool
        Whether the rate is good enough to identify B (module docstring).
    reason : str
        Why not, in words ("" when trusted).
    resampled : bool
        Whether uneven sampling made the derivation go through an even grid.
    stretches : int
        How many stretches between gaps the rate was derived over, each on its own (1: no gap).
    """

    rate: np.ndarray
    half_width: int
    step: float
    noise: float
    error: float
    trusted: bool
    reason: str = ""
    resampled: bool = False
    stretches: int = 1

    def describe(self):
        """One line: how the rate was derived and how good it is."""
        window = 2 * self.half_width + 1
        text = (f"derived by a local degree-{DEGREE} fit over {window} samples "
                f"({window * self.step:.3g} s, chosen by cross-validation)")
        if self.resampled:
            text += " on an even resampling of the uneven time steps"
        if self.stretches > 1:
            text += f", in each of the {self.stretches} stretches between the record's gaps"
        if math.isfinite(self.error):
            text += f", estimated error {100 * self.error:.2g} % of its RMS"
        return text


def _correlate(x, kernel):
    """``sum_k kernel[k] x[i + k]`` for every full window (length ``len(x) - len(kernel) + 1``)."""
    if len(kernel) <= 64:
        return np.convolve(x, kernel[::-1], mode="valid")
    from scipy.signal import oaconvolve  # here: scipy.signal takes most of a second to import

    return oaconvolve(x, kernel[::-1], mode="valid")


def _fit_matrix(h, degree):
    """Least-squares coefficients of a degree-``degree`` polynomial in ``u = k / h`` fitted to the
    samples at offsets ``k = -h .. h``: a ``(degree + 1, 2 h + 1)`` matrix (the scaled abscissa
    keeps it well conditioned for any window, unlike powers of ``k``)."""
    u = np.arange(-h, h + 1) / h
    return np.linalg.pinv(np.vander(u, degree + 1, increasing=True))


def _half_widths(n):
    lo = DEGREE // 2 + 2
    hi = max(lo, min(n // 4, MAX_HALF_WIDTH))
    return np.unique(np.round(np.geomspace(lo, hi, 40)).astype(int))


def _choose_half_width(y):
    """The half-width with the least leave-one-out score over the interior common to all."""
    n = len(y)
    widths = _half_widths(n)
    edge = int(widths[-1])
    scores = []
    for h in widths:
        c = _fit_matrix(h, DEGREE)[0]
        smooth = _correlate(y, c)[edge - h: len(y) - 2 * h - (edge - h)]
        resid = (y[edge: n - edge] - smooth) / (1.0 - c[h])
        scores.append(float(np.mean(resid**2)))
    return int(widths[int(np.argmin(scores))])


def _even(y, step, h):
    """Rate of evenly sampled ``y`` and its (noise, random error squared, bias squared)
    estimates, in ``y``'s units."""
    n = len(y)
    fit = _fit_matrix(h, DEGREE)
    c, g = fit[0], fit[1] / (h * step)
    rate = np.empty(n)
    rate[h: n - h] = _correlate(y, g)
    # the first and last h samples: the derivative of the end window's fit, off centre
    u = (np.arange(h) - h) / h
    powers = np.arange(1, DEGREE + 1)
    slope = powers * u[:, None] ** (powers - 1)  # d/du of u^k at each u
    ends = slope @ fit[1:] / (h * step)
    rate[:h] = ends @ y[: 2 * h + 1]
    rate[n - h:] = -(ends @ y[n - 2 * h - 1:][::-1])[::-1]
    resid = y[h: n - h] - _correlate(y, c)
    leverage = 1.0 - 2.0 * c[h] + float(c @ c)
    noise2 = float(np.mean(resid**2)) / leverage if leverage > 0 else 0.0
    random2 = noise2 * float(g @ g)
    bias2 = 0.0
    if 2 * h + 1 > DEGREE + 3:  # a degree-7 fit fits in the window: its difference shows the bias
        g7 = _fit_matrix(h, DEGREE + 2)[1] / (h * step)
        diff = _correlate(y, g - g7)
        bias2 = max(float(np.mean(diff**2)) - noise2 * float((g - g7) @ (g - g7)), 0.0)
    return rate, math.sqrt(noise2), random2, bias2


def estimate_rate(t, d):
    """Derive the rate of ``d(t)`` (module docstring).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps (s), strictly increasing.
    d : array_like, shape (N,)
        Depth or position, any length unit; the rate comes in that unit per second.

    Returns
    -------
    RateEstimate

    Examples
    --------
    >>> t = np.arange(1000) * 1e-3
    >>> est = estimate_rate(t, 0.002 + 0.001 * np.sin(2 * np.pi * 25 * t))  # 25 Hz, 1 mm
    >>> bool(est.trusted), est.half_width
    (True, 4)
    >>> truth = 0.001 * 2 * np.pi * 25 * np.cos(2 * np.pi * 25 * t)
    >>> bool(np.max(np.abs(est.rate - truth)) < 1e-4 * np.max(np.abs(truth)))
    True
    """
    t = np.asarray(t, dtype=float)
    d = np.asarray(d, dtype=float)
    if t.shape != d.shape or t.ndim != 1:
        raise InputError("time and depth must be 1-D arrays of the same length")
    n = len(t)
    if n < MIN_SAMPLES:
        raise InputError(f"need at least {MIN_SAMPLES} samples to derive the depth rate, got {n}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(d))):
        raise InputError("time and depth must be finite to derive the depth rate")
    tau = t - t[0]
    steps = np.diff(tau)
    if not (np.all(steps > 0) and math.isfinite(tau[-1])):
        raise InputError("time stamps must increase strictly to derive the depth rate")
    step = float(np.median(steps))
    gaps = np.flatnonzero(steps > MAX_GAP * (1.0 + 1e-6) * step)  # round-off: five steps read 5.0000001
    if gaps.size:
        return _across_gaps(t, d, gaps, step)
    reasons = []
    # scaled copy: the filters are linear, and this keeps depths near 1e300 or 1e-300 in range
    centre = 0.5 * (float(np.max(d)) + float(np.min(d)))
    with np.errstate(over="ignore"):
        scale = float(np.max(np.abs(d - centre)))
    if not math.isfinite(scale):
        raise InputError("the depth values span more than the float range")
    if scale == 0.0:
        return RateEstimate(rate=np.zeros(n), half_width=DEGREE // 2 + 2, step=step, noise=0.0,
                            error=math.nan, trusted=not reasons, reason="; ".join(reasons))
    y = (d - centre) / scale
    resampled = float(np.max(np.abs(steps - step))) > _EVEN * step
    if resampled:
        from scipy.interpolate import CubicSpline

        count = int(math.floor(tau[-1] / step)) + 1
        grid = np.arange(count) * step
        y_grid = CubicSpline(tau, y)(grid)
    else:
        step = tau[-1] / (n - 1)
        y_grid = y
    if len(y_grid) < MIN_SAMPLES:
        raise InputError(f"need at least {MIN_SAMPLES} evenly spaced samples to derive the depth rate")
    h = _choose_half_width(y_grid)
    rate, noise, random2, bias2 = _even(y_grid, step, h)
    if resampled:
        rate = CubicSpline(grid, rate)(tau)
    rms = math.sqrt(float(np.mean(rate**2)))
    error = math.sqrt(random2 + bias2) / rms if rms > 0 else math.nan
    if math.isfinite(error) and error > TRUST_LIMIT:
        reasons.append(f"its estimated error is {100 * error:.2g} % of its RMS (the depth scatters "
                       f"about {noise * scale:.2g} in its unit about its local fit, noise or motion too "
                       f"fast for the sampling every {step:.3g} s), above the {100 * TRUST_LIMIT:g} % at "
                       "which B can be fitted")
    return RateEstimate(rate=rate * scale, half_width=h, step=step, noise=noise * scale, error=error,
                        trusted=not reasons, reason="; ".join(reasons), resampled=resampled)


#: the share of a record's samples that may lie in stretches between gaps too short for a rate
#: (fewer than MIN_SAMPLES) before the rate is not trusted
SHORT_SHARE = 0.01


def _across_gaps(t, d, gaps, step):
    """The rate of a record with gaps (steps beyond :data:`MAX_GAP` median steps, across which no
    derivative can be known): each stretch between them derived on its own, as separate records
    are. A stretch too short for a rate gets the slope between its ends (or 0 for one sample); up
    to :data:`SHORT_SHARE` of the samples so, the rate is trusted as its stretches are."""
    rate = np.zeros(len(t))
    parts, short = [], 0
    for idx in np.split(np.arange(len(t)), gaps + 1):
        if len(idx) >= MIN_SAMPLES:
            est = estimate_rate(t[idx], d[idx])
            rate[idx] = est.rate
            parts.append((len(idx), est))
        else:
            short += len(idx)
            if len(idx) > 1:
                rate[idx] = (d[idx[-1]] - d[idx[0]]) / (t[idx[-1]] - t[idx[0]])
    widest = max((p[1] for p in parts), key=lambda e: e.half_width, default=None)
    if widest is None:
        raise InputError(f"no stretch between the record's gaps has the {MIN_SAMPLES} samples a rate "
                         "is derived from")
    reasons = [e.reason for _, e in parts if e.reason]
    i = int(gaps[np.argmax(np.diff(t)[gaps])])
    if short > SHORT_SHARE * len(t):
        reasons.append(f"{short} samples lie between gaps closer than {MIN_SAMPLES} samples (the "
                       f"widest gap, {t[i + 1] - t[i]:.3g} s, after {t[i]:.6g} s), where the rate is "
                       "not known")
    weights = np.array([m for m, _ in parts], dtype=float)
    errors = np.array([e.error for _, e in parts])
    error = (math.sqrt(float(np.sum(weights * errors**2) / np.sum(weights)))
             if np.all(np.isfinite(errors)) else math.nan)
    noise = math.sqrt(float(np.sum(weights * np.array([e.noise for _, e in parts]) ** 2) / np.sum(weights)))
    return RateEstimate(rate=rate, half_width=widest.half_width, step=step, noise=noise, error=error,
                        trusted=not reasons, reason="; ".join(reasons),
                        resampled=any(e.resampled for _, e in parts), stretches=len(parts))


def derive_rate(t, d):
    """The rate of :func:`estimate_rate` alone, an array like ``d``."""
    return estimate_rate(t, d).rate
