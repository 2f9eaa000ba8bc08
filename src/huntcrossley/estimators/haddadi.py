"""Haddadi's log-linearised Hunt-Crossley regression by RLS (paper section III, Table I; after
Haddadi & Hashtrudi-Zaad 2012).

The law, eq. (1), ``F = K d^n (1 + (B/K) dd)``, in logarithms:

    ``ln F = ln K + n ln d + ln(1 + (B/K) dd)``,   and with ``ln(1 + z) ~ z``,
    ``y = ln F = phi^T theta``,   ``phi = [1, dd, ln d]``,   ``theta = [ln K, B/K, n]``.

theta is learned by the engine's recursive update (:mod:`~huntcrossley.estimators.regression`:
directional forgetting ``lambda``, measurement variance ``r`` in the log's units); the prior is
``p0`` times the square of each entry's natural scale (10 for ln K, the inverse RMS rate for B/K,
1 for n). The force it predicts is the Hunt-Crossley law at ``K = e^theta0``, ``B = theta1 K``,
``n = theta2``, not the linearised regressor.

Validity gate. The approximation holds only for depths well above contact, forces well above
zero and ``|(B/K) dd| < z_max`` (with the current B/K): other samples are gated out (status 3,
counted in ``counts['gated']``; health "rejecting" when they are most of the recent ones). "Well
above zero" is also :data:`GATE_NOISE` standard deviations of the force's noise (estimated from
the second differences of the forces), judged on the predicted force, which a
sample's noise does not move, or on half the measured force where the estimate predicts far too
little; :data:`GATE_RESTART` such refusals in a row of forces above that level reopen the
estimate (fitted, then, to the first and noisiest samples). The logarithm of a noisy small force
is biased, ``E ln(F + e) ~ ln F - (sigma / F)^2 / 2`` (a deviation: docs/paper-notes.md). When
the last condition refuses :data:`GATE_RESTART` samples in a row while it would refuse the
record's RMS rate too, B/K restarts from its prior
and the estimate is reopened as for a changed material, ``ln K`` taking ``(B/K) dd`` in so that
the prediction does not jump: the estimate's B/K, fitted
to a misfit (an indentation's first, shallowest samples), would otherwise refuse every later
sample, the ones that would correct it (a deviation from the method: docs/paper-notes.md).

Partial start (a deviation: docs/paper-notes.md). Where the held samples leave B undetermined
(:func:`~huntcrossley.estimators.start.damping_undetermined`, the filters' rule: the rate barely
varies and B's relative standard error would exceed 25 %), B/K is held at its value (0 from the
default start) and out of the regression, ``phi = [1, 0, ln d]``: at one rate the law is exactly
``ln F = ln(K + B v) + n ln d`` (K absorbs B times the rate; nothing is linearised), and each
sample is weighted as the logarithm of a force with a constant noise, whose variance is
``(sigma / F)^2``: by ``max(predicted, half the measured force)`` over the held samples' RMS
force (uniform weights in the logarithm let the smallest, noisiest forces near contact set n).
The innovation test allows, beyond the noise, the misfit a B/K within the
validity range could cause at the sample's rate, ``z_max |dd - v| / v_rms`` (``v`` the mean rate
of about the last :data:`RATE_MEMORY` samples, which follows a change of motion sooner than the
rate K absorbs B at, the mean over the update's memory: ``absorbed_rate``).
The method's own regression runs beside it, unweighted, on the same samples; once the rates
of the samples used (over about the last :data:`RATE_MEMORY` samples, each clipped to
:data:`RATE_CLIP` RMS rates) no longer correlate with a constant beyond
:data:`~huntcrossley.estimators.start.START_B_CORRELATION`, ``|sum dd| < 0.5 sqrt(N sum dd^2)``,
B/K joins and the estimate becomes that regression's. Setting ``theta`` or ``P`` ends the partial
start too (the estimate is then the one set). While B/K is held, K's and n's intervals are those
of the partial regression (K as K + B v), B's that of its prior: B is not identified.

Intervals (beyond the paper): the regression's error is followed through each update, its noise,
its prior and its bias apart (:mod:`~huntcrossley.estimators.haddadi_error`).
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop
from huntcrossley._state import StateField, symmetric_positive_definite
from huntcrossley._validate import InputError, nonnegative, positive
from huntcrossley.estimators._base import ThetaField, register
from huntcrossley.estimators.haddadi_error import ERROR_FLOOR2, linearisation_bias, track_error
from huntcrossley.estimators.loops import linear_kernels
from huntcrossley.estimators.policy import ALPHA, GATED, KAPPA2, REJECTED, USED, WARMUP
from huntcrossley.estimators.regression import (
    D_CENTRE,
    F_SCALE,
    HADDADI,
    MISFIT_ORDER,
    V_SCALE,
    LinearRegression,
    correct,
    gaussian_update,
    learn_scales,
    linear_prediction,
    start_prior,
    unpack_linear,
)
from huntcrossley.estimators.start import START_B_CORRELATION, damping_undetermined, first_guess
from huntcrossley.estimators.uncertainty import delta_method, hc_force_gradient, information_of
from huntcrossley.model.law import haddadi_to_hc, hc_force
from huntcrossley.model.vector import export_hc

__all__ = ["Haddadi", "haddadi_prediction", "haddadi_regressor"]

#: samples in a row the validity gate refuses for the estimate's B/K (one that puts the record's
#: RMS rate out of the gate's range) before B/K restarts
GATE_RESTART = 50
#: the partial start's sums of the rates since it began (``s.rate_sums``, forgotten over at most
#: :data:`RATE_MEMORY` samples): ``[N, sum dd, sum dd^2]``, then ``[N, sum dd]`` forgotten as the
#: update forgets, whose mean is the rate its K absorbs B at
WEIGHT, SUM_RATE, SUM_RATE2, WEIGHT_LONG, SUM_RATE_LONG = range(5)
#: a rate enters those sums clipped to this many times the held samples' RMS rate: one spike of
#: the rate is not a motion that varies
RATE_CLIP = 3.0
#: the sums forget at least this fast (samples): a change of motion after a long constant-speed
#: stretch lets B/K in within about this many samples
RATE_MEMORY = 100.0
#: forces within this many noise standard deviations of zero are gated out: their logarithm is
#: biased (``E ln(F + e) ~ ln F - (sigma / F)^2 / 2``, 2 % at 5); a higher one leaves too few
#: samples where a material softens to forces a few tens of noise deviations high
GATE_NOISE = 5.0


@helper
def haddadi_regressor(phi, d, dd, force):
    """Fill ``phi = [1, dd, ln d]`` for an in-contact sample; return ``y = ln F`` (``-inf`` for a
    force that is not positive: the update then refuses the sample)."""
    phi[0] = 1.0
    phi[1] = dd
    phi[2] = math.log(d)
    return math.log(force) if force > 0.0 else -math.inf


@helper
def haddadi_prediction(theta, d, dd):
    """The force of ``theta = [ln K, B/K, n]``: the Hunt-Crossley law at ``K = e^theta0``,
    ``B = theta1 K``, ``n = theta2``."""
    K, B, n = haddadi_to_hc(theta[0], theta[1], theta[2])
    return hc_force(d, dd, K, B, n)


@helper
def _initialise(s, g, p):
    """From the held samples: the record's scales and the prior, ``p0`` times the square of
    ``(10, 1 / RMS rate, 1)`` for ``(ln K, B/K, n)``; the partial start where they leave B
    undetermined (module docstring)."""
    force, centre, deepest, rate = learn_scales(s)
    for i in range(p):
        scale = (10.0, 1.0 / rate, 1.0)[i]  # ln K, B/K, n
        s.P0[i] = g.p0 * scale * scale
    # B/K is in s/m: its bound is one on (B/K) times the RMS rate, as its prior's scale is, so
    # that a slow indentation's updates are not refused for a B/K that is large only in s/m
    s.bound[1] /= rate
    start_prior(s, p)
    count = int(s.boot_n[0])
    for k in range(count):
        s.ln_boot[k] = math.log(s.boot[0, k])
    K, B, n = first_guess(s.ln_boot, s.boot[1], s.boot[2], count)
    s.partial[0] = 0.0
    s.rate_sums[:] = 0.0
    if damping_undetermined(s.ln_boot, s.boot[1], s.boot[2], count, K, B, n, s.A, s.tmp,
                            s.work[0], s.work[1]):
        s.partial[0] = 1.0
        _copy_estimate(s.theta, s.P, s.full_theta, s.full_P, p)
        s.theta[1] = 0.0


@helper
def _note_rate(s, g, dd, p):
    """A used sample's rate into the partial start's sums, clipped to :data:`RATE_CLIP` RMS
    rates, forgotten as the update forgets or over about :data:`RATE_MEMORY` samples if that is
    shorter (and into the sums of the rate K absorbs B at, forgotten as the update forgets);
    B/K joins the regression once the rates no longer correlate with a constant beyond
    ``START_B_CORRELATION`` (the start's own rule): ``|sum dd| < c sqrt(N sum dd^2)``."""
    t = s.rate_sums
    rate = _clipped_rate(s, dd)
    lam = min(g.forgetting, 1.0 - 1.0 / RATE_MEMORY)
    t[WEIGHT] = lam * t[WEIGHT] + 1.0
    t[SUM_RATE] = lam * t[SUM_RATE] + rate
    t[SUM_RATE2] = lam * t[SUM_RATE2] + rate * rate
    t[WEIGHT_LONG] = g.forgetting * t[WEIGHT_LONG] + 1.0
    t[SUM_RATE_LONG] = g.forgetting * t[SUM_RATE_LONG] + rate
    if t[SUM_RATE] ** 2 < START_B_CORRELATION**2 * t[WEIGHT] * t[SUM_RATE2]:
        _open_ratio(s, p)


@helper
def _copy_estimate(theta, P, to_theta, to_P, p):
    """``theta`` and ``P`` into ``to_theta`` and ``to_P`` (element by element: the loops run
    without reference counting, so no slice assignment)."""
    for i in range(p):
        to_theta[i] = theta[i]
        for j in range(p):
            to_P[i, j] = P[i, j]


@helper
def _clipped_rate(s, dd):
    """``dd`` clipped to :data:`RATE_CLIP` times the held samples' RMS rate."""
    limit = RATE_CLIP * s.scales[V_SCALE]
    return min(max(dd, -limit), limit)


@helper
def _restart_residuals(s):
    """The residual statistics restarted: the errors before say nothing of the next ones."""
    s.resid_var[0] = 0.0
    s.resid_n[0] = 0.0


@helper
def _open_ratio(s, p):
    """B/K let into the regression: the estimate becomes the full regression's, run beside the
    partial one on the same samples (:func:`_learn_full`); the residual statistics restart (the
    partial start's are of weighted errors)."""
    _copy_estimate(s.full_theta, s.full_P, s.theta, s.P, p)
    s.partial[0] = 0.0
    _restart_residuals(s)


@helper
def _learn(s, g, d, dd, force, p):
    """One screened sample: the regressor, the prediction, the validity gate (module docstring),
    then the engine's correction with the measurement variance ``r`` (relative to the log)."""
    y = haddadi_regressor(s.phi, d, dd, force)
    predicted = haddadi_prediction(s.theta, d, dd)
    if not (d > g.d_min * s.scales[D_CENTRE] and force > g.f_min * s.scales[F_SCALE]):
        return GATED, predicted
    # judged on the predicted force, which the sample's noise does not move (gating the measured
    # one keeps the samples whose noise is positive, a bias), or on half the measured force
    # where the estimate predicts far too little
    floor = GATE_NOISE * _force_noise(s)
    if max(predicted, 0.5 * force) <= floor:
        _note_force(s, force)
        if force > floor:  # the data stand above the noise where the estimate does not
            s.noise[4] += 1.0
            if s.noise[4] >= GATE_RESTART:
                _reopen(s, force, predicted)
        else:
            s.noise[4] = 0.0
        return GATED, predicted
    s.noise[4] = 0.0
    if abs(s.theta[1] * dd) >= g.z_max:
        _note_force(s, force)
        # counted only while the estimate puts the record's typical (RMS) rate out of the range
        # too: a fast stretch of a motion is gated for its own rate, not for the estimate's
        if abs(s.theta[1]) * s.scales[V_SCALE] >= g.z_max:
            s.gate_run[0] += 1.0
            if s.gate_run[0] >= GATE_RESTART:
                _restart_ratio(s, dd)
        return GATED, predicted
    s.gate_run[0] = 0.0
    pinned = s.partial[0] != 0.0
    full_y = y
    floor2 = ERROR_FLOOR2
    if pinned:
        full_phi = s.tmp[1]  # the method's own regressor, for the regression run beside
        full_phi[0], full_phi[1], full_phi[2] = s.phi[0], s.phi[1], s.phi[2]
        # the exact law at one rate, its log's noise that of a force's, (sigma / F)^2: weighted
        # by the force (judged as the noise gate judges it) over the RMS force, whose log
        # variance is r; the errors the policy sees are weighted so too
        weight = max(predicted, 0.5 * force) / s.scales[F_SCALE]
        # B/K out of the regression, held where it is (0: K absorbs B times the rate)
        y = weight * (y - s.theta[1] * dd)
        s.phi[0], s.phi[1], s.phi[2] = weight, 0.0, weight * s.phi[2]
        # the misfit a B/K within the validity range may cause at this rate passes the test
        t = s.rate_sums
        held = t[SUM_RATE] / t[WEIGHT] if t[WEIGHT] > 0.0 else s.scales[V_SCALE]
        misfit = weight * g.z_max * abs(_clipped_rate(s, dd) - held) / s.scales[V_SCALE]
        floor2 = max(floor2, misfit * misfit / KAPPA2)
    # the mean of the log of this noisy force below the log of the force, for track_error (the
    # force judged as the noise gate judges it: at least GATE_NOISE deviations, so at most 2 %)
    log_bias = -0.5 * (_force_noise(s) / max(predicted, 0.5 * force)) ** 2
    ratio = s.theta[1]  # before the update, as the innovation is
    status, changed, err = correct(s, g, y, floor2, g.r, d, force, p)
    if status != REJECTED:  # a refused sample leaves no trace
        _note_force(s, force)
    if status == USED:
        # the error of the estimate the sample updated, the full regression's in the partial
        # start: one call site (the kernels inline it: a second would compile it twice)
        tracked, phi, err_t, ratio_t = True, s.phi, err, ratio
        if pinned:
            tracked, err_t, ratio_t = _learn_full(s, g, full_y, changed, p)
            phi = s.tmp[1]
        if tracked:
            track_error(s, g, phi, err_t, ratio_t, dd, log_bias, changed, p)
        if pinned:
            _note_rate(s, g, dd, p)
    return status, predicted


@helper
def _learn_full(s, g, y, changed, p):
    """The method's own regression (unweighted) on the partial start's sample, its regressor in
    ``s.tmp[1]`` and the drift variances the correction left in ``s.tmp[0]``, reopened where the
    estimate was: what B/K's joining the regression starts from (a step it would refuse leaves
    it as it was). Returns whether it was updated, its innovation and its B/K before the update
    (whose error :mod:`~huntcrossley.estimators.haddadi_error` then tracks)."""
    if changed:
        for i in range(p):
            s.full_P[i, i] += s.P0[i]
    err = y - linear_prediction(s.tmp[1], s.full_theta, p)
    ratio = s.full_theta[1]
    updated = gaussian_update(s.full_theta, s.full_P, s.tmp[1], y, g.forgetting, s.tmp[0], g.r,
                              s.bound, s.work, p)
    return updated, err, ratio


@helper
def _force_noise(s):
    """The force's noise standard deviation from its second differences, ``(F_k - 2 F_k-1 +
    F_k-2)^2 / 6`` averaged as the residuals are (``noise = [F_k-1, F_k-2, mean, count, noise
    gate's refusals in a row]``), over the samples within the depth and force scales that the
    innovation test does not refuse: a smooth motion sampled fast differs by little else, and
    this needs no estimate. 0 until WARMUP differences are in."""
    return math.sqrt(s.noise[2]) if s.noise[3] >= 2.0 + WARMUP else 0.0


@helper
def _note_force(s, force):
    """A sample's force into :func:`_force_noise`'s statistics; a second difference beyond
    ``KAPPA2`` times the mean (a step of the material, a spike) counts as that much."""
    k = s.noise[3]
    if k >= 2.0:
        d2 = force - 2.0 * s.noise[0] + s.noise[1]
        term = d2 * d2 / 6.0
        if k >= 2.0 + WARMUP:
            term = min(term, KAPPA2 * s.noise[2])
        s.noise[2] += max(1.0 / (k - 1.0), ALPHA) * (term - s.noise[2])
    s.noise[1] = s.noise[0]
    s.noise[0] = force
    s.noise[3] = k + 1.0


@helper
def _reopen(s, force, predicted):
    """The estimate reopened as for a changed material, ``ln K`` moved so that it predicts this
    sample's force (so the next samples pass), its residual statistics restarted: when the noise
    gate has refused :data:`GATE_RESTART` samples in a row whose force stands above the noise
    while the estimate's does not, the estimate (fitted to the first, noisiest samples) is
    wrong."""
    if predicted > 0.0:
        s.theta[0] += math.log(force / predicted)
    _reopen_estimate(s)
    s.noise[4] = 0.0


@helper
def _reopen_estimate(s):
    """Reopened as for a changed material (``P += P0``), the residual statistics restarted: the
    errors of the estimate before say nothing of the next one's noise."""
    for i in range(3):
        s.P[i, i] += s.P0[i]
        s.err_prior[i, i] += s.P0[i]
        if s.partial[0] != 0.0:  # the regression run beside was fitted to the same samples
            s.full_P[i, i] += s.P0[i]
    _restart_residuals(s)


@helper
def _forget_entry(matrix, k):
    """Row and column ``k`` of a covariance zeroed: what it said of entry ``k`` no longer holds."""
    for i in range(matrix.shape[0]):
        matrix[k, i] = 0.0
        matrix[i, k] = 0.0


@helper
def _restart_ratio(s, dd):
    """B/K learned afresh from its prior and the estimate reopened, its residual statistics
    restarted, the prediction at the rate ``dd`` kept (``ln K`` takes ``(B/K) dd`` in): when the
    validity gate has refused :data:`GATE_RESTART` samples in a row, it is the estimate's B/K,
    not the data, that is out of the validity range (a B/K fitted to a misfit, such as an
    indentation's first, shallowest samples, then refuses every later sample that would correct
    it)."""
    s.theta[0] += s.theta[1] * dd
    s.theta[1] = 0.0
    for matrix in (s.P, s.err_cov, s.err_prior):
        _forget_entry(matrix, 1)
    s.err_bias[1] = 0.0
    for j in range(MISFIT_ORDER - 1):
        s.err_moments[j, 1] = 0.0
    _reopen_estimate(s)  # ln K and n were fitted with that B/K
    s.gate_run[0] = 0.0


@helper
def _force(s, d, dd, p):
    """The force of the current estimate (:func:`haddadi_prediction`)."""
    return haddadi_prediction(s.theta, d, dd)


@loop
def _export(buf, size, model):
    """The model vector of the current estimate: the Hunt-Crossley law it implies."""
    s, _ = unpack_linear(buf, len(size))
    K, B, n = haddadi_to_hc(s.theta[0], s.theta[1], s.theta[2])
    export_hc(model, K, B, n)


_KERNELS = linear_kernels(_initialise, _learn, _force, _export, module=__name__,
                          name="Haddadi")


def _ending_partial_start(field_class, doc, **kwargs):
    """A state field whose assignment also ends the partial start (B/K joins the regression from
    the values set: the regression run beside would otherwise replace them at the switch) and
    restarts the tracked error from ``P``."""

    class Field(field_class):
        def __set__(self, obj, value):
            super().__set__(obj, value)
            v = obj._state.views
            v.err_prior[:, :] = v.P  # the error is now the one set: no noise or bias tracked in it
            v.err_cov[:, :] = 0.0
            v.err_bias[:] = 0.0
            v.err_moments[:, :] = 0.0
            if v.partial[0]:
                v.partial[0] = 0.0
                v.resid_var[0] = 0.0  # the partial start's residuals are of weighted errors
                v.resid_n[0] = 0.0

    return Field(doc, **kwargs)


def _jacobian(a, b):
    """d(K, B, n) / d(ln K, B/K, n) at ``ln K = a``, ``B/K = b``."""
    K = math.exp(a)
    return np.array([[K, 0.0, 0.0], [b * K, K, 0.0], [0.0, 0.0, 1.0]])


@register
class Haddadi(LinearRegression):
    """Log-linearised Hunt-Crossley by RLS (Haddadi & Hashtrudi-Zaad 2012; paper III, Table I).

    ``ln F = ln K + n ln d + ln(1 + (B/K) dd)`` with ``ln(1 + z) ~ z`` gives ``y = ln F``,
    ``phi = [1, dd, ln d]``, ``theta = [ln K, B/K, n]``. The approximation holds only for depths
    well above contact, forces well above zero (and above :data:`GATE_NOISE` deviations of their
    noise: module docstring) and ``|(B/K) dd| < z_max`` (with the current B/K): other samples are
    gated out (status 3, counted in ``counts['gated']``; health "rejecting" when they are most of
    the recent ones).

    Parameters
    ----------
    forgetting : float
        Forgetting factor lambda in (0, 1] (directional, module docstring).
    p0 : float
        Prior covariance relative to the parameters' scales (10 for ln K, the inverse RMS rate for
        B/K, 1 for n).
    theta0 : sequence of 3 floats
        Initial ``[ln K, B/K, n]``.
    d_min, f_min : float
        Validity limits relative to the record's centre depth and RMS force.
    z_max : float
        Validity limit on ``|(B/K) dd|``.
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "haddadi"
    description = "log-linearised HC law, ln F = ln K + n ln d + (B/K) dd, by RLS with forgetting"
    paper_row = "Haddadi"
    figure = 3
    study_note = ("the ln(1+z) ~ z linearisation alone costs {floor:.2e} N^2 here (the floor); "
                  "the paper's noise is unknown")
    parameter_names = ("ln K", "B/K", "n")
    #: the battery's noise-free limits: the linearisation costs accuracy even where it holds
    noise_free_tolerance = {"K": 0.05, "B": 0.05, "n": 0.02}
    _kind = HADDADI
    _kernels = _KERNELS
    _theta_max = 50.0  # |ln K|, |n| and |B/K| times the RMS rate: keeps e^theta0 and d^n representable
    _model_error = False  # its misfit is the linearisation's, carried in its intervals' bias

    def __init__(self, *, forgetting=0.999, p0=10.0, theta0=(0.0, 0.0, 1.0), d_min=0.05, f_min=1e-3,
                 z_max=0.2, r=1e-4, strict=False):
        self._d_min = nonnegative("d_min", d_min)
        self._f_min = nonnegative("f_min", f_min)
        self._z_max = positive("z_max", z_max)
        if np.shape(theta0) != (3,) or isinstance(theta0, str):
            got = repr(theta0) if np.ndim(theta0) == 0 else f"shape {np.shape(theta0)}"
            raise InputError(f"theta0 must have 3 entries [ln K, B/K, n], got {got}")
        super().__init__(theta0=theta0, p0=p0, forgetting=forgetting, r=r, strict=strict)

    @property
    def z_max(self):
        """The validity limit on ``|(B/K) dd|``."""
        return self._z_max

    def validity_holds(self, d, dd, K, B, n):
        """Whether the linearisation holds on a record of the true material (arrays ``d``,
        ``dd``, ``K``, ``B``): ``|B dd / K|`` within the validity gate on 95 % of it."""
        z = np.abs(np.asarray(B) * np.asarray(dd) / np.asarray(K))
        return bool(float(np.quantile(z, 0.95)) <= self._z_max)

    identifies = True
    relative_errors = True  # the policy's errors are of ln F
    _error_unit = "force (RMS in ln F)"
    _r_relative = False  # r is in the log's units

    theta = _ending_partial_start(ThetaField, "The estimate ``[ln K, B/K, n]``: a copy; assigning "
                                  "sets it (and ends the partial start).")
    P = _ending_partial_start(StateField, "Its covariance (symmetric positive definite); assigning "
                              "sets it (and ends the partial start).",
                              check=symmetric_positive_definite)

    def _theta_covariance(self):
        """theta's error covariance as the update tracked it (module docstring, "Intervals");
        during the partial start, whose regression is exact at its one rate and weighted by the
        force, the engine's ``P`` scaled by the residual variance
        (:meth:`LinearRegression._theta_covariance`)."""
        v = self._state.views
        if v.partial[0]:
            return super()._theta_covariance()
        if v.ready[0] == 0.0 or v.resid_n[0] < WARMUP:
            return None
        # the prior's part scaled as the engine scales P (its prior is one in the units of r)
        prior = v.err_prior * (v.resid_var[0] / self.r)
        return (v.err_cov + prior) * self._inflation()

    def _hc_covariance(self, with_bias=True):
        """(K, B, n) and their covariance: theta's (:meth:`_theta_covariance`, in ``ln K``,
        ``B/K``, ``n``) mapped by the delta method, ``K = e^a``, ``B = b e^a``, and, outside the
        partial start, each parameter's tracked bias squared on its variance (its mean squared
        error: one known direction added as a covariance would read as a confounding); the bias
        in K, B, n as a third entry (None during the partial start)."""
        cov = self._theta_covariance()
        if cov is None:
            return None
        v = self._state.views
        a, b, n = v.theta
        jac = _jacobian(a, b)
        cov = delta_method(jac, cov)
        bias = None
        if not v.partial[0]:
            bias = jac @ linearisation_bias(v.err_bias, v.err_moments, b) * math.sqrt(
                self._inflation())
            if with_bias:
                cov = cov + np.diag(bias**2)
        return np.array([math.exp(a), b * math.exp(a), n]), cov, bias

    def _held_rate(self):
        """The partial start's rate ``v`` (the mean of the rates it used, forgotten as the update
        forgets), or None where B/K is in the regression. Its ``ln K`` is ``c = ln K + (B/K) v``,
        B/K at its prior (module docstring): the covariance in ``(c, B/K, n)`` is block-diagonal,
        and the information is formed from those blocks (in ``(ln K, B/K, n)`` the two large,
        opposite variances of ``ln K`` and B/K would cancel)."""
        v = self._state.views
        t = v.rate_sums
        return t[SUM_RATE_LONG] / t[WEIGHT_LONG] if v.partial[0] and t[WEIGHT_LONG] > 0.0 else None

    def _hc_information(self):
        rate = self._held_rate()
        if rate is None:
            got = self._hc_covariance()
            return None if got is None else (got[0], information_of(got[1]))
        cov = self._theta_covariance()
        block = None if cov is None else information_of(cov[np.ix_([0, 2], [0, 2])])
        if block is None:
            return None
        info = np.zeros((3, 3))  # in (c, B/K, n)
        info[np.ix_([0, 2], [0, 2])] = block
        info[1, 1] = 1.0 / cov[1, 1]
        to_c = np.array([[1.0, rate, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # d(c, b, n)/d(a, b, n)
        a, b, n = self._state.views.theta
        inv_jac = np.linalg.inv(_jacobian(a, b))
        info = inv_jac.T @ (to_c.T @ info @ to_c) @ inv_jac
        return np.array([math.exp(a), b * math.exp(a), n]), info

    def _force_variance(self, d, dd):
        """The law's force variance by the delta method (in ``(c, B/K, n)`` during the partial
        start: :meth:`_held_rate`); the noise, estimated in the log's units, as a force variance:
        ``F^2 resid_var``, or, in the partial start (whose errors are weighted to the RMS force),
        ``F_rms^2 resid_var``."""
        v = self._state.views
        rate = self._held_rate()
        if rate is None:
            got = self._hc_covariance(with_bias=False)
            if got is None:
                return None
            force, grad = hc_force_gradient(d, dd, *got[0])
            bias = 0.0 if got[2] is None else float(grad @ got[2])  # the force's own bias
            return float(grad @ got[1] @ grad) + bias * bias, float(force**2 * v.resid_var[0])
        cov = self._theta_covariance()
        if cov is None:
            return None
        a, b, n = v.theta
        K = math.exp(a)
        force = d**n * K * (1.0 + b * dd)
        # F = e^(c - v b) d^n (1 + b dd)
        grad = np.array([force, K * d**n * (dd - rate * (1.0 + b * dd)), force * math.log(d)])
        return float(grad @ cov @ grad), float(v.scales[F_SCALE] ** 2 * v.resid_var[0])

    def _hc_from_theta(self, theta_rows):
        K = np.exp(theta_rows[:, 0])
        return K, theta_rows[:, 1] * K, theta_rows[:, 2].copy()

    def _design(self, d, dd, force):
        return np.stack([np.ones_like(d), dd, np.log(d)], axis=1), np.log(force)

    def _fixed_fit_force(self, theta, d, dd, A):
        from huntcrossley.model.contact import hunt_crossley_force

        K = math.exp(theta[0])
        return hunt_crossley_force(d, dd, K, max(theta[1] * K, 0.0), theta[2], clip_tensile=False)
