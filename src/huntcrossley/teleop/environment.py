"""What the follower touches: the environment component, and how to add one.

An environment is a compiled function and the parameters it reads::

    force, surface = kernel(params, t, x, v)

``params`` a 1-D float64 array, ``t`` the time (s), ``x``, ``v`` the tool's position (m) and
velocity (m/s); it returns the contact force on the tool (N, pushing it back; 0 out of contact)
and where the surface is (m). The follower measures the force; the master's transparency metric
evaluates the same function at the master's position. Both sides *model* the contact from the
a-priori surface position ``x_e`` of the setup (the paper's assumption), whatever the surface
does.

:class:`ContactEnvironment` is the built-in kernel: the paper's Hunt-Crossley material (eq. (1),
``F = d^n (K + B dd)``, a surface that cannot pull), optionally

- changing at a time: from ``change_at`` on the material becomes ``after``, at once (a step) or
  with K, B, n interpolated linearly over ``ramp`` s;
- layered: below the depth ``layer_depth`` a second material ``layer`` takes over, in series with
  the first: ``F = F_1(L, dd) + F_2(d - L, dd)`` for ``d > L`` (continuous at ``L``);
- moving: the surface at ``x_e + A sin(w t)``, the depth and its rate taken relative to it.

A new environment is a subclass of :class:`Environment` with its own kernel, compiled with
:func:`environment_kernel` (numba, no Python objects inside), for instance a Kelvin-Voigt wall::

    import numpy as np
    from huntcrossley.teleop import Environment, environment_kernel

    @environment_kernel
    def kelvin_voigt(params, t, x, v):
        x_e, k, c = params[0], params[1], params[2]
        d = x - x_e
        return (max(k * d + c * v, 0.0) if d > 0 else 0.0), x_e

    class KelvinVoigt(Environment):
        kernel = kelvin_voigt

        def __init__(self, x_e=0.01, k=200.0, c=5.0):
            self.x_e, self.k, self.c = x_e, k, c

        def parameters(self):
            return np.array([self.x_e, self.k, self.c])

    run = simulate_teleop(TELEOP.with_(environment=KelvinVoigt()))

A run with a user's kernel compiles the offline loop for it once per session (numba cannot cache
a loop that takes a compiled function as an argument across sessions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from huntcrossley._compile import helper
from huntcrossley._validate import InputError, finite, nonnegative, positive
from huntcrossley.model.contact import HuntCrossley
from huntcrossley.model.law import hc_force

__all__ = ["ContactEnvironment", "Environment", "contact_force", "environment_for",
           "environment_kernel"]

# the built-in kernel's parameters: positions in the array a compiled kernel reads (numba takes no
# objects), filled in one place, ContactEnvironment.parameters
(P_XE, P_K, P_B, P_N, P_AT, P_RAMP, P_K2, P_B2, P_N2, P_LAYER, P_K3, P_B3, P_N3, P_AMP,
 P_OMEGA) = range(15)
N_PARAMS = 15


def environment_kernel(fn):
    """Compile a user's environment kernel ``fn(params, t, x, v) -> (force, surface)``."""
    return njit(cache=False, nogil=True, error_model="numpy")(fn)


@helper
def contact_force(params, t, x, v):
    """The built-in environment (:class:`ContactEnvironment`): ``(force, surface)``."""
    surface = params[P_XE]
    rate = 0.0
    if params[P_AMP] != 0.0:
        surface += params[P_AMP] * math.sin(params[P_OMEGA] * t)
        rate = params[P_AMP] * params[P_OMEGA] * math.cos(params[P_OMEGA] * t)
    d = x - surface
    dd = v - rate
    K, B, n = params[P_K], params[P_B], params[P_N]
    if t >= params[P_AT]:
        ramp = params[P_RAMP]
        w = 1.0 if ramp <= 0.0 else min((t - params[P_AT]) / ramp, 1.0)
        K += w * (params[P_K2] - K)
        B += w * (params[P_B2] - B)
        n += w * (params[P_N2] - n)
    layer = params[P_LAYER]
    if d <= layer:
        f = hc_force(d, dd, K, B, n)
    else:
        f = hc_force(layer, dd, K, B, n) + hc_force(d - layer, dd, params[P_K3], params[P_B3],
                                                    params[P_N3])
    return max(f, 0.0), surface  # a surface cannot pull


class Environment:
    """Base class of an environment component (module docstring).

    A subclass sets ``kernel`` (a function compiled by :func:`environment_kernel`) and implements
    :meth:`parameters`.
    """

    kernel = None

    @classmethod
    def compiled(cls):
        """The kernel (read from the class: a compiled function would bind as a method)."""
        if cls.kernel is None:
            raise TypeError(f"{cls.__name__} sets no kernel")
        return cls.kernel

    def parameters(self):
        """The kernel's ``params`` (1-D float64 array)."""
        raise NotImplementedError

    def describe(self):
        """One line for reports."""
        return type(self).__name__

    def force(self, t, x, v):
        """``(force, surface)`` at one time and tool state, from Python."""
        return self.compiled()(np.ascontiguousarray(self.parameters(), dtype=float), float(t),
                               float(x), float(v))


