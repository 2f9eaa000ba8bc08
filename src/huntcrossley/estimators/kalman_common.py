"""What the EKF and the UKF share (paper section III): the joint state and parameter model, its
state, the start from the held samples, the test of each sample and the measurement update.

Augmented state ``x = [d, dd, K, B, n]``; transition ``d_k = d_{k-1} + dd_{k-1} dt``, the rest
constant, plus process noise ``q``; measurement ``z = [F, d]`` with ``F = d^n (K + B dd)``, plus noise
``r``. (The paper writes the observation with the previous state; predicting first and measuring the
predicted state is the same filter with the usual indexing.)

Beyond the paper (which found no convergence with K, B, n all unknown), two options:
``log_params``, the state holds ``ln K`` and ``ln B`` instead of K and B (the three parameters of
similar magnitudes, the stiffness and damping positive); ``use_rate``, the measured rate ``dd`` is
a third measurement (the paper measures only F and d).

Scale-free defaults (``scale_free=True``). The first samples in contact are held back (at least
``BOOTSTRAP``, more while they do not yet determine K, B and n, at most ``BOOTSTRAP_MAX``): from them
come the start (:func:`~huntcrossley.estimators.start.first_guess`), a centre depth ``c`` (their
geometric mean) and the record's scales, and the filter then runs on
``x = [d, dd, ln(K c^n), ln(B c^n), n]``: the same law, ``F = (d / c)^n (K c^n + B c^n dd)``, in
coordinates where the stiffness and exponent directions are nearly orthogonal. ``p0``, ``q`` and
``r`` are then relative (named ``p0_log``, ``q_log``, ``r_rel``, 3 each; ``p0``, ``q``, ``r`` are
accepted for them): the parameters' prior and drift variances in log units, the noise of force,
depth and rate relative to their RMS (the rate's drift from the first samples' rate changes).
With ``scale_free=False`` the filter is the plain one: ``theta0``, ``p0``, ``q``, ``r`` absolute,
in the state's units (5, 5 and 3 entries), no centre, no held samples.

As in filterpy, the state (``x``, ``P``), the noise (``q``, ``r``: Q's and R's diagonals, always
absolute, in the state's units, set from the relative settings once the held samples are in; the
settings stay as given) and the last accepted update's innovation ``y`` and its covariance ``S``
are attributes: ``y^T S^-1 y`` is the normalised innovation squared (NIS) for a consistency check.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from numba import types

from huntcrossley._compile import helper, loop, occasional
from huntcrossley._state import Layout, StateField, symmetric_positive_definite
from huntcrossley._validate import InputError, either, finite_array, flag, nonnegative_vector, positive
from huntcrossley.estimators._base import Estimator
from huntcrossley.estimators.kalman_data import fit_accumulate, fit_reset, fit_sample, hc_information
from huntcrossley.estimators.levenberg_marquardt import LM_FTOL, LM_TAU, LMScratch, lm_solve
from huntcrossley.estimators.policy import (
    CHANGE,
    OUT_OF_CONTACT,
    REJECT,
    REJECTED,
    USED,
    WARMUP,
    drop_spikes,
    gate,
    guard_fields,
    in_box,
    learn,
    project_hc,
    screen,
    separated,
    skipped_prediction,
)
from huntcrossley.estimators.start import (
    centred_normal_matrix,
    damping_undetermined,
    determinedness,
    first_guess,
    fit_without_damping,
)
from huntcrossley.linalg import cholesky, cholesky_solve
from huntcrossley.model.law import hc_force
from huntcrossley.model.vector import D_MAX, MODEL_HEADER, PARAM_MAX, RATE_MAX, export_hc, model_size

__all__ = ["JointKalman", "KALMAN_STATE", "NS", "NX", "PAPER_FORM", "begin_sample", "measurement_update",
           "PAPER_FORM_NOTE", "centred_params", "record_theta", "state_params"]

#: the plain filter's start and tuning (``scale_free=False``, docs/estimators.md): the paper's
#: [100, 100, 1]; p0 and q per state entry (d, dd, ln K, ln B, n); r for force (N^2), depth (m^2),
#: rate ((m/s)^2)
THETA0 = (100.0, 100.0, 1.0)
P0 = (1e-6, 1e-2, 4.0, 4.0, 0.25)
Q = (1e-12, 1e-6, 1e-9, 1e-8, 1e-12)
R = (1e-4, 1e-10, 1e-6)
#: the scale-free tuning: the parameters' prior variance (ln K c^n, ln B c^n, n) and drift per
#: sample; the noise standard deviations relative to the RMS force, depth and rate
P0_RELATIVE = (1.0, 4.0, 0.1)
Q_RELATIVE = (1e-10, 1e-10, 1e-11)
R_RELATIVE = (1e-3, 1e-5, 1e-3)
#: samples held back to learn the start and the scales: at least BOOTSTRAP, more (checked every
#: BOOTSTRAP) until they determine K, B and n to DETERMINED (``start.determinedness``), at most
#: BOOTSTRAP_MAX
BOOTSTRAP, BOOTSTRAP_MAX, DETERMINED = 50, 1000, 1e-3
#: a start may leave B undetermined (K, n determined) from this many held samples on: fewer would
#: start a sinusoid's filter before its rate has varied enough to tell B from K
PARTIAL_START = BOOTSTRAP_MAX // 4

NX = 5  # state size
NS = 2 * NX + 1  # sigma points
LOG_BOUND = 30.0  # |ln K|, |ln B| <= 30: e^30 = 1e13 stays inside the plausibility box

#: the filters' state: x, P, the noise diagonals, whether the first sample has set d and dd, the
#: last accepted innovation and its covariance, the UKF's weights, the centre's log, how much a
#: material change reopens the parameters' variances, the held samples (ln d, dd, force) and the
#: relative tuning (p0, q of the parameters), the innovation test, the data's information about
#: the parameters (:mod:`~huntcrossley.estimators.kalman_data`); then the health bookkeeping and
#: the scratch of one update. Settings: sample period, the two formulation options, the
#: measurement count m (2 or 3), which filter, the UKF's sigma-point spread, scale-free or not
_GUARD, _GUARD_BOOK = guard_fields(3)

KALMAN_STATE = Layout(
    "KalmanState", __name__,
    x=(NX,), P=(NX, NX), q=(NX,), r=(3,), started=(1,), y=(3,), S=(3, 3), wm=(NS,), wc=(NS,),
    ln_c=(1,), reopen=(3,), boot=(3, BOOTSTRAP_MAX), boot_n=(1,), tuning=(6,), refused=(1,), **_GUARD,
    fit_M=(3, 3), fit_M2=(3, 3), fit_u=(3,), fit_j=(4,),
    bookkeeping=_GUARD_BOOK,
    xp=(NX,), Pp=(NX, NX), H=(3, NX), C=(NX, 3), S_work=(3, 3), L=(3, 3), gain=(NX, 3), col=(3,),
    zp=(3,), z=(3,), x_new=(NX,), P_new=(NX, NX),
    sig=(NS, NX), A=(NX, NX), Lx=(NX, NX), Z=(NS, 3), dx=(NX,), dz=(3,),
    theta_lm=(3,), A_lm=(3, 3), A_trial=(3, 3), M=(3, 3), L_lm=(3, 3), g=(3,), g_trial=(3,),
    rhs=(3,), step=(3,), trial=(3,),
    scratch=("xp", "Pp", "H", "C", "S_work", "L", "gain", "col", "zp", "z", "x_new", "P_new", "sig",
             "A", "Lx", "Z", "dx", "dz", "theta_lm", "A_lm", "A_trial", "M", "L_lm", "g", "g_trial",
             "rhs", "step", "trial", "fit_j"),
    settings=("dt", "log_params", "m", "unscented", "spread", "scale_free"),
)
unpack_kalman = KALMAN_STATE.unpack
#: the filters' step kernels' one signature: ``step(buf, d, dd, force)``
STEP_SIGNATURE = (types.float64[::1], types.float64, types.float64, types.float64)


@helper
def centred_params(x, log_params):
    """(K c^n, B c^n, n) of a state vector (with no centre, c = 1: (K, B, n))."""
    if log_params:
        return math.exp(x[2]), math.exp(x[3]), x[4]
    return x[2], x[3], x[4]


@helper
def state_params(x, log_params, ln_c):
    """(K, B, n) of a state vector whose centre is ``c = exp(ln_c)``."""
    Kc, Bc, n = centred_params(x, log_params)
    shift = math.exp(-n * ln_c)
    return Kc * shift, Bc * shift, n


@occasional
def _start(s):
    """The log-linear first guess, polished by Levenberg-Marquardt on the held samples, into
    ``s.theta_lm``; returns how well the held samples determine it: the smallest eigenvalue of
    their normalised ``J^T J`` (``start.determinedness``), or, where they leave B undetermined
    (``start.damping_undetermined``: a partial start, from ``PARTIAL_START`` samples on), that of
    its K and n block, ``1 - |rho_Kn|``."""
    count = int(s.boot_n[0])
    t = s.theta_lm
    t[0], t[1], t[2] = first_guess(s.boot[0], s.boot[1], s.boot[2], count)
    lm_solve(t, s.boot[0], s.boot[1], s.boot[2], count, 100, 1e-10, 0.0, LM_TAU, LM_FTOL,
             LMScratch(s.A_lm, s.A_trial, s.M, s.L_lm, s.g, s.g_trial, s.rhs, s.step, s.trial))
    project_hc(t)
    full = determinedness(s.boot[0], s.boot[1], s.boot[2], count, t[0], t[1], t[2], s.M, s.L_lm)
    # s.M holds J^T J (normalised unless a column is zero: normalised here again)
    scale = s.M[0, 0] * s.M[2, 2]
    k_and_n = 1.0 - abs(s.M[0, 2]) / math.sqrt(scale) if scale > 0.0 else 0.0
    if count >= PARTIAL_START and full < DETERMINED <= k_and_n and damping_undetermined(
            s.boot[0], s.boot[1], s.boot[2], count, t[0], t[1], t[2], s.M, s.L_lm, s.rhs, s.step):
        return k_and_n
    return full


@occasional
def _initialise(s, g, log_params):
    """After the held samples: the start, the centre, the scale-free tuning (module docstring),
    and the held samples' information in the data sums (:mod:`~huntcrossley.estimators.kalman_data`)."""
    count = int(s.boot_n[0])
    t = s.theta_lm
    K, B, n = t[0], t[1], t[2]
    partial = damping_undetermined(s.boot[0], s.boot[1], s.boot[2], count, K, B, n, s.M, s.L_lm,
                                   s.rhs, s.step)
    if partial:  # B undetermined: start from K and n (K absorbing B times the rate), B at its floor
        K, _, n = first_guess(s.boot[0], s.boot[1], s.boot[2], count)
        K, n = fit_without_damping(s.boot[0], s.boot[2], count, K, n)
        B = 0.0
    ln_c = f2 = v2 = dv2 = 0.0
    for k in range(count):
        ln_c += s.boot[0, k]
        f2 += s.boot[2, k] ** 2
        v2 += s.boot[1, k] ** 2
        if k > 0:
            dv2 += (s.boot[1, k] - s.boot[1, k - 1]) ** 2
    ln_c /= count
    centre = math.exp(ln_c)
    force = math.sqrt(f2 / count)
    rate = max(math.sqrt(v2 / count), 0.01 * centre)  # at least 1 % of the depth per second
    B = max(B, 1e-3 * K / rate)  # a little damping: the state holds its logarithm
    shift = math.exp(n * ln_c)
    s.ln_c[0] = ln_c
    s.x[0] = math.exp(s.boot[0, count - 1])
    s.x[1] = s.boot[1, count - 1]
    s.x[2] = math.log(K * shift) if log_params else K * shift
    s.x[3] = math.log(B * shift) if log_params else B * shift
    s.x[4] = n
    rf, rd, rv = s.tuning[3] * force, s.tuning[4] * centre, s.tuning[5] * rate
    s.r[0], s.r[1], s.r[2] = rf * rf, rd * rd, rv * rv
    # the constant-rate prediction misses the depth by about half the acceleration times dt^2:
    # the depth's drift per sample covers twice that (a smaller one turns the miss into a bias of
    # n; a much larger one spreads the UKF's sigma points over the curvature of d^n), and the
    # rate is taken afresh from each measurement
    rate_step = math.sqrt(dv2 / max(count - 1, 1))  # the rate's change per sample
    s.q[0] = max((2.0 * rate_step * g.dt) ** 2, (1e-9 * centre) ** 2)
    s.q[1] = rate * rate
    for i in range(NX):
        for j in range(NX):
            s.P[i, j] = 0.0
    s.P[0, 0], s.P[1, 1] = s.r[1], s.r[2]
    _start_covariance(s, log_params, ln_c, count, partial)
    for i in range(3):
        s.reopen[i] = s.tuning[i]
    fit_reset(s)
    # the held samples are data the start was fitted to: their information counts, linearised
    # at the start (without them a short record's sums hold only its last samples)
    Kc, Bc, n = centred_params(s.x, log_params)
    for k in range(count):
        fit_sample(s, s.boot[0, k] - ln_c, s.boot[1, k], s.boot[2, k], Kc, Bc, n)
        fit_accumulate(s)
    s.started[0] = 1.0


