"""Estimators linear in their parameters (paper section III).

Four regressions share one recursive update, :func:`gaussian_update`: the Kalman filter for a
random-walk parameter vector, ``P- = P / lambda + q I``, ``g = P- phi / (r + phi^T P- phi)``,
``theta += g (y - phi^T theta)``, ``P = P- - g (P- phi)^T``. With ``q = 0, r = 1`` it is exactly the
exponentially weighted RLS (``g = P phi / (lambda + phi^T P phi)``, ``P = (P - g phi^T P) / lambda``);
with ``lambda = 1`` it is the Kalman filter.

=================  =============================  ===========================================
method             y                              phi
=================  =============================  ===========================================
``haddadi``        ``ln F``                       ``[1, dd, ln d]``  (theta = [ln K, B/K, n])
``quadpoly``       ``F``                          ``[d, d^2, d dd, d^2 dd]``
``chebyshev_rls``  ``F``                          section II ``phi(d, dd)``, by EWRLS
``chebyshev_kf``   ``F``                          section II ``phi(d, dd)``, by Kalman filter
=================  =============================  ===========================================
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from huntcrossley._compile import helper, loop, static_size
from huntcrossley._model import haddadi_to_hc, hc_force
from huntcrossley._state import Layout, StateField, symmetric_positive_definite
from huntcrossley._validate import InputError, in_unit_interval, nonnegative, positive
from huntcrossley.chebyshev import ChebyshevBasis, fill_regressor
from huntcrossley.estimators._base import (
    GATED,
    MODEL_CHEBYSHEV,
    MODEL_HEADER,
    PARAM_MAX,
    REJECTED,
    USED,
    Estimator,
    export_hc,
    register,
    screen,
    skipped_prediction,
)

HADDADI, QUADPOLY, CHEBYSHEV = 0, 1, 2

__all__ = ["ChebyshevKF", "ChebyshevRLS", "Haddadi", "QuadPoly", "gaussian_update"]

#: the state of every linear estimator: the estimate, its covariance, the depth range the updates
#: have used ([shallowest, deepest]), the regressor and two rows of scratch
LINEAR_STATE = Layout("LinearState", __name__, theta=("p",), P=("p", "p"), depth_range=(2,),
                      phi=("p",), work=(2, "p"), scratch=("phi", "work"),
                      settings=("kind", "forgetting", "q", "r", "p_max", "theta_max", "n_delta", "d_min",
                                "f_min", "z_max"))
unpack_linear = LINEAR_STATE.unpack


@helper
def gaussian_update(theta, P, phi, y, lam, q, r, p_max, theta_max, work, p):
    """One Kalman / EWRLS step in place (module docstring); False, state untouched, if it would be
    non-finite or put an entry of theta beyond ``theta_max`` in magnitude.

    ``p_max`` bounds the trace of P: past it the forgetting is suspended for this step, so that
    P cannot wind up without bound when the data stop exciting some direction. ``work`` (2 x p)
    is scratch space. ``p = len(theta)``, a compile-time constant where the caller makes it one
    (``huntcrossley._compile.static_size``), so that the loops unroll.
    """
    trace = 0.0
    for i in range(p):
        trace += P[i, i]
    forget = 1.0 / lam if trace / lam <= p_max else 1.0
    # work[0] = P- phi with P- = P / lambda + q I; work[1] = the new theta (rows indexed, not
    # sliced, in this innermost loop)
    s = r
    err = y
    for i in range(p):
        acc = 0.0
        for j in range(p):
            acc += P[i, j] * phi[j]
        work[0, i] = forget * acc + q * phi[i]
        s += phi[i] * work[0, i]
        err -= phi[i] * theta[i]
    # a finite s means every work[0, i] is finite too (an infinite one makes s infinite or NaN)
    if not (s > 0.0 and math.isfinite(s) and math.isfinite(err)):
        return False
    w_abs = 0.0
    for i in range(p):
        v = theta[i] + work[0, i] / s * err
        if not abs(v) <= theta_max:  # also catches NaN
            return False
        work[1, i] = v
        w_abs = max(w_abs, abs(work[0, i]))
    inv_s = 1.0 / s
    # The new P is written in place: each entry is at most forget |P_ij| + w_i w_j / s + q in
    # magnitude, all finite, so it is finite unless that bound overflows, checked first.
    p_abs = 0.0
    for i in range(p):
        for j in range(i, p):
            p_abs = max(p_abs, abs(P[i, j]))
    if not forget * p_abs + w_abs * w_abs * inv_s + q < 1e300:
        return False
    for i in range(p):
        theta[i] = work[1, i]
        for j in range(i, p):
            # P = P- - g (P- phi)^T with g = P- phi / s, written to both triangles, so P stays
            # exactly symmetric and the upper one suffices
            v = forget * P[i, j] - work[0, i] * work[0, j] * inv_s
            if i == j:
                v += q
            P[i, j] = v
            P[j, i] = v
    return True


@helper
def _regress(kind, phi, d, dd, force, n_delta, terms):
    """Fill ``phi`` for one in-contact sample and return the regression target ``y``."""
    if kind == HADDADI:
        phi[0] = 1.0
        phi[1] = dd
        phi[2] = math.log(d)
        return math.log(force) if force > 0.0 else -math.inf
    if kind == QUADPOLY:
        phi[0] = d
        phi[1] = d * d
        phi[2] = d * dd
        phi[3] = d * d * dd
        return force
    fill_regressor(phi, d, dd, n_delta, terms)
    return force


@helper
def _predict(kind, theta, d, dd, n_delta, phi, p):
    """Force the current estimate predicts at (d, dd); ``phi`` is scratch."""
    if not d > 0.0:
        return 0.0
    if kind == HADDADI:  # the Hunt-Crossley law with K = e^theta0, B = theta1 K, n = theta2
        K, B, n = haddadi_to_hc(theta[0], theta[1], theta[2])
        return hc_force(d, dd, K, B, n)
    _regress(kind, phi, d, dd, 0.0, n_delta, p // 2)  # Chebyshev: p = 2 terms
    acc = 0.0
    for i in range(p):
        acc += phi[i] * theta[i]
    return acc


@helper
def _update(s, g, d, dd, force, p):
    """Status and pre-update prediction for one sample; updates ``s.theta``, ``s.P`` in place when
    used, and ``s.depth_range``. ``p = len(theta)``."""
    status = screen(d, dd, force)
    if status != USED:
        return status, skipped_prediction(status)
    kind = int(g.kind)
    y = _regress(kind, s.phi, d, dd, force, g.n_delta, p // 2)
    if kind == HADDADI:  # predicts with the Hunt-Crossley law, not its log-linear regressor
        predicted = _predict(kind, s.theta, d, dd, g.n_delta, s.phi, p)
        if not (d > g.d_min and force > g.f_min and abs(s.theta[1] * dd) < g.z_max):
            return GATED, predicted
    else:  # phi is already filled: the prediction is theta^T phi
        predicted = 0.0
        for i in range(p):
            predicted += s.phi[i] * s.theta[i]
    if not gaussian_update(s.theta, s.P, s.phi, y, g.forgetting, g.q, g.r, g.p_max, g.theta_max,
                           s.work, p):
        return REJECTED, predicted
    s.depth_range[0] = min(s.depth_range[0], d)
    s.depth_range[1] = max(s.depth_range[1], d)
    return USED, predicted


@loop
def _step(buf, size, d, dd, force):
    """One sample, from Python. ``size`` carries ``p`` in its type (``static_size``)."""
    p = len(size)
    s, g = unpack_linear(buf, p)
    return _update(s, g, d, dd, force, p)


@loop
def _run(buf, size, d, dd, force, theta_hist, predicted, status, range_hist):
    """A record; ``range_hist`` (N x 2, or 0 x 2 to skip) gets the depth range after each sample."""
    p = len(size)
    s, g = unpack_linear(buf, p)
    ranges = range_hist.shape[0] > 0
    for k in range(d.shape[0]):
        status[k], predicted[k] = _update(s, g, d[k], dd[k], force[k], p)
        for i in range(p):
            theta_hist[k, i] = s.theta[i]
        if ranges:
            range_hist[k, 0] = s.depth_range[0]
            range_hist[k, 1] = s.depth_range[1]


@loop
def _predict_one(buf, size, d, dd):
    p = len(size)
    s, g = unpack_linear(buf, p)
    return _predict(int(g.kind), s.theta, d, dd, g.n_delta, s.work[1], p)


class _LinearEstimator(Estimator):
    """Shared plumbing of the four linear-in-parameters estimators."""

    _kind = -1
    _n_delta = 1.0
    _d_min = 0.0
    _f_min = 0.0
    _z_max = math.inf
    _theta_max = PARAM_MAX
    targets = {"latency_us": 3.0, "batch_us": 0.3}

    theta = StateField("The estimate (the method's own parameter vector); assigning sets it.")
    P = StateField("Its covariance (symmetric positive definite); assigning sets it.",
                   check=symmetric_positive_definite)

    def __init__(self, *, theta0, p0, forgetting=1.0, q=0.0, r=1.0, p_max=1e12, strict=False):
        self.theta0 = np.array(theta0, dtype=float)
        self.p0 = positive("p0", p0)
        self.forgetting = in_unit_interval("forgetting", forgetting)
        self.q = nonnegative("q", q)
        self.r = positive("r", r)
        self.p_max = positive("p_max", p_max)
        super().__init__(strict=strict)

    def _init_state(self):
        p = len(self.theta0)
        self._size = static_size(p)
        self._state = LINEAR_STATE.allocate(p=p)
        s = self._state.views
        s.theta[:] = self.theta0
        s.P[:, :] = self.p0 * np.eye(p)
        s.depth_range[:] = [np.inf, 0.0]  # shallowest and deepest depth used
        self._state.configure(kind=self._kind, forgetting=self.forgetting, q=self.q, r=self.r,
                              p_max=self.p_max, theta_max=self._theta_max, n_delta=self._n_delta,
                              d_min=self._d_min, f_min=self._f_min, z_max=self._z_max)
        self._step = partial(_step, self._state.buffer, self._size)
        self._export = partial(_export, self._state.buffer, self._size)

    @property
    def depth_range(self):
        """[shallowest, deepest] depth the updates have used (m)."""
        return self._state.views.depth_range

    _records_ranges = False

    def _run(self, d, dd, force, theta_hist, predicted, status):
        ranges = np.empty((len(d) if self._records_ranges else 0, 2))
        _run(self._state.buffer, self._size, d, dd, force, theta_hist, predicted, status, ranges)
        return ranges

    def _predict(self, d, dd):
        return _predict_one(self._state.buffer, self._size, d, dd)

    def _design(self, d, dd, force):
        """The regression ``y ~ A theta`` of this method over a record (for the fixed fit)."""
        raise NotImplementedError

    def best_fixed_fit(self, d, dd, force):
        """Least squares of the method's own regression over the record, as forces (N)."""
        A, y = self._design(d, dd, force)
        theta = np.linalg.lstsq(A, y, rcond=None)[0]
        return self._fixed_fit_force(theta, d, dd, A)

    def _fixed_fit_force(self, theta, d, dd, A):
        return A @ theta


