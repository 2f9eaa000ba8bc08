"""The offline driver: operator, master, channels, follower and environment in one compiled loop.

Each control period ``k`` (time ``t = k dt``), in this order:

1. the master sends a forward packet with its position (every ``packet_every`` periods);
2. the forward channel delivers to the follower every packet whose arrival time has come, in
   order of arrival (then of sequence number); the follower keeps the newest;
3. the environment gives the contact force at the follower's state; the follower takes one
   control and estimation step (GuAPE, or the baseline controller with a registered estimator),
   and sends a backward packet with its estimate;
4. the backward channel delivers to the master likewise;
5. the operator's force and the master's rendered model force drive the master's device.

With a constant delay of ``D_f`` forward and ``D_b`` backward periods this is the section VI loop
(the follower tracks the master position sent ``D_f`` periods ago, the master renders the
estimate the follower held ``D_b`` periods ago); the channels' schedules
(:mod:`huntcrossley.teleop.channel`) add jitter, loss, reordering and lower packet rates.

The components' steps (:mod:`~huntcrossley.teleop.master`, :mod:`~huntcrossley.teleop.follower`,
:mod:`~huntcrossley.teleop.environment`, :mod:`~huntcrossley.teleop.operator`) are compiled
functions; this loop calls them and a live process calls the very same ones
(:func:`simulate_stepwise` does it from Python, period by period, as a paced real-time loop would).
With GuAPE and the built-in environment the loop is cached on disk. With a registered estimator
on the follower it is compiled once per estimator from the loop's own source with the estimator's
step and export as its globals (:func:`_estimator_drive`), and cached on disk as the estimator's
own loops are. numba cannot cache a loop that takes compiled functions as arguments across
sessions, so with a user's environment it is compiled in memory once per session.
"""

from __future__ import annotations

import ast
import inspect
import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._compile import generate, loop, static_size
from huntcrossley.estimators import Estimator
from huntcrossley.guape import GuapeGains
from huntcrossley.model.chebyshev import ChebyshevBasis
from huntcrossley.model.contact import HuntCrossley
from huntcrossley.model.vector import MODEL_CHEBYSHEV, MODEL_HC
from huntcrossley.teleop.channel import Schedule, delivery
from huntcrossley.teleop.environment import ContactEnvironment, environment_for
from huntcrossley.teleop.follower import (
    Follower,
    follower_baseline_step,
    follower_emit,
    follower_guape_step,
    follower_receive,
    follower_sense,
    follower_state,
)
from huntcrossley.teleop.master import (
    Master,
    master_emit,
    master_period,
    master_receive,
    master_state,
)
from huntcrossley.teleop.packets import FORWARD_LENGTH
from huntcrossley.teleop.scale import for_material
from huntcrossley.teleop.setup import TELEOP, TeleopSetup
from huntcrossley.teleop.signals import COL, F_ENV_MASTER, SIGNALS, SURFACE, T

__all__ = ["SIGNALS", "TeleopRun", "channels_for", "sensor_noise", "simulate_stepwise", "simulate_teleop"]


