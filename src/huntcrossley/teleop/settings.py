"""The teleoperator's settings as small components, each validating itself when built.

:class:`~huntcrossley.teleop.setup.TeleopSetup` keeps every setting as a flat field (the names a
TOML file, a sweep spec and ``with_`` use) and builds these from them, its defaults for them
being theirs; each teleoperator component takes only its part:

- :class:`ChannelSettings`: the channels (:func:`huntcrossley.teleop.loop.channels_for`);
- :class:`Devices`: the master's and the follower's device and the master's render limits;
- :class:`Estimation`: the follower's estimator, GuAPE's gains (a
  :class:`~huntcrossley.guape.GuapeGains`), the a-priori set and the hand-over criterion;
- :class:`Rendering`: how the master blends and tapers the models it renders;
- :class:`OperatorSettings`: the user's force (:class:`~huntcrossley.teleop.operator.Operator`);
- :class:`SensorNoise`: the follower's measurement errors;
- the environment: :class:`~huntcrossley.teleop.environment.ContactEnvironment`, built from the
  material fields by :meth:`~huntcrossley.teleop.environment.ContactEnvironment.of`.

The rules that tie two components together (the round trip and the hand-over window in whole
control periods, a material change within the run, a material the basis can hold) are checked by
the setup that composes them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np

from huntcrossley import paper
from huntcrossley._settings import MAX_SAMPLES, Settings
from huntcrossley._validate import InputError, finite, nonnegative, positive
from huntcrossley.model.vector import FORCE_MAX
from huntcrossley.teleop.channel import PARETO_SHAPE, REORDER_DELAY

__all__ = ["NOISE_LIMITS", "ChannelSettings", "Devices", "Estimation", "OperatorSettings",
           "Rendering", "SensorNoise", "device_within_bounds", "trace_clash"]

#: the largest sensor noise (standard deviation) the follower and the section III study take: a
#: thousandth of the magnitude beyond which every estimator rejects a sample as implausible (1e9 N,
#: 100 m, 1e4 m/s; docs/estimators.md), so that noisy samples are still mostly estimated from, and
#: the simulated numbers stay finite
NOISE_LIMITS = {"noise_force": (1e6, "N"), "noise_position": (0.1, "m"), "noise_velocity": (10.0, "m/s")}


def _file_name(name, value):
    if value is not None and not isinstance(value, str | os.PathLike):
        raise InputError(f"{name} must be a file name, got {value!r}")


def _hash_fields(obj):
    """A hash over the fields, a dict field by its items."""
    return hash(tuple(tuple(sorted(v.items())) if isinstance(v, dict) else v
                      for v in (getattr(obj, f.name) for f in fields(obj))))


def trace_clash(names):
    """The one-line refusal of a delay trace given with the round trip or the jitter it replaces."""
    return ("delay_trace replaces the round trip and the jitter: give delay_trace or "
            f"{' and '.join(names)}, not both")


@dataclass(frozen=True)
class ChannelSettings(Settings):
    """The channel in each direction (:mod:`huntcrossley.teleop.channel`).

    Attributes
    ----------
    rtt : float
        Round-trip delay (s; paper: 2), a whole number of control periods ``dt``, at most
        ``2 MAX_DELAY``; split evenly (:attr:`delays`).
    dt : float
        The control period (s), which the delays and the packet period are counted in.
    jitter, jitter_dist, pareto_shape, loss, burst, reorder, reorder_delay
        As :class:`~huntcrossley.teleop.channel.ChannelModel` takes them (its rules: a burst needs
        loss, a distribution other than normal needs jitter).
    packet_rate : float, optional
        Packets per second each way (default one per control period); ``1 / (rate dt)`` must be
        a whole number.
    delay_trace : str, optional
        A recorded one-way delay trace (CSV), replacing the round trip and the jitter: given
        with it, ``rtt`` stays at its default and ``jitter`` at 0.
    """

    rtt: float = paper.TELEOP["rtt"]
    dt: float = 1e-3
    jitter: float = 0.0
    jitter_dist: Literal["normal", "uniform", "pareto"] = "normal"
    pareto_shape: float = PARETO_SHAPE
    loss: float = 0.0
    burst: float = 1.0
    reorder: float = 0.0
    reorder_delay: float = REORDER_DELAY
    packet_rate: float | None = None
    delay_trace: str | None = None

    def __post_init__(self):
        from huntcrossley.teleop.channel import MAX_DELAY, check_channel

        self._check_types()
        positive("dt", self.dt)
        nonnegative("rtt", self.rtt)
        if self.rtt > 2 * MAX_DELAY:
            raise InputError(f"rtt must be at most {2 * MAX_DELAY:g} s (one-way delays at most "
                             f"{MAX_DELAY:g} s), got {self.rtt:g} s")
        samples = self.rtt / self.dt
        if abs(samples - round(samples)) > 1e-9 * max(1.0, samples):
            raise InputError(f"rtt must be a whole number of {self.dt:g} s samples, got {self.rtt:g} s")
        _file_name("delay_trace", self.delay_trace)
        if self.delay_trace is not None:
            clash = [name for name, given in (("rtt", self.rtt != paper.TELEOP["rtt"]),
                                              ("jitter", self.jitter != 0)) if given]
            if clash:
                raise InputError(trace_clash(clash))
        check_channel(self.rtt / 2, self.dt, self.jitter, self.jitter_dist, self.pareto_shape,
                      self.loss, self.burst, self.reorder, self.reorder_delay)
        self.packet_every  # noqa: B018  (validates packet_rate)

    @property
    def delays(self):
        """(forward, backward) delay in control periods; they add up to the round trip exactly."""
        total = int(round(self.rtt / self.dt))
        return total // 2, total - total // 2

    @property
    def packet_every(self):
        """Control periods between two packets in each direction (1 unless ``packet_rate``)."""
        if self.packet_rate is None:
            return 1
        rate = positive("packet_rate", self.packet_rate)
        every = 1.0 / self.dt / rate
        if not every <= MAX_SAMPLES:  # inf for a subnormal rate
            raise InputError(f"packet_rate must be at least one packet per {MAX_SAMPLES:,} control "
                             f"periods ({1 / (MAX_SAMPLES * self.dt):g} Hz), got {rate:g} Hz")
        if every < 1 - 1e-9 or abs(every - round(every)) > 1e-9 * every:
            raise InputError(f"packet_rate must divide the control rate {1 / self.dt:g} Hz by a whole "
                             f"number, got {rate:g} Hz")
        return int(round(every))

    @property
    def ideal(self):
        """True for the paper's channel: a constant delay, no jitter, loss or reordering, every
        control period."""
        return (self.jitter == 0 and self.loss == 0 and self.reorder == 0 and self.packet_every == 1
                and self.delay_trace is None)

    def models(self):
        """The forward and backward :class:`~huntcrossley.teleop.channel.ChannelModel` (the delay
        trace, if any, read here)."""
        from huntcrossley.teleop.channel import ChannelModel, read_delay_trace

        traces = read_delay_trace(self.delay_trace) if self.delay_trace else (None, None)
        return tuple(ChannelModel(delay=delay * self.dt, period=self.packet_every * self.dt,
                                  jitter=self.jitter, jitter_dist=self.jitter_dist,
                                  pareto_shape=self.pareto_shape, loss=self.loss, burst=self.burst,
                                  reorder=self.reorder, reorder_delay=self.reorder_delay,
                                  trace=trace)
                     for delay, trace in zip(self.delays, traces, strict=True))

    def schedules(self, steps, seed=0):
        """The forward and backward :class:`~huntcrossley.teleop.channel.Schedule` of a run of
        ``steps`` control periods, one independent stream of ``seed`` per direction."""
        packets = -(-int(steps) // self.packet_every)
        seeds = np.random.SeedSequence(seed).spawn(2)
        return tuple(model.schedule(packets, seed=s)
                     for model, s in zip(self.models(), seeds, strict=True))


@dataclass(frozen=True)
class Devices(Settings):
    """The master's and the follower's device (identical) and what the master may render.

    Attributes
    ----------
    mass, damping, stiffness : float
        kg (> 0), N s/m (>= 0), N/m (>= 0) (chosen: 0.75, 2, 5).
    force_limit, force_rate_limit : float
        The master renders within ``+-force_limit`` N, changing by at most ``force_rate_limit``
        N/s (:mod:`huntcrossley.teleop.master`; chosen: 50 N, 5000 N/s).
    """

    mass: float = 0.75
    damping: float = 2.0
    stiffness: float = 5.0
    force_limit: float = 50.0
    force_rate_limit: float = 5000.0

    def __post_init__(self):
        self._check_types()
        self.plant()  # noqa: B018  (validates mass, damping, stiffness)
        device_within_bounds(self)
        positive("force_limit", self.force_limit)
        positive("force_rate_limit", self.force_rate_limit)

    def plant(self):
        """The device, a :class:`~huntcrossley.plant.MassSpringDamper`."""
        from huntcrossley.plant import MassSpringDamper

        return MassSpringDamper(self.mass, self.damping, self.stiffness)


@dataclass(frozen=True)
class Estimation(Settings):
    """What the follower estimates with, where it starts, and when it says it is ready.

    Attributes
    ----------
    estimator : str
        ``guape`` (the paper's GuAPE), or a registered estimator's name under the baseline
        controller (:mod:`huntcrossley.teleop.follower`).
    estimator_settings : dict
        A registered estimator's keyword settings (none for GuAPE, whose gains are below).
    c1, c2, reference_omega, forgetting : float
        GuAPE's backstepping gains, its reference model's natural frequency (rad/s) and the
        forgetting rate of its data accumulation (1/s), as :meth:`gains` gives them; the baseline
        controller uses the first three too.
    prior_scale : float
        The a-priori set is ``prior_scale`` times the material's projection (> 0).
    handover_tol, handover_window : float
        The ready flag is latched once the RMS force error over the last ``handover_window`` s,
        all in contact, is under ``handover_tol`` N.
    """

    estimator: str = "guape"
    estimator_settings: dict = field(default_factory=dict)
    c1: float = 20.0
    c2: float = 20.0
    reference_omega: float = 60.0
    forgetting: float = 0.8
    prior_scale: float = 1.5
    handover_tol: float = 0.01
    handover_window: float = 0.5

    def __post_init__(self):
        self._check_types()
        for name in ("c1", "c2", "reference_omega", "prior_scale", "handover_tol", "handover_window"):
            positive(name, getattr(self, name))
        nonnegative("forgetting", self.forgetting)
        self._check_estimator()

    def _check_estimator(self):
        if self.estimator == "guape" and not self.estimator_settings:
            return
        from huntcrossley.estimators import ESTIMATORS

        if not isinstance(self.estimator, str) or (self.estimator != "guape"
                                                   and self.estimator not in ESTIMATORS):
            raise InputError(f"unknown estimator {self.estimator!r}; choose from guape, "
                             + ", ".join(ESTIMATORS))
        given = settings = self.estimator_settings
        if isinstance(settings, tuple):  # pairs, as a copy may carry them
            try:
                settings = dict(settings)
            except (TypeError, ValueError):
                settings = None  # not pairs: refused below
        if not isinstance(settings, dict) or not all(isinstance(k, str) for k in settings):
            raise InputError(f"estimator_settings must be a table of settings, got {given!r}")
        if settings and self.estimator == "guape":
            raise InputError("estimator_settings apply to a registered estimator, not guape "
                             "(GuAPE's gains are the setup's c1, c2, reference_omega, forgetting)")
        if "strict" in settings:
            raise InputError("estimator_settings strict: the follower's estimator skips a bad sample "
                             "and counts it (its health says so); raising would stop the loop mid-run")
        if settings:
            known = ESTIMATORS[self.estimator].defaults()
            unknown = sorted(set(settings) - set(known))
            if unknown:
                raise InputError(f"{self.estimator} has no setting {', '.join(unknown)}; its "
                                 f"settings are {', '.join(known)}")
            # the setup's own: its basis (the projection the results are judged on) and period
            own = sorted(set(settings) & {"terms", "n_delta", "L_delta", "dt"})
            if own:
                raise InputError(f"estimator_settings {', '.join(own)}: the follower's estimator "
                                 "takes the setup's basis and period; set the setup's terms, "
                                 "n_delta or dt instead")
            try:  # its values, judged by it: now, not mid-run
                ESTIMATORS[self.estimator](**settings)
            except InputError:
                raise
            except (TypeError, ValueError) as exc:  # an estimator that checks a value less kindly
                raise InputError(f"estimator_settings of {self.estimator}: {exc}") from None
        object.__setattr__(self, "estimator_settings", dict(settings))

    def __hash__(self):
        return _hash_fields(self)

    def gains(self):
        """GuAPE's gains: the paper's (:class:`~huntcrossley.guape.GuapeGains`) with these c1, c2,
        reference frequency and forgetting."""
        from huntcrossley.guape import GuapeGains

        return GuapeGains(c1=self.c1, c2=self.c2, omega=self.reference_omega,
                          forgetting=self.forgetting)


@dataclass(frozen=True)
class Rendering(Settings):
    """How the master renders: the hand-over's sigmoid and the no-pull taper
    (:mod:`huntcrossley.teleop.master`).

    Attributes
    ----------
    gamma, beta_offset : float
        Sigmoid slope (1/s, > 0) and the delay from the ready flag's arrival to its midpoint
        (s, >= 0) (chosen: 10 /s, 0.5 s).
    no_pull : bool
        Taper each Chebyshev model in over ``taper_depth`` m and clip the blend at 0 N (default);
        False renders the raw blend, as the paper does.
    taper_depth : float
        m, >= 0 (chosen: 5 mm).
    """

    gamma: float = 10.0
    beta_offset: float = 0.5
    no_pull: bool = True
    taper_depth: float = 0.005

    def __post_init__(self):
        self._check_types()
        positive("gamma", self.gamma)
        nonnegative("beta_offset", self.beta_offset)
        nonnegative("taper_depth", self.taper_depth)
        if not isinstance(self.no_pull, bool | np.bool_):
            raise InputError(f"no_pull must be true or false, got {self.no_pull!r}")


#: the largest mass (kg), damping (N s/m) and stiffness (N/m) of a device (chosen: far beyond any
#: haptic device's, and far below where the simulation's squares would overflow)
DEVICE_MAX = 1e9


def device_within_bounds(settings):
    """Refuse a device (``settings`` with ``mass``, ``damping`` and ``stiffness``, any scenario's)
    beyond :data:`DEVICE_MAX` in any of the three."""
    for name, unit in (("mass", "kg"), ("damping", "N s/m"), ("stiffness", "N/m")):
        if not getattr(settings, name) <= DEVICE_MAX:
            raise InputError(f"{name} must be at most {DEVICE_MAX:g} {unit} (far beyond any haptic "
                             f"device's), got {getattr(settings, name):g}")
#: the largest user force a setup may ask of the operator, N: any contact's (the estimators'
#: plausibility bound; a material's scaled operator, :mod:`~huntcrossley.teleop.scale`, may ask far
#: more than a hand's push of a near-void material)
OPERATOR_FORCE_MAX = FORCE_MAX


@dataclass(frozen=True)
class OperatorSettings(Settings):
    """The user's force on the master (:mod:`huntcrossley.teleop.operator`).

    Attributes
    ----------
    user_bias, user_amplitude, user_omega : float
        ``F_u = bias + amplitude sin(omega t)`` (paper: 2.5 N, 0.5 N, 6 rad/s).
    operator_trace : str, optional
        A recorded user force (CSV of ``t``, ``force``) instead.
    peak_force : float, optional
        The contact force (N, > 0) the default operator presses with on a material other than
        the paper's (:func:`huntcrossley.teleop.scale.for_material`).
    """

    user_bias: float = paper.USER_FORCE["bias"]
    user_amplitude: float = paper.USER_FORCE["amplitude"]
    user_omega: float = paper.USER_FORCE["omega"]
    operator_trace: str | None = None
    peak_force: float | None = None

    def __post_init__(self):
        self._check_types()
        for name in ("user_bias", "user_amplitude"):
            if not abs(finite(name, getattr(self, name))) <= OPERATOR_FORCE_MAX:
                raise InputError(f"{name} must be within +-{OPERATOR_FORCE_MAX:g} N (any contact's), got "
                                 f"{getattr(self, name):g}")
        nonnegative("user_omega", self.user_omega)
        _file_name("operator_trace", self.operator_trace)
        if self.peak_force is not None:
            positive("peak_force", self.peak_force)

    def operator(self):
        """The :class:`~huntcrossley.teleop.operator.Operator` (the trace, if any, read here)."""
        from huntcrossley.teleop.operator import Operator, read_force_trace

        table = read_force_trace(self.operator_trace) if self.operator_trace else None
        return Operator(self.user_bias, self.user_amplitude, self.user_omega, table)


@dataclass(frozen=True)
class SensorNoise(Settings):
    """White Gaussian errors on what the follower measures (0: the paper's exact measurements).

    Attributes
    ----------
    noise_force, noise_position, noise_velocity : float
        Standard deviations (N, m, m/s), >= 0 and at most :data:`NOISE_LIMITS`.
    """

    noise_force: float = 0.0
    noise_position: float = 0.0
    noise_velocity: float = 0.0

    def __post_init__(self):
        self._check_types()
        for name, (limit, unit) in NOISE_LIMITS.items():
            if nonnegative(name, getattr(self, name)) > limit:
                raise InputError(f"{name} must be at most {limit:g} {unit}, got {getattr(self, name):g}")

    def draw(self, steps, seed=0):
        """The errors per period, shape (steps, 3): force, position, velocity, from their own
        stream of ``seed`` (the channels keep theirs); no rows when all three are 0."""
        sigma = np.array([self.noise_force, self.noise_position, self.noise_velocity], dtype=float)
        if not sigma.any():
            return np.zeros((0, 3))
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))
        return rng.standard_normal((int(steps), 3)) * sigma