@helper
def _start_covariance(s, log_params, ln_c, count, partial):
    """The parameters' prior: ten times the covariance of the start's least-squares fit to the held
    samples, ``sigma^2 (J^T J)^-1`` in the state's coordinates (``sigma`` the fit's residual RMS, at
    least the force noise assumed), between 1e-8 and the default prior (``p0``)."""
    Kc, Bc, n = centred_params(s.x, log_params)
    ssr = centred_normal_matrix(s.boot[0], s.boot[1], s.boot[2], count, ln_c, Kc, Bc, n, s.M)
    if log_params:  # derivatives with respect to ln(K c^n), ln(B c^n): d/d ln x = x d/dx
        scale = (Kc, Bc, 1.0)
        for i in range(3):
            for j in range(3):
                s.M[i, j] *= scale[i] * scale[j]
    sigma2 = max(ssr / max(count - 3, 1), s.r[0])
    s.r[0] = sigma2  # the force noise the start's fit measured, not the one assumed
    if partial:  # the fit given B: B's row and column dropped from J^T J
        for i in range(3):
            s.M[1, i] = s.M[i, 1] = 0.0
        s.M[1, 1] = 1.0
    if cholesky(s.M, s.L_lm):
        for i in range(3):
            for j in range(3):
                s.rhs[j] = 1.0 if i == j else 0.0
            cholesky_solve(s.L_lm, s.rhs, s.step)  # column i of (J^T J)^-1
            for j in range(3):
                s.P[2 + j, 2 + i] = 10.0 * sigma2 * s.step[j]
        for i in range(3):  # keep the prior within [1e-8, p0] per parameter, and its correlations
            scale = math.sqrt(min(max(s.P[2 + i, 2 + i], 1e-8), s.tuning[i]) / s.P[2 + i, 2 + i])
            for j in range(3):
                s.P[2 + i, 2 + j] *= scale
                s.P[2 + j, 2 + i] *= scale
        if partial:  # B stays at its floor: the data do not determine it
            s.P[3, 3] = s.tuning[1]
    else:
        for i in range(3):
            for j in range(3):
                s.P[2 + i, 2 + j] = s.tuning[i] if i == j else 0.0


