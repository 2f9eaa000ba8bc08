"""The checks of :func:`huntcrossley.adequacy.diagnose` that look at where a record's motion stops
or turns: the residual's drift during holds (relaxation, creep) and its step at turnarounds from
loading to unloading (relaxation or a rate-independent hysteresis), with the significance level,
the least effect and the finding's form all the checks share (module docstring of
:mod:`huntcrossley.adequacy`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import norm

__all__ = ["ALPHA", "EFFECT", "MIN_BAND", "TURNAROUND", "finding", "holds", "p_text", "turnarounds"]

#: significance level of each check
ALPHA = 1e-3
#: the least force, relative to the RMS force, an effect must explain to be named
EFFECT = 0.02
#: fewest samples in a band or hold
MIN_BAND = 20
#: the turnaround check's effect: the force continuous where the law's jumps, which relaxation
#: and a rate-independent hysteresis both give
TURNAROUND = "relaxation or rate-independent hysteresis"


def p_text(p):
    """A p-value in words (``p = 0.0012``, ``p < 1e-300``)."""
    return "p < 1e-300" if p < 1e-300 else f"p = {p:.2g}"


def finding(effect, evidence, suggestion):
    """A finding of the checks: ``{"effect", "evidence", "suggestion"}``."""
    return {"effect": effect, "evidence": evidence, "suggestion": suggestion}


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


def holds(t, d, dd, f, model, r, rms, unit_scale, unit, segments):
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
    return finding(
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


def turnarounds(d, dd, f, model, r, rms, segments, w=10):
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
    return finding(
        TURNAROUND,
        f"at {len(steps)} turnaround(s) from loading to unloading the law's force jumps by "
        f"{mean_jump:+.3g} N on average (B d^n dd reversing with the rate) while the measured force "
        f"changes by {measured:+.3g} N (lines through {w} samples each side): what B stands for is "
        "not viscous damping",
        "a relaxing material's force (a viscoelastic model: a standard linear solid, a Maxwell arm "
        "beside the law) or a rate-independent hysteresis (a loading and an unloading law) would do "
        "this; records at two or more speeds tell them apart, and at one speed B is not told from "
        "either")
