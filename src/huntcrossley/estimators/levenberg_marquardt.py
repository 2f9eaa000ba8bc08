"""Mini-batch Levenberg-Marquardt on the Hunt-Crossley law over a tapped delay line (paper section
III, Table I; the paper used MATLAB's lsqnonlin), and the same solver over a whole record.

Each in-contact sample enters the window of the last samples (:mod:`~huntcrossley.estimators.window`,
the paper's remedy for LM); the nonlinear least squares problem
``min_theta sum_k (d_k^n (K + B dd_k) - h_k)^2`` (eq. (1)) over the window is then solved by
:func:`lm_solve`, warm-started from the previous estimate: the normal equations
``(J^T J + mu diag(J^T J)) step = -J^T r`` (Marquardt's diagonal scaling), the damping ``mu``
updated by Nielsen's rule from the ratio of the actual to the predicted reduction.
:func:`fit_least_squares` and :func:`window_solver` run the same solver over whole arrays.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from huntcrossley._compile import helper, loop, occasional
from huntcrossley._validate import InputError, nonnegative, positive, positive_int
from huntcrossley.estimators._base import register
from huntcrossley.estimators.loops import window_kernels
from huntcrossley.estimators.window import (
    LEVENBERG_MARQUARDT,
    WINDOW_STATE,
    WindowEstimator,
    start_of,
    unpack_window,
)
from huntcrossley.linalg import cholesky, cholesky_solve
from huntcrossley.model.law import hc_gradient_ln

__all__ = ["LMScratch", "LM_FTOL", "LM_TAU", "MiniBatchLM", "fit_least_squares", "lm_solve",
           "window_solver"]

#: Levenberg-Marquardt: initial damping factor (Nielsen's tau) and relative-reduction tolerance
LM_TAU, LM_FTOL = 1e-3, 1e-12

#: the scratch lm_solve needs: every caller passes one (so that lm_solve is compiled once), from
#: its state's fields whatever their names
LMScratch = collections.namedtuple("LMScratch", ["A", "A_trial", "M", "L", "g", "g_trial", "rhs",
                                                 "step", "trial"], module=__name__)



@helper
def _scratch(s):
    """The :data:`LMScratch` of a window state."""
    return LMScratch(s.A, s.A_trial, s.M, s.L, s.g, s.g_trial, s.rhs, s.step, s.trial)


@helper
def _lm_normal(theta, ln_d, dd, h, count, A, g):
    """Cost ``sum r^2`` of ``r = F - h`` over the window, with ``A = J^T J`` and ``g = J^T r``."""
    cost = g0 = g1 = g2 = a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    K, B, n = theta[0], theta[1], theta[2]
    for k in range(count):
        F, j0, j1, j2 = hc_gradient_ln(ln_d[k], dd[k], K, B, n)
        r = F - h[k]
        cost += r * r
        g0 += j0 * r
        g1 += j1 * r
        g2 += j2 * r
        a00 += j0 * j0
        a01 += j0 * j1
        a02 += j0 * j2
        a11 += j1 * j1
        a12 += j1 * j2
        a22 += j2 * j2
    g[0], g[1], g[2] = g0, g1, g2
    A[0, 0], A[0, 1], A[0, 2] = a00, a01, a02
    A[1, 0], A[1, 1], A[1, 2] = a01, a11, a12
    A[2, 0], A[2, 1], A[2, 2] = a02, a12, a22
    return cost


@helper
def _raise_damping(mu, nu, A, tau):
    if mu == 0.0:
        return tau * max(A[0, 0], A[1, 1], A[2, 2]), 2.0
    return mu * nu, nu * 2.0


@occasional
def lm_solve(theta, ln_d, dd, h, count, max_iter, xtol, gtol, tau, ftol, w):
    """Levenberg-Marquardt (Marquardt's diagonal scaling, Nielsen's damping update) in place; the
    paper's mini-batch LM (section III; lsqnonlin in the paper).

    The damping starts at zero (the Gauss-Newton step, right for a warm start) and is raised to
    ``tau max diag(J^T J)`` at the first step that fails to reduce the cost. An undamped step whose
    predicted reduction is below ``ftol`` times the cost is taken and ends the solve.

    Minimises ``sum_k (d_k^n (K + B dd_k) - h_k)^2`` over the first ``count`` samples, from
    ``theta``. Stops when the step is below ``xtol (|theta| + xtol)``, ``|g|_inf < gtol`` or the
    predicted reduction below ``ftol`` (relative). ``w`` holds the scratch (an :data:`LMScratch`).
    Returns the number of iterations; ``theta`` is left unchanged if no step reduced the cost.

    Compiled once and called by every solver (the mini-batch step, the batch fit, the filters'
    start), not inlined into each: a call around a solve over a window costs nothing measurable.
    """
    A, g = w.A, w.g
    mu = 0.0  # warm-started: try the Gauss-Newton step first (Moré's LM allows a zero parameter)
    nu = 2.0
    cost = _lm_normal(theta, ln_d, dd, h, count, A, g)
    it = 0
    while it < max_iter:
        it += 1
        gmax = max(abs(g[0]), abs(g[1]), abs(g[2]))
        if not gmax > gtol:
            break
        for i in range(3):
            for j in range(3):
                w.M[i, j] = A[i, j]
            w.M[i, i] += mu * max(A[i, i], 1e-300)
            w.rhs[i] = -g[i]
        if not cholesky(w.M, w.L):
            mu, nu = _raise_damping(mu, nu, A, tau)
            continue
        cholesky_solve(w.L, w.rhs, w.step)
        small = True
        for i in range(3):
            w.trial[i] = theta[i] + w.step[i]
            if abs(w.step[i]) > xtol * (abs(theta[i]) + xtol):
                small = False
        # reduction the linear model predicts (cost = sum r^2, so no 1/2)
        predicted_red = 0.0
        for i in range(3):
            predicted_red += w.step[i] * (mu * max(A[i, i], 1e-300) * w.step[i] - g[i])
        if mu == 0.0 and 0.0 <= predicted_red <= ftol * cost:
            # a Gauss-Newton step that promises no relative reduction above ftol: converged; take
            # it without paying for another pass over the window
            for i in range(3):
                theta[i] = w.trial[i]
            break
        # the normal equations at the trial come in the same pass as its cost, ready if accepted
        new_cost = _lm_normal(w.trial, ln_d, dd, h, count, w.A_trial, w.g_trial)
        if new_cost < cost and predicted_red > 0.0:
            rho = (cost - new_cost) / predicted_red
            cost = new_cost
            for i in range(3):
                theta[i] = w.trial[i]
                g[i] = w.g_trial[i]
                for j in range(3):
                    A[i, j] = w.A_trial[i, j]
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
        else:
            mu, nu = _raise_damping(mu, nu, A, tau)
        if small or not math.isfinite(mu) or mu > 1e300:
            break  # the step is below round-off of theta: converged (accepted or not)
    return it


@loop
def _lm_fit(theta, ln_d, dd, h, max_iter, xtol, gtol, work):
    return lm_solve(theta, ln_d, dd, h, ln_d.shape[0], max_iter, xtol, gtol, LM_TAU, LM_FTOL,
                    _scratch(unpack_window(work, 0)[0]))


def window_solver(*, max_iter=50, xtol=1e-10, gtol=1e-14):
    """A reusable :func:`lm_solve` over whole arrays, with its scratch allocated once:
    ``solve(theta, ln_d, dd, h)`` updates ``theta`` in place and returns the iterations taken
    (``ln_d`` is the log of the depth; every sample in contact)."""
    work = WINDOW_STATE.allocate(window=0).buffer

    def solve(theta, ln_d, dd, h):
        ln_d, dd, h = (np.ascontiguousarray(x, dtype=float) for x in (ln_d, dd, h))  # one signature
        return _lm_fit(theta, ln_d, dd, h, int(max_iter), float(xtol), float(gtol), work)

    return solve


def fit_least_squares(theta0, d, dd, h, *, max_iter=500, xtol=1e-13, gtol=0.0):
    """Least squares of the law over a whole record by :func:`lm_solve` (all samples in contact).

    Parameters
    ----------
    theta0 : sequence of 3 floats
        Start [K, B, n].
    d, dd, h : array_like
        Depth (m, all > 0), rate (m/s), force (N).
    max_iter : int
        Iterations at most.
    xtol, gtol : float
        Stopping tolerances (relative step, gradient), as :func:`lm_solve`.

    Returns
    -------
    ndarray, shape (3,)
        [K, B, n] at the solution (the start if no step reduced the cost).
    """
    theta = np.array(theta0, dtype=float)
    solve = window_solver(max_iter=max_iter, xtol=xtol, gtol=gtol)
    solve(theta, np.log(np.ascontiguousarray(d, dtype=float)), np.ascontiguousarray(dd, dtype=float),
          np.ascontiguousarray(h, dtype=float))
    return theta



@helper
def _solve(s, g, count):
    """Levenberg-Marquardt (:func:`lm_solve`) over the window's first ``count`` samples, from the
    current estimate, once the window holds ``min_samples``."""
    if count >= g.min_samples:
        lm_solve(s.theta, s.window[0], s.window[1], s.window[2], count, int(g.max_iter), g.xtol,
                 g.gtol, g.tau, g.ftol, _scratch(s))


_KERNELS = window_kernels(_solve, module=__name__, name="MiniBatchLM")


@register
class MiniBatchLM(WindowEstimator):
    """Mini-batch Levenberg-Marquardt over a tapped delay line (paper III, Table I).

    Each in-contact sample enters a window of the last ``window`` samples; the nonlinear least
    squares problem ``min sum (K d^n + B d^n dd - h)^2`` over that window is then solved by
    :func:`lm_solve`, warm-started from the previous estimate (the paper used MATLAB's lsqnonlin).

    Parameters
    ----------
    theta0 : sequence of 3 floats, optional
        Initial [K, B, n]; by default from the first samples (module docstring).
    window : int
        Tapped-delay-line length (paper: 500).
    min_samples : int
        Samples needed before the first solve (at least 3).
    max_iter : int
        LM iterations per solve.
    xtol, gtol : float
        Stopping tolerances (relative step, gradient).
    strict : bool
        Raise on non-finite or out-of-contact samples instead of skipping them.
    """

    name = "lm"
    description = "Levenberg-Marquardt on the HC law over a 500-sample tapped delay line"
    paper_row = "Mini Batch LM"
    study_note = "same method; the paper's noise is unknown"
    _scale2 = None
    _kernels = _KERNELS

    def __init__(self, *, theta0=None, window=500, min_samples=10, max_iter=50, xtol=1e-10,
                 gtol=1e-14, strict=False):
        self.theta0 = start_of(theta0)
        self.window_size = positive_int("window", window)
        self.min_samples = max(3, positive_int("min_samples", min_samples))
        if self.min_samples > self.window_size:
            raise InputError(f"min_samples ({self.min_samples}) exceeds the window ({self.window_size} "
                             "samples): the window would never hold enough to solve")
        self.max_iter = positive_int("max_iter", max_iter)
        self.xtol = positive("xtol", xtol)
        self.gtol = nonnegative("gtol", gtol)
        self._settings = {"method": LEVENBERG_MARQUARDT, "min_samples": self.min_samples,
                          "max_iter": self.max_iter, "xtol": self.xtol, "gtol": self.gtol,
                          "tau": LM_TAU, "ftol": LM_FTOL}
        super().__init__(strict=strict)
