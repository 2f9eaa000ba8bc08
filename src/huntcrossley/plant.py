"""Second-order devices: ``m x'' + c x' + k x = u - F_ext`` (paper sections IV and VI).

In the paper's notation ``x1' = x2``, ``x2' = -a1 x1 - a2 x2 + b (u - F_e)`` with
``a1 = k / m``, ``a2 = c / m``, ``b = 1 / m``. One equation of motion, :func:`acceleration`, and
the two integrators the simulations use.
"""

from __future__ import annotations

from dataclasses import dataclass

from huntcrossley._compile import helper
from huntcrossley._validate import nonnegative, positive

__all__ = ["MassSpringDamper", "acceleration", "euler_step", "semi_implicit_step"]


@helper
def acceleration(x, v, a1, a2, b, u, f_ext):
    """``x2' = -a1 x1 - a2 x2 + b (u - F_ext)`` (section IV)."""
    return -a1 * x - a2 * v + b * (u - f_ext)


@helper
def euler_step(x, a1, a2, b, u, f_ext, dt):
    """One explicit Euler step of the device state ``x = [position, velocity]`` in place (the step
    GuAPE's filters take, so that the swapping filter's identity holds to round-off)."""
    acc = acceleration(x[0], x[1], a1, a2, b, u, f_ext)
    x[0] += dt * x[1]
    x[1] += dt * acc


@helper
def semi_implicit_step(x, a1, a2, b, u, f_ext, dt):
    """One semi-implicit (symplectic) Euler step in place: velocity first, then position."""
    x[1] += dt * acceleration(x[0], x[1], a1, a2, b, u, f_ext)
    x[0] += dt * x[1]


@dataclass(frozen=True)
class MassSpringDamper:
    """A mass-spring-damper device.

    Parameters
    ----------
    mass : float
        kg (> 0).
    damping : float
        N s/m (>= 0).
    stiffness : float
        N/m (>= 0).
    """

    mass: float = 0.5
    damping: float = 2.0
    stiffness: float = 5.0

    def __post_init__(self):
        positive("mass", self.mass)
        nonnegative("damping", self.damping)
        nonnegative("stiffness", self.stiffness)

    @property
    def a1(self):
        """``k / m``."""
        return self.stiffness / self.mass

    @property
    def a2(self):
        """``c / m``."""
        return self.damping / self.mass

    @property
    def b(self):
        """``1 / m``."""
        return 1.0 / self.mass
