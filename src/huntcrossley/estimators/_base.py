"""The interface every online estimator offers, its bad-sample policy, and the registry.

An estimator takes one sample at a time, ``update(d, dd, force)``, as a 1 kHz control loop calls it,
or a whole record at once, ``run(d, dd, force)``; both go through the same compiled step kernel.

Bad-sample policy. Each sample gets a status code:

====  ==============  ===============================================================
code  name            meaning
====  ==============  ===============================================================
0     used            the estimate was updated
1     non-finite      d, dd or force is NaN or infinite: skipped
2     out-of-contact  d <= 1e-12 m, or the estimate's law pulls where the force reads zero
                      (the surface has left the probe: ``policy.separated``): skipped
3     gated           outside the method's validity region (e.g. Haddadi's limits)
4     rejected        implausible sample, or an update that would leave a non-finite or
                      implausible state (below): undone
====  ==============  ===============================================================

A sample beyond physical plausibility (``|d| > 100 m``, ``|dd| > 1e4 m/s`` or ``|force| > 1e9 N``)
is rejected outright. Estimates stay inside the box ``|K|, |B| <= 1e15``, ``0.01 <= n <= 10``:
gradient descent and LM project their solution onto it (clipping: their next solve, over nearly
the same window, would fail the same way if refused); the EKF and UKF refuse a step that leaves it
(projecting would let the covariance carry on from a clipped state, which derails them); the
linear methods refuse an update putting an entry of theta beyond ``1e15`` (``50``: Haddadi's log form).

A skipped, gated or rejected sample leaves the estimate exactly as it was, bit for bit (a window
that took the sample in takes it out again); only the counters move. With ``strict=True``, codes
1 and 2 raise :class:`~huntcrossley.InputError` instead (state still untouched).

Gross outliers. Every estimator tests each sample's prediction error (its innovation) before the
sample can touch the estimate: an error beyond 10 times the running RMS of the accepted errors
(with a floor of 1e-6 of the RMS force) rejects the sample (status 4). A spike is one such sample;
a material that changes under the tool makes them persist: after 10 in a row the estimator takes
the change as real, accepts the sample and opens up (its covariance is inflated, its window
restarted), so that it tracks the new material instead of rejecting it for ever.

Health. ``est.health`` is one of ``"converging"``, ``"converged"``, ``"partial"`` (some of K, B, n
identified, others not: :mod:`~huntcrossley.estimators.uncertainty`), ``"unexcited"``, ``"rejecting"``
and ``"diverged"``; ``est.health_reason`` says why in words (docs/estimators.md).

The model an estimate describes. ``Estimator.model()`` exports the current estimate in one of two
forms a model-mediated teleoperator can render: the Hunt-Crossley law (``K, B, n``) or a Chebyshev
regression (``theta`` with its basis), as a flat vector ``[kind, n_delta, terms, parameters...]``
(:func:`model_force` evaluates it). Compiled drivers take the same through ``step_kernel`` and
``model_kernel``: a compiled function and the arguments that bind it to this estimator's state.

The contract (docs/estimators.md). A new estimator is one class, registered by one call: it
supplies its state (``layout``, from :func:`~huntcrossley.estimators.policy.estimator_layout`), its
start (``initialise``), and two compiled pieces, ``predict_kernel`` (the force it predicts) and
``correct_kernel`` (what it learns from a sample the policy accepted); optionally
``export_kernel`` (its model vector, when theta is not ``[K, B, n]``) and ``excitation`` (for
health). The base builds its step, its record loop, its prediction and its export around them, the
policy above included (:func:`~huntcrossley.estimators.policy.contract_kernels`), so that it gets
``update``, ``run``, ``predict_force``, ``model()``, ``health`` and a ``step_kernel`` the compiled
teleoperation loop drives, and joins the study, the battery and the report.

Attributes. ``theta`` is a copy of the estimate in the method's own parameters (assign to set it);
the other arrays of the state an estimator exposes (``P``, ``x``, ``q``, ``r``) are live views.

Registry. :func:`register` adds a class (its metadata: :class:`Estimator`'s class attributes) to
:data:`ESTIMATORS`, which the study, the figures, the report and the bench iterate over: the
built-in estimators in :data:`ORDER`, then any other in the order it was registered.
"""

