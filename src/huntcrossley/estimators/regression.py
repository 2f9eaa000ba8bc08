"""The linear-regression engine shared by Haddadi, Quad Poly and the Chebyshev RLS and KF (paper
section III): every method linear in its parameters, ``y = phi^T theta``, by one recursive update.

The update, :func:`gaussian_update`, is a Kalman filter for a parameter vector that drifts,
``g = P- phi / (r + phi^T P- phi)``, ``theta += g (y - phi^T theta)``, ``P = P- - g (P- phi)^T``,
with the prior ``P- = P + beta phi phi^T + diag(q)``. The rank-one term is *directional*
forgetting: it raises the prediction variance along the current regressor by the factor
``1 / lambda`` exactly as the exponentially weighted RLS of the paper does
(``phi^T P- phi = phi^T P phi / lambda``), but leaves every direction the data do not excite
alone, so that P cannot wind up while the depth is held still (docs/paper-notes.md). With
``q = 0`` it is the forgetting RLS; with ``lambda = 1`` the random-walk Kalman filter.

=================  =============================  ===========================================
method (module)    y                              phi
=================  =============================  ===========================================
``haddadi``        ``ln F``                       ``[1, dd, ln d]``  (theta = [ln K, B/K, n])
``quadpoly``       ``F``                          ``[d, d^2, d dd, d^2 dd]``
``chebyshev_rls``  ``F``                          section II ``phi(d, dd)``, by RLS
``chebyshev_kf``   ``F``                          section II ``phi(d, dd)``, by Kalman filter
=================  =============================  ===========================================

Each method's module holds its regressor, its prediction, its prior's scales, its measurement
variance and its validity gate: its start from the held samples (``initialise``), its learning
from one sample (its regressor and prediction, then :func:`correct`: the innovation test, the
update, the statistics) and its force prediction.
:func:`~huntcrossley.estimators.loops.linear_kernels` builds the standard loops around them, the
same for every method: the screen, the bootstrap (:func:`hold_back`), the learning, the
bookkeeping.

Scale-free settings. The first ``BOOTSTRAP`` samples in contact are held back and give the
record's scales (:func:`learn_scales`): the RMS force, the geometric-mean depth, the deepest depth
and the RMS rate. The prior covariance, the measurement and drift variances and Haddadi's validity
limits are set in those units (``p0``, ``r``, ``q`` are relative), the Chebyshev basis range is
chosen to span the depths held (and widened, with theta carried over exactly, once the update
uses a deeper sample), and the held samples are then fed through the update; no sample is lost.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from huntcrossley._compile import helper, static_size
from huntcrossley._state import Layout, StateField, symmetric_positive_definite
from huntcrossley._validate import finite_array, in_unit_interval, nonnegative, positive
from huntcrossley.estimators import policy, uncertainty
from huntcrossley.estimators._base import Estimator, ThetaField
from huntcrossley.estimators.model_error import (
    SCALARS,
    learn_misfit,
    model_error_variance,
    next_terms_interval,
    remembered,
    reset_misfit,
)
from huntcrossley.model.vector import PARAM_MAX

#: the methods' codes, stored in the state's settings (``kind``)
HADDADI, QUADPOLY, CHEBYSHEV = 0, 1, 2
#: samples in contact held back to learn the record's scales before the first update
BOOTSTRAP = 50
#: the highest power of ``(B/K) dd`` in Haddadi's linearisation misfit, ``ln(1 + z) - z``, its
#: intervals' bias is formed from (the next term is under 1e-5 within its ``z_max = 0.2``)
MISFIT_ORDER = 5

__all__ = ["BOOTSTRAP", "LINEAR_STATE", "LinearRegression", "correct", "correct_force", "gaussian_update",
           "hold_back", "learn_scales", "linear_prediction", "robust_depth_range", "start_prior"]

_GUARD, _GUARD_BOOK = policy.guard_fields("p")

#: the state of every linear estimator: the estimate, its covariance and prior diagonal, the
#: Chebyshev basis scale, the record's scales [force, centre depth, deepest depth, rate], the
#: bootstrap samples, statistics of ln d (Quad Poly's depth range), Haddadi's partial start
#: (``partial``, the rates' sums, and the regression run beside it, ``full_theta``, ``full_P``:
#: :mod:`~huntcrossley.estimators.haddadi`), Haddadi's error covariance, the noise's part and the
#: prior's, and the sums of its bias (``err_cov``, ``err_prior``, ``err_bias``, ``err_moments``),
#: the innovation test; then health bookkeeping and scratch
LINEAR_STATE = Layout(
    "LinearState", __name__,
    theta=("p",), P=("p", "p"), P0=("p",), bound=("p",), gate_run=(1,), noise=(5,), n_delta=(1,),
    scales=(4,),
    ready=(1,),
    boot=(3, BOOTSTRAP), boot_n=(1,), depth_stats=(5,), partial=(1,), full_theta=("p",),
    full_P=("p", "p"), rate_sums=(5,), err_cov=("p", "p"), err_prior=("p", "p"), err_bias=("p",),
    err_moments=(MISFIT_ORDER - 1, "p"), mis_A=("p", "p"), mis_D=("p", "p"), mis_b=(2, "p"),
    mis_c=(2, "p"), mis_q=(5,), mis_prev=("p",), mis_s=(SCALARS,), **_GUARD,
    phi=("p",), psi=(2,), work=(2, "p"), A=("p", "p"), tmp=("p", "p"), ln_boot=(BOOTSTRAP,),
    bookkeeping=_GUARD_BOOK, scratch=("phi", "psi", "work", "A", "tmp", "ln_boot"),
    settings=("kind", "forgetting", "q", "r", "p0", "fixed_range", "d_min", "f_min", "z_max"),
)
unpack_linear = LINEAR_STATE.unpack
F_SCALE, D_CENTRE, D_DEEPEST, V_SCALE = range(4)
N_LD, MEAN_LD, M2_LD, LO_D, HI_D = range(5)  # Welford's mean and M2 of ln d, shallowest, deepest


@helper
def gaussian_update(theta, P, phi, y, lam, q, r, bound, work, p):
    """One update in place (module docstring); False, state untouched, if it would be non-finite
    or put an entry of theta beyond its ``bound`` (an array) in magnitude. ``q`` is the drift
    variance of each entry (an array), ``work`` (2 x p) scratch. ``p = len(theta)``, a compile-time constant
    where the caller makes it one (``huntcrossley._compile.static_size``), so the loops unroll."""
    # w0 = P phi, v = phi^T P phi, |phi|^2
    v = 0.0
    nrm2 = 0.0
    err = y
    for i in range(p):
        acc = 0.0
        for j in range(p):
            acc += P[i, j] * phi[j]
        work[0, i] = acc
        v += phi[i] * acc
        nrm2 += phi[i] * phi[i]
        err -= phi[i] * theta[i]
    beta = (1.0 / lam - 1.0) * v / (nrm2 * nrm2) if nrm2 > 0.0 else 0.0
    # w = P- phi = P phi + beta |phi|^2 phi + q phi; s = r + phi^T P- phi
    s = r
    for i in range(p):
        work[0, i] += (beta * nrm2 + q[i]) * phi[i]
        s += phi[i] * work[0, i]
    # a finite s means every w_i is finite too (an infinite one makes s infinite or NaN)
    if not (s > 0.0 and math.isfinite(s) and math.isfinite(err) and math.isfinite(beta)):
        return False
    w_abs = 0.0
    for i in range(p):
        value = theta[i] + work[0, i] / s * err
        if not abs(value) <= bound[i]:  # also catches NaN
            return False
        work[1, i] = value
        w_abs = max(w_abs, abs(work[0, i]))
    inv_s = 1.0 / s
    # each new entry is at most |P_ij| + beta |phi_i phi_j| + q_i + w_i w_j / s in magnitude:
    # finite unless that bound overflows, checked before anything is written
    p_abs = 0.0
    phi_abs = 0.0
    q_abs = 0.0
    for i in range(p):
        phi_abs = max(phi_abs, abs(phi[i]))
        q_abs = max(q_abs, q[i])
        for j in range(i, p):
            p_abs = max(p_abs, abs(P[i, j]))
    if not p_abs + beta * phi_abs * phi_abs + q_abs + w_abs * w_abs * inv_s < 1e300:
        return False
    for i in range(p):
        theta[i] = work[1, i]
        for j in range(i, p):
            # written to both triangles, so P stays exactly symmetric
            value = P[i, j] + beta * phi[i] * phi[j] - work[0, i] * work[0, j] * inv_s
            if i == j:
                value += q[i]
            P[i, j] = value
            P[j, i] = value
    return True



@helper
def hold_back(s, d, dd, force):
    """Hold one sample in contact back for the bootstrap; once ``BOOTSTRAP`` are in, the spikes
    among them are dropped (:func:`~huntcrossley.estimators.policy.drop_spikes`: they would set the
    scales) and the holding goes on until ``BOOTSTRAP`` remain. Returns ``(all in, this sample
    dropped)``."""
    k = int(s.boot_n[0])
    s.boot[0, k] = d
    s.boot[1, k] = dd
    s.boot[2, k] = force
    s.boot_n[0] = k + 1
    if k + 1 < BOOTSTRAP:
        return False, False
    kept, dropped = policy.drop_spikes(s.counts, s.spike_end, s.boot[0], s.boot[1], s.boot[2], BOOTSTRAP,
                                       False)
    s.boot_n[0] = kept
    return kept == BOOTSTRAP, dropped


@helper
def learn_scales(s):
    """The record's scales from the held samples (module docstring), into ``s.scales``; returns
    (RMS force, centre depth, deepest depth, RMS rate)."""
    count = int(s.boot_n[0])
    f2 = 0.0
    v2 = 0.0
    ln_c = 0.0
    deepest = 0.0
    for k in range(count):
        f2 += s.boot[2, k] ** 2
        v2 += s.boot[1, k] ** 2
        ln_c += math.log(s.boot[0, k])
        deepest = max(deepest, s.boot[0, k])
    centre = math.exp(ln_c / count)
    force = max(math.sqrt(f2 / count), 1e-300)
    rate = max(math.sqrt(v2 / count), 0.01 * centre)  # at least 1 % of the depth per second
    s.scales[F_SCALE] = force
    s.scales[D_CENTRE] = centre
    s.scales[D_DEEPEST] = deepest
    s.scales[V_SCALE] = rate
    return force, centre, deepest, rate


@helper
def start_prior(s, p):
    """The prior covariance ``P = diag(P0)`` (the method has set ``P0``, ``p0`` times the square
    of each entry's natural scale), the prior's part of the error covariance Haddadi tracks too,
    the rest of it and its bias 0; the estimator is ready."""
    reset_misfit(s, p)
    for i in range(p):
        s.err_bias[i] = 0.0
        for j in range(MISFIT_ORDER - 1):
            s.err_moments[j, i] = 0.0
        for j in range(p):
            s.P[i, j] = s.P0[i] if i == j else 0.0
            s.err_prior[i, j] = s.P[i, j]
            s.err_cov[i, j] = 0.0
    s.ready[0] = 1.0


@helper
def linear_prediction(phi, theta, p):
    """``phi^T theta``."""
    acc = 0.0
    for i in range(p):
        acc += phi[i] * theta[i]
    return acc


@helper
def correct(s, g, y, floor2, r, d, force, p):
    """The update proper for a sample whose regressor ``s.phi`` and target ``y`` are filled:
    the innovation test (``floor2`` the smallest error variance it assumes), the Gaussian update
    with measurement variance ``r`` (a material change reopens the covariance by the prior), the
    running statistics and ln d's (Quad Poly's depth range). Returns (status, whether the
    innovation test took the sample for a changed material, the innovation ``y - phi^T theta``
    before the update)."""
    err = y - linear_prediction(s.phi, s.theta, p)
    decision = policy.gate(s, err * err, floor2)
    if decision == policy.REJECT:
        return policy.REJECTED, False, err
    if decision == policy.CHANGE:  # the material changed: reopen the covariance to learn it afresh
        for i in range(p):
            s.P[i, i] += s.P0[i]
    for i in range(p):  # the drift variance of each entry, relative to its prior
        s.tmp[0, i] = g.q * s.P0[i] / g.p0
    if not gaussian_update(s.theta, s.P, s.phi, y, g.forgetting, s.tmp[0], r, s.bound, s.work,
                           p):
        return policy.REJECTED, False, err
    policy.learn(s, err, force * force, decision == policy.CHANGE)
    # ln d's running mean and spread (Welford), and the extremes: Quad Poly's depth range
    t = s.depth_stats
    t[N_LD] += 1.0
    ln_d = math.log(d)
    delta = ln_d - t[MEAN_LD]
    t[MEAN_LD] += delta / t[N_LD]
    t[M2_LD] += delta * (ln_d - t[MEAN_LD])
    t[LO_D] = min(t[LO_D], d)
    t[HI_D] = max(t[HI_D], d)
    return policy.USED, decision == policy.CHANGE, err


@helper
def correct_force(s, g, y, d, dd, force, p):
    """:func:`correct` for a regression whose target is the force itself (Chebyshev, Quad Poly):
    its measurement variance ``r`` and its smallest error variance relative to the squared RMS
    force, and the sample added to the model error's sums (its next terms in ``s.psi``,
    :mod:`~huntcrossley.estimators.model_error`); returns the status."""
    floor2 = 1e-12 * max(s.force_var[0], s.scales[F_SCALE] ** 2)
    status, changed, _ = correct(s, g, y, floor2, g.r * s.scales[F_SCALE] ** 2, d, force, p)
    if status == policy.USED:
        if changed:  # the data before the change say nothing of the new material's model error
            reset_misfit(s, p)
        learn_misfit(s, y, d, dd, p)
    return status


@helper
def robust_depth_range(t):
    """Quad Poly's depth range: the depths used, trimmed to ln d's mean +- 2.5 standard deviations
    (so that one stray sample cannot stretch it)."""
    if t[N_LD] < 1.0:
        return math.inf, 0.0
    spread = 2.5 * math.sqrt(t[M2_LD] / t[N_LD])
    return max(t[LO_D], math.exp(t[MEAN_LD] - spread)), min(t[HI_D], math.exp(t[MEAN_LD] + spread))



class LinearRegression(Estimator):
    """The Python side of the engine: the settings, the state, the record's scales, health.

    A method supplies ``_kind`` (its code), ``_kernels``: its compiled ``(step, run, predict,
    export)`` loops (:func:`~huntcrossley.estimators.loops.linear_kernels`, ``size`` carrying
    ``p`` in its type), and ``_design`` (its regression over a record, for the fixed fit).
    """

    _kind = -1
    _kernels: tuple = ()
    _n_delta = 1.0
    _fixed_range = True
    _d_min = 0.0
    _f_min = 0.0
    _z_max = math.inf
    _theta_max = PARAM_MAX
    targets = {"latency_us": 3.0, "batch_us": 0.3}

    theta = ThetaField("The estimate (the method's own parameter vector): a copy; assigning sets "
                       "it.")
    P = StateField("Its covariance (symmetric positive definite); assigning sets it.",
                   check=symmetric_positive_definite)

    def __init__(self, *, theta0, p0, forgetting=1.0, q=0.0, r=1.0, strict=False):
        self.theta0 = finite_array("theta0", theta0).copy()
        self.p0 = positive("p0", p0)
        self.forgetting = in_unit_interval("forgetting", forgetting)
        self.q = nonnegative("q", q)
        self.r = positive("r", r)
        super().__init__(strict=strict)

    def _init_state(self):
        p = len(self.theta0)
        self._size = static_size(p)
        self._state = LINEAR_STATE.allocate(p=p)
        s = self._state.views
        s.theta[:] = self.theta0
        s.P[:, :] = np.eye(p)  # replaced by the scaled prior once the bootstrap is in
        s.P0[:] = 1.0
        s.bound[:] = self._theta_max  # a method may rescale an entry's once it knows the scales
        s.n_delta[0] = self._n_delta
        s.depth_stats[:] = [0.0, 0.0, 0.0, np.inf, 0.0]
        self._state.configure(kind=self._kind, forgetting=self.forgetting, q=self.q, r=self.r,
                              p0=self.p0, fixed_range=self._fixed_range,
                              d_min=self._d_min, f_min=self._f_min, z_max=self._z_max)
        self._step = partial(self._kernels[0], self._state.buffer, self._size)
        self._export = partial(self._kernels[3], self._state.buffer, self._size)

    @property
    def scales(self):
        """The record's scales learned from the first samples: RMS force (N), centre and deepest
        depth (m), RMS rate (m/s); zeros until then."""
        s = self._state.views.scales
        return {"force": s[F_SCALE], "depth": s[D_CENTRE], "deepest": s[D_DEEPEST], "rate": s[V_SCALE]}

    @property
    def depth_range(self):
        """The depth range the updates have used (m), trimmed of strays (Quad Poly's range)."""
        return _depth_range(self._state.views.depth_stats)

    _records_ranges = False

    def _run(self, d, dd, force, theta_hist, predicted, status):
        ranges = np.empty((len(d) if self._records_ranges else 0, 2))
        self._kernels[1](self._state.buffer, self._size, d, dd, force, theta_hist, predicted, status,
                         ranges)
        return ranges

    def _predict(self, d, dd):
        return self._kernels[2](self._state.buffer, self._size, d, dd)

    def _has_estimate(self):
        return self._state.views.ready[0] != 0.0

    def _excitation(self):
        v = self._state.views
        if v.ready[0] == 0.0:
            return True, f"{int(v.boot_n[0])} of the first {BOOTSTRAP} samples in; no estimate yet"
        scale = np.sqrt(v.P0 / self._state.settings["p0"])  # each entry's natural scale
        normalised = v.P / np.outer(scale, scale)
        worst = float(np.linalg.eigvalsh(normalised)[-1])
        if worst > 1.0:
            return True, (f"the data so far leave a direction of theta undetermined (its posterior "
                          f"standard deviation is {math.sqrt(worst):.2g} times its natural scale)")
        return False, ""

    #: the update's measurement variance is ``r`` times the squared RMS force (Haddadi's: ``r``)
    _r_relative = True

    def _theta_covariance(self):
        """theta's covariance made honest (docs/estimators.md, "Uncertainty"): ``P`` scaled by the
        residual variance the policy estimated (``resid_var``) over the measurement variance the
        update assumed, times the sandwich factor of exponentially weighted least squares,
        ``(1 + lambda^N) / (1 + lambda)`` after N samples; None before an estimate."""
        v = self._state.views
        if v.ready[0] == 0.0 or v.resid_n[0] < policy.WARMUP:
            return None
        r = self.r * (v.scales[F_SCALE] ** 2 if self._r_relative else 1.0)
        lam = self.forgetting
        sandwich = (1.0 + lam ** v.counts[policy.USED]) / (1.0 + lam)
        return v.P * (v.resid_var[0] / r * sandwich * self._inflation())

    def _inflation(self):
        """The variance inflation of this method's covariance
        (:data:`~huntcrossley.estimators.uncertainty.INFLATION`)."""
        return uncertainty.INFLATION.get(self.name, 1.0)

    #: whether the force interval holds the regression's model error
    #: (:mod:`~huntcrossley.estimators.model_error`): the force regressions', whose regressor only
    #: approximates the law (not Haddadi's)
    _model_error = True

    def _force_variance(self, d, dd):
        """``phi^T C phi`` of the regression at ``(d, dd)`` (C: :meth:`_theta_covariance`) plus
        its model error (:func:`model_error_variance`), and the estimated noise variance."""
        cov = self._theta_covariance()
        if cov is None:
            return None
        phi = self._design_row(d, dd)
        misfit = model_error_variance(self._state.views) if self._model_error else None
        return float(phi @ cov @ phi) + (misfit or 0.0), float(self._state.views.resid_var[0])

    def force_interval(self, d, dd, level=0.95, prediction=False):
        """``(lo, hi)``: the ``level`` interval of the mean force at ``(d, dd)`` (with
        ``prediction``, of a measured force), as for every estimator, with the regression's model
        error in it, for the force regressions (not Haddadi):

        - its variance holds the model error's mean square (:attr:`model_error` is its RMS);
        - it is widened to hold the interval the regression with the method's next two
          regressors (``_next_terms``: Chebyshev's ``T_m``, ``dd T_m``; Quad Poly's ``d^3``,
          ``d^3 dd``) gives there, fitted by least squares over the samples the model error's
          sums remember (:func:`next_terms_interval`), at the depths and rates they remember
          (:func:`remembered`: beyond, on a ramp's earlier depths, say, that fit would
          extrapolate). A polynomial's misfit is largest at the ends of the depths visited and
          follows its first neglected term, which the mean square cannot tell from noise where it
          is below the noise's resolution but above the estimate's own uncertainty.

        None without an estimate; ``(0, 0)`` out of contact.
        """
        got = super().force_interval(d, dd, level, prediction)
        if (got is None or not self._model_error or not float(d) > 0.0
                or not remembered(self._state.views, float(d), float(dd))):
            return got
        wider = next_terms_interval(self._state.views, self._design_row(float(d), float(dd)),
                                    self._next_terms(float(d), float(dd)), uncertainty.quantile(level),
                                    prediction)
        return got if wider is None else (min(got[0], wider[0]), max(got[1], wider[1]))

    def _design_row(self, d, dd):
        return self._design(np.array([d]), np.array([dd]), np.array([1.0]))[0][0]

    def _next_terms(self, d, dd):
        """The method's next two regressors at ``(d, dd)`` (``s.psi`` in its kernel)."""
        raise NotImplementedError

    @property
    def model_error(self):
        """The RMS of the regression's model error at its current estimate (N; the part of its
        residuals the noise does not explain, :func:`model_error_variance`), 0 where it is not
        significant: its square is added to :meth:`force_interval`'s variance. None where it is
        not measured: before 18 pairs of consecutive samples are in, and for a method that does
        not measure it (Haddadi's, whose regression is of ln F and its misfit its own)."""
        variance = model_error_variance(self._state.views) if self._model_error else None
        return None if variance is None else math.sqrt(variance)

    def _design(self, d, dd, force):
        """The regression ``y ~ A theta`` of this method over a record (for the fixed fit)."""
        raise NotImplementedError

    def best_fixed_fit(self, d, dd, force):
        """Least squares of the method's own regression over the record, as forces (N)."""
        A, y = self._design(np.asarray(d, dtype=float), np.asarray(dd, dtype=float),
                            np.asarray(force, dtype=float))
        theta = np.linalg.lstsq(A, y, rcond=None)[0]
        return self._fixed_fit_force(theta, d, dd, A)

    def _fixed_fit_force(self, theta, d, dd, A):
        return A @ theta


def _depth_range(t):
    lo, hi = robust_depth_range(t)
    return np.array([lo, hi])


_LinearEstimator = LinearRegression  # the former name

