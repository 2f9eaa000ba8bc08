"""Closed-loop simulations: the follower under GuAPE (section IV).

The device is integrated by the same explicit Euler step as the controller's filters, at the
control period, so that the swapping filter's identity holds to round-off (see ``guape``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._validate import InputError
from huntcrossley.experiments.scenarios import GUAPE, GuapeSetup
from huntcrossley.guape import GuAPE, GuapeGains
from huntcrossley.model.chebyshev import ChebyshevBasis
from huntcrossley.model.contact import HuntCrossley
from huntcrossley.plant import MassSpringDamper, euler_step

__all__ = ["ChebyshevEnvironment", "GuapeDiverged", "GuapeRun", "pd_since", "simulate_guape"]


class GuapeDiverged(FloatingPointError):
    """A GuAPE simulation whose state stopped being finite; ``run`` holds it up to there and
    ``time`` is when (s)."""

    def __init__(self, run, time, steps, step):
        self.run, self.time, self.steps, self.step = run, time, steps, step
        super().__init__(f"GuAPE diverged at t = {time:.4g} s, step {step} of {steps}: its state would "
                         "no longer be finite, so the closed loop is unstable with this setup and these "
                         "gains (the run up to there is this exception's .run)")

    def __reduce__(self):  # rebuilt from its fields (a sweep's worker hands it back pickled)
        return type(self), (self.run, self.time, self.steps, self.step)


@dataclass(frozen=True)
class ChebyshevEnvironment:
    """An environment whose force is exactly ``theta^T phi(d, dd)``: inside GuAPE's model class."""

    basis: ChebyshevBasis
    theta: np.ndarray

    def force(self, d, dd):
        """``theta^T phi(d, dd)`` (zero out of contact)."""
        return float(self.basis.force(self.theta, d, dd))


@dataclass
class GuapeRun:
    """Histories of one GuAPE simulation, one row per control period."""

    t: np.ndarray
    x: np.ndarray  # (N, 2) device position, velocity
    r: np.ndarray
    y_r: np.ndarray
    u: np.ndarray
    theta_hat: np.ndarray  # (N, p), before each step's update
    lambda_min: np.ndarray
    force: np.ndarray  # environment force
    force_hat: np.ndarray  # phi^T theta_hat
    theta_true: np.ndarray
    controller: GuAPE

    def summary(self, pd_tol=1e-8):
        """The numbers the CLI reports (force MSE and tracking over the second half)."""
        half = self.t >= self.t[-1] / 2
        q_r = self.controller._diagonals["q_r"]
        err = self.force_hat[half] - self.force[half]
        return {
            "theta_true": self.theta_true,
            "theta_hat": self.controller.theta.copy(),
            "force_mse": float(np.mean(err**2)),
            "tracking_rmse": float(np.sqrt(np.mean((self.x[:, 0] - self.y_r) ** 2))),
            "M_pd_since": pd_since(self.t, self.lambda_min, pd_tol),
            "lambda_min_final": float(self.lambda_min[-1]),
            "Q_rank": int(np.linalg.matrix_rank(self.controller.Q, tol=1e-8 * np.max(q_r))),
        }


def pd_since(t, lambda_min, tol=1e-8):
    """First time from which the smallest eigenvalue of M stays above ``tol`` (None if never)."""
    ok = np.asarray(lambda_min) > tol
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[min(bad[-1] + 1, len(t) - 1)])


def simulate_guape(setup: GuapeSetup = GUAPE, *, environment=None, gains=None, implicit=True,
                   monitor=True, theta0=None):
    """Simulate the follower tracking ``setup.command`` into an environment under GuAPE.

    Parameters
    ----------
    setup : GuapeSetup
    environment : object with ``force(d, dd)``, optional
        Default: the Hunt-Crossley material of ``setup``.
    gains : GuapeGains, optional
        Default: the paper's.
    implicit : bool
        Integrate theta_hat implicitly (False: the naive explicit step, which diverges).
    monitor : bool
        Record the smallest eigenvalue of M at each step.
    theta0 : array_like, optional
        Initial estimate; default ``setup.prior_scale`` x the projected theta.

    Returns
    -------
    GuapeRun

    Raises
    ------
    GuapeDiverged
        A ``FloatingPointError`` saying when the loop went unstable, holding the run up to there.
    """
    device = MassSpringDamper(setup.mass, setup.damping, setup.stiffness)
    basis = ChebyshevBasis(terms=setup.terms, n_delta=setup.n_delta)
    material = HuntCrossley(setup.K, setup.B, setup.n)
    theta_true = basis.project(material)
    env = environment if environment is not None else material
    if not callable(getattr(env, "force", None)):
        raise InputError(f"environment must have a force(d, dd) method, got {type(env).__name__}")
    if theta0 is None:
        theta0 = setup.prior_scale * theta_true
    ctrl = GuAPE(device.a1, device.a2, device.b, basis=basis, x_e=setup.x_e, theta0=theta0,
                 gains=gains or GuapeGains(), dt=setup.dt, implicit=implicit)
    steps = int(round(setup.duration / setup.dt))
    t = np.arange(steps) * setup.dt
    r = setup.command(t)
    x = np.zeros(2)
    ctrl.reset(x)
    hist = {k: np.empty(steps) for k in ("u", "y_r", "lambda_min", "force", "force_hat")}
    xs = np.empty((steps, 2))
    thetas = np.empty((steps, basis.size))
    def run_until(k):
        return GuapeRun(t=t[:k], x=xs[:k], r=r[:k], theta_hat=thetas[:k], theta_true=theta_true,
                        controller=ctrl, **{name: h[:k] for name, h in hist.items()})

    for k in range(steps):
        xs[k] = x
        thetas[k] = ctrl.theta
        f = env.force(x[0] - setup.x_e, x[1])
        try:
            u = ctrl.step(x, r[k], monitor=monitor)
        except FloatingPointError:
            raise GuapeDiverged(run_until(k), float(t[k]), steps, k + 1) from None
        hist["u"][k], hist["y_r"][k], hist["lambda_min"][k], hist["force_hat"][k] = (
            u, ctrl.out[3], ctrl.out[4], ctrl.out[5])
        hist["force"][k] = f
        euler_step(x, device.a1, device.a2, device.b, u, f, setup.dt)
        if not (math.isfinite(x[0]) and math.isfinite(x[1])):  # the device, beyond what floats hold
            raise GuapeDiverged(run_until(k + 1), float(t[k]), steps, k + 1)
    return run_until(steps)