from __future__ import annotations

import inspect
import math
from functools import partial

import numpy as np

from huntcrossley import paper
from huntcrossley._state import StateField
from huntcrossley._validate import InputError, flag, real_sample, sample_array
from huntcrossley.estimators.consistency import error_ratio, running_findings
from huntcrossley.estimators.history import History, counts_of
from huntcrossley.estimators.policy import (
    CHECKPOINT,
    HEALTH_ALPHA,
    STATUS_NAMES,
    USED,
    WARMUP,
    contract_kernels,
)
from huntcrossley.estimators.registry import ESTIMATORS, ORDER, register  # noqa: F401  (re-exported)
from huntcrossley.estimators.uncertainty import Uncertain
from huntcrossley.model.vector import (
    D_MIN,
    MODEL_CHEBYSHEV,
    MODEL_HC,
    MODEL_HEADER,
    N_MAX,
    N_MIN,
    PARAM_MAX,
    model_force,
    model_force_array,
    model_size,
)

__all__ = ["ESTIMATORS", "Estimator", "History", "MODEL_CHEBYSHEV", "MODEL_HC", "ORDER", "STATUS_NAMES",
           "ThetaField", "Variant", "model_force", "model_size", "register"]


class ThetaField(StateField):
    """``theta``: reading it gives a copy of the state's ``theta`` field (module docstring),
    assigning writes the state in place, checked as a :class:`~huntcrossley._state.StateField`."""

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return getattr(obj._state.views, self.name).copy()


