"""The eight online estimators of paper section III on one interface.

Every estimator offers ``update(d, dd, force)`` (one sample, as a 1 kHz loop calls it),
``run(d, dd, force)`` (a record, returning a :class:`History`), ``predict(d, dd)``, ``reset()``,
``theta`` and, where the method defines them, ``K``, ``B``, ``n``. See ``_base`` for the
bad-sample policy.
"""

from huntcrossley._validate import InputError
from huntcrossley.estimators._base import STATUS_NAMES, Estimator, History
from huntcrossley.estimators.kalman import EKF, UKF
from huntcrossley.estimators.linear import ChebyshevKF, ChebyshevRLS, Haddadi, QuadPoly
from huntcrossley.estimators.nonlinear import GradientDescent, MiniBatchLM

#: CLI name -> class, in Table I's order
ESTIMATORS = {
    cls.name: cls
    for cls in (Haddadi, QuadPoly, ChebyshevRLS, ChebyshevKF, GradientDescent, MiniBatchLM, EKF, UKF)
}

__all__ = [
    "ESTIMATORS",
    "EKF",
    "UKF",
    "ChebyshevKF",
    "ChebyshevRLS",
    "Estimator",
    "GradientDescent",
    "Haddadi",
    "History",
    "MiniBatchLM",
    "QuadPoly",
    "STATUS_NAMES",
    "make",
]


def make(name, **settings):
    """Build the estimator called ``name`` (see :data:`ESTIMATORS`) with keyword ``settings``."""
    try:
        cls = ESTIMATORS[name]
    except KeyError:
        raise InputError(f"unknown method {name!r}; choose from {', '.join(ESTIMATORS)}") from None
    return cls(**settings)
