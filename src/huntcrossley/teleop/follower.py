"""The follower: the remote device, its controller and its estimator (sections IV and VI).

Each control period the follower keeps the newest forward packet (:func:`follower_receive`) and
tracks the position in it, ``r`` (its own start position until the first arrives), in contact
with the environment, whose force ``F_e`` it measures; then it sends back a packet with its
estimate as a model vector, the measured force and the *ready* flag (:func:`follower_emit`).

The flag is latched once the RMS error between the estimated and the measured force over the
last ``handover_window`` s, all of them in contact, is under ``handover_tol`` (section V's
criterion); the estimated force is the one the estimate gave *before* the period's update.

Two controllers:

GuAPE (the paper, :func:`follower_guape_step`)
    adaptive backstepping with the swapping filter and data accumulation of section IV
    (:func:`huntcrossley.guape.guape_step`), whose theta_hat is the estimate sent back, as a
    Chebyshev model.
baseline, for any registered estimator (:func:`follower_baseline_step`)
    GuAPE's own tracking law with the adaptation taken out: the same reference model
    ``xr' = A_r xr + B_r r``, errors ``z1 = x1 - y_r``, ``z2 = x2 - (-c1 z1 + y_r')`` and control
    ``u = (1/b)(-z1 - c2 z2 + a1 x1 + a2 x2 + b F_e - c1 x2 + c1 y_r' + y_r'')``, the force
    compensated the one the follower measures. It gives ``z1' = z2 - c1 z1``,
    ``z2' = -z1 - c2 z2``, the closed loop GuAPE has once its estimate is right, so the devices
    move alike for every estimator, and the estimators differ in what they estimate and how fast
    (the model the master renders, the hand-over), not in how the follower is driven. The
    estimator's prediction is not fed back: used as the compensation, its error in a direction
    the data do not excite (the rate coefficients, while the push is quasi-static) is a loop gain
    with no bound: on a stiff rubber pressed quasi-statically ``chebyshev_kf``'s model has a
    velocity gain ``b dt |dF_hat/dv|`` past 2 at the follower's state, beyond which an explicitly
    stepped velocity feedback is unstable (``benchmarks/teleop_cases.py --group controller``). The
    estimator is fed the measured depth ``x1 - x_e``, rate ``x2`` and force, through its compiled
    ``step_kernel``; its prediction (before the sample's update) is the hand-over criterion's
    estimated force; its ``model_kernel`` writes the model sent back.

The functions are the component's compiled steps; the offline loop calls them, and
:class:`Follower` calls the same steps from Python, as a live process does.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop
from huntcrossley._state import Layout
from huntcrossley.guape import guape_buffer_step, reference_model, unpack_guape
from huntcrossley.model.vector import MODEL_CHEBYSHEV, MODEL_HEADER
from huntcrossley.plant import euler_step
from huntcrossley.teleop.environment import contact_force
from huntcrossley.teleop.packets import (
    B_ECHO,
    B_FORCE,
    B_MODEL,
    B_READY,
    B_V,
    B_X,
    F_X,
    SEND_TIME,
    SEQ,
)
from huntcrossley.teleop.signals import (
    AGE_FWD,
    F_E,
    F_HAT_FOLLOWER,
    LAMBDA_MIN,
    SURFACE,
    U_F,
    V_F,
    X_F,
    R,
)

__all__ = ["BASELINE_STATE", "FOLLOWER_STATE", "Follower", "follower_baseline_step",
           "follower_emit", "follower_guape_step", "follower_receive",
           "follower_sense", "build_estimator", "model_length_for"]

#: the follower's device, start position, newest forward packet, the hand-over criterion's last
#: ``window`` squared force errors and contact flags, and
#: ``status = [ready, sum of squared errors, contacts in the window, periods, F_e, x, v]``
#: (the last three: the measurement of the last period, sent back)
FOLLOWER_STATE = Layout(
    "FollowerState", __name__,
    x=(2,), start=(2,), held=(4,), err_sq=("window",), in_contact=("window",), status=(7,),
    settings=("dt", "a1", "a2", "b", "x_e", "tol"),
)
unpack_follower = FOLLOWER_STATE.unpack
READY, ERR_SUM, CONTACTS, PERIODS, LAST_F, LAST_X, LAST_V = range(7)

#: the baseline controller: reference model state and matrices
BASELINE_STATE = Layout(
    "BaselineState", __name__,
    xr=(2,), A_r=(2, 2), B_r=(2,),
    settings=("a1", "a2", "b", "c1", "c2", "dt"),
)
unpack_baseline = BASELINE_STATE.unpack


@helper
def _reference(s):
    """The position the follower tracks: the newest command, or where it started."""
    return s.held[F_X] if s.held[SEQ] >= 0.0 else s.start[0]


@helper
def _begin(s, t, fe, row):
    """Record the period's measurement."""
    row[X_F] = s.x[0]
    row[V_F] = s.x[1]
    row[AGE_FWD] = t - s.held[SEND_TIME] if s.held[SEQ] >= 0.0 else math.nan
    s.status[LAST_F] = fe
    s.status[LAST_X] = s.x[0]
    s.status[LAST_V] = s.x[1]