@register
class Haddadi(_LinearEstimator):
    """Log-linearised Hunt-Crossley with EWRLS (Haddadi & Hashtrudi-Zaad 2012; paper III, Table I).

    ``ln F = ln K + n ln d + ln(1 + (B/K) dd)`` with ``ln(1 + z) ~ z`` gives ``y = ln F``,
    ``phi = [1, dd, ln d]``, ``theta = [ln K, B/K, n]``. The approximation holds only for
    ``d > d_min``, ``F > f_min`` and ``|(B/K) dd| < z_max`` (with the current B/K): other samples
    are gated out (status 3, counted in ``counts['gated']``).

    Parameters
    ----------
    forgetting : float
        EWRLS forgetting factor lambda in (0, 1].
    p0 : float
        Initial covariance ``P0 = p0 I``.
    theta0 : sequence of 3 floats
        Initial ``[ln K, B/K, n]``.
    d_min, f_min, z_max : float
        Validity limits (m, N, dimensionless).
    p_max : float
        Bound on trace(P) (see :func:`gaussian_update`).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "haddadi"
    description = "log-linearised HC law, ln F = ln K + n ln d + (B/K) dd, by exponentially weighted RLS"
    paper_row = "Haddadi"
    figure = 3
    study_note = ("the ln(1+z) ~ z linearisation alone costs {floor:.2e} N^2 here (the floor); "
                  "the paper's noise is unknown")
    parameter_names = ("ln K", "B/K", "n")
    _kind = HADDADI
    _theta_max = 50.0  # theta = [ln K, B/K, n]: keeps e^theta0 and d^n representable

    def __init__(self, *, forgetting=0.999, p0=1e3, theta0=(0.0, 0.0, 1.0), d_min=1e-3, f_min=1e-3,
                 z_max=0.2, p_max=1e8, strict=False):
        self._d_min = nonnegative("d_min", d_min)
        self._f_min = nonnegative("f_min", f_min)
        self._z_max = positive("z_max", z_max)
        if len(theta0) != 3:
            raise InputError("theta0 must have 3 entries [ln K, B/K, n]")
        super().__init__(theta0=theta0, p0=p0, forgetting=forgetting, p_max=p_max, strict=strict)

    def _hc_from_theta(self, theta_rows):
        K = np.exp(theta_rows[:, 0])
        return K, theta_rows[:, 1] * K, theta_rows[:, 2].copy()

    def _design(self, d, dd, force):
        return np.stack([np.ones_like(d), dd, np.log(d)], axis=1), np.log(force)

    def _fixed_fit_force(self, theta, d, dd, A):
        from huntcrossley.contact import hunt_crossley_force

        K = math.exp(theta[0])
        return hunt_crossley_force(d, dd, K, max(theta[1] * K, 0.0), theta[2], clip_tensile=False)


@register
class QuadPoly(_LinearEstimator):
    """Quadratic-polynomial linearisation with EWRLS (after Schindeler & Hashtrudi-Zaad 2018;
    paper III, Table I).

    The method's idea: replace the nonlinear depth term ``d^n`` by a quadratic polynomial in the
    penetration, here ``d^n ~ c1 d + c2 d^2`` (no constant term, since ``d^n`` vanishes at 0), so
    ``F ~ a1 d + a2 d^2 + (b1 d + b2 d^2) dd`` is linear in ``theta = [a1, a2, b1, b2]``
    (``a = K c``, ``b = B c``). K, B, n are recovered by fitting ``K d^n`` to the stiffness
    polynomial and ``B d^n`` to the damping polynomial in log space over the depth range used so
    far (16 log-spaced depths): ``ln(a1 d + a2 d^2) = ln K + n ln d`` by least squares.

    Parameters
    ----------
    forgetting, p0, p_max, strict
        As for :class:`Haddadi`.
    """

    name = "quadpoly"
    description = "HC law with d^n replaced by a quadratic c1 d + c2 d^2, by exponentially weighted RLS"
    paper_row = "Quad Poly"
    figure = 3
    study_note = "regressor derived here (d^n ~ c1 d + c2 d^2); its fixed-fit floor is {floor:.2e}"
    parameter_names = ("a1", "a2", "b1", "b2")
    _kind = QUADPOLY

    def __init__(self, *, forgetting=0.999, p0=1e8, p_max=1e14, strict=False):
        super().__init__(theta0=np.zeros(4), p0=p0, forgetting=forgetting, p_max=p_max, strict=strict)

    _records_ranges = True

    def _hc_from_theta(self, theta_rows):
        return self._hc_fit(theta_rows, np.broadcast_to(self.depth_range, (len(theta_rows), 2)))

    def _hc_from_record(self, theta_rows, ranges):
        # each row with the depth range used up to its sample, as update() would have reported
        return self._hc_fit(theta_rows, ranges)

    @staticmethod
    def _hc_fit(theta_rows, ranges):
        K, B, n = (np.empty(len(theta_rows)) for _ in range(3))
        _quadpoly_hc(np.ascontiguousarray(theta_rows), np.ascontiguousarray(ranges), K, B, n)
        return K, B, n

    def _design(self, d, dd, force):
        return np.stack([d, d * d, d * dd, d * d * dd], axis=1), force


@helper
def quadpoly_to_hc(a1, a2, b1, b2, lo, hi):
    """K, B, n of Quad Poly's ``theta = [a1, a2, b1, b2]``: ``ln(a1 d + a2 d^2) = ln K + n ln d``
    (and ``b`` for B) by least squares over 16 log-spaced depths of ``[lo, hi]``; NaN where a
    polynomial is <= 0 there or the range is empty."""
    points = 16
    if not hi > 0.0:
        return math.nan, math.nan, math.nan
    lo = min(lo, hi / 1.5)  # a usable spread even when the depth barely varied
    step = math.log(hi / lo) / (points - 1)
    s_d = s_dd = s_k = s_kd = s_b = 0.0
    for j in range(points):
        ln_d = math.log(lo) + j * step
        depth = math.exp(ln_d)
        # log of a non-positive value is NaN, and a NaN propagates to the result
        stiff = a1 * depth + a2 * depth * depth
        damp = b1 * depth + b2 * depth * depth
        ln_k = math.log(stiff) if stiff > 0.0 else math.nan
        ln_b = math.log(damp) if damp > 0.0 else math.nan
        s_d += ln_d
        s_dd += ln_d * ln_d
        s_k += ln_k
        s_kd += ln_k * ln_d
        s_b += ln_b
    mean_d = s_d / points
    n = (s_kd - s_k * mean_d) / (s_dd - s_d * mean_d)
    return math.exp(s_k / points - n * mean_d), math.exp(s_b / points - n * mean_d), n


@loop
def _quadpoly_hc(theta_rows, ranges, K, B, n):
    """:func:`quadpoly_to_hc` per row, each with its own depth range."""
    for k in range(theta_rows.shape[0]):
        K[k], B[k], n[k] = quadpoly_to_hc(theta_rows[k, 0], theta_rows[k, 1], theta_rows[k, 2],
                                          theta_rows[k, 3], ranges[k, 0], ranges[k, 1])


@loop
def _export(buf, size, model):
    """The model vector of the current estimate (``Estimator.model``)."""
    p = len(size)
    s, g = unpack_linear(buf, p)
    kind = int(g.kind)
    t = s.theta
    if kind == HADDADI:
        K, B, n = haddadi_to_hc(t[0], t[1], t[2])
        export_hc(model, K, B, n)
    elif kind == QUADPOLY:
        K, B, n = quadpoly_to_hc(t[0], t[1], t[2], t[3], s.depth_range[0], s.depth_range[1])
        export_hc(model, K, B, n)
    else:
        model[0] = MODEL_CHEBYSHEV
        model[1] = g.n_delta
        model[2] = p // 2
        for i in range(p):
            model[MODEL_HEADER + i] = t[i]


class _ChebyshevEstimator(_LinearEstimator):
    estimates_hc = False
    figure = 3
    _kind = CHEBYSHEV

    def __init__(self, *, terms, L_delta, n_delta, p0, forgetting, q, r, p_max, strict):
        if L_delta is None and n_delta is None:
            n_delta = ChebyshevBasis().n_delta
        self.basis = ChebyshevBasis(terms=terms, L_delta=L_delta, n_delta=n_delta)
        self._n_delta = self.basis.n_delta
        self.parameter_names = tuple(f"alpha_{i}" for i in range(self.basis.terms)) + tuple(
            f"beta_{i}" for i in range(self.basis.terms)
        )
        super().__init__(theta0=np.zeros(self.basis.size), p0=p0, forgetting=forgetting, q=q, r=r,
                         p_max=p_max, strict=strict)

    @classmethod
    def study_settings(cls, setup):
        return {"terms": setup.terms, "L_delta": setup.L_delta}

    def _design(self, d, dd, force):
        return self.basis.regressor(d, dd), force


@register
class ChebyshevRLS(_ChebyshevEstimator):
    """Section II Chebyshev regression ``F = theta^T phi`` by exponentially weighted RLS (paper III,
    Table I).

    Parameters
    ----------
    terms : int
        Chebyshev terms m (theta has 2 m entries).
    L_delta, n_delta : float
        Penetration limit, or ``N_d = 2 / L_d`` (default N_d = 20, the paper's).
    forgetting, p0, p_max, strict
        As for :class:`Haddadi`.
    """

    name = "chebyshev_rls"
    description = "section II Chebyshev regression theta^T phi(d, dd), by exponentially weighted RLS"
    paper_row = "Chebyshev RLS"
    study_note = "{terms} terms here (the paper does not say): floor {floor:.2e}, below Table I"

    def __init__(self, *, terms=3, L_delta=None, n_delta=None, forgetting=0.999, p0=1e4, p_max=1e10,
                 strict=False):
        super().__init__(terms=terms, L_delta=L_delta, n_delta=n_delta, p0=p0, forgetting=forgetting,
                         q=0.0, r=1.0, p_max=p_max, strict=strict)


@register
class ChebyshevKF(_ChebyshevEstimator):
    """Section II Chebyshev regression by a Kalman filter with a random-walk parameter model
    (paper III, Table I).

    ``theta_k = theta_{k-1} + w``, ``w ~ N(0, q I)``; ``F_k = theta_k^T phi_k + v``, ``v ~ N(0, r)``.

    Parameters
    ----------
    terms, L_delta, n_delta
        As for :class:`ChebyshevRLS`.
    q : float
        Parameter random-walk variance per sample.
    r : float
        Force measurement variance (N^2).
    p0, p_max, strict
        As for :class:`Haddadi`.
    """

    name = "chebyshev_kf"
    description = "section II Chebyshev regression theta^T phi(d, dd), by a random-walk Kalman filter"
    paper_row = "Chebyshev KF"
    study_note = "{terms} terms here (the paper does not say): floor {floor:.2e}, below Table I"

    def __init__(self, *, terms=3, L_delta=None, n_delta=None, q=1e-9, r=1e-4, p0=1e2, p_max=1e10,
                 strict=False):
        super().__init__(terms=terms, L_delta=L_delta, n_delta=n_delta, p0=p0, forgetting=1.0,
                         q=q, r=r, p_max=p_max, strict=strict)
