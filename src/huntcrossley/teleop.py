"""Time-delayed teleoperation with a Smith-predictor master (paper sections V-VI).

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

from huntcrossley._compile import helper, loop, static_size
from huntcrossley._model import hc_force
from huntcrossley._state import Layout
from huntcrossley.chebyshev import ChebyshevBasis, fill_regressor
from huntcrossley.contact import HuntCrossley
from huntcrossley.guape import GuAPE, GuapeGains, guape_step, unpack_guape
from huntcrossley.plant import MassSpringDamper, euler_step
from huntcrossley.scenarios import TELEOP, TeleopSetup

__all__ = ["SIGNALS", "TeleopRun", "simulate_teleop"]

# columns of the per-step signal record
SIGNALS = ("t", "x_m", "v_m", "x_f", "v_f", "r", "F_u", "F_render", "F_corrected", "F_e",
           "F_env_master", "alpha", "F_hat_follower", "lambda_min", "u_f", "F1", "F2")
COL = {name: i for i, name in enumerate(SIGNALS)}
(T, X_M, V_M, X_F, V_F, R, F_U, F_RENDER, F_CORRECTED, F_E, F_ENV_MASTER, ALPHA, F_HAT_FOLLOWER,
 LAMBDA_MIN, U_F, F1, F2) = range(len(SIGNALS))

#: the teleoperator's own state (the follower's GuAPE has its own): both devices, the a-priori
#: parameters, the follower's last ``window`` squared force errors and contact flags (kept with
#: running sums for the hand-over criterion), and the master's regressor
TELEOP_STATE = Layout(
    "TeleopState", __name__,
    x_m=(2,), x_f=(2,), theta_prior=("p",), err_sq=("window",), in_contact=("window",), phi=("p",),
    scratch=("phi",),
    settings=("dt", "d_fwd", "d_bwd", "a1", "a2", "b", "x_e", "K", "B", "n", "n_delta", "terms",
              "user_bias", "user_amplitude", "user_omega", "tol", "gamma", "beta_offset"),
)
unpack_teleop = TELEOP_STATE.unpack


@helper
def _environment_force(d, dd, K, B, n):
    """The Hunt-Crossley environment (eq. (1)); a surface cannot pull."""
    return max(hc_force(d, dd, K, B, n), 0.0)


@loop
def _teleop_loop(steps, buf, size, window, guape_buf, monitor, sig, theta_sent, ready_sent):
    p = len(size)
    s, g = unpack_teleop(buf, p, window)
    f, fg = unpack_guape(guape_buf, p)
    d_fwd, d_bwd = int(g.d_fwd), int(g.d_bwd)
    terms = int(g.terms)
    err_sum = 0.0
    contacts = 0
    ready = False
    started = False
    beta = 0.0
    alpha0 = 0.0
    for k in range(steps):
        t = k * g.dt
        sig[k, T] = t
        sig[k, X_M] = s.x_m[0]
        sig[k, V_M] = s.x_m[1]
        sig[k, X_F] = s.x_f[0]
        sig[k, V_F] = s.x_f[1]
        # --- follower: track the master position sent d_fwd samples ago ---------------------
        r = sig[k - d_fwd, X_M] if k >= d_fwd else sig[0, X_M]
        fe = _environment_force(s.x_f[0] - g.x_e, s.x_f[1], g.K, g.B, g.n)
        if not guape_step(f, fg, s.x_f[0], s.x_f[1], r, monitor, p):
            return k  # diverged: the record ends here
        # the hand-over criterion: RMS force error over the last window, all in contact
        slot = k % window
        e2 = (f.out[5] - fe) ** 2
        touching = s.x_f[0] > g.x_e
        err_sum += e2 - s.err_sq[slot]
        contacts += int(touching) - int(s.in_contact[slot] != 0.0)
        s.err_sq[slot] = e2
        s.in_contact[slot] = 1.0 if touching else 0.0
        if not ready and k >= window - 1 and contacts == window:
            ready = math.sqrt(max(err_sum, 0.0) / window) < g.tol
        for i in range(p):
            theta_sent[k, i] = f.theta[i]
        ready_sent[k] = ready
        sig[k, R] = r
        sig[k, F_E] = fe
        sig[k, F_HAT_FOLLOWER] = f.out[5]
        sig[k, LAMBDA_MIN] = f.out[4]
        sig[k, U_F] = f.out[0]
        euler_step(s.x_f, g.a1, g.a2, g.b, f.out[0], fe, g.dt)
        # --- master: the Smith model with the estimate received d_bwd samples late ------------
        kb = k - d_bwd
        if kb >= 0 and ready_sent[kb] and not started:
            started = True
            beta = t + g.beta_offset
            alpha0 = 1.0 - 1.0 / (1.0 + math.exp(g.gamma * (t - beta)))
        alpha = 0.0
        if started:
            raw = 1.0 - 1.0 / (1.0 + math.exp(g.gamma * (t - beta)))
            alpha = (raw - alpha0) / (1.0 - alpha0)
        fill_regressor(s.phi, s.x_m[0] - g.x_e, s.x_m[1], g.n_delta, terms)
        f1 = 0.0
        f2 = 0.0
        for i in range(p):
            f1 += s.phi[i] * s.theta_prior[i]
            if kb >= 0:
                f2 += s.phi[i] * theta_sent[kb, i]
        if kb < 0:
            f2 = f1
        f_render = alpha * f2 + (1.0 - alpha) * f1
        # Smith correction: measured force received now minus the model force one round trip back
        sig[k, F_RENDER] = f_render
        kr = k - d_fwd - d_bwd
        sig[k, F_CORRECTED] = f_render + (sig[kb, F_E] - sig[kr, F_RENDER] if kr >= 0 else 0.0)
        fu = g.user_bias + g.user_amplitude * math.sin(g.user_omega * t)
        sig[k, F_U] = fu
        sig[k, F_ENV_MASTER] = _environment_force(s.x_m[0] - g.x_e, s.x_m[1], g.K, g.B, g.n)
        sig[k, ALPHA] = alpha
        sig[k, F1] = f1
        sig[k, F2] = f2
        euler_step(s.x_m, g.a1, g.a2, g.b, fu, f_render, g.dt)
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
    follower = GuAPE(device.a1, device.a2, device.b, basis=basis, x_e=setup.x_e, theta0=theta_prior,
                     gains=gains, dt=setup.dt)
    steps = int(round(setup.duration / setup.dt))
    p = basis.size
    window = int(round(setup.handover_window / setup.dt))
    state = TELEOP_STATE.allocate(p=p, window=window)
    state.views.theta_prior[:] = theta_prior
    d_fwd, d_bwd = setup.delays
    state.configure(dt=setup.dt, d_fwd=d_fwd, d_bwd=d_bwd, a1=device.a1, a2=device.a2, b=device.b,
                    x_e=setup.x_e, K=setup.K, B=setup.B, n=setup.n, n_delta=basis.n_delta,
                    terms=basis.terms, user_bias=setup.user_bias, user_amplitude=setup.user_amplitude,
                    user_omega=setup.user_omega, tol=setup.handover_tol, gamma=setup.gamma,
                    beta_offset=setup.beta_offset)
    sig = np.full((steps, len(SIGNALS)), np.nan)
    theta_sent = np.empty((steps, p))
    ready_sent = np.zeros(steps, dtype=np.bool_)
    done = _teleop_loop(steps, state.buffer, static_size(p), window, follower.buffer, monitor, sig,
                        theta_sent, ready_sent)
    return TeleopRun(setup=setup, gains=gains, signals=sig[:done], theta_hat=theta_sent[:done],
                     theta_true=theta_true, theta_prior=theta_prior, completed=done == steps)
