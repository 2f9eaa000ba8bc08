"""The master: the user's device, the Smith-predictor model and the parameter hand-over (section V).

Each control period the master

1. sends its position and velocity (:func:`master_emit`, a forward packet);
2. keeps the newest backward packet it has received (:func:`master_receive`);
3. renders at once, from its own position, the model force (:func:`master_step`)
   ``F = a F2 + (1 - a) F1``: ``F1`` the a-priori model (a Chebyshev regression ``theta_1^T phi``),
   ``F2`` the model in the newest backward packet (a Chebyshev regression or the Hunt-Crossley
   law, whichever the follower's estimator exports), ``a`` the paper's sigmoid
   ``1 - 1 / (1 + exp(gamma (t - beta)))`` with ``beta`` set ``beta_offset`` after the first
   packet whose ready flag is set arrives. ``a`` is renormalised to ``(a - a_0) / (1 - a_0)``,
   ``a_0`` its value when the hand-over starts, so that the rendered force is continuous there
   (docs/paper-notes.md);
4. integrates its device under the user force and the rendered force.

A received model that gives no finite force (an estimator that has no estimate yet) is rendered
as the a-priori model.

Limits. What the device renders is bounded, whatever a model asks for: the force to
``+-force_limit`` N and its change to ``force_rate_limit`` N/s (``force_rate_limit dt`` per
period), after the fade (:func:`limit`). A demand beyond either is clamped and the period counted
(``limits``, reported by the run's summary as ``render_limit``), and a demand that is not a
number (NaN) holds the last rendered force and is counted too, so the rendered force is finite in
every period. The defaults (:class:`~huntcrossley.experiments.scenarios.TeleopSetup`) lie far above the
paper's scenario's forces and rates, which they leave unchanged.

A live master (:mod:`huntcrossley.live`) fades the rendered force out when its peer falls silent:
``status[FADE]`` (0 offline, so the offline loop is unchanged) scales it by ``1 - fade``.

No pull (the default, ``no_pull``): a Chebyshev model does not vanish at ``d -> 0+``
(``T_i(-1) = +-1``), so each Chebyshev force is multiplied by the taper ``s^2 (3 - 2 s)``,
``s = min(d / taper_depth, 1)``, which is 0 at the surface, and the blend is clipped at 0 N: the
rendered force is continuous at first contact and never negative. A Hunt-Crossley model vanishes
at the surface by itself and is only clipped.

The "corrected" Smith output, ``F + F_e - F(t - RTT)``, is recorded for comparison (the paper found
it worse and renders only the model force): ``F_e`` the force measured in the newest backward
packet, ``F(t - RTT)`` the force the master rendered when it sent the forward packet that packet
echoes, so the round trip is the one measured from the time stamps, not an assumed constant.

The functions below are the component's steps; the offline loop (:mod:`huntcrossley.teleop.loop`)
calls them, and :class:`Master` calls the same compiled steps from Python, as a live process does.
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop
from huntcrossley._state import Layout
from huntcrossley._validate import InputError
from huntcrossley.model.vector import MODEL_CHEBYSHEV, check_model, model_force
from huntcrossley.plant import euler_step
from huntcrossley.teleop.environment import contact_force
from huntcrossley.teleop.operator import user_force
from huntcrossley.teleop.packets import B_ECHO, B_FORCE, B_MODEL, B_READY, F_V, F_X, SEND_TIME, SEQ
from huntcrossley.teleop.signals import (
    AGE_BWD,
    ALPHA,
    F1,
    F2,
    F_CORRECTED,
    F_ENV_MASTER,
    F_RENDER,
    F_U,
    RTT_MEASURED,
    V_M,
    X_M,
    T,
)

__all__ = ["MASTER_STATE", "Master", "prior_model", "master_emit", "master_period", "master_receive",
           "master_step", "master_state", "taper"]

#: the master's state: its device, the a-priori model, the newest backward packet held, the
#: rendered forces of the last ``history`` periods (for the corrected Smith output), and
#: ``status = [hand-over started, beta, a_0, fade]`` (fade in [0, 1]: the rendered force is
#: scaled by ``1 - fade``; a live master's silent-peer fade, 0 otherwise), and
#: ``limits = [last rendered force, periods clamped at the force limit, periods clamped by the
#: rate limit, periods whose demand was NaN]`` (:func:`limit`)
MASTER_STATE = Layout(
    "MasterState", __name__,
    x=(2,), prior=("model",), held=("packet",), history=("history",), status=(4,), limits=(4,),
    settings=("dt", "a1", "a2", "b", "x_e", "gamma", "beta_offset", "no_pull", "taper_depth",
              "force_limit", "rate_limit"),
)
unpack_master = MASTER_STATE.unpack
STARTED, BETA, ALPHA0, FADE = range(4)
LAST, FORCE_LIMITED, RATE_LIMITED, NOT_A_NUMBER = range(4)


@helper
def taper(d, depth):
    """``s^2 (3 - 2 s)`` with ``s = d / depth`` clipped to [0, 1] (1 for ``depth`` 0 in contact)."""
    if d <= 0.0:
        return 0.0
    if d >= depth:
        return 1.0
    s = d / depth
    return s * s * (3.0 - 2.0 * s)


@helper
def limit(lim, force_limit, step, f):
    """The force rendered for a demand ``f``: within ``+-force_limit`` and within ``step`` of the
    last rendered force (``lim[LAST]``), each clamp counted in ``lim``; a NaN demand holds the last
    force (module docstring)."""
    last = lim[LAST]
    if f != f:
        lim[NOT_A_NUMBER] += 1.0
        f = last
    if f > force_limit:
        lim[FORCE_LIMITED] += 1.0
        f = force_limit
    elif f < -force_limit:
        lim[FORCE_LIMITED] += 1.0
        f = -force_limit
    if f > last + step:
        lim[RATE_LIMITED] += 1.0
        f = last + step
    elif f < last - step:
        lim[RATE_LIMITED] += 1.0
        f = last - step
    lim[LAST] = f
    return f


@helper
def emit(s, seq, t, packet):
    """Write the forward packet ``seq`` sent at ``t``: the master's position and velocity."""
    packet[SEQ] = seq
    packet[SEND_TIME] = t
    packet[F_X] = s.x[0]
    packet[F_V] = s.x[1]


