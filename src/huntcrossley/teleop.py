"""Time-delayed teleoperation with a Smith-predictor master (paper sections V-VI, SPEC.md 5).

Each control period, in this order:

1. follower: tracks the master position sent ``D_f`` samples ago with GuAPE (``guape_step``) in
   contact with the Hunt-Crossley environment, and sends back its estimate theta_hat, the measured
   contact force and a *ready* flag, latched once the RMS error between its estimated and measured
   force over the last ``handover_window`` s (all in contact) is under ``handover_tol``;
2. master: renders at once, from its own position, the model force
   ``F = a F2 + (1 - a) F1`` with ``F1 = theta_1^T phi`` (the a-priori set) and ``F2 = theta_2^T phi``
   (the newest estimate received, ``D_b`` samples old), where ``a`` is the paper's sigmoid
   ``1 - 1 / (1 + exp(gamma (t - beta)))``, ``beta`` set ``beta_offset`` after the ready flag arrives;
   the user force and the rendered force drive the master device.

Deviation (one line): ``a`` is renormalised to ``(a - a_0) / (1 - a_0)``, ``a_0`` its value when the
hand-over starts, so the rendered force is continuous there (the raw sigmoid would jump by
``a_0 (F2 - F1)``).

The "corrected" Smith output ``F + F_e(t - D_b) - F(t - D_f - D_b)`` (measured minus modelled force
one round trip back) is computed for comparison; like the paper, only the model force is rendered.

The channels are exact to the sample: the recorded histories are the delay lines. The whole loop is
compiled, allocation-free (``huntcrossley._compile.loop``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._compile import helper, loop
from huntcrossley.chebyshev import ChebyshevBasis, fill_regressor
from huntcrossley.contact import HuntCrossley
from huntcrossley.guape import GuapeGains, guape_step, guape_workspace, reference_model
from huntcrossley.plant import MassSpringDamper, euler_step
from huntcrossley.scenarios import TELEOP, TeleopSetup

__all__ = ["TeleopRun", "simulate_teleop"]

# columns of the per-step signal record
SIGNALS = ("t", "x_m", "v_m", "x_f", "v_f", "r", "F_u", "F_render", "F_corrected", "F_e",
           "F_env_master", "alpha", "F_hat_follower", "lambda_min", "u_f", "F1", "F2")
COL = {name: i for i, name in enumerate(SIGNALS)}


@helper
def _hc(d, dd, K, B, n):
    if not d > 0.0:
        return 0.0
    return max(d**n * (K + B * dd), 0.0)  # a surface cannot pull


@loop
def _teleop_loop(steps, dt, d_fwd, d_bwd, a1, a2, b, x_e, K, B, n, n_delta, terms, user_bias,
                 user_amp, user_omega, theta1, tol, window, gamma, beta_offset, c1, c2, A_r, B_r,
                 gains, monitor, xr, xhat, W, eps, Q, psi, theta, sig, theta_sent, ready_sent, ws,
                 scratch, in_contact):
    p = theta.shape[0]
    xm = scratch[0:2]
    xf = scratch[2:4]
    out = scratch[4:10]
    phi = scratch[10:10 + p]
    err_sq = scratch[10 + p:]  # the last window's squared force errors, kept with running sums
    err_sum = 0.0
    contacts = 0
    ready = False
    started = False
    t_start = 0.0
    beta = 0.0
    alpha0 = 0.0
    for k in range(steps):
        t = k * dt
        sig[k, 0] = t
        sig[k, 1] = xm[0]
        sig[k, 2] = xm[1]
        sig[k, 3] = xf[0]
        sig[k, 4] = xf[1]
        # --- follower -----------------------------------------------------------------------
        r = sig[k - d_fwd, 1] if k >= d_fwd else sig[0, 1]
        fe = _hc(xf[0] - x_e, xf[1], K, B, n)
        if not guape_step(xr, xhat, W, eps, Q, psi, theta, xf, r, dt, a1, a2, b, c1, c2, A_r, B_r,
                          x_e, n_delta, terms, gains, True, monitor, out, ws):
            return k  # diverged: the record ends here
        slot = k % window
        e2 = (out[5] - fe) ** 2
        touching = xf[0] > x_e
        err_sum += e2 - err_sq[slot]
        contacts += int(touching) - int(in_contact[slot])
        err_sq[slot] = e2
        in_contact[slot] = touching
        if not ready and k >= window - 1 and contacts == window:
            ready = math.sqrt(max(err_sum, 0.0) / window) < tol
        for i in range(p):
            theta_sent[k, i] = theta[i]
        ready_sent[k] = ready
        sig[k, 5] = r
        sig[k, 9] = fe
        sig[k, 12] = out[5]
        sig[k, 13] = out[4]
        sig[k, 14] = out[0]
        euler_step(xf, a1, a2, b, out[0], fe, dt)
        # --- master -------------------------------------------------------------------------
        kb = k - d_bwd
        if kb >= 0 and ready_sent[kb] and not started:
            started = True
            t_start = t
            beta = t + beta_offset
            alpha0 = 1.0 - 1.0 / (1.0 + math.exp(gamma * (t_start - beta)))
        alpha = 0.0
        if started:
            raw = 1.0 - 1.0 / (1.0 + math.exp(gamma * (t - beta)))
            alpha = (raw - alpha0) / (1.0 - alpha0)
        fill_regressor(phi, xm[0] - x_e, xm[1], n_delta, terms)
        f1 = 0.0
        f2 = 0.0
        for i in range(p):
            f1 += phi[i] * theta1[i]
            if kb >= 0:
                f2 += phi[i] * theta_sent[kb, i]
        if kb < 0:
            f2 = f1
        f_render = alpha * f2 + (1.0 - alpha) * f1
        # Smith correction: measured force received now minus the model force one round trip back
        sig[k, 7] = f_render
        kr = k - d_fwd - d_bwd
        sig[k, 8] = f_render + (sig[kb, 9] - sig[kr, 7] if kr >= 0 else 0.0)
        fu = user_bias + user_amp * math.sin(user_omega * t)
        sig[k, 6] = fu
        sig[k, 10] = _hc(xm[0] - x_e, xm[1], K, B, n)
        sig[k, 11] = alpha
        sig[k, 15] = f1
        sig[k, 16] = f2
        euler_step(xm, a1, a2, b, fu, f_render, dt)
    return steps


@dataclass
class TeleopRun:
    """Signals of one teleoperation run (columns :data:`SIGNALS`) and the estimates sent back."""

    setup: TeleopSetup
    gains: GuapeGains
    signals: np.ndarray
    theta_hat: np.ndarray  # (N, p): the follower's estimate after each step
    theta_true: np.ndarray
    theta_prior: np.ndarray
    completed: bool

    def __getattr__(self, name):
        if name in COL:
            return self.signals[:, COL[name]]
        raise AttributeError(name)

    @property
    def handover_start(self):
        """Time the hand-over began at the master (None if it never did)."""
        idx = np.flatnonzero(self.alpha > 0)
        return float(self.t[idx[0] - 1]) if idx.size else None

    @property
    def switch_time(self):
        """Sigmoid midpoint beta: when the blend is half way (None if never)."""
        start = self.handover_start
        return None if start is None else start + self.setup.beta_offset

    def summary(self):
        """The numbers the CLI reports; MSEs are taken once the blend is complete (alpha > 0.99).

        ``force_mse`` is the rendered force against the environment's at the master's position;
        ``follower_force_mse`` the follower's estimate against the measured contact force;
        ``final_estimate_force_mse`` the final estimate, held fixed, over the master's states.
        """
        done = self.alpha > 0.99
        contact = self.x_f > self.setup.x_e
        result = {
            "rtt": self.setup.rtt,
            "forgetting": self.gains.forgetting,
            "theta_true": self.theta_true,
            "theta_prior": self.theta_prior,
            "theta_hat": self.theta_hat[-1],
            "switch_time": self.switch_time,
            "handover_start": self.handover_start,
            "force_mse": _mse(self.F_render[done] - self.F_env_master[done]),
            "force_mse_corrected": _mse(self.F_corrected[done] - self.F_env_master[done]),
            "follower_force_mse": _mse((self.F_hat_follower - self.F_e)[done & contact]),
            "final_estimate_force_mse": self._final_estimate_mse(done),
            "tracking_rmse": float(np.sqrt(np.mean((self.x_f - self.r) ** 2))),
            **self._render_rates(),
            "completed": self.completed,
        }
        lam = self.lambda_min[np.isfinite(self.lambda_min)]
        result["lambda_min_final"] = float(lam[-1]) if lam.size else None
        return result

    def _final_estimate_mse(self, done):
        """MSE of the last estimate, held fixed, over the master's states after the hand-over."""
        if not done.any():
            return None
        basis = ChebyshevBasis(terms=self.setup.terms, n_delta=self.setup.n_delta)
        f = basis.force(self.theta_hat[-1], self.x_m[done] - self.setup.x_e, self.v_m[done])
        return _mse(f - self.F_env_master[done])

    def _render_rates(self):
        """Largest rate of the rendered force (N/s) during the hand-over (from its start to
        ``2 beta_offset + 8 / gamma`` later) and over the final 2 s, for comparison."""
        rate = np.abs(np.diff(self.F_render)) / self.setup.dt
        t = self.t[1:]
        start = self.handover_start
        out = {"handover_max_rate": None,
               "final_max_rate": float(rate[t >= t[-1] - 2.0].max()) if rate.size else None}
        if start is not None:
            span = (t >= start) & (t <= start + 2 * self.setup.beta_offset + 8 / self.setup.gamma)
            out["handover_max_rate"] = float(rate[span].max())
        return out


