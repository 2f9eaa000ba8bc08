"""Honest uncertainty for the online estimators: intervals, identification, force intervals.

The pieces every method shares (issue #22; docs/estimators.md, "Uncertainty"):

- the level of an interval to its normal quantile (:func:`quantile`);
- the delta method, a covariance mapped through a Jacobian (:func:`delta_method`);
- the identification rule (:func:`identify`): a parameter is *identified* when the relative
  half-width of its 95 % interval is below ``IDENTIFIED_WIDTH`` (settable:
  ``huntcrossley.estimators.uncertainty.IDENTIFIED_WIDTH = ...``); where it is not, its reason says
  whether the data confound it with the others (its variance inflation, the ratio of its marginal
  to its conditional variance, at least ``DEGENERATE``) or only leave it too wide;
- partial identification: where B is not identified (a constant-speed ramp: the damping force
  ``B dd`` is then a constant multiple of the elastic one), K absorbs B times the rate: the
  interval given for K is that of ``K + B v`` (``v`` the rate the data saw, weighted as the
  information weighs it: ``v = I_KB / I_KK``), given B; n's is given B too;
- the mixin :class:`Uncertain` the base estimator inherits: ``interval()``, ``identified``,
  ``identification``, ``force_interval()``, and the health verdict that uses them.

Each method supplies its own information about K, B, n (``_hc_information``: its estimate and the
information matrix in K, B, n, built from its own covariance scaled by the noise level it
estimated) and, for the regressions, its own force variance (``_force_variance``). Nothing here
runs in ``update()``; each call costs O(p^2) beyond the method's own (LM's and gradient descent's
J^T J over their window, O(window p^2)).
"""

from __future__ import annotations

import math
import threading
from functools import lru_cache
from statistics import NormalDist

import numpy as np

from huntcrossley._validate import InputError, finite, real_sample
from huntcrossley.estimators import uncertainty_kernels as kernels
from huntcrossley.model.contact import hunt_crossley_force, hunt_crossley_jacobian

__all__ = ["CONVERGED_WIDTH", "DEGENERATE", "IDENTIFIED_WIDTH", "NO_HC", "Uncertain", "data_step",
           "delta_method", "hc_force_gradient", "identify", "information_of", "marginal", "quantile"]

#: a parameter is identified when the relative half-width of its 95 % interval is below this
IDENTIFIED_WIDTH = 0.5
#: "converged" needs every parameter identified with a 95 % relative half-width below this
CONVERGED_WIDTH = 0.1
#: a parameter not identified whose marginal variance exceeds its conditional variance (all
#: others known) by this factor is one the data confound with the others (a narrow interval
#: identifies a parameter however much of it comes through the others: on noise-free data the
#: error is all in the direction the data determine least)
DEGENERATE = 1e6
#: the reason given for each parameter by a method that estimates no K, B, n
NO_HC = "this method estimates no K, B, n"
NAMES = ("K", "B", "n")


def quantile(level):
    """The two-sided normal quantile of an interval's ``level`` (0.95 -> 1.96)."""
    level = finite("level", level)
    if not 0.0 < level < 1.0:
        raise InputError(f"level must lie in (0, 1), got {level}")
    return _normal_quantile(level)


@lru_cache(maxsize=64)
def _normal_quantile(level):
    return NormalDist().inv_cdf(0.5 + 0.5 * level)


def delta_method(jacobian, cov):
    """The covariance ``J C J^T`` of a mapping with Jacobian ``J`` of quantities with covariance
    ``C``."""
    jacobian = np.asarray(jacobian, dtype=float)
    return jacobian @ np.asarray(cov, dtype=float) @ jacobian.T


def _mask(p, keep):
    """``keep`` (indices, or None for all of ``p``) as a mask of 1.0 and 0.0."""
    if keep is None:
        return np.ones(p)
    mask = np.zeros(p)
    mask[list(keep)] = 1.0
    return mask


def _square(name, a, p=None):
    """``a`` as a C-contiguous float matrix, square (of size ``p`` if given)."""
    a = np.ascontiguousarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or (p is not None and a.shape[0] != p) or not a.size:
        size = "a square matrix" if p is None else f"a {p} x {p} matrix"
        raise InputError(f"{name} must be {size}, got shape {a.shape}")
    return a