@helper
def _finish(s, g, window, r, u, f_hat, fe, row):
    """The hand-over criterion on this period's estimated force, the record, the device step."""
    k = int(s.status[PERIODS])
    slot = k % window
    e2 = (f_hat - fe) ** 2
    touching = s.x[0] > g.x_e
    s.status[ERR_SUM] += e2 - s.err_sq[slot]
    s.status[CONTACTS] += int(touching) - int(s.in_contact[slot] != 0.0)
    s.err_sq[slot] = e2
    s.in_contact[slot] = 1.0 if touching else 0.0
    if s.status[READY] == 0.0 and k >= window - 1 and s.status[CONTACTS] == window:
        if math.sqrt(max(s.status[ERR_SUM], 0.0) / window) < g.tol:
            s.status[READY] = 1.0
    row[R] = r
    row[F_E] = fe
    row[F_HAT_FOLLOWER] = f_hat
    row[U_F] = u
    euler_step(s.x, g.a1, g.a2, g.b, u, fe, g.dt)
    s.status[PERIODS] = k + 1


@helper
def receive(s, packet):
    """Keep the forward ``packet`` if it is newer than the one held; returns whether it was kept."""
    if packet[SEQ] <= s.held[SEQ]:
        return False
    for i in range(4):
        s.held[i] = packet[i]
    return True


@helper
def export_guape(c, cg, p, model):
    """GuAPE's estimate as a Chebyshev model vector ``[kind, n_delta, terms, theta...]``."""
    model[0] = MODEL_CHEBYSHEV
    model[1] = cg.n_delta
    model[2] = cg.terms
    for i in range(p):
        model[MODEL_HEADER + i] = c.theta[i]


@helper
def baseline_period(s, g, window, c, cg, t, fe, f_hat, row):
    """One period under the baseline controller with the measured force ``fe`` compensated and
    the estimator's force ``f_hat`` judged by the hand-over criterion (module docstring); False
    if the control is not finite."""
    if not math.isfinite(f_hat):
        f_hat = 0.0
    r = _reference(s)
    x0, x1 = s.x[0], s.x[1]
    yr, yr_d = c.xr[0], c.xr[1]
    yr_dd = c.A_r[1, 0] * yr + c.A_r[1, 1] * yr_d + c.B_r[1] * r
    z1 = x0 - yr
    z2 = x1 - (-cg.c1 * z1 + yr_d)
    u = (-z1 - cg.c2 * z2 + cg.a1 * x0 + cg.a2 * x1 + cg.b * fe - cg.c1 * x1 + cg.c1 * yr_d
         + yr_dd) / cg.b
    if not math.isfinite(u):
        return False
    c.xr[0] += cg.dt * yr_d
    c.xr[1] += cg.dt * yr_dd
    _begin(s, t, fe, row)
    row[LAMBDA_MIN] = math.nan
    _finish(s, g, window, r, u, f_hat, fe, row)
    return True


@helper
def emit(s, seq, t, model, packet):
    """Write the backward packet ``seq`` sent at ``t`` with the estimate ``model``."""
    packet[SEQ] = seq
    packet[SEND_TIME] = t
    packet[B_ECHO] = s.held[SEND_TIME] if s.held[SEQ] >= 0.0 else math.nan
    packet[B_READY] = s.status[READY]
    packet[B_FORCE] = s.status[LAST_F]
    packet[B_X] = s.status[LAST_X]
    packet[B_V] = s.status[LAST_V]
    for i in range(model.shape[0]):
        packet[B_MODEL + i] = model[i]


@loop
def follower_receive(buf, window, packet):
    """Offer a forward packet; returns whether it was kept (:func:`receive`)."""
    s, g = unpack_follower(buf, window)
    return receive(s, packet)


@loop
def follower_state(buf, window):
    """The device state ``(position, velocity)``, where the environment is evaluated."""
    s, g = unpack_follower(buf, window)
    return s.x[0], s.x[1]