def _material(name, value):
    if value is None:
        return None
    try:
        K, B, n = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three numbers K, B, n, got {value!r}") from None
    HuntCrossley(K, B, n)
    return K, B, n


@dataclass(frozen=True)
class ContactEnvironment(Environment):
    """The built-in environment (module docstring).

    Parameters
    ----------
    K, B, n : float
        The material (eq. (1)).
    x_e : float
        Rest position of the surface (m).
    after : (K, B, n), optional
        The material from ``change_at`` on.
    change_at, ramp : float
        When the material changes (s) and over how long (s; 0: a step).
    layer : (K, B, n), optional
        The material below ``layer_depth`` (m).
    layer_depth : float
    amplitude, omega : float
        The surface moves as ``x_e + amplitude sin(omega t)`` (m, rad/s).
    """

    K: float = 300.0
    B: float = 122.0
    n: float = 1.5
    x_e: float = 0.01
    after: tuple | None = None
    change_at: float = math.inf
    ramp: float = 0.0
    layer: tuple | None = None
    layer_depth: float = math.inf
    amplitude: float = 0.0
    omega: float = 0.0

    kernel = contact_force

    def __post_init__(self):
        HuntCrossley(self.K, self.B, self.n)
        finite("x_e", self.x_e)
        object.__setattr__(self, "after", _material("the changed material", self.after))
        object.__setattr__(self, "layer", _material("the layer's material", self.layer))
        if self.after is not None:
            nonnegative("material change time", self.change_at)
        nonnegative("ramp", self.ramp)
        if self.layer is not None:
            positive("layer depth", self.layer_depth)
        nonnegative("surface amplitude", self.amplitude)
        nonnegative("surface frequency", self.omega)

    @classmethod
    def of(cls, K, B, n, x_e, material_step=None, material_ramp=0.0, layer=None,
           surface_motion=None):
        """The environment a setup's material fields describe
        (:class:`~huntcrossley.teleop.setup.TeleopSetup`): ``material_step = (K, B, n, T)``,
        ``material_ramp``, ``layer = (K, B, n, depth)``, ``surface_motion = (amplitude, omega)``
        (each optional, as numbers)."""
        nonnegative("material_ramp", material_ramp)
        after, change_at = None, math.inf
        if material_step is not None:
            *after, change_at = material_step
            HuntCrossley(*after)
            nonnegative("material step time", change_at)
        layer_material, depth = None, math.inf
        if layer is not None:
            *layer_material, depth = layer
        amplitude, omega = (0.0, 0.0) if surface_motion is None else surface_motion
        return cls(K=K, B=B, n=n, x_e=x_e, after=after, change_at=change_at, ramp=material_ramp,
                   layer=layer_material, layer_depth=depth, amplitude=amplitude, omega=omega)

    def parameters(self):
        """The kernel's ``params``, laid out as the ``P_*`` indices name them: the one place the
        built-in environment's settings become that array."""
        after = self.after or (self.K, self.B, self.n)
        layer = self.layer or (0.0, 0.0, 1.0)
        return np.array([self.x_e, self.K, self.B, self.n,
                         self.change_at if self.after is not None else math.inf, self.ramp, *after,
                         self.layer_depth if self.layer is not None else math.inf, *layer,
                         self.amplitude, self.omega])

    def material_at(self, t):
        """``(K, B, n)`` of the top material at time ``t``."""
        p = self.parameters()
        if t < p[P_AT]:
            return self.K, self.B, self.n
        w = 1.0 if self.ramp <= 0 else min((t - p[P_AT]) / self.ramp, 1.0)
        return tuple(a + w * (b - a) for a, b in zip((self.K, self.B, self.n), p[P_K2:P_N2 + 1],
                                                      strict=True))

    def describe(self):
        parts = [f"Hunt-Crossley K={self.K:g}, B={self.B:g}, n={self.n:g}, surface at {self.x_e:g} m"]
        if self.after is not None:
            K, B, n = self.after
            how = f"over {self.ramp:g} s" if self.ramp > 0 else "(step)"
            parts.append(f"becoming K={K:g}, B={B:g}, n={n:g} at {self.change_at:g} s {how}")
        if self.layer is not None:
            K, B, n = self.layer
            parts.append(f"over K={K:g}, B={B:g}, n={n:g} below {1e3 * self.layer_depth:g} mm")
        if self.amplitude > 0:
            parts.append(f"surface moving {1e3 * self.amplitude:g} mm at {self.omega:g} rad/s")
        return ", ".join(parts)


def environment_for(setup):
    """The environment of a :class:`~huntcrossley.teleop.setup.TeleopSetup`: its ``environment``
    if set, else the built-in one its material fields describe (``setup.contact``)."""
    return setup.environment if setup.environment is not None else setup.contact