def _drive(steps, dt, every, master, follower, guape, size, monitor, control, step, args, export,
           export_args, env_params, env_fn, user_params, operator, fwd, bwd, counts, sig, models, noise):
    """The loop of the module docstring, on the components' compiled steps.

    ``master`` is the master's state ``(buffer, model, packet, history)``, ``follower = (buffer,
    window)`` the follower's; ``guape`` GuAPE's state with ``size = static_size(p)``, or None for a
    registered estimator: ``control`` the baseline controller's state and ``step, args, export,
    export_args`` the estimator's ``step_kernel`` and ``model_kernel`` (all None with GuAPE).
    ``env_params`` are the built-in environment's parameters (empty for a user's environment:
    ``env_fn`` with ``user_params``, else None); ``operator = (params, table)``; ``fwd``, ``bwd``
    ``(packets, order, arrival_step)``; ``counts[direction] = [delivered, late]``; ``noise`` the
    follower's sensor errors per period, ``(force, position, velocity)`` (no rows: none). Returns
    the periods completed.

    It calls the components' steps rather than inlining them, so that it stays small: each is
    compiled once, for this loop, the one generated per estimator (:func:`_estimator_drive`) and a
    live process alike. numba drops a branch on ``x is None`` or ``x is not None`` when ``x`` is
    None, so each specialisation holds only the calls its arguments need.
    """
    f_packets, f_order, f_arrival = fwd
    b_packets, b_order, b_arrival = bwd
    f_next = 0
    b_next = 0
    for k in range(steps):
        t = k * dt
        row = sig[k]
        send = k % every == 0
        j = k // every
        if send:
            master_emit(*master, j, t, f_packets[j])
        while f_next < f_order.shape[0] and f_arrival[f_order[f_next]] <= k:
            kept = follower_receive(*follower, f_packets[f_order[f_next]])
            counts[0, 0 if kept else 1] += 1
            f_next += 1
        d, dd, fe = follower_sense(*follower, env_params, t, row)
        if env_fn is not None:
            x, v = follower_state(*follower)
            fe, row[SURFACE] = env_fn(user_params, t, x, v)
        nx = 0.0
        nv = 0.0
        if noise.shape[0] > 0:
            fe += noise[k, 0]
            nx = noise[k, 1]
            nv = noise[k, 2]
        if guape is not None:
            if not follower_guape_step(*follower, guape, size, monitor, t, fe, row, models[k], nx, nv):
                return k
        if step is not None:
            _, predicted = step(*args, d + nx, dd + nv, fe)
            if not follower_baseline_step(*follower, control, t, fe, predicted, row):
                return k
            export(*export_args, models[k])
        if send:
            follower_emit(*follower, j, t, models[k], b_packets[j])
        while b_next < b_order.shape[0] and b_arrival[b_order[b_next]] <= k:
            kept = master_receive(*master, b_packets[b_order[b_next]])
            counts[1, 0 if kept else 1] += 1
            b_next += 1
        fm = 0.0
        if env_fn is not None:
            xm, vm = master_state(*master)
            fm = env_fn(user_params, t, xm, vm)[0]
        master_period(*master, k, t, operator[0], operator[1], env_params, fm, row)
    return steps


_drive_cached = loop(_drive)
_drive_fresh = loop(_drive, cache=False)


#: :func:`_drive`'s parameters in order (its callers pass them by these names), and those the
#: loop for a registered estimator takes as its globals instead (:func:`_estimator_template`)
DRIVE_PARAMETERS = tuple(inspect.signature(_drive).parameters)
_AS_GLOBALS = ("step", "export")


def _estimator_template():
    """:func:`_drive`'s source as a template for :func:`~huntcrossley._compile.generate`, with
    ``step`` and ``export`` its globals rather than its arguments: numba caches a loop that takes
    compiled functions as arguments only for the session, but one that names them as globals on
    disk. From the one source, so the two cannot drift apart: its parameters from its signature,
    its body from where the parser says it starts."""
    source = inspect.getsource(_drive)
    first = ast.parse(source).body[0].body[0].lineno  # the body's first line (its docstring)
    body = "".join(source.splitlines(keepends=True)[first - 1:])
    kept = ", ".join(p for p in DRIVE_PARAMETERS if p not in _AS_GLOBALS)
    return f"def drive_{{tag}}({kept}):\n" + body.replace("{", "{{").replace("}", "}}")


_estimator_drives = {}


def _kernel_owner(estimator):
    """The class whose compiled kernels ``estimator`` steps with (a registered variant shares its
    base's): the teleoperator's loop for them is named, and cached, after it."""
    return next((c for c in type(estimator).__mro__
                 if "_kernels" in c.__dict__ or "_contract_kernels" in c.__dict__), type(estimator))