@helper
def receive(s, packet, length):
    """Keep ``packet`` if it is newer than the one held; returns whether it was kept."""
    if packet[SEQ] <= s.held[SEQ]:
        return False
    for i in range(length):
        s.held[i] = packet[i]
    return True


@helper
def render(s, g, history, k, t, fu, row):
    """Control period ``k``: render, record into ``row``, integrate (module docstring)."""
    row[X_M] = s.x[0]
    row[V_M] = s.x[1]
    held = s.held
    have = held[SEQ] >= 0.0
    if have and held[B_READY] != 0.0 and s.status[STARTED] == 0.0:
        s.status[STARTED] = 1.0
        beta = t + g.beta_offset
        s.status[BETA] = beta
        s.status[ALPHA0] = 1.0 - 1.0 / (1.0 + math.exp(g.gamma * (t - beta)))
    alpha = 0.0
    if s.status[STARTED] != 0.0:
        raw = 1.0 - 1.0 / (1.0 + math.exp(g.gamma * (t - s.status[BETA])))
        alpha = (raw - s.status[ALPHA0]) / (1.0 - s.status[ALPHA0])
    d = s.x[0] - g.x_e
    dd = s.x[1]
    received = held[B_MODEL:]
    f1 = model_force(s.prior, d, dd)
    f2 = model_force(received, d, dd) if have else f1
    if not math.isfinite(f2):  # an estimator with no estimate yet: the a-priori model stands in
        f2 = f1
    if g.no_pull != 0.0:
        w = taper(d, g.taper_depth)
        r1 = f1 * w if s.prior[0] == MODEL_CHEBYSHEV else f1
        r2 = r1
        if have:
            r2 = f2 * w if received[0] == MODEL_CHEBYSHEV else f2
        f_render = max(alpha * r2 + (1.0 - alpha) * r1, 0.0)
    else:
        f_render = alpha * f2 + (1.0 - alpha) * f1
    f_render *= 1.0 - s.status[FADE]
    f_render = limit(s.limits, g.force_limit, g.rate_limit * g.dt, f_render)
    s.history[k % history] = f_render
    # Smith correction: measured force received now minus the force rendered one measured round
    # trip back (when the forward packet it echoes was sent)
    correction = 0.0
    row[AGE_BWD] = t - held[SEND_TIME] if have else math.nan
    row[RTT_MEASURED] = math.nan
    if have and 0.0 <= held[B_ECHO] <= t:  # an echo from this run (never NaN or beyond it)
        back = int(math.floor(held[B_ECHO] / g.dt + 0.5))
        row[RTT_MEASURED] = t - held[B_ECHO]
        if back >= 0 and k - back < history:
            correction = held[B_FORCE] - s.history[back % history]
    row[F_RENDER] = f_render
    row[F_CORRECTED] = f_render + correction
    row[F_U] = fu
    row[ALPHA] = alpha
    row[F1] = f1
    row[F2] = f2
    euler_step(s.x, g.a1, g.a2, g.b, fu, f_render, g.dt)
    return f_render


