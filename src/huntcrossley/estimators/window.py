"""The tapped delay line shared by gradient descent and mini-batch LM (paper section III): a window
of the last samples, its bootstrap, its stride, and the policy around each method's solve.

Both methods minimise ``r = sum_k (h_k - F_k)^2`` with ``F = K d^n + B d^n dd`` over a tapped delay
line of the last samples (the paper's remedy for LM; a window of one is the paper's gradient
descent), using the law and its derivatives from :mod:`huntcrossley.model.law`: gradient descent
in :mod:`~huntcrossley.estimators.gradient_descent`, Levenberg-Marquardt in
:mod:`~huntcrossley.estimators.levenberg_marquardt`. Each sample goes :func:`window_begin` (the
screen, the bootstrap, the innovation test, the stride), then the method's solve over the window,
then :func:`window_finish` (a solve that leaves a non-finite estimate is undone and the sample
taken out of the window again, so that a rejected sample leaves no trace).

Scale-free defaults. The first samples (``BOOTSTRAP``, or the window if shorter) only fill the
window (their predictions are NaN: no estimate yet; when the window fills again after a change of
material, the last estimate goes on predicting, so every prediction after the first is finite);
from them come a data-driven start (:func:`~huntcrossley.estimators.start.first_guess`:
the log-linear fit, then B by least squares) and, for gradient descent, the magnitude scaling of
the step: the descent runs in the centred coordinates ``k = K c^n``, ``b = B c^n`` (``c`` the
geometric-mean depth, so that the stiffness and exponent directions are nearly orthogonal) with
each coordinate scaled by the inverse RMS of its derivative. Given an explicit ``theta0`` (the
paper's ``[100, 100, 1]``, say) the estimator starts there instead; given an explicit ``scale``,
gradient descent uses it in ``[K, B, n]`` as the paper does.

A window that spans the motion. For slow motion 500 consecutive samples see a sliver of the
depth range, and a noisy record then does not determine K, B, n inside one window. So the window
takes every ``stride``-th sample (the others are still tested against the estimate): whenever the
window has been refilled, a spread of ``ln d`` in it below ``SPREAD_LOW`` doubles the stride (up to
``STRIDE_MAX``) and one above ``SPREAD_HIGH`` halves it. ``window_stride`` shows it.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from huntcrossley._compile import helper, loop, occasional
from huntcrossley._state import Layout
from huntcrossley._validate import InputError, finite_array
from huntcrossley.estimators import uncertainty
from huntcrossley.estimators._base import Estimator, ThetaField
from huntcrossley.estimators.policy import (
    CHANGE,
    OUT_OF_CONTACT,
    REJECT,
    REJECTED,
    USED,
    drop_spikes,
    gate,
    guard_fields,
    learn,
    project_hc,
    screen,
    separated,
    skipped_prediction,
)
from huntcrossley.estimators.start import first_guess
from huntcrossley.model.law import hc_force, hc_gradient_ln
from huntcrossley.model.vector import export_hc

__all__ = ["BOOTSTRAP", "WINDOW_STATE", "WindowEstimator", "scale2_of", "start_of", "window_begin",
           "window_finish", "window_pop", "window_push"]

#: samples that only fill the window before the first solve, and give the start and the scales
BOOTSTRAP = 50
#: the window's stride adapts between 1 and STRIDE_MAX to keep the spread of ln d in the window
#: between SPREAD_LOW and SPREAD_HIGH (module docstring)
STRIDE_MAX, SPREAD_LOW, SPREAD_HIGH = 16, 0.25, 1.0


_GUARD, _GUARD_BOOK = guard_fields(3)

#: the state of both methods: the estimate, the tapped delay line (rows ln d, dd, h; ring =
#: [head, count], stored as floats), whether the bootstrap is done, gradient descent's scaling
#: (squared scales of k, b, n and ln c, the centre's log), the window's [stride, samples since the
#: last stored one, stored since the stride last changed], the innovation test; then the health
#: bookkeeping and Levenberg-Marquardt's scratch (normal matrices, gradients, the trial step).
#: Settings: which method, gradient descent's steps, LM's stopping rules, whether theta0 and the
#: scale were given.
WINDOW_STATE = Layout(
    "WindowState", __name__, theta=(3,), window=(3, "window"), ring=(2,), ready=(1,), descent=(4,),
    stride=(3,), **_GUARD,
    A=(3, 3), A_trial=(3, 3), M=(3, 3), L=(3, 3), g=(3,), g_trial=(3,), rhs=(3,), step=(3,),
    trial=(3,), bookkeeping=_GUARD_BOOK,
    scratch=("A", "A_trial", "M", "L", "g", "g_trial", "rhs", "step", "trial"),
    settings=("method", "iterations", "min_samples", "max_iter", "xtol", "gtol", "tau", "ftol",
              "given_start", "given_scale"))
unpack_window = WINDOW_STATE.unpack


def _theta0(values):
    """A start inside the plausibility box the updates keep the estimate in (a negative K sent
    gradient descent away to K = 2e12, n = 9)."""
    from huntcrossley.model.vector import N_MAX, N_MIN, PARAM_MAX

    theta = finite_array("theta0", values)
    if theta.shape != (3,):
        raise InputError("theta0 must be [K, B, n]")
    K, B, n = theta
    if not (0.0 <= K <= PARAM_MAX and 0.0 <= B <= PARAM_MAX and N_MIN <= n <= N_MAX):
        raise InputError(f"theta0 must have K and B from 0 to {PARAM_MAX:g} and n from {N_MIN:g} to "
                         f"{N_MAX:g}, got [{K:g}, {B:g}, {n:g}]")
    return theta.copy()


@helper
def window_push(s, d, dd, h):
    """Append one sample (stored as ln d, dd, h) to the tapped delay line; returns what it
    overwrote, so that :func:`window_pop` can undo it exactly."""
    head = int(s.ring[0])
    size = s.window.shape[1]
    old0, old1, old2 = s.window[0, head], s.window[1, head], s.window[2, head]
    old_count = s.ring[1]
    s.window[0, head] = math.log(d)
    s.window[1, head] = dd
    s.window[2, head] = h
    s.ring[0] = (head + 1) % size
    s.ring[1] = min(s.ring[1] + 1.0, float(size))
    return head, old0, old1, old2, old_count


@helper
def window_pop(s, head, old0, old1, old2, old_count):
    """Undo the last :func:`window_push`."""
    s.window[0, head] = old0
    s.window[1, head] = old1
    s.window[2, head] = old2
    s.ring[0] = float(head)
    s.ring[1] = old_count


@loop
def _hc_predict(theta, d, dd):
    return hc_force(d, dd, theta[0], theta[1], theta[2])


@loop
def _window_export(buf, window, model):
    s, _ = unpack_window(buf, window)
    export_hc(model, s.theta[0], s.theta[1], s.theta[2])


GRADIENT, LEVENBERG_MARQUARDT = 0, 1  # the methods' codes, stored in the settings (``method``)


@occasional
def _bootstrap(s, g, count):
    """The data-driven start and gradient descent's scaling, from the samples in the window."""
    if g.given_start == 0.0 or s.changes[0] > 0.0:  # after a change, the data's start in any case
        s.theta[0], s.theta[1], s.theta[2] = first_guess(s.window[0], s.window[1], s.window[2],
                                                         count)
        project_hc(s.theta)
    if g.given_scale == 0.0:
        # centre and scale: ln c the mean ln d; each coordinate scaled by the inverse RMS of its
        # derivative at the start
        ln_c = 0.0
        for k in range(count):
            ln_c += s.window[0, k]
        ln_c /= count
        centre_n = math.exp(s.theta[2] * ln_c)
        j2 = s.g  # scratch: the squared derivatives summed
        j2[0] = j2[1] = j2[2] = 0.0
        for k in range(count):
            _, jK, jB, jn = hc_gradient_ln(s.window[0, k] - ln_c, s.window[1, k],
                                           s.theta[0] * centre_n, s.theta[1] * centre_n, s.theta[2])
            j2[0] += jK * jK
            j2[1] += jB * jB
            j2[2] += jn * jn
        for i in range(3):
            s.descent[i] = count / j2[i] if j2[i] > 0.0 else count / max(j2[0], 1e-300)
        s.descent[3] = ln_c
    s.ready[0] = 1.0
    s.stride[0], s.stride[1], s.stride[2] = 1.0, 0.0, float(count)