def _scratch(p):
    """The scratch arrays of the compiled arithmetic (:mod:`~huntcrossley.estimators.uncertainty_kernels`)."""
    return np.empty((4, p, p)), np.empty((4, p))


def data_step(M, M2, score, sigma2, keep=None):
    """One Gauss-Newton step on weighted data, and its covariance.

    ``M = sum w J J^T`` and ``M2 = sum w^2 J J^T`` over samples with weights ``w`` and gradients
    ``J``; ``score = sum w J r`` with ``r`` the residuals (data less model) at the estimate.
    Returns ``(step, cov)``: ``step = M^+ score`` (the weighted least squares' solution less the
    estimate) and ``cov = sigma2 M^+ M2 M^+`` (its sandwich covariance, the noise of variance
    ``sigma2``), ``M^+`` the pseudo-inverse (in unit-diagonal scaling: a direction the data do not
    excite, an eigenvalue up to ``1e-12`` times the largest, gets no step and no variance, hence no
    information); with ``keep`` (indices) the step in those coordinates only, the others held
    (zero there). None without data (``M`` or ``sigma2`` not finite, a kept diagonal entry of
    ``M`` not positive).
    """
    M = _square("M", M)
    p = len(M)
    M2 = _square("M2", M2, p)
    score = np.ascontiguousarray(score, dtype=float)
    if score.shape != (p,):
        raise InputError(f"score must have {p} entries, got shape {score.shape}")
    step, cov = np.empty(p), np.empty((p, p))
    if not kernels.data_step(M, M2, score, float(sigma2), _mask(p, keep), step, cov, *_scratch(p)):
        return None
    return step, cov


def information_of(cov):
    """The information matrix (inverse covariance) of a covariance, through its eigenvalues in
    unit-diagonal scaling: a direction whose variance is at most ``1e-14`` times the largest
    (zero, say) gets no information; a covariance that is not finite gives None."""
    cov = _square("cov", cov)
    info = np.empty_like(cov)
    return info if kernels.information(cov, info, *_scratch(len(cov))) else None


def marginal(info, keep=None):
    """Marginal variances of an information matrix and each one's variance inflation (marginal
    over conditional, in unit-diagonal scaling).

    ``keep`` (indices, or None for all) selects the parameters the information is about (the
    submatrix on them); the results are for those, in ascending index order. A parameter gets inf
    for both where the information is degenerate for it: none of its own (a diagonal entry not
    positive), or it loads by more than ``1e-6`` a direction the information does not reach (a
    unit-diagonal eigenvalue up to ``1e-12``). Information that is not finite gives inf for all.
    """
    info = _square("info", info)
    p = len(info)
    mask = _mask(p, keep)
    m = int(mask.sum())
    var, vif = np.empty(m), np.empty(m)
    kernels.marginal(info, mask, var, vif, *_scratch(p))
    return var, vif


#: K's and B's information correlating beyond this (squared) is a rate that barely varies: B
#: keeps under 30 % of its information beside K's (a constant-speed ramp whose measured rate
#: carries noise of half its value correlates at 0.8; a rate swinging from -1 to 3 times its
#: mean at 0.33)
RATE_CORRELATION2 = 0.7


def absorbing_rate(info):
    """The rate ``v`` at which K absorbs B, ``K + B v``, in the information ``info`` (3 x 3, in K,
    B, n): the data's weighted mean rate ``I_KB / I_KK`` (0 without information about K)."""
    return info[0, 1] / info[0, 0] if info[0, 0] > 0.0 else 0.0


