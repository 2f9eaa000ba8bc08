"""The section VI teleoperator's settings: :class:`TeleopSetup` and the paper's :data:`TELEOP`.

Every value the paper leaves open is chosen here, in one place. A setup is a flat record of
settings (the names of a TOML file and a sweep spec) composed of small components
(:mod:`huntcrossley.teleop.settings`), which it builds from its fields when it is built and which
validate themselves; the setup checks only what ties them together. So Python, TOML and sweep
callers, and the command line, meet the same rules.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Literal  # noqa: F401  (resolves jitter_dist's annotation, copied from the channel)

import numpy as np

from huntcrossley import paper
from huntcrossley._settings import MAX_SAMPLES, Settings
from huntcrossley._validate import InputError
from huntcrossley.teleop.settings import (
    NOISE_LIMITS,
    ChannelSettings,
    Devices,
    Estimation,
    OperatorSettings,
    Rendering,
    SensorNoise,
    _hash_fields,
    trace_clash,
)

__all__ = ["COMPONENTS", "NOISE_LIMITS", "TELEOP", "TeleopSetup"]

#: the setup's components: attribute -> class, each built from the setup's fields of its names
COMPONENTS = {"channel": ChannelSettings, "devices": Devices, "estimation": Estimation,
              "rendering": Rendering, "operator": OperatorSettings, "sensors": SensorNoise}

_COMPONENT_FIELDS = {name: (cls, tuple(f.name for f in fields(cls))) for name, cls in COMPONENTS.items()}

#: the setup's fields in their order (a sweep's parameters, a report's setup table, the
#: constructor's): the run's and the material's, and every component's
_FIELD_ORDER = """K B n x_e mass damping stiffness c1 c2 reference_omega forgetting rtt duration dt
    user_bias user_amplitude user_omega operator_trace terms n_delta prior_scale handover_tol
    handover_window gamma beta_offset jitter jitter_dist pareto_shape loss burst reorder reorder_delay
    packet_rate delay_trace seed estimator estimator_settings material_step material_ramp layer
    surface_motion environment no_pull taper_depth force_limit force_rate_limit noise_force
    noise_position noise_velocity peak_force""".split()


def _declare_components(cls):
    """Declare on ``cls`` (before it is made a dataclass) every component's fields, each with its
    component's annotation and default, so that a default is written once; and put all its fields
    in the order of :data:`_FIELD_ORDER`."""
    own = cls.__dict__.get("__annotations__", {})
    declared = {f.name: f for part in COMPONENTS.values() for f in fields(part)}
    if set(_FIELD_ORDER) != set(own) | set(declared) or len(_FIELD_ORDER) != len(set(_FIELD_ORDER)):
        raise TypeError("_FIELD_ORDER must name each of the setup's and its components' fields once")
    annotations = {}
    for name in _FIELD_ORDER:
        if name in own:
            annotations[name] = own[name]
            continue
        f = declared[name]
        annotations[name] = f.type
        setattr(cls, name, f.default if f.default_factory is MISSING
                else field(default_factory=f.default_factory))
    cls.__annotations__ = annotations
    return cls


#: the farthest surface from the devices' start, m, and the largest amplitude of its motion
#: (chosen: a haptic device's workspace is well within a metre)
SURFACE_MAX = SURFACE_MOTION_MAX = 1.0


@dataclass(frozen=True)
@_declare_components
class TeleopSetup(Settings):
    """The section VI teleoperator, with the values the paper leaves open, and the testbed's
    channel, follower, environment and rendering settings (docs/teleoperation.md).

    Every setting is a field, so a sweep or a TOML file (:meth:`with_mapping`) can set any of them.
    The setup is composed of small components (:mod:`huntcrossley.teleop.settings`), built from
    its fields of the same names and each validating its own, and each teleoperator part takes
    only its component:

    ``channel`` (:class:`~huntcrossley.teleop.settings.ChannelSettings`)
        rtt, dt, jitter, jitter_dist, pareto_shape, loss, burst, reorder, reorder_delay,
        packet_rate, delay_trace;
    ``devices`` (:class:`~huntcrossley.teleop.settings.Devices`)
        mass, damping, stiffness, force_limit, force_rate_limit;
    ``estimation`` (:class:`~huntcrossley.teleop.settings.Estimation`; ``gains`` its
    :class:`~huntcrossley.guape.GuapeGains`)
        estimator, estimator_settings, c1, c2, reference_omega, forgetting, prior_scale,
        handover_tol, handover_window;
    ``rendering`` (:class:`~huntcrossley.teleop.settings.Rendering`)
        gamma, beta_offset, no_pull, taper_depth;
    ``operator`` (:class:`~huntcrossley.teleop.settings.OperatorSettings`)
        user_bias, user_amplitude, user_omega, operator_trace, peak_force;
    ``sensors`` (:class:`~huntcrossley.teleop.settings.SensorNoise`)
        noise_force, noise_position, noise_velocity;
    ``contact`` (:class:`~huntcrossley.teleop.environment.ContactEnvironment`)
        K, B, n, x_e, material_step, material_ramp, layer, surface_motion;

    and ``duration``, ``dt``, ``terms``, ``n_delta`` (``basis``), ``seed`` and ``environment``
    are the run's own. The setup checks what ties components together: a run of 10 to
    :data:`~huntcrossley._settings.MAX_SAMPLES` periods, the hand-over window within it, the
    reference model stable at ``dt``, a material change within the run, every material within
    what the basis can hold; and, in :meth:`with_`, a delay trace not given with the round trip
    or jitter it replaces. :meth:`compose` builds a setup from components.

    Attributes
    ----------
    K, B, n, x_e : float
        Environment (paper: 300, 122, 1.5, surface at 0.01 m, known a priori).
    mass, damping, stiffness : float
        Master and follower, identical (chosen: 0.75 kg, 2 N s/m, 5 N/m).
    c1, c2, reference_omega : float
        The follower's backstepping gains and reference-model natural frequency (critically
        damped; chosen: 20, 20, 60 rad/s).
    forgetting : float
        Forgetting rate sigma (1/s) of GuAPE's data accumulation, an extension (the paper's is 0,
        see :class:`~huntcrossley.guape.GuapeGains`). Chosen 0.8 /s: without it the accumulation
        saturates on the contact transient (first touch at 0.24 m/s, depths to 54 mm), where three
        Chebyshev terms fit the law differently than at the 31-46 mm the contact then settles in;
        and its memory, about ``1/sigma`` s, is how long a changed material is rendered wrong.
        Devices and gains were chosen by ``benchmarks/teleop_sweep.py`` (a low worst-case force
        MSE over round trips of 0, 0.5 and 2 s, over the setting and its grid neighbours), sigma
        then for these devices by the same runs and a material that stiffens threefold
        (docs/teleoperation.md).
    rtt : float
        Round-trip delay (paper: 2 s), split evenly (the forward half rounded down to a sample).
    duration, dt : float
        10 s at 1 kHz (paper).
    user_bias, user_amplitude, user_omega : float
        User force ``F_u = 2.5 + 0.5 sin(6 t)`` N (paper).
    operator_trace : str, optional
        A recorded user force (CSV of ``t``, ``force``) instead of the scripted one.
    terms, n_delta : int, float
        Chebyshev basis (paper: 3 terms, N_d = 20).
    prior_scale : float
        The a-priori set ``theta_1 = prior_scale x`` the projection (paper: "too large"; 1.5).
    handover_tol, handover_window : float
        The hand-over starts when the follower's RMS error between estimated and measured force
        over the last ``handover_window`` s, all in contact, falls under ``handover_tol`` N
        (chosen: 0.01 N over 0.5 s).
    gamma, beta_offset : float
        Sigmoid slope (1/s) and the delay from the ready signal's arrival to the midpoint
        ``beta`` (s) (chosen: 10 /s, 0.5 s).
    jitter, jitter_dist, pareto_shape : float, str, float
        Standard deviation of each one-way delay (s; 0: the paper's constant delay), its
        distribution (``normal``, ``uniform`` or heavy-tailed ``pareto``; other than normal only
        with jitter above 0) and the Pareto shape (> 2) (:mod:`huntcrossley.teleop.channel`).
    loss, burst : float
        Fraction of packets lost in each direction, in [0, 1), and the mean loss-burst length in
        packets (1: independent losses; more, which needs ``loss`` above 0: Gilbert-Elliott
        bursts).
    reorder, reorder_delay : float
        Probability that a packet is held back, and by how long (s), so that later ones overtake it.
    packet_rate : float, optional
        Packets per second in each direction (default: one per control period); ``1 / (rate dt)``
        must be a whole number.
    delay_trace : str, optional
        A recorded one-way delay trace (CSV, :func:`~huntcrossley.teleop.channel.read_delay_trace`)
        replacing the round trip's constant delay and the jitter.
    seed : int
        Seed of every random element of the run (the channels' jitter, loss and reordering).
    estimator : str
        The follower's estimator: ``guape`` (the paper's GuAPE, controller and estimator in one),
        or a registered estimator's name (:data:`huntcrossley.estimators.ESTIMATORS`) under the
        baseline controller (:mod:`huntcrossley.teleop.follower`).
    estimator_settings : dict
        Keyword settings for a registered estimator (its constructor's), beyond the setup's basis
        and sample period, which are passed where the estimator takes them.
    material_step : (K, B, n, T), optional
        The material becomes K, B, n at time T (s), within the run (``T < duration``): a step, or
        a ramp over ``material_ramp`` s.
    material_ramp : float
        Duration of the material change (s; 0: a step).
    layer : (K, B, n, depth), optional
        A second material below ``depth`` (m) of penetration, in series with the first.
    surface_motion : (amplitude, omega), optional
        The surface moves as ``x_e + amplitude sin(omega t)`` (m, rad/s); both sides still model
        the contact from ``x_e``.
    environment : Environment, optional
        A user's environment component (:mod:`huntcrossley.teleop.environment`), replacing the
        built-in one and the material fields above.
    no_pull : bool
        Render a force that never pulls and does not step at first contact (default): each
        Chebyshev model force is tapered by ``s^2 (3 - 2 s)``, ``s = d / taper_depth`` clipped to
        [0, 1], and the blend is clipped at 0 N. False renders the raw blend, as the paper does
        (it dips to about -0.2 N at first contact, docs/paper-notes.md).
    taper_depth : float
        Depth (m) over which the Chebyshev models are tapered in (chosen: 5 mm, where the 3-term
        projection of the paper's material first meets the law; below it the regression is wrong
        anyway, negative up to 2.7 mm).
    force_limit, force_rate_limit : float
        The master device's limits on what it renders: the force within ``+-force_limit`` N and
        its change at most ``force_rate_limit`` N/s; a model asking for more is clamped and the
        periods counted (:mod:`huntcrossley.teleop.master`). Chosen: 50 N and 5000 N/s, far above
        the paper's scenario (docs/teleoperation.md), which they leave unchanged.
    noise_force, noise_position, noise_velocity : float
        Standard deviations (N, m, m/s) of white Gaussian errors on what the follower measures:
        its contact force, position and velocity, drawn from their own stream of ``seed``
        (default 0: the paper's exact measurements). The estimator is fed the measured values
        (GuAPE, which measures no force, the measured position and velocity); the force MSE is
        still judged against the environment's own force. At most :data:`NOISE_LIMITS`.
    peak_force : float, optional
        The contact force (N) the default operator presses with, for a material other than the
        paper's (default 3 N, the paper's operator's peak): the operator's force, the basis
        range, the hand-over tolerance, the devices' damping and the follower's gains (c1, c2 and
        GuAPE's forgetting), wherever left at the paper's values, are then chosen from the material
        when the run starts (:func:`huntcrossley.teleop.scale.for_material`); the paper's scenario
        keeps its own.
    """

    # the run's and the material's own settings; every component's are declared by
    # _declare_components, with the component's annotation and default
    K: float = paper.MATERIAL["K"]
    B: float = paper.MATERIAL["B"]
    n: float = paper.MATERIAL["n"]
    x_e: float = paper.X_E
    duration: float = paper.TELEOP["duration"]
    terms: int = paper.TERMS
    n_delta: float = paper.N_DELTA
    seed: int = 0
    material_step: tuple[float, float, float, float] | None = None
    material_ramp: float = 0.0
    layer: tuple[float, float, float, float] | None = None
    surface_motion: tuple[float, float] | None = None
    environment: object | None = None

    def _check_material_force(self, name, K, B, n):
        """The force at the basis depth ``L_d = 2 / n_delta`` and 1 m/s within the plausible."""
        depth = 2.0 / self.n_delta
        self._check_force(name, K, B, n, depth, 1.0, f"the basis depth {depth:g} m and 1 m/s")

    def __post_init__(self):
        # the run itself: its length, basis and seed
        self._check(("duration", "dt", "n_delta"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise InputError(f"seed must be a whole number >= 0, got {self.seed!r}")
        for name, size, what in (("material_step", 4, "K,B,n@T"), ("layer", 4, "K, B, n, depth"),
                                 ("surface_motion", 2, "amplitude, omega")):
            value = getattr(self, name)
            if value is None:
                continue
            try:
                values = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise InputError(f"{name} must be {size} numbers ({what}), got {value!r}") from None
            if len(values) != size or not all(math.isfinite(v) for v in values):
                raise InputError(f"{name} must be {size} finite numbers ({what}), got {value!r}")
            object.__setattr__(self, name, values)
        # the components, each validating its own fields
        for name, (cls, names) in _COMPONENT_FIELDS.items():
            object.__setattr__(self, name, cls(**{key: getattr(self, key) for key in names}))
        if self.estimation.estimator_settings is not self.estimator_settings:
            object.__setattr__(self, "estimator_settings", self.estimation.estimator_settings)
        from huntcrossley.teleop.environment import ContactEnvironment, Environment

        object.__setattr__(self, "contact", ContactEnvironment.of(
            self.K, self.B, self.n, self.x_e, self.material_step, self.material_ramp, self.layer,
            self.surface_motion))
        if self.environment is not None and not isinstance(self.environment, Environment):
            raise InputError("environment must be an Environment object (from Python); a "
                             "setup file sets material_step, layer or surface_motion instead")
        # the rules that tie components together
        if self.handover_window / self.dt > MAX_SAMPLES:
            raise InputError(f"handover_window must be at most {MAX_SAMPLES:,} samples "
                             f"({MAX_SAMPLES * self.dt:g} s), got {self.handover_window:g} s")
        nyquist = math.pi / self.dt
        if not self.user_omega < nyquist:
            raise InputError(f"user_omega must be below pi / dt = {nyquist:g} rad/s (the force would "
                             f"alias at 1 / dt samples per second), got {self.user_omega:g}")
        if self.surface_motion is not None:
            amplitude, omega = self.surface_motion
            if not (abs(amplitude) <= SURFACE_MOTION_MAX and omega < nyquist):
                raise InputError(f"surface_motion must be an amplitude within +-{SURFACE_MOTION_MAX:g} m "
                                 f"and an omega below pi / dt = {nyquist:g} rad/s, got "
                                 f"{self.surface_motion}")
        if not 0.0 <= self.x_e <= SURFACE_MAX:
            raise InputError(f"x_e (the surface) must be from 0 to {SURFACE_MAX:g} m ahead of the devices' "
                             f"start at 0 m, got {self.x_e:g}")
        if not self.reference_omega * self.dt < 2:
            raise InputError(f"reference_omega must be below 2 / dt = {2 / self.dt:g} rad/s (the "
                             f"reference model is stepped by explicit Euler), got {self.reference_omega:g}")
        from huntcrossley.guape import check_terms

        if self.estimator == "guape":
            check_terms(self.terms)
        if self.environment is None:
            self._check_material_force("the material", self.K, self.B, self.n)
            if not self.K > 0:  # the operator's push finds no depth where it is held
                raise InputError(f"the material's K must be positive for teleoperation (the operator "
                                 f"presses into it), got {self.K:g}")
        if self.material_step is not None:
            self._check_material_force("the stepped material", *self.material_step[:3])
            if self.material_step[3] >= self.duration:
                raise InputError(f"material_step changes the material at {self.material_step[3]:g} s, "
                                 f"not within the run's {self.duration:g} s duration")
        if self.layer is not None:
            self._check_material_force("the layer", *self.layer[:3])

    @classmethod
    def compose(cls, *parts, **values):
        """A setup from components (:mod:`huntcrossley.teleop.settings`, a
        :class:`~huntcrossley.teleop.environment.ContactEnvironment` for the material) and flat
        settings; a setting given twice must agree.

        >>> from huntcrossley.teleop.settings import ChannelSettings, Devices
        >>> TeleopSetup.compose(ChannelSettings(rtt=0.5, loss=0.05), Devices(mass=1.0)).rtt
        0.5
        """
        from huntcrossley.teleop.environment import ContactEnvironment

        for part in parts:
            if isinstance(part, ContactEnvironment):
                flat = _contact_fields(part)
            elif type(part) in COMPONENTS.values():
                flat = {f.name: getattr(part, f.name) for f in fields(part)}
            else:
                raise InputError(f"compose takes the setup's components, got {type(part).__name__}")
            for key, value in flat.items():
                if key in values and values[key] != value:
                    raise InputError(f"{key} is given twice, as {values[key]!r} and {value!r}")
                values[key] = value
        return cls(**values)

    def with_(self, **changes):
        """A copy with some settings changed; a delay trace and the round trip or jitter it
        replaces are not given together (see :class:`~huntcrossley.teleop.settings.ChannelSettings`)."""
        out = super().with_(**changes)
        clash = [name for name in ("rtt", "jitter") if name in changes]
        if out.delay_trace is not None and clash:
            raise InputError(trace_clash(clash))
        return out

    def __hash__(self):  # estimator_settings is a dict: hash its items
        return _hash_fields(self)

    @property
    def gains(self):
        """GuAPE's gains of this setup (:meth:`~huntcrossley.teleop.settings.Estimation.gains`)."""
        return self.estimation.gains()

    @property
    def basis(self):
        """The follower's Chebyshev basis (``terms``, ``n_delta``)."""
        from huntcrossley.model.chebyshev import ChebyshevBasis

        return ChebyshevBasis(terms=self.terms, n_delta=self.n_delta)

    @property
    def steps(self):
        """Control periods in the run."""
        return int(round(self.duration / self.dt))

    @property
    def delays(self):
        """(forward, backward) delay in samples; they add up to the round trip exactly."""
        return self.channel.delays

    @property
    def packet_every(self):
        """Control periods between two packets in each direction (1 unless ``packet_rate``)."""
        return self.channel.packet_every

    @property
    def ideal_channel(self):
        """True for the paper's channel: a constant delay, no jitter, loss or reordering, every
        control period."""
        return self.channel.ideal


def _contact_fields(env):
    """The setup's material fields of a built-in environment (the inverse of
    :meth:`~huntcrossley.teleop.environment.ContactEnvironment.of`)."""
    out = {"K": env.K, "B": env.B, "n": env.n, "x_e": env.x_e, "material_ramp": env.ramp,
           "material_step": None if env.after is None else (*env.after, env.change_at),
           "layer": None if env.layer is None else (*env.layer, env.layer_depth),
           "surface_motion": None}
    if env.amplitude or env.omega:
        out["surface_motion"] = (env.amplitude, env.omega)
    return out


TELEOP = TeleopSetup()