@helper
def begin_sample(s, g, d, dd, force, log_params):
    """Screen a sample, predict its force and test it (``_base``); the first good ones start the
    filter. Returns ``(status, predicted, proceed, change)``; the filter step runs only when
    ``proceed``."""
    status = screen(d, dd, force)
    if status != USED:
        return status, skipped_prediction(status), False, False
    if s.started[0] == 0.0:
        if g.scale_free == 0.0:  # the plain filter: the first sample sets d, dd
            s.x[0] = d
            s.x[1] = dd
            s.started[0] = 1.0
            return USED, math.nan, False, False
        k = int(s.boot_n[0])
        s.boot[0, k] = math.log(d)
        s.boot[1, k] = dd
        s.boot[2, k] = force
        s.boot_n[0] = k + 1
        status = USED
        if (k + 1) % BOOTSTRAP == 0:  # the spikes dropped first: they would set the start
            kept, dropped = drop_spikes(s.counts, s.spike_end, s.boot[0], s.boot[1], s.boot[2], k + 1, True)
            s.boot_n[0] = kept
            status = REJECTED if dropped else USED
            if kept == k + 1 and (_start(s) >= DETERMINED or k + 1 == BOOTSTRAP_MAX):
                _initialise(s, g, log_params)
        return status, math.nan, False, False
    K, B, n = state_params(s.x, log_params, s.ln_c[0])
    predicted = hc_force(d, dd, K, B, n)
    if separated(s, predicted, force):
        return OUT_OF_CONTACT, 0.0, False, False  # the surface has left the probe
    r2 = (force - predicted) ** 2
    decision = gate(s, r2, 1e-12 * max(s.force_var[0], force * force))
    if decision == REJECT:
        return REJECTED, predicted, False, False
    if decision == CHANGE:
        learn(s, force - predicted, force * force, True)
        if g.scale_free != 0.0:  # the material changed: start again from the coming samples
            s.started[0] = 0.0
            s.boot_n[0] = 0.0
            return USED, predicted, False, True
        for i in range(3):  # the plain filter reopens the parameters' variances
            s.P[2 + i, 2 + i] += s.reopen[i]
        fit_reset(s)
    s.z[0] = force
    s.z[1] = d
    s.z[2] = dd
    if decision != CHANGE:
        learn(s, force - predicted, force * force, False)
    Kc, Bc, n = centred_params(s.x, log_params)
    fit_sample(s, math.log(d) - s.ln_c[0], dd, force, Kc, Bc, n)
    return USED, predicted, True, decision == CHANGE


