"""Whether the model fits, checked as an estimator learns: the cheap running form of the fit's
residual checks (:mod:`huntcrossley.adequacy`), reported in ``health_reason`` and listed by
``Estimator.adequacy`` in the fit's form, ``{"effect", "evidence", "suggestion"}``.

Innovation whiteness. Where the model describes the data, each prediction error (innovation) is
the sample's noise plus the estimate's small error, and consecutive errors are nearly independent.
Where it does not (a viscoelastic material, creep, a depth-dependent n), the errors follow the
motion and each error resembles the last. The policy keeps, over the last ``1 / ALPHA`` accepted
samples (forgetting ``ALPHA``, :mod:`~huntcrossley.estimators.policy`), the mean squared error and
the mean product of consecutive errors; their ratio ``rho`` is the errors' lag-1
autocorrelation. It fires when ``rho`` exceeds :data:`RHO_LIMIT` (independent errors give ``rho``
within about ``3 sqrt(ALPHA / 2)``, 0.15, of 0) and the structured part of the error,
``sqrt(rho)`` of its RMS, is at least :data:`EFFECT` of the RMS force (a model that is
imperfect by less than that is not worth a warning).

Drift beyond the interval. Where the law holds, the estimate settles within its own interval.
Where the parameters depend on where or when the material is probed, the estimate keeps moving:
over each of the last two stretches of ``CHECKPOINT`` used samples (one alone may be the
estimate still converging), by more than :data:`DRIFT_FACTOR` times the widest 95 % relative
half-width of the parameters it identified. Only for estimators that report intervals of K, B, n
(``identifies``).

Neither runs while health says there is no estimate to judge (:data:`UNJUDGED`), and either may
fire for a wrong estimate as well as for a law that does not fit: both are errors the interval
alone does not show.
"""

from __future__ import annotations

import math

from huntcrossley.estimators.policy import ALPHA, CHECKPOINT

__all__ = ["DRIFT_FACTOR", "EFFECT", "RHO_LIMIT", "UNJUDGED", "running_findings"]

#: the health verdicts under which there is no estimate to judge the model by
UNJUDGED = ("diverged", "unexcited", "rejecting")
#: the innovations' lag-1 autocorrelation above which they are not independent
RHO_LIMIT = 0.6
#: the structured part of the innovations, as a fraction of the RMS force, worth a warning (the
#: fit's threshold, :data:`huntcrossley.adequacy.EFFECT`)
EFFECT = 0.02
#: the estimate moving by more than this many times its 95 % relative half-width between checkpoints
DRIFT_FACTOR = 3.0
_SUGGESTION = ("fit the record offline (huntcrossley fit) to see what the law misses: rate "
               "dependence, relaxation, creep or a depth-dependent n; a narrower depth band or a "
               "viscoelastic model may describe the data")


def _finding(effect, evidence):
    return {"effect": effect, "evidence": evidence, "suggestion": _SUGGESTION}


def error_ratio(est):
    """The RMS prediction error as a multiple of the force: over the RMS force, or, for errors
    of ln F (Haddadi's), ``e^rms - 1`` (a prediction off by a factor ``e^rms``)."""
    rms = math.sqrt(max(float(est._state.views.resid_var[0]), 0.0))
    if est.relative_errors:
        return math.expm1(min(rms, 700.0))
    scale = error_scale(est)
    return rms / scale if scale > 0.0 else 0.0


def error_scale(est):
    """The scale of ``est``'s prediction errors: the RMS force, or 1 for a method whose errors
    are relative already (Haddadi's, of ln F)."""
    return 1.0 if est.relative_errors else math.sqrt(max(float(est._state.views.force_var[0]), 0.0))


def running_findings(est, health=None):
    """What the running checks (module docstring) found about ``est``'s model: a list of
    ``{"effect", "evidence", "suggestion"}``, empty when they found nothing or have too few
    samples to judge.

    Parameters
    ----------
    est : huntcrossley.estimators.Estimator
    health : str, optional
        ``est.health``, where the caller has it already (else it is assessed here).

    Returns
    -------
    list of dict
    """
    v = est._state.views
    found = []
    if not est.has_estimate or v.resid_n[0] < 1.0 / ALPHA or not v.resid_var[0] > 0.0:
        return found
    if (est.health if health is None else health) in UNJUDGED:  # health says why
        return found
    rho = float(v.resid_lag[0] / v.resid_var[0])
    rms_error = math.sqrt(float(v.resid_var[0]))
    scale = error_scale(est)
    structured = math.sqrt(max(rho, 0.0)) * rms_error
    if rho > RHO_LIMIT and scale > 0.0 and structured >= EFFECT * scale:
        found.append(_finding(
            "non-white innovations",
            f"the prediction errors follow each other (lag-1 autocorrelation {rho:.2f} over the "
            f"last ~{int(1.0 / ALPHA)} samples used, about 0 where the model fits); their "
            f"structured part is {100 * structured / scale:.2g} % of the RMS force"))
    moves = (float(v.drift_prev[0]), float(v.drift[0]))
    if est.identifies and all(math.isfinite(m) for m in moves):
        interval, identified = est.interval(0.95), est.identified
        bounds = [interval[k] for k in ("K", "B", "n") if identified[k] and interval[k]]
        widths = [abs(hi - lo) / abs(hi + lo) for lo, hi in bounds if hi + lo != 0.0]
        if widths and min(moves) > DRIFT_FACTOR * max(widths):
            found.append(_finding(
                "drift beyond the interval",
                f"the estimate moved by {100 * moves[0]:.2g} % and then {100 * moves[1]:.2g} % "
                f"over the last two stretches of {CHECKPOINT} samples used, each more than "
                f"{DRIFT_FACTOR:g} times its own 95 % interval (+-{100 * max(widths):.2g} %): "
                "the parameters change with where or when the material is probed"))
    return found