@loop
def master_emit(buf, model, packet_length, history, seq, t, packet):
    """Write the forward packet ``seq`` sent at ``t`` (:func:`emit`)."""
    s, g = unpack_master(buf, model, packet_length, history)
    emit(s, seq, t, packet)


@loop
def master_receive(buf, model, packet_length, history, packet):
    """Offer a backward packet; returns whether it was kept (:func:`receive`)."""
    s, g = unpack_master(buf, model, packet_length, history)
    return receive(s, packet, packet_length)


@loop
def master_step(buf, model, packet_length, history, k, t, fu, row):
    """Control period ``k`` at time ``t`` with user force ``fu`` (:func:`render`): records the
    master's signals into ``row`` (columns of :data:`~huntcrossley.teleop.signals.SIGNALS`),
    integrates the device; returns the rendered force."""
    s, g = unpack_master(buf, model, packet_length, history)
    return render(s, g, history, k, t, fu, row)


@loop
def master_state(buf, model, packet_length, history):
    """The device state ``(position, velocity)``."""
    s, g = unpack_master(buf, model, packet_length, history)
    return s.x[0], s.x[1]


@loop
def master_period(buf, model, packet_length, history, k, t, op_params, op_table, env_params,
                  f_env, row):
    """The offline loop's master period: the operator's force at ``t``, the environment's force
    at the master's state (the built-in environment's if ``env_params`` is non-empty, else
    ``f_env``) recorded for the transparency metrics, then :func:`render`. A call of its own, not
    inlined: the master's state has no matrices, so unpacking it costs nothing, and every offline
    loop calls this one compiled step."""
    s, g = unpack_master(buf, model, packet_length, history)
    row[T] = t
    if env_params.shape[0] > 0:
        f_env = contact_force(env_params, t, s.x[0], s.x[1])[0]
    row[F_ENV_MASTER] = f_env
    return render(s, g, history, k, t, user_force(op_params, op_table, t), row)


def prior_model(setup):
    """The master's a-priori model: ``prior_scale`` x the projection of the setup's material, as a
    Chebyshev model vector ``[kind, n_delta, terms, theta...]`` (the paper's "too large" set)."""
    from huntcrossley.model.contact import HuntCrossley

    basis = setup.basis
    theta = setup.prior_scale * basis.project(HuntCrossley(setup.K, setup.B, setup.n))
    return np.concatenate([[MODEL_CHEBYSHEV, basis.n_delta, basis.terms], theta])