class Estimator(Uncertain):
    """Base class: bookkeeping, the bad-sample policy, the registry metadata, and the contract.

    The contract (module docstring, docs/estimators.md): a subclass supplies

    ``layout``
        its state, a :class:`~huntcrossley._state.Layout` from
        :func:`~huntcrossley.estimators.policy.estimator_layout` (a ``theta`` field among its own,
        the policy's fields merged in; fixed shapes);
    ``initialise(state)``
        writes the start into a freshly allocated state (``state.views``; ``state.configure(...)``
        sets its settings); called by ``reset()``;
    ``predict_kernel``
        compiled (``huntcrossley.estimators.kernel``): ``predict(s, g, d, dd) -> force`` of the
        current estimate at a sample in contact (``s`` the state's views, ``g`` its settings);
    ``correct_kernel``
        compiled: ``correct(s, g, d, dd, force, change) -> bool`` learns from a sample the policy
        accepted (``change``: a new material, reopen); False, the state untouched, refuses it;

    and optionally ``export_kernel`` (compiled ``export(s, g, model)``; by default theta is
    ``[K, B, n]``), ``excitation()`` (``(True, why)`` while the data cannot determine the
    estimate) and, for theta other than ``[K, B, n]``, ``_hc_from_theta``.

    The built-in families implement the same interface through their own compiled loops (one
    module per method): ``_init_state()`` sets ``self._state``, ``self._step`` (the one-sample
    kernel bound to the state, a ``functools.partial``) and ``self._export`` (anything else it
    binds to the state named in ``_bound_to_state``, for pickling); ``_run``,
    ``_predict``, ``_has_estimate``, ``_excitation`` and ``_hc_from_theta`` complete it.

    Metadata (class attributes) read by the study, the figures, the report and the bench:

    ``name``
        the CLI name (:func:`huntcrossley.estimators.make`);
    ``description``
        one line saying what the method is;
    ``paper_row``
        the row of the paper's Table I it reproduces (a key of :data:`huntcrossley.paper.TABLE_I`),
        or None;
    ``figure``
        the paper's figure that shows it: 2 (nonlinear methods), 3 (linearised), or None;
    ``variant_of``, ``variant_settings``
        for a configuration of another registered estimator (the paper's own EKF form, say), that
        estimator's name and the settings that make the variant;
    ``study_note``
        where and why its Table I row differs from the paper's, with ``{floor}`` and ``{conv}``
        filled in by the report;
    ``targets``
        speed targets the bench checks (``latency_us`` per update, ``batch_us`` per sample);
    ``judged_on``, ``noise_free_tolerance``
        what the material battery judges (``"parameters"``: K, B, n against the truth; ``"force"``:
        the force error against the optimum of the method's regressor family, ``regressor_family``
        or ``best_fixed_fit``), and the noise-free limits on K, B, n where the method's differ from
        the battery's; ``validity_holds`` says whether a record lies in the method's validity
        region.
    """

    name = ""
    description = ""
    paper_row: str | None = None
    figure: int | None = None
    variant_of: str | None = None
    variant_settings: dict = {}
    study_note = ""
    targets: dict = {}
    #: True where the method estimates K, B, n (otherwise only theta)
    estimates_hc = True
    #: names of the entries of ``theta``
    parameter_names: tuple = ()
    #: the battery's criterion: "parameters" or "force" (None: "parameters" where the method
    #: estimates K, B, n, else "force")
    judged_on: str | None = None
    #: the battery's noise-free limits on K, B, n (relative) where the method's differ from its own
    noise_free_tolerance: dict | None = None

    # --- the contract (class docstring) ------------------------------------------------------------
    layout = None
    predict_kernel = None
    correct_kernel = None
    export_kernel = None
    theta = ThetaField("The estimate (the method's own parameter vector): a copy; assigning sets it.")

    def initialise(self, state):
        """Write the start into a freshly allocated ``state`` (the contract; default: zeros)."""

    def excitation(self):
        """``(True, why)`` while the data so far cannot determine the estimate (health), else
        ``(False, "")``; the contract's default never says so."""
        return False, ""

    @classmethod
    def _contract(cls):
        """The compiled loops of an estimator written to the contract, built once per class."""
        kernels = cls.__dict__.get("_contract_kernels")
        if kernels is None:
            if cls.layout is None or cls.predict_kernel is None or cls.correct_kernel is None:
                raise NotImplementedError(
                    f"{cls.__name__} supplies neither the contract (layout, initialise, "
                    f"predict_kernel, correct_kernel: docs/estimators.md) nor its own kernels")
            pieces = [cls.predict_kernel, cls.correct_kernel]
            if cls.export_kernel is not None:
                pieces.append(cls.export_kernel)
            kernels = contract_kernels(cls.layout.unpack, *pieces, origin=cls)
            cls._contract_kernels = kernels
        return kernels

    def _init_state(self):
        kernels = self._contract()
        self._state = self.layout.allocate()
        self.initialise(self._state)
        self._step = partial(kernels.step, self._state.buffer)
        self._export = partial(kernels.export, self._state.buffer)

    def _run(self, d, dd, force, theta_hist, predicted, status):
        self._contract().run(self._state.buffer, d, dd, force, theta_hist, predicted, status)

    def _predict(self, d, dd):
        if not d > 0.0:
            return 0.0
        return self._contract().predict(self._state.buffer, d, dd)

    # --- the material battery ---------------------------------------------------------------------
    def validity_holds(self, d, dd, K, B, n):
        """Whether a record of the true material (arrays of depth, rate, K, B; the exponent
        ``n``) lies in this method's validity region: None for a method valid everywhere."""
        return None

    def regressor_family(self, d, dd):
        """A design matrix spanning this method's regressor family over samples ``d``, ``dd`` (for
        the battery's optimum, fitted there), or None."""
        return None

    def __init__(self, *, strict=False):
        self._strict = flag("strict", strict)
        self.reset()

    @property
    def strict(self):
        """Raise :class:`~huntcrossley.InputError` on a non-finite or out-of-contact sample
        instead of counting it (module docstring)."""
        return self._strict

    @strict.setter
    def strict(self, value):
        self._strict = flag("strict", value)
        self._plain = self._kept and not self._strict

    @classmethod
    def paper_values(cls):
        """The paper's Table I row for this method (dict), or None."""
        return paper.TABLE_I.get(cls.paper_row) if cls.paper_row else None

    @classmethod
    def defaults(cls):
        """The keyword settings and their defaults, from the constructor's signature (a variant's:
        its base's, with the variant's settings); all but ``strict``, which chooses what a bad
        sample does (raise or be skipped), not how the method estimates."""
        if cls.variant_of:
            return {**ESTIMATORS[cls.variant_of].defaults(), **cls.variant_settings}
        return {name: p.default for name, p in inspect.signature(cls.__init__).parameters.items()
                if p.kind is p.KEYWORD_ONLY and name != "strict"}

    @classmethod
    def study_settings(cls, setup):
        """Settings for the section III scenario ``setup`` (a ComparisonSetup): its sample period
        or basis where the method needs them, and the study's own tuning (Quad Poly's forgetting)."""
        return {}

    def best_fixed_fit(self, d, dd, force):
        """The force of the best fixed fit of this method's model to a record, in its own criterion
        (a linear method's approximation floor), or None."""
        return None

    # --- bookkeeping ------------------------------------------------------------------------------
    def reset(self):
        """Return to the initial estimate and clear the counters."""
        self._init_state()
        # the registered estimators keep their counts and last prediction in the state (their
        # kernels' bookkeeping); an estimator whose state has no such fields keeps them here
        self._kept = hasattr(self._state.views, "counts")
        self._plain = self._kept and not self._strict  # update()'s path with nothing to check
        self._counts = [0] * len(STATUS_NAMES)
        self._last_prediction = math.nan
        if self._kept:
            self._state.views.last_predicted[0] = math.nan

    @property
    def counts(self):
        """Samples seen so far, by status (see the module docstring)."""
        if self._kept:
            return dict(zip(STATUS_NAMES, (int(c) for c in self._state.views.counts), strict=True))
        return dict(zip(STATUS_NAMES, self._counts, strict=True))

    @property
    def last_prediction(self):
        """The force (N) predicted for the last sample before it was learned from (NaN before
        the first, or where nothing was predicted)."""
        if self._kept:
            return float(self._state.views.last_predicted[0])
        return self._last_prediction

    # --- one sample ---------------------------------------------------------------------------
    def update(self, d, dd, force):
        """Feed one sample (depth m, rate m/s, force N). Returns True if the estimate was updated.

        Follows the bad-sample policy of the module docstring; never leaves a non-finite state.
        Anything but three real numbers raises :class:`~huntcrossley.InputError`.
        """
        # three floats to a non-strict estimator, the usual case in a 1 kHz loop: straight to the
        # kernel, whose bookkeeping counts the sample (each Python step here costs a 1 kHz loop)
        if self._plain and type(d) is float and type(dd) is float and type(force) is float:
            return self._step(d, dd, force)[0] == USED
        d, dd, force = real_sample("d", d), real_sample("dd", dd), real_sample("force", force)
        if self._strict:
            if not (math.isfinite(d) and math.isfinite(dd) and math.isfinite(force)):
                raise InputError(f"non-finite sample: d={d}, dd={dd}, force={force}")
            if not d > 0.0:
                raise InputError(f"sample out of contact: d={d} <= 0")
        status, predicted = self._step(d, dd, force)
        if not self._kept:
            self._counts[status] += 1
            self._last_prediction = predicted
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
        d, dd, force = sample_array("d", d), sample_array("dd", dd), sample_array("force", force)
        if not (d.ndim == dd.ndim == force.ndim == 1) or not (len(d) == len(dd) == len(force)):
            raise InputError("d, dd and force must be 1-D arrays of the same length")
        if self.strict:
            bad = ~(np.isfinite(d) & np.isfinite(dd) & np.isfinite(force))
            if bad.any():
                raise InputError(f"{int(bad.sum())} non-finite sample(s), first at index {bad.argmax()}")
            if (d <= D_MIN).any():
                raise InputError(f"{int((d <= D_MIN).sum())} sample(s) out of contact (d <= {D_MIN:g} m)")
        n = len(d)
        theta_hist = np.empty((n, len(self.theta)))
        predicted = np.empty(n)
        status = np.empty(n, dtype=np.int8)
        extra = self._run(d, dd, force, theta_hist, predicted, status)
        counts = counts_of(status)
        if not self._kept:
            for code, name in enumerate(STATUS_NAMES):
                self._counts[code] += counts[name]
            if n:
                self._last_prediction = float(predicted[-1])
        derive = partial(self._hc_from_record, theta_hist, extra) if self.estimates_hc else None
        return History(theta=theta_hist, predicted=predicted, status=status, counts=counts,
                       derive=derive)

    # --- the model, for other programs ------------------------------------------------------------
    @property
    def step_kernel(self):
        """``(function, args)``: the compiled one-sample step bound to this estimator's state, for a
        compiled driver: ``function(*args, d, dd, force) -> (status, predicted)``. The registered
        estimators' steps count the sample (:attr:`counts`, :attr:`last_prediction`) as
        :meth:`update` does."""
        return self._compiled("_step")

    @property
    def model_kernel(self):
        """``(function, args)``: ``function(*args, model)`` writes the current model into ``model``
        (length :meth:`model_length`, see the module docstring), compiled."""
        return self._compiled("_export")

    def _compiled(self, which):
        bound = getattr(self, which, None)
        if not isinstance(bound, partial):
            raise TypeError(f"{type(self).__name__} has no compiled {which[1:]} kernel: write it to "
                            "the estimator contract (docs/estimators.md)")
        return bound.func, bound.args

    def model_length(self):
        """Length of the vector :meth:`model` returns."""
        return model_size(len(self.theta))

    def model(self):
        """The current estimate as a model vector ``[kind, n_delta, terms, parameters...]``
        (module docstring); :func:`model_force` or :meth:`model_forces` evaluate it."""
        out = np.zeros(self.model_length())
        self._export(out)
        return out

    @staticmethod
    def model_forces(model, d, dd):
        """Forces of a model vector at arrays of depths and rates; :class:`InputError` for a
        vector that is not a model (:func:`huntcrossley.model.vector.check_model`)."""
        from huntcrossley.model.vector import check_model

        model = check_model(model)
        d, dd = np.broadcast_arrays(np.asarray(d, dtype=float), np.asarray(dd, dtype=float))
        out = np.empty(d.size)
        model_force_array(model, np.ascontiguousarray(d).ravel(),
                           np.ascontiguousarray(dd).ravel(), out)
        return out.reshape(d.shape)

    def predict_force(self, d, dd):
        """Force (N) the current estimate predicts at depth ``d`` (m) and rate ``dd`` (m/s): 0 out
        of contact, NaN for a NaN or infinite input (no estimate reaches an infinite depth or
        rate: each would give its own extrapolation, inf, NaN or a clipped value)."""
        d, dd = real_sample("d", d), real_sample("dd", dd)
        if not (math.isfinite(d) and math.isfinite(dd)):
            return math.nan
        return float(self._predict(d, dd))

    #: the former name of :meth:`predict_force` (a force prediction, not a filter's predict step)
    predict = predict_force

    # --- health ---------------------------------------------------------------------------------
    @property
    def health(self):
        """One of ``"converging"``, ``"converged"``, ``"partial"``, ``"unexcited"``, ``"rejecting"``,
        ``"diverged"`` (module docstring); :attr:`health_reason` says why."""
        return self._assessed()[0]

    @property
    def health_reason(self):
        """Why :attr:`health` says what it says, in words, and what the running checks of the
        model found it misses (:attr:`adequacy`)."""
        verdict, reason = self._assessed()
        if callable(reason):  # worked out only when read (bayes: from its exact or full draws' numbers)
            reason = self._remember("health_reason", reason)
        found = running_findings(self, verdict)
        if not found:
            return reason
        return reason + "; the model may not fit: " + "; ".join(
            f"{f['effect']} ({f['evidence']})" for f in found)

    #: whether the policy's prediction errors are relative (Haddadi's, of ln F), not forces
    relative_errors = False
    _error_unit = "RMS force"  # what those errors are measured against

    @property
    def adequacy(self):
        """What the running checks found the model misses, in the fit's form
        (:mod:`~huntcrossley.estimators.consistency`): ``[{"effect", "evidence", "suggestion"}]``,
        empty when they found nothing."""
        return running_findings(self)

    @property
    def has_estimate(self):
        """False while the state holds only a placeholder (no sample used yet, samples held back
        for a start, no solve yet): :attr:`K`, :attr:`B` and :attr:`n` then estimate nothing."""
        return bool(self._has_estimate())

    def _assess(self):
        v = self._state.views
        seen = int(v.seen[0])
        if seen == 0:  # out of contact, nothing is judged
            return "converging", "no sample in contact yet" if any(self.counts.values()) else "no sample yet"
        rejecting, why_rejecting = self._rejecting(seen)
        if not self._has_estimate():  # the state holds a placeholder, not an estimate to judge
            return ("rejecting", why_rejecting) if rejecting else ("unexcited", self._excitation()[1])
        model = self.model()
        params = model[MODEL_HEADER:]
        if not np.all(np.isfinite(params)):
            return "diverged", "the estimate is not finite"
        if model[0] == MODEL_HC and (abs(params[0]) >= PARAM_MAX or abs(params[1]) >= PARAM_MAX
                                     or not N_MIN < params[2] < N_MAX):
            return "diverged", (f"the estimate sits on the plausibility bound (K={params[0]:.3g}, "
                                f"B={params[1]:.3g}, n={params[2]:.3g})")
        if model[0] != MODEL_HC and np.max(np.abs(params), initial=0.0) >= PARAM_MAX:
            return "diverged", (f"a coefficient of the estimate, {np.max(np.abs(params)):.3g}, is beyond "
                                f"the plausibility bound {PARAM_MAX:g}")
        if v.resid_n[0] >= WARMUP and (ratio := error_ratio(self)) > 10.0:  # Haddadi's: of ln F
            return "diverged", f"its prediction error is {ratio:.3g} times the {self._error_unit}"
        if rejecting:
            return "rejecting", why_rejecting
        unexcited, why = self._excitation()
        verdict, wide = self._identification_health() if self.identifies else (None, "")
        if verdict:  # "partial", or "unexcited" (K, B, n all undetermined)
            return verdict, why if unexcited and verdict == "unexcited" else wide
        if unexcited:
            return "unexcited", why
        if model[0] == MODEL_HC and params[0] < 0.0:  # K identified (else "partial" above)
            return "diverged", (f"the estimate's K = {params[0]:.4g} is below zero: no passive contact "
                                "has a negative stiffness (the force's sign, or the law, is wrong for "
                                "these data)")
        # (at 99.9 %: a B of 0, an elastic material's, is not called negative one time in 40)
        damping = self.interval(0.999).get("B") if model[0] == MODEL_HC and self.identifies else None
        if damping is not None and damping[1] < 0.0:
            return "diverged", (f"the estimate's B = {params[1]:.4g} is below zero beyond its 99.9 % "
                                f"interval ({damping[0]:.4g} to {damping[1]:.4g}): no passive contact "
                                "dissipates negatively (a force lagging the depth, or a rate lagging the "
                                "force, reads as negative damping; or the law is wrong for these data)")
        if not math.isfinite(v.drift[0]):
            return "converging", f"fewer than {2 * CHECKPOINT} samples used so far"
        if wide:
            return "converging", wide
        if v.drift[0] <= 1e-2:
            return "converged", (f"the estimate moved by {v.drift[0]:.1e} (relative) over the last "
                                 f"{CHECKPOINT} samples used")
        return "converging", (f"the estimate moved by {v.drift[0]:.1e} (relative) over the last "
                              f"{CHECKPOINT} samples used")

    def _rejecting(self, seen):
        """``(True, why)`` when most recent samples in contact were not used."""
        v = self._state.views
        if not (seen >= WARMUP and v.frac_used[0] < 0.5):
            return False, ""
        recent = min(seen, int(1.0 / HEALTH_ALPHA))
        skipped = 1.0 - v.frac_used[0] - v.frac_rejected[0] - v.frac_gated[0]
        return True, (f"of the last ~{recent} samples in contact {100 * v.frac_rejected[0]:.0f} % "
                      f"were rejected, {100 * v.frac_gated[0]:.0f} % gated out of the method's "
                      f"validity range and {100 * max(skipped, 0.0):.0f} % skipped (not finite)")

    def _has_estimate(self):
        """False while the state holds only a placeholder (samples held back, no solve yet); by
        default, until a sample has been used."""
        return self.counts["used"] > 0

    def _excitation(self):
        """``(True, why)`` when the data so far cannot determine the parameters."""
        return self.excitation()

    # --- the estimate -------------------------------------------------------------------------
    K = property(lambda self: float(self._hc()[0]), doc="Current stiffness estimate (N/m^n).")
    B = property(lambda self: float(self._hc()[1]), doc="Current damping estimate (N s/m^(n+1)).")
    n = property(lambda self: float(self._hc()[2]), doc="Current exponent estimate.")

    def _hc(self):
        if not self.estimates_hc:
            raise AttributeError(f"{self.name} estimates theta, not K, B, n")
        K, B, n = self._hc_from_theta(np.asarray(self.theta)[None, :])
        return K[0], B[0], n[0]

    def _hc_from_theta(self, theta_rows):
        return theta_rows[:, 0], theta_rows[:, 1], theta_rows[:, 2]

    def _hc_from_record(self, theta_rows, extra):
        return self._hc_from_theta(theta_rows)

    #: what ``_init_state`` binds to the buffer: not pickled, bound again to the copy's (a family
    #: that binds more names them)
    _bound_to_state = ("_step", "_export")

    def __getstate__(self):
        """Pickled: the settings and the state; the kernels bound to it are bound again."""
        return {k: v for k, v in vars(self).items() if k not in self._bound_to_state}

    def __setstate__(self, attrs):
        self.__dict__.update(attrs)
        self._init_state()
        self._state.buffer[:] = attrs["_state"].buffer

    def __repr__(self):
        est = (f"K={self.K:.4g}, B={self.B:.4g}, n={self.n:.4g}" if self.estimates_hc
               else "theta=" + np.array2string(np.asarray(self.theta), precision=4))
        return f"<{type(self).__name__} {est}, used={self.counts['used']}>"


def estimator_health(est):
    """``(health, health_reason)`` of an estimator now (:attr:`Estimator.health`), or ``("unknown",
    why)`` for one whose state keeps no health bookkeeping (no ``guard_fields``)."""
    try:
        return est.health, est.health_reason
    except AttributeError:
        return "unknown", (f"{type(est).__name__} keeps no health bookkeeping (its state has no "
                           "guard fields)")


class Variant:
    """Mixin for a registered configuration of another estimator: list it first among the bases
    and set ``variant_of`` and ``variant_settings``; its settings apply unless given explicitly.
    Variants are left out of the paper's figures."""

    figure = None
    variant_settings: dict = {}

    def __init__(self, **settings):
        super().__init__(**{**self.variant_settings, **settings})