def _mse(err):
    return float(np.mean(err**2)) if err.size else None


def simulate_teleop(setup: TeleopSetup = TELEOP, *, gains=None, monitor=True):
    """Simulate the section VI teleoperator (module docstring).

    Parameters
    ----------
    setup : TeleopSetup
    gains : GuapeGains, optional
        The follower's GuAPE gains (default: the paper's, with ``setup``'s c1, c2, reference and
        forgetting).
    monitor : bool
        Record the smallest eigenvalue of M at each step (costs an eigen-decomposition per step).

    Returns
    -------
    TeleopRun
    """
    device = MassSpringDamper(setup.mass, setup.damping, setup.stiffness)
    basis = ChebyshevBasis(terms=setup.terms, n_delta=setup.n_delta)
    theta_true = basis.project(HuntCrossley(setup.K, setup.B, setup.n))
    theta_prior = setup.prior_scale * theta_true
    gains = gains or GuapeGains(c1=setup.c1, c2=setup.c2, omega=setup.reference_omega,
                                forgetting=setup.forgetting)
    g = gains.diagonals(basis.size)
    A_r, B_r = reference_model(gains.omega, gains.zeta)
    steps = int(round(setup.duration / setup.dt))
    p = basis.size
    sig = np.full((steps, len(SIGNALS)), np.nan)
    theta_sent = np.empty((steps, p))
    ready_sent = np.zeros(steps, dtype=np.bool_)
    state = (np.zeros(2), np.zeros(2), np.zeros((2, p)), np.zeros(2), np.zeros((p, p)), np.zeros(p),
             theta_prior.copy())
    d_fwd, d_bwd = setup.delays
    window = int(round(setup.handover_window / setup.dt))
    done = _teleop_loop(steps, setup.dt, d_fwd, d_bwd, device.a1, device.a2, device.b, setup.x_e,
                        setup.K, setup.B, setup.n, basis.n_delta, basis.terms, setup.user_bias,
                        setup.user_amplitude, setup.user_omega, theta_prior, setup.handover_tol,
                        window, setup.gamma, setup.beta_offset, gains.c1, gains.c2, A_r, B_r, g,
                        monitor, *state, sig, theta_sent, ready_sent, guape_workspace(p),
                        np.zeros(10 + p + window), np.zeros(window, dtype=np.bool_))
    return TeleopRun(setup=setup, gains=gains, signals=sig[:done], theta_hat=theta_sent[:done],
                     theta_true=theta_true, theta_prior=theta_prior, completed=done == steps)
