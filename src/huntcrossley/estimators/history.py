"""What :meth:`~huntcrossley.estimators.Estimator.run` returns: a record's estimates, predictions and
statuses (:class:`History`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from huntcrossley.estimators.policy import STATUS_NAMES

__all__ = ["History", "counts_of"]


@dataclass
class History:
    """What :meth:`Estimator.run` returns: the estimate after every sample.

    Attributes
    ----------
    theta : ndarray, shape (N, p)
        The method's own parameter vector after each sample.
    predicted : ndarray, shape (N,)
        Force predicted for each sample *before* that sample's update (NaN where undefined).
    status : ndarray of int8, shape (N,)
        Per-sample status code (see module docstring).
    K, B, n : ndarray, shape (N,), or None
        Hunt-Crossley parameters after each sample, for methods that define them (None for the
        others). Derived from ``theta`` when first read, not during the run: for Quad Poly that
        is a 16-point log fit per row, which costs more than the estimator itself.
    counts : dict
        Samples of the record by status.
    """

    theta: np.ndarray
    predicted: np.ndarray
    status: np.ndarray
    counts: dict = field(default_factory=dict)
    derive: Callable[[], tuple] | None = field(default=None, repr=False)
    _hc: tuple | None = field(default=None, init=False, repr=False)

    def _hc_rows(self):
        if self.derive is None:
            return None, None, None
        if self._hc is None:
            self._hc = self.derive()
        return self._hc

    K = property(lambda self: self._hc_rows()[0], doc="Stiffness after each sample (or None).")
    B = property(lambda self: self._hc_rows()[1], doc="Damping after each sample (or None).")
    n = property(lambda self: self._hc_rows()[2], doc="Exponent after each sample (or None).")


def counts_of(status):
    """Samples of a status array, by status name."""
    return {name: int(np.count_nonzero(status == code)) for code, name in enumerate(STATUS_NAMES)}