def _estimator_drive(estimator):
    """The loop for a registered estimator on the follower and the built-in environment
    (:func:`_estimator_template`), compiled once for its steps and cached on disk, in the file of
    the class that owns them, as its own loops are (:func:`~huntcrossley._compile.generate`)."""
    step, export = estimator.step_kernel[0], estimator.model_kernel[0]
    if (step, export) not in _estimator_drives:
        owner = _kernel_owner(estimator)
        namespace = dict(_drive.__globals__, step=step, export=export)
        _estimator_drives[step, export] = generate(
            _estimator_template(), namespace, [("drive", loop)], module=owner.__module__,
            name=f"{owner.__qualname__}.teleop")["drive"]
    return _estimator_drives[step, export]


def sensor_noise(setup: TeleopSetup, steps=None):
    """The follower's sensor errors per period, shape (steps, 3): force (N), position (m) and
    velocity (m/s), white Gaussian with the setup's ``noise_force``, ``noise_position`` and
    ``noise_velocity``, from its own stream of ``setup.seed`` (the channels keep theirs); no rows
    when all three are 0 (the paper's exact measurements) (:meth:`SensorNoise.draw
    <huntcrossley.teleop.settings.SensorNoise.draw>`)."""
    return setup.sensors.draw(setup.steps if steps is None else steps, setup.seed)


def channels_for(setup: TeleopSetup, steps=None):
    """The forward and backward :class:`~huntcrossley.teleop.channel.Schedule` of a setup's run:
    its round trip split as :attr:`TeleopSetup.delays`, its jitter, loss, reordering, packet rate
    or delay trace, seeded by ``setup.seed`` (one independent stream per direction)
    (:meth:`ChannelSettings.schedules <huntcrossley.teleop.settings.ChannelSettings.schedules>`)."""
    return setup.channel.schedules(setup.steps if steps is None else steps, setup.seed)


@dataclass
class _Parts:
    """Everything a run is built from (shared by the compiled and the stepwise drivers)."""

    setup: TeleopSetup
    gains: GuapeGains
    basis: ChebyshevBasis
    theta_true: np.ndarray
    theta_prior: np.ndarray
    master: Master
    follower: Follower
    environment: object
    operator: object
    schedules: tuple
    steps: int
    noise: np.ndarray


def _parts(setup, gains, schedules):
    setup = for_material(setup)  # the operator and basis of a material other than the paper's
    basis = setup.basis
    theta_true = basis.project(HuntCrossley(setup.K, setup.B, setup.n))
    follower = Follower.for_setup(setup, gains)
    gains = follower.guape.gains if follower.guape is not None else (gains or setup.gains)
    steps = setup.steps
    master = Master.for_setup(setup, history=steps, packet_length=follower.packet_length)
    schedules = channels_for(setup, steps) if schedules is None else tuple(schedules)
    _check_schedules(schedules, setup, steps)
    return _Parts(setup, gains, basis, theta_true, setup.prior_scale * theta_true, master, follower,
                  environment_for(setup), setup.operator.operator(), schedules, steps,
                  sensor_noise(setup, steps))