@loop
def follower_guape_step(buf, window, guape_buf, size, monitor, t, fe, row, model, nx, nv):
    """One period under GuAPE with measured force ``fe`` and the device state measured with the
    errors ``nx``, ``nv`` (sensor noise, 0 without), its estimate into ``model``; records into
    ``row``. Returns False (the state left as it was) if GuAPE's step would not be finite.
    GuAPE's step is called, not inlined: it is compiled once, for GuAPE stepped alone and on the
    follower alike."""
    p = len(size)
    s, g = unpack_follower(buf, window)
    r = _reference(s)
    if not guape_buffer_step(guape_buf, size, s.x[0] + nx, s.x[1] + nv, r, monitor):
        return False
    c, cg = unpack_guape(guape_buf, p)
    _begin(s, t, fe, row)
    row[LAMBDA_MIN] = c.out[4]
    _finish(s, g, window, r, c.out[0], c.out[5], fe, row)
    export_guape(c, cg, p, model)
    return True


@loop
def follower_sense(buf, window, env_params, t, row):
    """The measured depth ``x - x_e`` and rate the estimator is fed, and the measured force: the
    built-in environment's (recording the surface) if ``env_params`` is non-empty, else NaN."""
    s, g = unpack_follower(buf, window)
    fe = math.nan
    if env_params.shape[0] > 0:
        fe, row[SURFACE] = contact_force(env_params, t, s.x[0], s.x[1])
    return s.x[0] - g.x_e, s.x[1], fe


@loop
def follower_baseline_step(buf, window, control_buf, t, fe, f_hat, row):
    """One period under the baseline controller with the measured force ``fe`` and the
    estimator's force ``f_hat`` (:func:`baseline_period`); records into ``row``. Returns False
    if the control is not finite."""
    s, g = unpack_follower(buf, window)
    c, cg = unpack_baseline(control_buf)
    return baseline_period(s, g, window, c, cg, t, fe, f_hat, row)


@loop
def follower_emit(buf, window, seq, t, model, packet):
    """Write the backward packet ``seq`` sent at ``t`` with the estimate ``model`` (:func:`emit`)."""
    s, g = unpack_follower(buf, window)
    emit(s, seq, t, model, packet)


def build_estimator(setup):
    """The registered estimator ``setup.estimator`` with ``setup.estimator_settings``, given the
    setup's Chebyshev basis (``terms``, ``n_delta``) and sample period (``dt``) where its
    constructor takes them (None for GuAPE)."""
    from huntcrossley.estimators import ESTIMATORS, make

    if setup.estimator == "guape":
        return None
    defaults = ESTIMATORS[setup.estimator].defaults()
    settings = {}
    if "terms" in defaults:
        settings["terms"] = setup.terms
    if "n_delta" in defaults:
        settings["n_delta"] = setup.n_delta
        if "L_delta" in defaults:
            settings["L_delta"] = None
    if "dt" in defaults:
        settings["dt"] = setup.dt
    settings.update(setup.estimator_settings)
    return make(setup.estimator, **settings)


def model_length_for(setup):
    """Length of the model vector the setup's follower sends back."""
    estimator = build_estimator(setup)
    return MODEL_HEADER + 2 * setup.terms if estimator is None else estimator.model_length()


#: ``env_params`` for the steps that take the measured force as given
NO_ENVIRONMENT = np.zeros(0)