@occasional
def _adapt_stride(s):
    """Once the window has been refilled at the current stride: double or halve the stride by the
    spread of ln d in the window (module docstring)."""
    count = int(s.ring[1])
    mean = 0.0
    for k in range(count):
        mean += s.window[0, k]
    mean /= count
    var = 0.0
    for k in range(count):
        var += (s.window[0, k] - mean) ** 2
    spread = math.sqrt(var / count)
    if spread < SPREAD_LOW and s.stride[0] < STRIDE_MAX:
        s.stride[0] *= 2.0
    elif spread > SPREAD_HIGH and s.stride[0] > 1.0:
        s.stride[0] /= 2.0
    s.stride[2] = 0.0


@helper
def window_begin(s, g, d, dd, h):
    """Everything before a method's solve: the screen; while the bootstrap lasts, the sample only
    fills the window (module docstring); then the innovation test (``_base``; after a change the
    window starts again from this sample), the stride (a sample between the window's is tested
    and learned from, not stored). Returns ``(status, predicted, r2, solve)``: the method pushes
    the sample and solves only when ``solve``."""
    status = screen(d, dd, h)
    if status != USED:
        return status, skipped_prediction(status), 0.0, False
    if s.ready[0] == 0.0:
        # no estimate yet at first (NaN); starting again after a change, the last one predicts
        predicted = hc_force(d, dd, s.theta[0], s.theta[1], s.theta[2]) if s.changes[0] > 0.0 else math.nan
        window_push(s, d, dd, h)
        count = int(s.ring[1])
        if count >= min(BOOTSTRAP, s.window.shape[1]):
            # the spikes among the first samples dropped (they would set the scales), then
            # filling goes on until enough remain
            kept, dropped = drop_spikes(s.counts, s.spike_end, s.window[0], s.window[1], s.window[2],
                                        count, True)
            if kept == count:
                _bootstrap(s, g, count)
            else:
                s.ring[1] = float(kept)
                s.ring[0] = float(kept % s.window.shape[1])
            if dropped:
                return REJECTED, predicted, 0.0, False
        return USED, predicted, 0.0, False
    predicted = hc_force(d, dd, s.theta[0], s.theta[1], s.theta[2])
    if separated(s, predicted, h):  # the surface has left the probe: out of contact
        return OUT_OF_CONTACT, 0.0, 0.0, False
    r2 = (h - predicted) ** 2
    decision = gate(s, r2, 1e-12 * max(s.force_var[0], h * h))
    if decision == REJECT:
        return REJECTED, predicted, r2, False
    if decision == CHANGE:  # the material changed: start again from this sample, as at first
        learn(s, h - predicted, h * h, True)
        s.ring[0] = 0.0
        s.ring[1] = 0.0
        s.ready[0] = 0.0
        s.stride[0], s.stride[1], s.stride[2] = 1.0, 0.0, 0.0
        window_push(s, d, dd, h)
        return USED, predicted, r2, False
    s.stride[1] += 1.0
    if s.stride[1] < s.stride[0]:  # between the window's samples: tested, agrees, not stored
        learn(s, h - predicted, h * h, False)
        return USED, predicted, r2, False
    s.stride[1] = 0.0
    s.stride[2] += 1.0
    if s.stride[2] >= s.window.shape[1]:
        _adapt_stride(s)
    return USED, predicted, r2, True