def _check_schedules(schedules, setup, steps):
    if len(schedules) != 2 or not all(isinstance(s, Schedule) for s in schedules):
        raise TypeError("schedules must be (forward, backward) Schedule objects")
    every = setup.packet_every
    need = -(-steps // every)
    for name, s in zip(("forward", "backward"), schedules, strict=True):
        if len(s) < need:
            raise ValueError(f"the {name} schedule has {len(s)} packets; the run sends {need}")
        expected = np.arange(len(s)) * every * setup.dt
        if not np.allclose(s.send_time, expected, rtol=0, atol=1e-9):
            raise ValueError(f"the {name} schedule's send times must be one packet every "
                             f"{every * setup.dt:g} s from 0")


def _environment_args(env, custom):
    """``(env_params, env_fn, user_params)`` of the loop for an environment."""
    params = np.ascontiguousarray(env.parameters(), dtype=float)
    if custom:
        return np.zeros(0), env.compiled(), params
    return params, None, np.zeros(0)


def _channel_arrays(schedule, dt, steps, length):
    order, arrival, _ = delivery(schedule, dt, steps)
    return np.zeros((len(schedule), length)), order, arrival


def simulate_teleop(setup: TeleopSetup = TELEOP, *, gains=None, monitor=True, schedules=None):
    """Simulate the teleoperator (module docstring).

    Parameters
    ----------
    setup : TeleopSetup
    gains : GuapeGains, optional
        The follower's GuAPE gains (default: the paper's, with ``setup``'s c1, c2, reference and
        forgetting).
    monitor : bool
        Record GuAPE's smallest eigenvalue of M each period (an eigen-decomposition per period).
    schedules : (Schedule, Schedule), optional
        Forward and backward channel schedules to replay (for instance what a live run's network
        did), instead of drawing them from the setup's channel settings.

    Returns
    -------
    TeleopRun
    """
    parts = _parts(setup, gains, schedules)
    s, steps = parts.setup, parts.steps
    follower, master = parts.follower, parts.master
    fwd = _channel_arrays(parts.schedules[0], s.dt, steps, FORWARD_LENGTH)
    bwd = _channel_arrays(parts.schedules[1], s.dt, steps, follower.packet_length)
    sig = np.full((steps, len(SIGNALS)), np.nan)
    models = np.zeros((steps, follower.model_length))
    counts = np.zeros((2, 2), dtype=np.int64)
    env = parts.environment
    custom_env = not isinstance(env, ContactEnvironment)
    guape = control = None
    est = (None, None, None, None)
    if follower.guape is None:
        control = follower.control.buffer
        est = (*follower.estimator.step_kernel, *follower.estimator.model_kernel)
    else:
        guape = follower.guape.buffer
    env_params, env_fn, user_params = _environment_args(env, custom_env)
    by_name = {"steps": steps, "dt": s.dt, "every": s.packet_every, "master": master.args,
               "follower": follower.args, "guape": guape, "size": static_size(parts.basis.size),
               "monitor": monitor, "control": control, "step": est[0], "args": est[1],
               "export": est[2], "export_args": est[3], "env_params": env_params, "env_fn": env_fn,
               "user_params": user_params,
               "operator": (parts.operator.params, parts.operator.table_array), "fwd": fwd,
               "bwd": bwd, "counts": counts, "sig": sig, "models": models, "noise": parts.noise}
    if control is not None and not custom_env:  # the estimator's loop, cached on disk too
        done = _estimator_drive(follower.estimator)(
            *(by_name[p] for p in DRIVE_PARAMETERS if p not in _AS_GLOBALS))
    else:
        done = (_drive_fresh if custom_env else _drive_cached)(*(by_name[p] for p in DRIVE_PARAMETERS))
    return TeleopRun(setup=s, gains=parts.gains, signals=sig[:done], models=models[:done],
                     theta_true=parts.theta_true, theta_prior=parts.theta_prior,
                     completed=done == steps, schedules=parts.schedules, received=counts,
                     environment=env, limited=master.limited)


def simulate_stepwise(setup: TeleopSetup = TELEOP, *, gains=None, schedules=None, steps=None):
    """The same run as :func:`simulate_teleop` (``monitor=False``), driven from Python one control
    period at a time through the components' own steps, as a live process drives them: each
    side's packets go into a queue, delivered when the schedule says.

    Returns
    -------
    TeleopRun
    """
    parts = _parts(setup, gains, schedules)
    s = parts.setup
    steps = parts.steps if steps is None else min(int(steps), parts.steps)
    master, follower, env, operator = parts.master, parts.follower, parts.environment, parts.operator
    every = s.packet_every
    queues = []
    for schedule in parts.schedules:
        order, arrival, _ = delivery(schedule, s.dt, parts.steps)
        queues.append([order, arrival, 0, {}])
    sig = np.full((steps, len(SIGNALS)), np.nan)
    models = np.zeros((steps, follower.model_length))
    counts = np.zeros((2, 2), dtype=np.int64)

    def deliver(direction, k, receiver):
        order, arrival, i, sent = queues[direction]
        while i < len(order) and arrival[order[i]] <= k:
            counts[direction, 0 if receiver(sent.pop(int(order[i]))) else 1] += 1
            i += 1
        queues[direction][2] = i

    done = steps
    for k in range(steps):
        t = k * s.dt
        row = sig[k]
        row[T] = t
        if k % every == 0:
            queues[0][3][k // every] = master.emit(k // every, t)
        deliver(0, k, follower.receive)
        fe, row[SURFACE] = env.force(t, follower.x[0], follower.x[1])
        try:
            follower.step(t, fe, row, parts.noise[k] if len(parts.noise) else None)
        except FloatingPointError:
            done = k
            break
        models[k] = follower.model
        if k % every == 0:
            queues[1][3][k // every] = follower.emit(k // every, t)
        deliver(1, k, master.receive)
        row[F_ENV_MASTER] = env.force(t, master.x[0], master.x[1])[0]
        master.step(k, t, operator.force(t), row)
    return TeleopRun(setup=s, gains=parts.gains, signals=sig[:done], models=models[:done],
                     theta_true=parts.theta_true, theta_prior=parts.theta_prior,
                     completed=done == parts.steps, schedules=parts.schedules, received=counts,
                     environment=env, limited=master.limited)


@dataclass
class TeleopRun:
    """Signals of one teleoperation run (columns :data:`SIGNALS`), the estimates sent back and
    what the channels did.

    Attributes
    ----------
    models : ndarray, shape (N, m)
        The follower's estimate after each period, as a model vector
        ``[kind, n_delta, terms, params...]``.
    schedules : (Schedule, Schedule)
        The forward and backward channels' schedules.
    received : ndarray, shape (2, 2)
        Per direction (forward, backward), packets delivered and packets dropped as late.
    limited : dict, optional
        What the master's render limits clamped (:attr:`~huntcrossley.teleop.master.Master.limited`),
        where known.
    """

    setup: TeleopSetup
    gains: GuapeGains
    signals: np.ndarray
    models: np.ndarray
    theta_true: np.ndarray
    theta_prior: np.ndarray
    completed: bool
    schedules: tuple = ()
    received: np.ndarray | None = None
    environment: object = None
    limited: dict | None = None

    def __getattr__(self, name):
        if name in COL:
            return self.signals[:, COL[name]]
        raise AttributeError(name)

    @property
    def theta_hat(self):
        """(N, p): the follower's estimated parameters after each period (theta for a Chebyshev
        model, K, B, n for a Hunt-Crossley one)."""
        return self.models[:, 3:]

    @property
    def model_kind(self):
        """``"chebyshev"`` or ``"hunt-crossley"``: what the estimate sent back is."""
        kind = self.models[-1, 0] if len(self.models) else MODEL_CHEBYSHEV
        return "hunt-crossley" if kind == MODEL_HC else "chebyshev"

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

    def channel_counts(self):
        """Per direction: packets sent, delivered (kept by the receiver), lost, dropped as late
        (older than one already held), and still in flight at the end."""
        out = {}
        # a run that stopped early sent and received in the step it stopped in, unrecorded
        steps = len(self.t) + (0 if self.completed else 1)
        for i, (name, schedule) in enumerate(zip(("forward", "backward"), self.schedules,
                                                 strict=True)):
            _, arrival, status = delivery(schedule, self.setup.dt, steps)
            sent = int(np.count_nonzero(status != 4))
            delivered, late = (int(c) for c in self.received[i])
            lost = int(np.count_nonzero(status == 2))
            delays = (arrival * self.setup.dt - schedule.send_time)[status <= 1]
            out[name] = {"sent": sent, "delivered": delivered, "lost": lost, "late_dropped": late,
                         "in_flight": sent - delivered - late - lost,
                         "delay_mean": float(np.mean(delays)) if delays.size else None,
                         "delay_std": float(np.std(delays)) if delays.size else None}
        return out

    def summary(self):
        """The numbers the CLI reports; MSEs after the hand-over are taken once the blend is
        complete (alpha > 0.99).

        ``force_mse`` is the rendered force against the environment's at the master's position;
        ``force_mse_last_2s`` the same over the final 2 s; ``transparency_rmse`` its RMS over the
        whole run; ``follower_force_mse`` the follower's estimate against the measured contact
        force; ``final_estimate_force_mse`` the final estimate, held fixed, over the master's states;
        ``tracking_rmse`` the follower against its reference (None if no command reached it).
        """
        s = self.setup
        done = self.alpha > 0.99
        contact = self.x_f > s.x_e
        last2 = self.t >= self.t[-1] - 2.0 if len(self.t) else np.zeros(0, bool)
        err = self.F_render - self.F_env_master
        commanded = np.isfinite(self.age_fwd)
        result = {
            "rtt": s.rtt if s.delay_trace is None else None,  # a trace's delays: see "channel"
            "estimator": s.estimator,
            "model_kind": self.model_kind,
            "forgetting": self.gains.forgetting if s.estimator == "guape" else None,
            "theta_true": self.theta_true,
            "theta_prior": self.theta_prior,
            "theta_hat": self.theta_hat[-1] if len(self.models) else None,
            "switch_time": self.switch_time,
            "handover_start": self.handover_start,
            "force_mse": _mse(err[done]),
            "force_mse_last_2s": _mse(err[last2]),
            "transparency_rmse": _rms(err),
            "force_mse_corrected": _mse(self.F_corrected[done] - self.F_env_master[done]),
            "follower_force_mse": _mse((self.F_hat_follower - self.F_e)[done & contact]),
            "final_estimate_force_mse": self._final_estimate_mse(done),
            "tracking_rmse": (float(np.sqrt(np.mean((self.x_f - self.r) ** 2)))
                              if commanded.any() else None),
            "min_rendered_force": float(np.min(self.F_render)) if len(self.t) else None,
            **self._render_rates(),
            "channel": self.channel_counts(),
            "render_limit": self.render_limit(),
            "completed": self.completed,
        }
        lam = self.lambda_min[np.isfinite(self.lambda_min)]
        result["lambda_min_final"] = float(lam[-1]) if lam.size else None
        return result

    def render_limit(self):
        """The master's render limits (:mod:`huntcrossley.teleop.master`) and what they did: the
        limits, the largest force rendered and its largest rate of change (N/s), and the periods
        clamped at the force limit, by the rate limit, and with a NaN demand (None where the run
        does not know them)."""
        s = self.setup
        rate = np.abs(np.diff(self.F_render)) / s.dt
        out = {"force_limit": s.force_limit, "force_rate_limit": s.force_rate_limit,
               "max_abs_rendered_force": float(np.max(np.abs(self.F_render))) if len(self.t) else None,
               "max_abs_rate": float(rate.max()) if rate.size else None,
               "force_limited": None, "rate_limited": None, "not_a_number": None}
        out.update(self.limited or {})
        return out

    def _final_estimate_mse(self, done):
        """MSE of the last estimate, held fixed, over the master's states after the hand-over."""
        if not done.any():
            return None
        f = Estimator.model_forces(self.models[-1], self.x_m[done] - self.setup.x_e, self.v_m[done])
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


def _rms(err):
    return float(math.sqrt(np.mean(err**2))) if err.size else None