@helper
def measurement_update(s, m, log_params):
    """The measurement update shared by both filters, from the prior ``s.xp``, ``s.Pp``, the
    predicted measurement ``s.zp``, its covariance ``s.S_work`` and the cross covariance ``s.C``:
    gain ``G = C S^-1``, ``x = xp + G (z - zp)``, ``P = Pp - G C^T`` (``= Pp - G S G^T``).

    With two measurements (``m = 2``) the third is switched off (a unit variance, no correlation,
    no innovation), so the algebra is always 3 x 3 with constant bounds. Committed only if finite
    and inside the plausibility box (a step out of it is refused: projecting onto the box lets the
    covariance carry on from a clipped state, which derails the filter). Returns the status."""
    if m == 2:
        for a in range(3):
            s.S_work[2, a] = 0.0
            s.S_work[a, 2] = 0.0
        s.S_work[2, 2] = 1.0
        for i in range(NX):
            s.C[i, 2] = 0.0
        s.z[2] = s.zp[2] = 0.0
    if not cholesky(s.S_work, s.L):
        return REJECTED
    for i in range(NX):
        cholesky_solve(s.L, s.C[i], s.col)  # S g_i = C_i, S symmetric
        for a in range(3):
            s.gain[i, a] = s.col[a]
    total = 0.0
    for i in range(NX):
        acc = s.xp[i]
        for a in range(3):
            acc += s.gain[i, a] * (s.z[a] - s.zp[a])
        s.x_new[i] = acc
        total += acc
        for j in range(NX):
            acc = s.Pp[i, j]
            for a in range(3):
                acc -= s.gain[i, a] * s.C[j, a]
            s.P_new[i, j] = acc
            total += acc
    if not math.isfinite(total):
        return REJECTED
    if not (abs(s.x_new[0]) <= D_MAX and abs(s.x_new[1]) <= RATE_MAX):
        return REJECTED
    if not in_box(s.x_new[2], s.x_new[3], s.x_new[4], LOG_BOUND if log_params else PARAM_MAX):
        return REJECTED
    for i in range(NX):
        s.x[i] = s.x_new[i]
        for j in range(NX):
            s.P[i, j] = 0.5 * (s.P_new[i, j] + s.P_new[j, i])
    for a in range(3):
        s.y[a] = s.z[a] - s.zp[a]
        for b in range(3):
            s.S[a, b] = s.S_work[a, b] if a < m and b < m else 0.0
    fit_accumulate(s)
    return USED