def from_absorbed(rate):
    """The map from ``(K + v B, B, n)`` to ``(K, B, n)`` at the rate ``v``."""
    return np.array([[1.0, -rate, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def identify(values, info, given_b=None, design=None, *, width=None):
    """The identification rule (module docstring) for an estimate ``values = [K, B, n]`` with
    information matrix ``info`` (3 x 3, in K, B, n). ``given_b``, if given, is the information to
    judge K and n by where B is not identified (they are then judged given B: a method whose
    uncertainty given B differs from the conditional of ``info``, such as a lag of the estimate
    that B's error dominates, says so here), or a function of no arguments returning it (called
    only there). ``design``, if given, is the data's own information
    (``sum J J^T``), which says whether the rate varies, and at what rate K absorbs B, where
    ``info`` also holds the estimate's lag (whose error correlates K and B whatever the rate did).

    Returns ``(centre, variance, identified, reasons)``: the values the intervals are centred on
    (K + B v where B is not identified), their variances, and per parameter whether it is
    identified and, if not, why (``""`` where it is).
    """
    width = IDENTIFIED_WIDTH if width is None else width
    z = quantile(0.95)
    values = np.asarray(values, dtype=float).copy()
    info = None if info is None else np.asarray(info, dtype=float)
    reasons = dict.fromkeys(NAMES, "")
    if info is None or not (np.all(np.isfinite(info)) and np.all(np.isfinite(values))):
        why = "the estimate or its information is not finite"
        return values, np.full(3, math.inf), dict.fromkeys(NAMES, False), dict.fromkeys(NAMES, why)
    var, vif = marginal(info)

    def verdict(i, name, what):
        rel = z * math.sqrt(var[i]) / abs(values[i]) if values[i] != 0.0 else math.inf
        if rel < width:
            return ""
        if not vif[i] < DEGENERATE:
            return f"the data confound {what} with the other parameters (no information of its own)"
        return (f"its 95 % interval is +-{100 * rel:.3g} % of the estimate (identified needs "
                f"under {100 * width:.3g} %)")

    reasons["B"] = verdict(1, "B", "the damping")
    # the rate is to blame where the data's columns for K and B correlate as on a constant-speed
    # ramp, else B is lost in the noise (asking whether B given K would be identified instead
    # judges by the estimate of B, which is far off exactly there: an EKF's 2200 for a truth of 1)
    rate_info = info if design is None else np.asarray(design, dtype=float)
    corr2 = (rate_info[0, 1] ** 2 / (rate_info[0, 0] * rate_info[1, 1])
             if rate_info[0, 0] * rate_info[1, 1] > 0.0 else 1.0)
    why = ("the rate barely varies apart from the stiffness" if corr2 >= RATE_CORRELATION2 else
           "the damping force is too small beside the noise, although the rate varies")
    if reasons["B"] and callable(given_b):
        given_b = given_b()
    if reasons["B"] and given_b is not None and np.all(np.isfinite(given_b)):
        info = np.asarray(given_b, dtype=float)
    if reasons["B"] and info[0, 0] > 0.0 and rate_info[0, 0] > 0.0:
        # K absorbs B v: the coordinates (K + v B, B, n), B dropped (given B); v is the rate the
        # data weigh (the lag's share of a filter's information would shift K by its own error)
        rate = absorbing_rate(rate_info)
        A = from_absorbed(rate)
        info_u = A.T @ info @ A
        var2, vif2 = marginal(info_u, keep=(0, 2))
        values[0] = values[0] + rate * values[1]
        var[0], var[2], vif[0], vif[2] = var2[0], var2[1], vif2[0], vif2[1]
        reasons["B"] += (f"; {why} (weighted mean rate {rate:.3g} m/s), so K absorbs B times the "
                         "rate: K is given as K + B v and n given B")
    reasons["K"] = verdict(0, "K", "the stiffness")
    reasons["n"] = verdict(2, "n", "the exponent")
    identified = {k: not reasons[k] for k in NAMES}
    return values, var, identified, reasons


def hc_force_gradient(d, dd, K, B, n):
    """The force of the law (eq. (1), not clipped) and its gradient in (K, B, n) at one sample
    (:func:`~huntcrossley.model.contact.hunt_crossley_jacobian`)."""
    return (hunt_crossley_force(d, dd, K, B, n, clip_tensile=False),
            hunt_crossley_jacobian([d], [dd], K, B, n)[0])


def _frozen(value):
    """``value`` as a key that compares by value, now: a string, an integer or None as it is, a
    Python float by its hex form (-0.0 is not 0.0; every NaN alike), an array, a NumPy number or a
    sequence of numbers by its shape and bits, anything else by its repr. (The same number as a
    float and as a NumPy float makes two keys: a recomputation, never a wrong hit.)"""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if type(value) is float:  # the common case, without an array (-0.0 is not 0.0)
        return "float", value.hex()
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return repr(value)
    return array.shape, array.tobytes()


_SETTING_NAMES = {}
#: per thread, the settings key of each estimator (by id) whose summary is being worked out
_WORKING = threading.local()


def _setting_names(kind):
    """The keyword settings of an estimator class (its ``defaults()``), which Python-side
    derivations may read beside the state (bayes's ``identify_ratio``, say)."""
    if kind not in _SETTING_NAMES:
        defaults = getattr(kind, "defaults", None)
        _SETTING_NAMES[kind] = tuple(defaults()) if defaults is not None else ()
    return _SETTING_NAMES[kind]


class Uncertain:
    """The uncertainty interface every estimator has (module docstring); the defaults are those
    of a method that estimates no K, B, n."""

    #: whether health judges the identification of K, B, n (the methods with their own covariance)
    identifies = False

    def _hc_information(self):
        """``(values [K, B, n], information 3 x 3 in K, B, n)`` of the current estimate, or None
        (no estimate yet, or a method without K, B, n); a third and fourth entry, if any, are the
        information given B (or a function of no arguments giving it, called only where B is not
        identified) and the data's own (:func:`identify`'s ``given_b``, ``design``)."""
        return None

    def _not_identified(self):
        """Why K, B, n are not identified when the method has no information about them."""
        if not getattr(self, "estimates_hc", False):
            return NO_HC
        if not self.identifies:
            return "this method keeps no covariance of K, B, n"
        if self.has_estimate:  # a number, but nothing to judge it by: never to be read as one
            return ("its estimate has no covariance to judge it by (it has just started again, or "
                    "the covariance is singular): K, B and n are undetermined")
        return "no estimate yet"

    def _information(self):
        """:meth:`_hc_information` with the per-parameter inflation of :data:`PARAMETER_INFLATION`
        (of the estimate's information, not of the data's own, ``design``, whose rate it keeps)."""
        return self._judged()[0]

    def _identification(self):
        return self._judged()[1]

    def _remember(self, name, compute):
        """``compute()`` once per state, setting of the module's limits and of the estimator's
        keyword settings (:meth:`~huntcrossley._state.State.remember`): health, its reason, the
        intervals and the identification read the same small matrices on every sample, which from
        Python cost far more than comparing the state with the one they were worked out for."""
        state = getattr(self, "_state", None)
        if state is None:
            return compute()
        working = _WORKING.__dict__.setdefault("keys", {})
        key = working.get(id(self))
        if key is not None:  # within another summary's compute(), which changes no setting
            return state.remember(name, key, compute)
        method = getattr(self, "name", "")
        key = (IDENTIFIED_WIDTH, CONVERGED_WIDTH, DEGENERATE, RATE_CORRELATION2,
               _frozen(INFLATION.get(method)), _frozen(PARAMETER_INFLATION.get(method)),
               tuple(_frozen(getattr(self, k, None)) for k in _setting_names(type(self))))
        working[id(self)] = key
        try:
            return state.remember(name, key, compute)
        finally:
            del working[id(self)]

    def _assessed(self):
        """``(health, reason)`` (:meth:`_assess`), once per state."""
        return self._remember("health", self._assess)

    def _judged(self):
        """``(information, identification)``, once per state."""
        return self._remember("identification", self._judge)

    def _judge(self):
        got = self._hc_information()
        factors = PARAMETER_INFLATION.get(getattr(self, "name", ""))
        if got is not None and factors is not None:
            scale = np.outer(*[1.0 / np.sqrt(np.asarray(factors, dtype=float))] * 2)
            given_b = got[2] if len(got) > 2 else None
            if callable(given_b):
                given_b = given_b()
            got = (got[0], *(i if i is None else i * scale for i in (got[1], given_b)), *got[3:])
        if got is None:
            why = self._not_identified()
            return got, (None, None, dict.fromkeys(NAMES, False), dict.fromkeys(NAMES, why))
        return got, identify(*got)

    @property
    def identified(self):
        """``{"K": bool, "B": bool, "n": bool}``: which parameters the data determine (module
        docstring)."""
        return dict(self._identification()[2])

    @property
    def identification(self):
        """``{"K": reason, ...}``: why each parameter is not identified (``""`` where it is)."""
        return dict(self._identification()[3])

    @property
    def absorbed_rate(self):
        """The rate ``v`` (m/s) at which K absorbs B where B is not identified: K's interval is
        then of ``K + B v`` (module docstring); None where B is identified or nothing is."""
        got = self._information()
        if got is None or self._identification()[2]["B"]:
            return None
        design = got[3] if len(got) > 3 and got[3] is not None else got[1]
        return float(absorbing_rate(np.asarray(design, dtype=float)))

    def interval(self, level=0.95):
        """``{"K": (lo, hi) or None, "B": ..., "n": ...}``: the ``level`` confidence interval of
        each identified parameter, None where it is not identified (:attr:`identification` says
        why). Where B is not identified, K's is that of K + B v (module docstring)."""
        z = quantile(level)
        centre, var, identified, _ = self._identification()
        out = {}
        for i, k in enumerate(NAMES):
            if not identified[k]:
                out[k] = None
                continue
            half = z * math.sqrt(var[i])
            out[k] = (float(centre[i] - half), float(centre[i] + half))
        return out

    def _force_variance(self, d, dd):
        """The variance of the mean force the estimate predicts at ``(d, dd)`` and the estimated
        noise variance of a measured force there, or None."""
        got = self._information()
        if got is None:
            return None
        values, info = got[0], got[1]
        _, grad = hc_force_gradient(d, dd, *values)
        cov = information_of(info)  # the same inversion, information to covariance (unit-diagonal scaled)
        return float(grad @ cov @ grad), float(self._state.views.resid_var[0])

    def force_interval(self, d, dd, level=0.95, prediction=False):
        """``(lo, hi)``: the ``level`` confidence interval of the mean force the current estimate
        predicts at depth ``d`` and rate ``dd`` (the uncertainty of the estimate only); with
        ``prediction=True``, the prediction interval of a measured force (the estimated noise
        added). None without an estimate or a covariance; ``(0, 0)`` out of contact."""
        z = quantile(level)
        d, dd = real_sample("d", d), real_sample("dd", dd)
        if not (math.isfinite(d) and math.isfinite(dd)):
            return None
        force = self.predict_force(d, dd)
        if not d > 0.0:
            return 0.0, 0.0
        got = self._force_variance(d, dd)
        if got is None or not all(math.isfinite(v) for v in got):
            return None
        var = got[0] + (got[1] if prediction else 0.0)
        half = z * math.sqrt(max(var, 0.0))
        return float(force - half), float(force + half)

    def _identification_health(self):
        """``(health, reason)`` from the identification ("partial", "unexcited"); with every
        parameter identified ``(None, why)``, ``why`` saying which interval is too wide for
        "converged" (``""`` if none is)."""
        identified, reasons, rel = self._identification_widths()
        got = [k for k in NAMES if identified[k]]
        missing = [k for k in NAMES if not identified[k]]
        if not got:
            return "unexcited", _not_identified(NAMES, reasons)
        if missing:
            return "partial", ", ".join(got) + " identified; " + _not_identified(missing, reasons)
        name = max(NAMES, key=rel.get)
        if rel[name] <= CONVERGED_WIDTH:
            return None, ""
        return None, (f"{name}'s 95 % interval is +-{100 * rel[name]:.3g} % of the estimate "
                      f"(converged needs under {100 * CONVERGED_WIDTH:.3g} %)")

    def _identification_widths(self):
        """``(identified, reasons, widths)``: :attr:`identified`, :attr:`identification` and, per
        identified parameter, its 95 % interval's half-width relative to the estimate."""
        centre, var, identified, reasons = self._identification()
        z = quantile(0.95)
        return identified, reasons, {k: z * math.sqrt(var[i]) / abs(centre[i])
                                     for i, k in enumerate(NAMES) if identified[k]}


#: variance inflation of a method's own covariance where it is known to be overconfident, by the
#: estimator's name (1 elsewhere; none needed now: Haddadi's tracks its error, heteroscedastic
#: noise and linearisation bias included, ``estimators/haddadi_error.py``), read by the method's
#: module
INFLATION: dict = {}
#: variance inflation per parameter (K, B, n) of a method's information about K, B, n, by the
#: estimator's name (none elsewhere; none needed now: the joint Kalman filters take theirs from the
#: data they used, ``kalman_common.JointKalman._hc_information``)
PARAMETER_INFLATION: dict = {}


def _not_identified(names, reasons):
    """``"K not identified: why; B ..."``, the parameters that share a reason named once with it
    (``"K, B, n not identified: why"``)."""
    groups = {}
    for name in names:
        groups.setdefault(reasons[name], []).append(name)
    return "; ".join(f"{', '.join(group)} not identified: {why}" for why, group in groups.items())
