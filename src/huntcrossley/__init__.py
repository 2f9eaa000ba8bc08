"""huntcrossley: online Hunt-Crossley parameter estimation and time-delayed teleoperation.

Implements Guape et al., "Guaranteed Parameter Estimation of Hunt-Crossley Model with Chebyshev
Polynomial Approximation for Teleoperation", with the departures from the printed paper listed in
docs/paper-notes.md.
"""

from huntcrossley._validate import InputError
from huntcrossley.chebyshev import ChebyshevBasis, chebyshev_moments, project
from huntcrossley.contact import (
    HuntCrossley,
    from_drake,
    from_drake_combined,
    from_rigidbodydynamics,
    from_simbody,
    from_simbody_combined,
    hunt_crossley_force,
)

__version__ = "0.1.0"

__all__ = [
    "ChebyshevBasis",
    "HuntCrossley",
    "InputError",
    "chebyshev_moments",
    "from_drake",
    "from_drake_combined",
    "from_rigidbodydynamics",
    "from_simbody",
    "from_simbody_combined",
    "hunt_crossley_force",
    "project",
]