@helper
def record_theta(s, g, theta_hist, k):
    """The estimate [K, B, n] into row ``k`` of ``theta_hist``."""
    K, B, n = state_params(s.x, g.log_params != 0.0, s.ln_c[0])
    theta_hist[k, 0] = K
    theta_hist[k, 1] = B
    theta_hist[k, 2] = n


@loop
def _kalman_export(buf, model):
    s, g = unpack_kalman(buf)
    K, B, n = state_params(s.x, g.log_params != 0.0, s.ln_c[0])
    export_hc(model, K, B, n)


@loop
def _kalman_predict(buf, d, dd):
    s, g = unpack_kalman(buf)
    K, B, n = state_params(s.x, g.log_params != 0.0, s.ln_c[0])
    return hc_force(d, dd, K, B, n)


def _noise(est, values):
    if np.any(values < 0):
        raise InputError("noise variances must be non-negative")


def _measurement_noise(est, values):
    _noise(est, values)
    if np.any(values[: est._m] <= 0):
        raise InputError("r must be positive for every measurement used")


class JointKalman(Estimator):
    """The Python side of both filters: the settings, the state, health (module docstring). A
    filter supplies ``_kernels``, its compiled loops ``step(buf, d, dd, force) -> (status,
    predicted)``, ``run(buf, d, dd, force, theta_hist, predicted, status)``, ``used(...)``."""

    _kernels: tuple = ()
    parameter_names = ("K", "B", "n")
    figure = 2
    study_note = "ln K, ln B in the state and the rate measured: {conv}"
    _bound_to_state = ("_step", "_export", "_used", "_buffer")  # by _init_state

    @classmethod
    def study_settings(cls, setup):
        return {"dt": setup.dt}

    x = StateField("The state [d, dd, K c^n or its log, B c^n or its log, n] (c the centre depth: "
                   "``exp(ln_c)``, 1 without one); assigning sets it.")
    P = StateField("Its covariance (symmetric positive definite); assigning sets it.",
                   check=symmetric_positive_definite)
    q = StateField("Process noise variances, the diagonal of Q (state units per sample; with "
                   "scale_free, set from q_log and the record's scales once the held samples are "
                   "in).", check=_noise)
    r = StateField("Measurement noise variances, the diagonal of R: force (N^2), depth (m^2), rate "
                   "((m/s)^2), always absolute (with scale_free, set from r_rel and the record's "
                   "scales once the held samples are in).", check=_measurement_noise)
    y = StateField("Innovation z - h(x) of the last accepted update (zero-padded to 3).")
    S = StateField("Its covariance (the used m x m block, zero-padded to 3 x 3).")

    def __init__(self, *, theta0, dt, p0, q, r, log_params, use_rate, scale_free, strict,
                 p0_log=None, q_log=None, r_rel=None, spread=0.0, wm=(), wc=()):
        self.scale_free = flag("scale_free", scale_free)
        self.dt = positive("dt", dt)
        self.log_params = flag("log_params", log_params)
        self.use_rate = flag("use_rate", use_rate)
        if self.scale_free:
            if theta0 is not None:
                raise InputError("theta0 is learned from the data with scale_free=True; give "
                                 "scale_free=False to start from a given theta0")
            self.theta0 = None
            self.p0_log = nonnegative_vector("p0_log", either("p0_log", p0_log, "p0", p0, P0_RELATIVE), 3)
            self.q_log = nonnegative_vector("q_log", either("q_log", q_log, "q", q, Q_RELATIVE), 3)
            self.r_rel = nonnegative_vector("r_rel", either("r_rel", r_rel, "r", r, R_RELATIVE), 3)
            self.p0, self.q0, self.r0 = self.p0_log, self.q_log, self.r_rel  # the old names
        else:
            if not (p0_log is None and q_log is None and r_rel is None):
                raise InputError("p0_log, q_log and r_rel are the scale-free settings; with "
                                 "scale_free=False give p0, q and r (absolute)")
            self.p0_log = self.q_log = self.r_rel = None
            self.theta0 = nonnegative_vector("theta0", THETA0 if theta0 is None else theta0, 3)
            self.p0 = nonnegative_vector("p0", P0 if p0 is None else p0, 5)
            self.q0 = nonnegative_vector("q", Q if q is None else q, 5)
            self.r0 = nonnegative_vector("r", R if r is None else r, 3)
            if self.log_params and np.any(self.theta0[:2] <= 0):
                raise InputError("theta0 K and B must be positive with log_params")
        if not np.all(self.p0 > 0):  # a zero prior variance fixes that entry for ever (P singular)
            raise InputError(("p0_log" if self.scale_free else "p0") + " must be positive")
        if np.any(self.r0[: self._m] <= 0):
            raise InputError(("r_rel" if self.scale_free else "r")
                             + " must be positive for every measurement used")
        self._settings = {"dt": self.dt, "log_params": self.log_params, "m": self._m,
                          "unscented": spread > 0.0, "spread": spread,
                          "scale_free": self.scale_free}
        self._weights = (wm, wc)
        super().__init__(strict=strict)

    @property
    def _m(self):
        return 3 if self.use_rate else 2

    def _init_state(self):
        self._state = KALMAN_STATE.allocate()
        s = self._state.views
        if self.scale_free:  # the start, the centre and the tuning come with the first samples
            s.P[:, :] = np.eye(NX)
            s.q[2:] = self.q0
            s.r[:] = self.r0  # replaced by the scaled variances
            s.tuning[:] = [*self.p0, *self.r0]
        else:
            K, B, n = self.theta0
            s.x[:] = [0.0, 0.0, math.log(K) if self.log_params else K,
                      math.log(B) if self.log_params else B, n]
            s.P[:, :] = np.diag(self.p0)
            s.q[:] = self.q0
            s.r[:] = self.r0
            s.reopen[:] = self.p0[2:]
        if len(self._weights[0]):
            s.wm[:], s.wc[:] = self._weights
        self._state.configure(**self._settings)
        step = self._kernels[0]
        if not step.signatures:
            # compiled (or loaded) on its own before the loops that call it: compiled inside the
            # first of them, it takes numba about twice as long (benchmarks/compile_time.py)
            step.compile(STEP_SIGNATURE)
        self._step = partial(step, self._state.buffer)
        self._used, self._buffer = self._kernels[2], self._state.buffer
        self._export = partial(_kalman_export, self._state.buffer)

    def update(self, d, dd, force):
        """Feed one sample (depth m, rate m/s, force N). Returns True if the estimate was updated
        (:meth:`Estimator.update`)."""
        # the usual case straight to the filter's bool step (the base's path costs a tuple, a
        # partial another few percent of the step)
        if self._plain and type(d) is float and type(dd) is float and type(force) is float:
            return self._used(self._buffer, d, dd, force)
        return super().update(d, dd, force)

    def model_length(self):
        return model_size(3)

    @property
    def theta(self):
        """Current [K, B, n] (a copy: assign to ``theta`` to set the parameters in ``x``)."""
        return self.model()[MODEL_HEADER:MODEL_HEADER + 3]

    @theta.setter
    def theta(self, value):
        v = finite_array("theta", value)
        if v.shape != (3,):
            raise InputError("theta must be [K, B, n]")
        if self.log_params and np.any(v[:2] <= 0):
            raise InputError("theta's K and B must be positive with log_params")
        K, B = v[:2] * math.exp(min(v[2] * self._state.views.ln_c[0], 709.0))  # the filter's scale
        if not (math.isfinite(K) and math.isfinite(B)) or (self.log_params and not (K > 0 and B > 0)):
            raise InputError(f"theta {v.tolist()} is beyond the float range in the filter's scaled "
                             "parameters (K and B times the depth scale to the n)")
        self.x = np.r_[self.x[:2], (math.log(K), math.log(B)) if self.log_params else (K, B), v[2]]

    def _run(self, d, dd, force, theta_hist, predicted, status):
        self._kernels[1](self._state.buffer, d, dd, force, theta_hist, predicted, status)

    def _predict(self, d, dd):
        return _kalman_predict(self._state.buffer, d, dd)

    def _has_estimate(self):
        return self._state.views.started[0] != 0.0

    identifies = True

    def _hc_information(self):
        """(K, B, n) and the information of the filter's estimate, from the data it used
        (:mod:`~huntcrossley.estimators.kalman_data`; docs/estimators.md, "Uncertainty").

        Not the filter's own ``P``: scaled by the measured noise over the predicted innovation
        variance ``S[0, 0]`` (mostly the depth's and rate's prior spread, which the same update's
        depth and rate measurements remove) it is overconfident by tens in standard deviation, and
        where the data barely determine B the estimate carries its start's error, which the
        linearised ``P`` does not see. So: the estimate's mean squared error from the data of the
        last ``kalman_data.FIT_MEMORY`` accepted samples
        (:func:`~huntcrossley.estimators.kalman_data.hc_information`)."""
        v = self._state.views
        if self._paper_form or v.started[0] == 0.0 or v.resid_n[0] < WARMUP:
            return None
        return hc_information(v, self.log_params)

    @property
    def _paper_form(self):
        return not (self.log_params or self.use_rate or self.scale_free)

    def _not_identified(self):
        if self._paper_form:
            # measured on the calibration study's records: they settle at local solutions (n a
            # fifth of the truth, say) where the data's Gauss-Newton step is small, so the data's
            # information would vouch for a wrong estimate
            return ("the paper's formulation (K, B linear, the rate not measured, no data-driven "
                    "start) settles at local solutions its data cannot tell from the truth: it "
                    "gives no intervals")
        return super()._not_identified()

    def _excitation(self):
        v = self._state.views
        if v.started[0] == 0.0:
            return True, (f"{int(v.boot_n[0])} samples held back so far; they do not yet determine "
                          f"K, B and n, so there is no estimate yet")
        prior = v.reopen
        worst = float(np.linalg.eigvalsh(v.P[2:, 2:] / np.sqrt(np.outer(prior, prior)))[-1])
        if worst > 0.25:
            return True, (f"the data so far leave K, B, n undetermined in some direction (posterior "
                          f"standard deviation {math.sqrt(worst):.2g} of the prior's)")
        return False, ""


#: the paper's own formulation (K, B linear in the state, no rate measurement), with the same
#: tuning as the defaults mapped to linear units (q_K = K^2 q_lnK), to show what converges
PAPER_FORM = {"log_params": False, "use_rate": False, "scale_free": False,
               "p0": (1e-6, 1e-2, 1e4, 1e4, 0.25), "q": (1e-12, 1e-6, 1e-4, 1.5e-4, 1e-12)}
PAPER_FORM_NOTE = "the paper's own formulation (K, B linear, rate not measured): {conv}"