class Follower:
    """The follower component, stepped from Python through the same compiled steps as the
    offline loop (for a live process, and for tests).

    Parameters
    ----------
    devices : Devices
        The device (:class:`~huntcrossley.teleop.settings.Devices`).
    estimation : Estimation
        The hand-over criterion and the baseline controller's gains
        (:class:`~huntcrossley.teleop.settings.Estimation`).
    controller : GuAPE or None
        GuAPE (controller and estimator), or None for the baseline controller with ``estimator``.
    estimator : Estimator, optional
        A registered estimator (:mod:`huntcrossley.estimators`), with the baseline controller.
    monitor : bool
        Record GuAPE's smallest eigenvalue of M each period.
    x_e : float
        The a-priori surface position (m): depths are measured from it.
    dt : float
        The control period (s).
    """

    def __init__(self, devices, estimation, controller=None, estimator=None, *, x_e, dt,
                 monitor=False):
        from huntcrossley.teleop.packets import backward_length

        if (controller is None) == (estimator is None):
            raise TypeError("give GuAPE as the controller, or an estimator, not both")
        device = devices.plant()
        self.window = int(round(estimation.handover_window / dt))
        self._state = FOLLOWER_STATE.allocate(window=self.window)
        self._state.views.held[SEQ] = -1.0
        self._state.configure(dt=dt, a1=device.a1, a2=device.a2, b=device.b, x_e=x_e,
                              tol=estimation.handover_tol)
        self.guape, self.estimator, self.monitor = controller, estimator, bool(monitor)
        if controller is not None:
            from huntcrossley._compile import static_size

            self.size = static_size(controller.basis.size)
            self.model_length = MODEL_HEADER + controller.basis.size
        else:
            self.control = BASELINE_STATE.allocate()
            v = self.control.views
            v.A_r[:], v.B_r[:] = reference_model(estimation.reference_omega, 1.0)
            self.control.configure(a1=device.a1, a2=device.a2, b=device.b, c1=estimation.c1,
                                   c2=estimation.c2, dt=dt)
            self.model_length = estimator.model_length()
        self.packet_length = backward_length(self.model_length)
        self.model = np.zeros(self.model_length)

    @classmethod
    def for_setup(cls, setup, gains=None, *, monitor=False):
        """The follower of a setup: GuAPE from the a-priori set (``prior_scale`` x the
        projection) with ``gains`` (default: the paper's, with the setup's c1, c2, reference and
        forgetting), or the baseline controller with the setup's registered estimator
        (:func:`build_estimator`)."""
        from huntcrossley.guape import GuAPE, GuapeGains
        from huntcrossley.model.chebyshev import ChebyshevBasis
        from huntcrossley.model.contact import HuntCrossley
        from huntcrossley.plant import MassSpringDamper

        estimator = build_estimator(setup)
        if estimator is not None:
            return cls(setup.devices, setup.estimation, estimator=estimator, x_e=setup.x_e,
                       dt=setup.dt, monitor=monitor)
        device = MassSpringDamper(setup.mass, setup.damping, setup.stiffness)
        basis = ChebyshevBasis(terms=setup.terms, n_delta=setup.n_delta)
        gains = gains or GuapeGains(c1=setup.c1, c2=setup.c2, omega=setup.reference_omega,
                                    forgetting=setup.forgetting)
        theta0 = setup.prior_scale * basis.project(HuntCrossley(setup.K, setup.B, setup.n))
        return cls(setup.devices, setup.estimation,
                   GuAPE(device.a1, device.a2, device.b, basis=basis, x_e=setup.x_e,
                         theta0=theta0, gains=gains, dt=setup.dt),
                   x_e=setup.x_e, dt=setup.dt, monitor=monitor)

    @property
    def buffer(self):
        """The follower's own state in one array (the controller's is apart)."""
        return self._state.buffer

    @property
    def args(self):
        """``(buffer, window)``: the leading arguments of every step."""
        return (self._state.buffer, self.window)

    @property
    def x(self):
        """The device state [position m, velocity m/s]."""
        return self._state.views.x

    @property
    def ready(self):
        """Whether the hand-over criterion has been met."""
        return bool(self._state.views.status[READY])

    def receive(self, packet):
        """Offer a forward packet; True if it was newer than the one held and is kept."""
        return bool(follower_receive(*self.args, np.ascontiguousarray(packet, dtype=float)))

    def step(self, t, fe, row, noise=None):
        """One period at ``t`` with measured contact force ``fe`` (N); fills ``row`` and updates
        :attr:`model`. ``noise``: the period's sensor errors ``(force, position, velocity)``
        (N, m, m/s), added to what the follower measures (``fe`` is then the true force).
        Raises FloatingPointError if the step would not be finite."""
        nf, nx, nv = (0.0, 0.0, 0.0) if noise is None else (float(v) for v in noise)
        fe = float(fe) + nf
        if self.guape is not None:
            ok = follower_guape_step(*self.args, self.guape.buffer, self.size, self.monitor,
                                     float(t), fe, row, self.model, nx, nv)
        else:
            step, args = self.estimator.step_kernel
            d, dd, _ = follower_sense(*self.args, NO_ENVIRONMENT, float(t), row)
            _, predicted = step(*args, d + nx, dd + nv, fe)
            ok = follower_baseline_step(*self.args, self.control.buffer, float(t), float(fe),
                                        predicted, row)
            export, export_args = self.estimator.model_kernel
            export(*export_args, self.model)
        if not ok:
            raise FloatingPointError("the follower's step diverged (non-finite state)")

    def emit(self, seq, t, packet=None):
        """The backward packet ``seq`` sent at ``t`` with the current :attr:`model`."""
        packet = np.empty(self.packet_length) if packet is None else packet
        follower_emit(*self.args, int(seq), float(t), self.model, packet)
        return packet
