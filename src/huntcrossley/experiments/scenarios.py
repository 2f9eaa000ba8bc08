"""The paper's scenarios, with every value the paper leaves open chosen here, in one place.

Section III (comparison study): a second-order remote device ``m x'' + c x' + k x = u - F_e``
tracks ``x_d = 0.1 + 0.05 sin(2 t)`` m into a stationary Hunt-Crossley environment whose surface is
at 0 (so ``d = x``), at 1 kHz. The values the paper does not give are :data:`COMPARISON`.

Section IV (GuAPE alone): :data:`GUAPE`. The section VI teleoperator's settings,
:class:`~huntcrossley.teleop.setup.TeleopSetup` and :data:`TELEOP`, belong to the teleoperator
(the library) and are re-exported here, where the scenarios have always been found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley import paper
from huntcrossley._compile import loop
from huntcrossley._settings import MAX_SAMPLES, Settings
from huntcrossley._validate import InputError, positive
from huntcrossley.guape import check_terms
from huntcrossley.model.law import hc_force
from huntcrossley.plant import MassSpringDamper, semi_implicit_step
from huntcrossley.teleop.settings import NOISE_LIMITS, SensorNoise, device_within_bounds
from huntcrossley.teleop.setup import SURFACE_MAX, TELEOP, TeleopSetup

__all__ = ["COMPARISON", "GUAPE", "MAX_SAMPLES", "NOISE_LIMITS", "TELEOP", "ComparisonSetup",
           "GuapeSetup", "TeleopSetup", "Trajectory", "comparison_trajectory"]


@dataclass(frozen=True)
class ComparisonSetup(Settings):
    """Section III settings. The paper states the trajectory, material and rate; the rest is ours.

    Attributes
    ----------
    K, B, n : float
        Material (paper: 300, 122, 1.5).
    dt : float
        Control and estimation period (paper: 1 kHz).
    duration : float
        Simulated time (s); at most :data:`MAX_SAMPLES` samples, as in every scenario.
    offset, amplitude, omega : float
        ``x_d = offset + amplitude sin(omega t)`` (paper: 0.1, 0.05, 2).
    mass, damping, stiffness : float
        The remote device (chosen: 0.5 kg, 2 N s/m, 5 N/m).
    kp, kv : float
        Tracking controller gains (chosen: natural frequency 20 rad/s, critically damped); the
        controller is computed-torque with measured-force compensation. Its tracking error obeys
        ``e'' + kv e' + kp e = 0``, which semi-implicit Euler keeps stable only while ``kp, kv > 0``,
        ``kv dt < 2`` and ``kp dt^2 + 2 kv dt < 4`` (the step matrix's Jury conditions); other
        gains are refused.
    noise_force, noise_position, noise_velocity : float
        Sensor noise standard deviations (N, m, m/s), white Gaussian. Chosen to match a
        6-axis force sensor of the Nano17 class (0.01 N), an optical encoder (10 um) and a
        filtered velocity estimate (1 mm/s). At most :data:`NOISE_LIMITS`.
    terms, L_delta : int, float
        Chebyshev terms and penetration limit for this study (chosen: 4 terms, whose approximation
        floor over this record, 1.9e-6 N^2, lies below Table I's Chebyshev errors, where 3 terms'
        floor, 1.9e-4 N^2, lies above the paper's KF value; L_d = 0.2 m so the deepest contact,
        0.15 m, lies inside [0, L_d]).
    seed : int
        Seed of the noise generator (a non-negative whole number).
    """

    K: float = paper.MATERIAL["K"]
    B: float = paper.MATERIAL["B"]
    n: float = paper.MATERIAL["n"]
    dt: float = 1e-3
    duration: float = 20.0
    offset: float = paper.TRAJECTORY["offset"]
    amplitude: float = paper.TRAJECTORY["amplitude"]
    omega: float = paper.TRAJECTORY["omega"]
    mass: float = 0.5
    damping: float = 2.0
    stiffness: float = 5.0
    kp: float = 400.0
    kv: float = 40.0
    noise_force: float = 0.01
    noise_position: float = 1e-5
    noise_velocity: float = 1e-3
    terms: int = 4
    L_delta: float = 0.2
    seed: int = 0

    def __post_init__(self):
        self._check(("dt", "duration", "mass", "L_delta", "kp", "kv"),
                    ("noise_force", "noise_position", "noise_velocity", "damping", "stiffness"))
        SensorNoise(self.noise_force, self.noise_position, self.noise_velocity)  # within NOISE_LIMITS
        device_within_bounds(self)
        kv_dt, kp_dt2 = self.kv * self.dt, self.kp * self.dt**2
        if not (kv_dt < 2.0 and kp_dt2 + 2.0 * kv_dt < 4.0):
            raise InputError(f"the tracking loop kp={self.kp:g}, kv={self.kv:g} is unstable at "
                             f"dt={self.dt:g} s: semi-implicit Euler needs kv dt < 2 and kp dt^2 + 2 kv "
                             f"dt < 4, got {kv_dt:.3g} and {kp_dt2 + 2.0 * kv_dt:.3g}")
        if not abs(self.omega) * self.dt < math.pi:
            raise InputError(f"omega must be below pi / dt = {math.pi / self.dt:g} rad/s (the trajectory "
                             f"would alias at 1 / dt samples per second), got {self.omega:g}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise InputError(f"seed must be a non-negative whole number, got {self.seed!r}")
        deepest, fastest = self.offset + abs(self.amplitude), abs(self.amplitude * self.omega)
        self._check_force("the material", self.K, self.B, self.n, deepest, fastest,
                          f"the deepest depth {deepest:g} m and the fastest rate {fastest:g} m/s")


COMPARISON = ComparisonSetup()


@dataclass
class Trajectory:
    """A simulated contact record: true and measured depth, rate and force at each sample."""

    t: np.ndarray
    d: np.ndarray
    dd: np.ndarray
    force: np.ndarray
    d_meas: np.ndarray
    dd_meas: np.ndarray
    force_meas: np.ndarray


def comparison_trajectory(setup: ComparisonSetup = COMPARISON) -> Trajectory:
    """Simulate the section III contact (see :class:`ComparisonSetup`).

    The device is integrated by semi-implicit Euler at ``dt``; the controller sees measured
    position, velocity and force, ``u = m (x_d'' + kp (x_d - x) + kv (x_d' - x')) + c x' + k x + F``.
    """
    s = setup
    steps = int(round(s.duration / s.dt))
    t = np.arange(steps) * s.dt
    rng = np.random.default_rng(s.seed)
    noise = rng.standard_normal((3, steps)) * np.array(
        [[s.noise_position], [s.noise_velocity], [s.noise_force]]
    )
    d, dd, f = np.empty(steps), np.empty(steps), np.empty(steps)
    device = MassSpringDamper(s.mass, s.damping, s.stiffness)
    state = np.array([s.offset, s.amplitude * s.omega])  # on the trajectory at t = 0
    _track(t, noise, (s.K, s.B, s.n), (s.offset, s.amplitude, s.omega),
           (device.mass, device.damping, device.stiffness, device.a1, device.a2, device.b),
           (s.kp, s.kv), s.dt, state, d, dd, f)
    bad = np.flatnonzero(~(np.isfinite(d) & np.isfinite(dd) & np.isfinite(f)))
    if bad.size:  # what the stability rule cannot see: the noise's push on a device too light
        raise InputError(f"the section III record runs beyond the float range at t = {t[bad[0]]:.6g} s "
                         f"(mass {s.mass:g} kg, damping {s.damping:g} N s/m, stiffness {s.stiffness:g} "
                         f"N/m, kp {s.kp:g}, kv {s.kv:g}, force noise {s.noise_force:g} N)")
    return Trajectory(t, d, dd, f, d + noise[0], dd + noise[1], f + noise[2])


@loop
def _track(t, noise, material, trajectory, device, gains, dt, x, d, dd, f):
    """The section III loop: record, measure, control, integrate (:func:`comparison_trajectory`)."""
    K, B, n = material
    offset, amplitude, omega = trajectory
    mass, damping, stiffness, a1, a2, b = device
    kp, kv = gains
    for k in range(t.shape[0]):
        d[k], dd[k] = x[0], x[1]
        f[k] = max(hc_force(x[0], x[1], K, B, n), 0.0)  # a surface cannot pull
        xm, vm, fm = x[0] + noise[0, k], x[1] + noise[1, k], f[k] + noise[2, k]
        xd = offset + amplitude * math.sin(omega * t[k])
        vd = amplitude * omega * math.cos(omega * t[k])
        ad = -amplitude * omega**2 * math.sin(omega * t[k])
        u = mass * (ad + kp * (xd - xm) + kv * (vd - vm)) + damping * vm + stiffness * xm + fm
        semi_implicit_step(x, a1, a2, b, u, f[k], dt)


@dataclass(frozen=True)
class GuapeSetup(Settings):
    """The follower alone under GuAPE (section IV), with the values the paper leaves open.

    Attributes
    ----------
    K, B, n : float
        Environment (paper: 300, 122, 1.5).
    x_e : float
        Surface position (paper, section VI: 0.01 m).
    mass, damping, stiffness : float
        The device (chosen: 0.5 kg, 2 N s/m, 5 N/m, i.e. a1 = 10, a2 = 4, b = 2).
    terms, n_delta : int, float
        Chebyshev basis (paper: 3 terms, N_d = 20).
    depth, amplitude, omegas : float, float, tuple
        The reference command ``r = x_e + depth + amplitude (sin(w1 t) + 0.5 sin(w2 t))`` (chosen to
        press about 4 cm into the material, the depth the section VI teleoperator reaches, with two
        tones inside the loop's 20 rad/s bandwidth, fast enough to excite the damping terms);
        depth > 0, amplitude >= 0, two positive frequencies in rad/s.
    prior_scale : float
        ``theta_hat(0) = prior_scale x`` the projected theta (chosen: 1.5, deliberately wrong, as
        the paper's a-priori set is "greater than the true parameters"; > 0).
    duration, dt : float
        10 s at 1 kHz.
    """

    K: float = paper.MATERIAL["K"]
    B: float = paper.MATERIAL["B"]
    n: float = paper.MATERIAL["n"]
    x_e: float = paper.X_E
    mass: float = 0.5
    damping: float = 2.0
    stiffness: float = 5.0
    terms: int = paper.TERMS
    n_delta: float = paper.N_DELTA
    depth: float = 0.04
    amplitude: float = 0.015
    omegas: tuple = (5.0, 13.0)
    prior_scale: float = 1.5
    duration: float = 10.0
    dt: float = 1e-3

    def __post_init__(self):
        self._check(("mass", "duration", "dt", "n_delta", "prior_scale", "depth"),
                    ("damping", "stiffness", "amplitude"))
        device_within_bounds(self)
        check_terms(self.terms)
        if not 0.0 <= self.x_e <= SURFACE_MAX:
            raise InputError(f"x_e (the surface) must be from 0 to {SURFACE_MAX:g} m ahead of the device's "
                             f"start at 0 m, got {self.x_e:g}")
        try:  # two positive numbers, as every setting's number is checked
            if not (isinstance(self.omegas, tuple | list) and len(self.omegas) == 2):
                raise InputError
            omegas = tuple(positive("omega", w) for w in self.omegas)
        except InputError:
            raise InputError(f"omegas must be two positive finite frequencies (rad/s), got "
                             f"{self.omegas!r}") from None
        object.__setattr__(self, "omegas", omegas)  # frozen: hashable, as read
        deepest = self.depth + 1.5 * self.amplitude
        fastest = self.amplitude * (omegas[0] + 0.5 * omegas[1])
        self._check_force("the material", self.K, self.B, self.n, deepest, fastest,
                          f"the command's deepest depth {deepest:g} m and fastest rate {fastest:g} m/s")

    def command(self, t):
        """The reference command r(t) (m)."""
        w1, w2 = self.omegas
        return self.x_e + self.depth + self.amplitude * (np.sin(w1 * t) + 0.5 * np.sin(w2 * t))


GUAPE = GuapeSetup()