@helper
def window_finish(s, h, r2, predicted, head, old0, old1, old2, old_count, saved0, saved1, saved2):
    """After a method's solve over the window (the sample pushed by :func:`window_push`, which
    returned ``head, old0, old1, old2, old_count``; the estimate before it ``saved``): project
    the estimate onto the plausibility box, or, if it is not finite, undo the solve and the push.
    Returns (status, predicted)."""
    if not project_hc(s.theta):
        s.theta[0], s.theta[1], s.theta[2] = saved0, saved1, saved2
        window_pop(s, head, old0, old1, old2, old_count)
        s.stride[1] = s.stride[0] - 1.0  # the next sample takes this one's place in the window
        s.stride[2] -= 1.0
        return REJECTED, predicted
    learn(s, h - predicted, h * h, False)
    return USED, predicted


class WindowEstimator(Estimator):
    """The Python side of the window: the state, the start, health. A method supplies
    ``_kernels``, its compiled ``(step, run)`` loops
    (:func:`~huntcrossley.estimators.loops.window_kernels`: ``step(buf, window, d, dd, h)``,
    ``run(buf, window, d, dd, h, theta_hist, predicted, status)``), and ``_settings``."""

    _kernels: tuple = ()
    parameter_names = ("K", "B", "n")
    figure = 2
    theta = ThetaField("The estimate [K, B, n]: a copy; assigning sets it.")

    _settings: dict = {}

    def _init_state(self):
        self._state = WINDOW_STATE.allocate(window=self.window_size)
        self._state.views.theta[:] = [1.0, 0.0, 1.5] if self.theta0 is None else self.theta0
        self._state.views.stride[0] = 1.0
        if self._scale2 is not None:
            self._state.views.descent[:] = [*self._scale2, 0.0]
        unused = dict.fromkeys(WINDOW_STATE.setting_names, 0.0)
        self._state.configure(**{**unused, **self._settings, "given_start": self.theta0 is not None,
                                 "given_scale": self._scale2 is not None})
        self._step = partial(self._kernels[0], self._state.buffer, self.window_size)
        self._export = partial(_window_export, self._state.buffer, self.window_size)

    @property
    def window(self):
        """The tapped delay line: rows ln d, dd, force; ``count`` columns in use (a ring)."""
        return self._state.views.window

    @property
    def window_stride(self):
        """The window takes every ``window_stride``-th sample (module docstring)."""
        return max(int(self._state.views.stride[0]), 1)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        self._kernels[1](self._state.buffer, self.window_size, d, dd, force, theta_hist, predicted, status)

    def _predict(self, d, dd):
        return _hc_predict(self._state.views.theta, d, dd)

    def _has_estimate(self):
        return self._state.views.ready[0] != 0.0

    identifies = True

    def _hc_information(self):
        """(K, B, n) and the information ``J^T J / sigma^2`` of the least squares over the window,
        ``sigma^2`` the window's residual variance (``sum r^2 / (count - 3)``); None before the
        first solve."""
        v = self._state.views
        count = int(v.ring[1])
        if v.ready[0] == 0.0 or count < 6:
            return None
        ln_d, dd, h = v.window[0, :count], v.window[1, :count], v.window[2, :count]
        K, B, n = v.theta
        dn = np.exp(n * ln_d)
        F = dn * (K + B * dd)
        J = np.stack([dn, dn * dd, F * ln_d], axis=1)
        sigma2 = max(float(np.sum((h - F) ** 2)) / (count - 3), 1e-24 * float(np.mean(h * h)), 1e-300)
        inflation = uncertainty.INFLATION.get(self.name, 1.0)
        return np.array([K, B, n]), J.T @ J / (sigma2 * inflation)

    def _excitation(self):
        v = self._state.views
        count = int(v.ring[1])
        if v.ready[0] == 0.0:
            first = min(BOOTSTRAP, self.window_size)
            return True, f"{count} samples in the window; the first solve needs {first}"
        if count < 3:
            return True, f"only {count} samples in the window since the material changed"
        ln_d, dd = v.window[0, :count], v.window[1, :count]
        K, B, n = v.theta
        ln_x = ln_d - ln_d.mean()  # centred, as the identifiability of n given K is judged
        dn = np.exp(n * ln_x)
        F = dn * (K + B * dd)
        J = np.stack([dn, dn * dd, F * ln_x], axis=1)
        norms = np.linalg.norm(J, axis=0)
        if np.any(norms == 0.0):
            which = ["the stiffness", "the damping (the rate is zero)", "the exponent"]
            return True, f"the window does not excite {which[int(np.argmin(norms))]}"
        smallest = float(np.linalg.eigvalsh((J / norms).T @ (J / norms))[0])
        if smallest < 1e-8:
            return True, (f"the {count} samples in the window do not determine K, B and n (the "
                          f"depth or the rate barely varies there); holding the estimate")
        return False, ""


def scale2_of(scale):
    """Gradient descent's given scaling ``[K, B, n]`` as squares, checked, or None."""
    if scale is None:
        return None
    scale = finite_array("scale", scale)
    if scale.shape != (3,) or np.any(scale <= 0):
        raise InputError("scale must be 3 positive numbers")
    return scale**2


def start_of(theta0):
    """A given start ``[K, B, n]`` checked, or None (the data's start)."""
    return None if theta0 is None else _theta0(theta0)

