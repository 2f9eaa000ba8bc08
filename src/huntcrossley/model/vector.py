"""The model vector: the one form in which an estimate travels to a renderer, and the bounds of
plausibility every sample and estimate is held to.

An estimate is exported (``Estimator.model()``, a backward packet of the teleoperator) as a flat
vector ``[kind, n_delta, terms, parameters...]`` in one of two forms:

- ``MODEL_HC``: ``[0, 0, 0, K, B, n]``, the Hunt-Crossley law, paper eq. (1);
- ``MODEL_CHEBYSHEV``: ``[1, n_delta, terms, alpha_0..alpha_{m-1}, beta_0..beta_{m-1}]``, the
  Chebyshev regression of paper section II, eqs. (7)-(8), on the depth range ``[0, 2 / n_delta]``.

Both are zero-padded to the length of the exporting estimator's (:func:`model_size`: Quad Poly's
Hunt-Crossley model has seven). :func:`model_force` evaluates either in compiled code. The
plausibility bounds: a depth at or below ``D_MIN`` is no contact; a sample beyond ``|d| > D_MAX``,
``|dd| > RATE_MAX`` or ``|force| > FORCE_MAX`` is not physical; an estimate keeps
``|K|, |B| <= PARAM_MAX`` and ``N_MIN <= n <= N_MAX``.

Checking a vector. :func:`model_problem` says what is wrong with a vector (None if nothing),
:func:`check_model` raises it as an :class:`~huntcrossley.InputError`. A vector passes when

- its kind is 0 or 1;
- for a Chebyshev model, ``N_d`` is finite and positive, ``m`` a whole number from 1 to
  :data:`~huntcrossley.model.chebyshev.MAX_TERMS`; for a Hunt-Crossley model both header entries
  are 0;
- it holds the values its kind and ``m`` need (so ``m`` never indexes beyond it), at most
  ``3 + 2`` :data:`~huntcrossley.model.chebyshev.MAX_TERMS`, every one after them 0;
- its parameters are within the estimators' plausibility box: ``|K|, |B|`` and every Chebyshev
  coefficient at most :data:`PARAM_MAX` (1e15), ``n`` within
  ``[0, N_MAX]`` (0 to 10: the estimators' box reaches down to ``N_MIN``, 0.01, and the Kalman
  filters export ``K = B = 1, n = 0`` before their first estimate), padding 0; or every
  parameter is NaN, the form of "no estimate yet" (it renders no force: a master renders its
  a-priori model instead).

Infinite parameters, NaN mixed with numbers, and any other header are refused. The compiled
force of a model (:func:`model_force`) checks the same structure
itself and gives NaN for a vector that fails it, so a kernel never indexes with an unchecked
number even when it is handed one directly.

Examples
--------
>>> from huntcrossley.model.vector import model_problem
>>> model_problem([1.0, 20.0, 3.0, 0.5, 1.0, 0.2, 0.1, 0.3, 0.0]) is None
True
>>> model_problem([1.0, 20.0, 1e9, 0.5, 1.0, 0.2, 0.1, 0.3, 0.0])
'terms must be a whole number from 1 to 499, got 1e+09'
>>> model_problem([0.0, 0.0, 0.0, 300.0, 122.0, float("nan")])
'the parameters must all be finite (or all NaN: no estimate yet)'
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._compile import helper, loop
from huntcrossley._validate import InputError
from huntcrossley.model.chebyshev import MAX_TERMS, chebyshev_force
from huntcrossley.model.law import hc_force

__all__ = ["D_MAX", "D_MIN", "FORCE_MAX", "MODEL_CHEBYSHEV", "MODEL_HC", "MODEL_HEADER", "N_MAX", "N_MIN",
           "PARAM_MAX", "RATE_MAX", "check_model", "export_hc", "model_force", "model_force_array",
           "model_problem", "model_size"]

#: plausibility of a sample: depth (m), rate (m/s), force (N)
D_MAX, RATE_MAX, FORCE_MAX = 100.0, 1e4, 1e9
#: the shallowest depth that is contact (m): a picometre, below any measured contact and far above
#: the subnormal numbers (5e-324) that a sensor's arithmetic can produce; shallower is no contact
D_MIN = 1e-12
#: plausibility of an estimate: |K|, |B| and the range of n
PARAM_MAX, N_MIN, N_MAX = 1e15, 0.01, 10.0


#: the two forms of an exported model: [kind, n_delta, terms, K, B, n] or
#: [kind, n_delta, terms, alpha_0..alpha_{m-1}, beta_0..beta_{m-1}]
MODEL_HC, MODEL_CHEBYSHEV = 0, 1
MODEL_HEADER = 3


def model_size(p):
    """Length of an exported model vector for a parameter vector of length ``p``."""
    return MODEL_HEADER + max(3, p)


@helper
def export_hc(model, K, B, n):
    """Write a Hunt-Crossley model ``(K, B, n)`` into ``model``."""
    model[0] = MODEL_HC
    model[1] = 0.0
    model[2] = 0.0
    model[3] = K
    model[4] = B
    model[5] = n


@helper
def model_force(model, d, dd):
    """Force (N) of an exported model at depth ``d``, rate ``dd``: the raw law or regression
    (negative where it would pull), 0 out of contact; NaN for a vector that is not a model
    (:func:`huntcrossley.model.vector.check_model` names the problem), so that no entry of it is
    used as an index unchecked."""
    if model.shape[0] < MODEL_HEADER + 3:
        return math.nan
    if model[0] == MODEL_HC:
        return hc_force(d, dd, model[3], model[4], model[5])
    if not (model[0] == MODEL_CHEBYSHEV and model[1] > 0.0
            and 1.0 <= model[2] <= (model.shape[0] - MODEL_HEADER) // 2):
        return math.nan
    return chebyshev_force(model, MODEL_HEADER, d, dd, model[1], int(model[2]))


@loop
def model_force_array(model, d, dd, out):
    """:func:`model_force` at every ``(d[k], dd[k])``, into ``out``."""
    for k in range(d.shape[0]):
        out[k] = model_force(model, d[k], dd[k])


def model_problem(model):
    """What is wrong with ``model`` as a model vector (module docstring), in a few words; None if
    nothing is."""
    try:
        values = np.asarray(model, dtype=float)
    except (TypeError, ValueError):
        return "a model vector must be numbers"
    longest = MODEL_HEADER + 2 * MAX_TERMS
    if values.ndim != 1 or not MODEL_HEADER + 3 <= values.size <= longest:
        return f"a model vector is one row of {MODEL_HEADER + 3} to {longest} numbers"
    kind, n_delta, terms = (float(v) for v in values[:MODEL_HEADER])
    if kind == MODEL_HC:
        if n_delta != 0.0 or terms != 0.0:
            return "a Hunt-Crossley model's header is [0, 0, 0]"
        length = model_size(3)
    elif kind == MODEL_CHEBYSHEV:
        if not (math.isfinite(n_delta) and n_delta > 0.0):
            return f"n_delta must be finite and positive, got {n_delta:g}"
        if not (1.0 <= terms <= MAX_TERMS and terms == math.floor(terms)):
            return f"terms must be a whole number from 1 to {MAX_TERMS}, got {terms:g}"
        length = model_size(2 * int(terms))
    else:
        return (f"the model's kind must be {MODEL_HC} (Hunt-Crossley) or {MODEL_CHEBYSHEV} "
                f"(Chebyshev), got {kind:g}")
    if values.size < length:
        return f"this model needs {length} values, got {values.size}"
    if np.any(values[length:] != 0.0):
        return "the padding after the parameters must be 0"
    params = values[MODEL_HEADER:length]
    nan = np.isnan(params)
    if nan.all():
        return None  # no estimate yet
    if nan.any() or not np.isfinite(params).all():
        return "the parameters must all be finite (or all NaN: no estimate yet)"
    if kind == MODEL_HC:
        K, B, n = params
        if abs(K) > PARAM_MAX or abs(B) > PARAM_MAX or not 0.0 <= n <= N_MAX:
            return (f"K={K:.3g}, B={B:.3g}, n={n:.3g} lie outside |K|, |B| <= {PARAM_MAX:g}, "
                    f"0 <= n <= {N_MAX:g}")
        return None
    used = 2 * int(terms)
    if np.max(np.abs(params[:used])) > PARAM_MAX:
        return f"a coefficient of {np.max(np.abs(params[:used])):.3g} exceeds {PARAM_MAX:g}"
    if np.any(params[used:] != 0.0):
        return "the padding after the coefficients must be 0"  # m = 1: six values, two used
    return None


def check_model(model, what="model"):
    """``model`` as a contiguous float array if it is a model vector (module docstring); raises
    :class:`~huntcrossley.InputError` naming the problem otherwise."""
    problem = model_problem(model)
    if problem is not None:
        raise InputError(f"{what}: {problem}")
    return np.ascontiguousarray(model, dtype=float)
