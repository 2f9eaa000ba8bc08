"""The interface every online estimator offers, and its bad-sample policy.

An estimator takes one sample at a time, ``update(d, dd, force)``, as a 1 kHz control loop calls it,
or a whole record at once, ``run(d, dd, force)``; both go through the same compiled step kernel.

Bad-sample policy. Each sample gets a status code:

====  ==============  ===============================================================
code  name            meaning
====  ==============  ===============================================================
0     used            the estimate was updated
1     non-finite      d, dd or force is NaN or infinite: skipped
2     out-of-contact  d <= 0: skipped (no contact force to learn from)
3     gated           outside the method's validity region (e.g. Haddadi's limits)
4     rejected        implausible sample, or an update that would leave a non-finite or
                      implausible state (below): undone
====  ==============  ===============================================================

A sample beyond physical plausibility (``|d| > 100 m``, ``|dd| > 1e4 m/s`` or
``|force| > 1e9 N``) is rejected outright. Estimates stay inside the box ``|K|, |B| <= 1e15``,
``0.01 <= n <= 10``: gradient descent and LM project their solution onto it (clipping: their next
solve, over nearly the same window, would fail the same way if refused); the EKF and UKF refuse a
step that leaves it (projecting would let the covariance carry on from a clipped state, which
derails them); the linear methods refuse an update that would put an entry of theta beyond
``1e15`` (``50`` for Haddadi's logarithmic theta).

A skipped, gated or rejected sample leaves the state exactly as it was. With ``strict=True``,
codes 1 and 2 raise :class:`~huntcrossley.InputError` instead (state still untouched).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from huntcrossley._compile import helper
from huntcrossley._validate import InputError

USED, NON_FINITE, OUT_OF_CONTACT, GATED, REJECTED = range(5)
STATUS_NAMES = ("used", "non-finite", "out-of-contact", "gated", "rejected")


D_MAX, RATE_MAX, FORCE_MAX = 100.0, 1e4, 1e9
PARAM_MAX, N_MIN, N_MAX = 1e15, 0.01, 10.0


@helper
def screen(d, dd, force):
    """Status of a sample before any method looks at it: USED, NON_FINITE, OUT_OF_CONTACT or
    REJECTED (implausible magnitude)."""
    if not (math.isfinite(d) and math.isfinite(dd) and math.isfinite(force)):
        return NON_FINITE
    if not d > 0.0:
        return OUT_OF_CONTACT
    if d > D_MAX or abs(dd) > RATE_MAX or abs(force) > FORCE_MAX:
        return REJECTED
    return USED


@helper
def project_hc(theta):
    """Clip ``theta = [K, B, n]`` into the plausibility box in place; False if it is not finite."""
    if not (math.isfinite(theta[0]) and math.isfinite(theta[1]) and math.isfinite(theta[2])):
        return False
    theta[0] = min(max(theta[0], -PARAM_MAX), PARAM_MAX)
    theta[1] = min(max(theta[1], -PARAM_MAX), PARAM_MAX)
    theta[2] = min(max(theta[2], N_MIN), N_MAX)
    return True


@helper
def skipped_prediction(status):
    """The prediction reported for a skipped sample: NaN if non-finite, 0 N out of contact."""
    return math.nan if status == NON_FINITE else 0.0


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

    @property
    def K(self):
        return self._hc_rows()[0]

    @property
    def B(self):
        return self._hc_rows()[1]

    @property
    def n(self):
        return self._hc_rows()[2]


def _counts(status):
    return {name: int(np.count_nonzero(status == code)) for code, name in enumerate(STATUS_NAMES)}


class Estimator:
    """Base class: bookkeeping and the bad-sample policy. Subclasses supply the kernels.

    Subclasses implement ``_init_state()``, ``_step(d, dd, force) -> (status, predicted)``,
    ``_run(d, dd, force, theta_hist, predicted, status)`` (returning whatever else the record's
    K, B, n need, or None), ``predict(d, dd)`` and, where the method defines Hunt-Crossley
    parameters, ``_hc_from_theta(theta_rows) -> (K, B, n)`` (and ``_hc_from_record`` if the rows
    need more than theta).
    """

    #: name used by the CLI and :func:`huntcrossley.estimators.make`
    name = ""
    #: True where the method estimates K, B, n (otherwise only theta)
    estimates_hc = True
    #: names of the entries of ``theta``
    parameter_names: tuple = ()

    def __init__(self, *, strict=False):
        self.strict = bool(strict)
        self.reset()

    def reset(self):
        """Return to the initial estimate and clear the counters."""
        self._counts = [0] * len(STATUS_NAMES)
        self._init_state()

    @property
    def counts(self):
        """Samples seen so far, by status (see the module docstring)."""
        return dict(zip(STATUS_NAMES, self._counts, strict=True))

    # --- one sample ---------------------------------------------------------------------------
    def update(self, d, dd, force):
        """Feed one sample (depth m, rate m/s, force N). Returns True if the estimate was updated.

        Follows the bad-sample policy of the module docstring; never leaves a non-finite state.
        """
        d = float(d)
        dd = float(dd)
        force = float(force)
        if self.strict:
            if not (math.isfinite(d) and math.isfinite(dd) and math.isfinite(force)):
                raise InputError(f"non-finite sample: d={d}, dd={dd}, force={force}")
            if not d > 0.0:
                raise InputError(f"sample out of contact: d={d} <= 0")
        status, self.last_prediction = self._step(d, dd, force)
        self._counts[status] += 1
        return status == USED

    # --- a whole record -----------------------------------------------------------------------
    def run(self, d, dd, force):
        """Feed a record sample by sample, continuing from the current state.

        Parameters
        ----------
        d, dd, force : array_like, shape (N,)
            Depth (m), depth rate (m/s), measured force (N).

        Returns
        -------
        History
        """
        d = np.ascontiguousarray(d, dtype=float)
        dd = np.ascontiguousarray(dd, dtype=float)
        force = np.ascontiguousarray(force, dtype=float)
        if not (d.ndim == dd.ndim == force.ndim == 1) or not (len(d) == len(dd) == len(force)):
            raise InputError("d, dd and force must be 1-D arrays of the same length")
        if self.strict:
            bad = ~(np.isfinite(d) & np.isfinite(dd) & np.isfinite(force))
            if bad.any():
                raise InputError(f"{int(bad.sum())} non-finite sample(s), first at index {bad.argmax()}")
            if (d <= 0).any():
                raise InputError(f"{int((d <= 0).sum())} sample(s) out of contact (d <= 0)")
        n = len(d)
        theta_hist = np.empty((n, len(self.theta)))
        predicted = np.empty(n)
        status = np.empty(n, dtype=np.int8)
        extra = self._run(d, dd, force, theta_hist, predicted, status)
        counts = _counts(status)
        for code, name in enumerate(STATUS_NAMES):
            self._counts[code] += counts[name]
        derive = partial(self._hc_from_record, theta_hist, extra) if self.estimates_hc else None
        return History(theta=theta_hist, predicted=predicted, status=status, counts=counts,
                       derive=derive)

    # --- the estimate -------------------------------------------------------------------------
    @property
    def K(self):
        """Current stiffness estimate (N/m^n)."""
        return float(self._hc()[0])

    @property
    def B(self):
        """Current damping estimate (N s/m^(n+1))."""
        return float(self._hc()[1])

    @property
    def n(self):
        """Current exponent estimate."""
        return float(self._hc()[2])

    def _hc(self):
        if not self.estimates_hc:
            raise AttributeError(f"{self.name} estimates theta, not K, B, n")
        K, B, n = self._hc_from_theta(self.theta[None, :])
        return K[0], B[0], n[0]

    def _hc_from_theta(self, theta_rows):
        return theta_rows[:, 0], theta_rows[:, 1], theta_rows[:, 2]

    def _hc_from_record(self, theta_rows, extra):
        return self._hc_from_theta(theta_rows)

    def __repr__(self):
        est = (
            f"K={self.K:.4g}, B={self.B:.4g}, n={self.n:.4g}"
            if self.estimates_hc
            else "theta=" + np.array2string(self.theta, precision=4)
        )
        return f"<{type(self).__name__} {est}, used={self.counts['used']}>"