class Master:
    """The master component, stepped from Python through the same compiled steps as the offline
    loop (for a live process, and for tests).

    Parameters
    ----------
    devices : Devices
        The device and the render limits (:class:`~huntcrossley.teleop.settings.Devices`).
    rendering : Rendering
        The hand-over's sigmoid and the no-pull taper
        (:class:`~huntcrossley.teleop.settings.Rendering`).
    prior : ndarray
        The a-priori model vector ``[kind, n_delta, terms, params...]``.
    packet_length : int
        Length of the backward packets it will receive.
    history : int
        Control periods of rendered force kept for the corrected Smith output (at least the
        longest round trip, in periods).
    x_e : float
        The a-priori surface position (m) the models are rendered from.
    dt : float
        The control period (s).
    """

    def __init__(self, devices, rendering, prior, packet_length, history, *, x_e, dt):
        device = devices.plant()
        self.sizes = (len(prior), int(packet_length), int(history))
        self._state = MASTER_STATE.allocate(model=self.sizes[0], packet=self.sizes[1],
                                            history=self.sizes[2])
        prior = check_model(prior, "the a-priori model")
        if not np.all(np.isfinite(prior)):
            raise InputError("the a-priori model: an estimate is needed, got NaN parameters")
        self._state.views.prior[:] = prior
        self._state.views.held[SEQ] = -1.0  # nothing received yet
        self._state.configure(dt=dt, a1=device.a1, a2=device.a2, b=device.b, x_e=x_e,
                              gamma=rendering.gamma, beta_offset=rendering.beta_offset,
                              no_pull=rendering.no_pull, taper_depth=rendering.taper_depth,
                              force_limit=devices.force_limit,
                              rate_limit=devices.force_rate_limit)

    @classmethod
    def for_setup(cls, setup, history=None, packet_length=None):
        """The master of a setup: its devices and rendering, its a-priori model
        (:func:`prior_model`), backward packets as long as the setup's follower sends (or
        ``packet_length``), and ``history`` periods of rendered force (default: the whole run)."""
        from huntcrossley.teleop.follower import model_length_for
        from huntcrossley.teleop.packets import backward_length

        history = setup.steps if history is None else history
        if packet_length is None:
            packet_length = backward_length(model_length_for(setup))
        return cls(setup.devices, setup.rendering, prior_model(setup), packet_length, history,
                   x_e=setup.x_e, dt=setup.dt)

    @property
    def buffer(self):
        """The whole state in one array, as the compiled steps take it."""
        return self._state.buffer

    @property
    def args(self):
        """``(buffer, model, packet_length, history)``: the leading arguments of every step."""
        return (self._state.buffer, *self.sizes)

    @property
    def x(self):
        """The device state [position m, velocity m/s]."""
        return self._state.views.x

    @property
    def fade(self):
        """How far the rendered force is faded out, 0 (not at all, the default) to 1 (zero force);
        a live master's silent-peer fade (:mod:`huntcrossley.live`)."""
        return float(self._state.views.status[FADE])

    @fade.setter
    def fade(self, value):
        self._state.views.status[FADE] = min(max(float(value), 0.0), 1.0)

    @property
    def limited(self):
        """What the render limits did so far (module docstring): ``{"force_limited": periods
        clamped at the force limit, "rate_limited": periods clamped by the rate limit,
        "not_a_number": periods whose demand was NaN}``."""
        lim = self._state.views.limits
        return {"force_limited": int(lim[FORCE_LIMITED]), "rate_limited": int(lim[RATE_LIMITED]),
                "not_a_number": int(lim[NOT_A_NUMBER])}

    def emit(self, seq, t, packet=None):
        """The forward packet ``seq`` sent at ``t`` (written into ``packet`` if given)."""
        packet = np.empty(4) if packet is None else packet
        master_emit(*self.args, int(seq), float(t), packet)
        return packet

    def receive(self, packet):
        """Offer a backward packet; True if it was newer than the one held and is kept."""
        return bool(master_receive(*self.args, np.ascontiguousarray(packet, dtype=float)))

    def step(self, k, t, fu, row):
        """Control period ``k`` at ``t`` with user force ``fu`` N; fills ``row``; returns the
        rendered force."""
        return float(master_step(*self.args, int(k), float(t), float(fu), row))
