"""The online estimators of paper section III on one interface, and their registry.

Every estimator offers ``update(d, dd, force)`` (one sample, as a 1 kHz loop calls it),
``run(d, dd, force)`` (a record, returning a :class:`History`), ``predict_force(d, dd)`` (alias
``predict``), ``model()``, ``health``, ``reset()``, ``theta`` and, where the method defines them,
``K``, ``B``, ``n``. See ``_base`` for the bad-sample policy and the metadata each class carries.

One module per method: :mod:`.haddadi`, :mod:`.quadpoly`, :mod:`.chebyshev` (RLS and KF) on the
linear-regression engine :mod:`.regression`; :mod:`.gradient_descent` and
:mod:`.levenberg_marquardt` on the tapped delay line :mod:`.window`; :mod:`.ekf` and :mod:`.ukf`
(each with the paper's own formulation beside it) on :mod:`.kalman_common`; :mod:`.bayes`, the
posterior over K, B, n (its NumPy side :mod:`.posterior`). The policy every step
goes through is :mod:`.policy`; the data-driven starts :mod:`.start`.

:data:`ESTIMATORS` maps each registered name to its class, in Table I's order, then the paper-form
variants (:data:`ORDER`), then any other estimator as registered. A new estimator is one class
written to the contract (docs/estimators.md, :class:`Estimator`), registered by one call,
:func:`register`.
"""

import inspect

from huntcrossley._validate import InputError
from huntcrossley.estimators._base import Estimator, Variant, estimator_health
from huntcrossley.estimators.bayes import Bayes
from huntcrossley.estimators.chebyshev import ChebyshevKF, ChebyshevRLS
from huntcrossley.estimators.ekf import EKF, PaperEKF
from huntcrossley.estimators.gradient_descent import GradientDescent
from huntcrossley.estimators.haddadi import Haddadi
from huntcrossley.estimators.history import History
from huntcrossley.estimators.levenberg_marquardt import MiniBatchLM
from huntcrossley.estimators.policy import STATUS_NAMES, estimator_layout, kernel
from huntcrossley.estimators.quadpoly import QuadPoly
from huntcrossley.estimators.registry import ESTIMATORS, ORDER, register
from huntcrossley.estimators.ukf import UKF, PaperUKF

__all__ = [
    "Bayes",
    "ESTIMATORS",
    "EKF",
    "ORDER",
    "UKF",
    "ChebyshevKF",
    "ChebyshevRLS",
    "Estimator",
    "GradientDescent",
    "Haddadi",
    "History",
    "MiniBatchLM",
    "PaperEKF",
    "PaperUKF",
    "QuadPoly",
    "STATUS_NAMES",
    "Variant",
    "estimator_health",
    "estimator_layout",
    "kernel",
    "make",
    "register",
]


def make(name, **settings):
    """Build the estimator called ``name`` (see :data:`ESTIMATORS`) with keyword ``settings``.

    Examples
    --------
    >>> est = make("lm", window=200)
    >>> est.health, est.health_reason  # it starts from the data, so nothing is known yet
    ('converging', 'no sample yet')
    >>> make("ekf_paper").K  # the paper's filter starts at [100, 100, 1]
    100.0
    """
    try:
        cls = ESTIMATORS[name]
    except (KeyError, TypeError):  # TypeError: not a name at all (a list, say)
        raise InputError(f"unknown method {name!r}; choose from {', '.join(ESTIMATORS)}") from None
    params = inspect.signature(cls).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        taken = [k for k, p in params.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
        unknown = [key for key in settings if key not in taken]
        if unknown:
            raise InputError(f"{name} has no setting {unknown[0]!r}; its settings: {', '.join(taken)}")
    return cls(**settings)
