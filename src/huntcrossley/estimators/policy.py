"""The policy every estimator's step goes through, compiled once: screen, gate, learn, bookkeeping.

The status codes, the bad-sample screen, the innovation test (gross outliers, and the change of
material that makes them persist), the running error statistics it learns, the health bookkeeping
after every sample and the plausibility box are defined here, once; their rules are stated in
:mod:`huntcrossley.estimators._base`. Every built-in method's step calls these pieces (inlined:
``huntcrossley._compile.helper``), and :func:`contract_kernels` builds the whole step, record loop,
prediction and export of an estimator written to the contract (``docs/estimators.md``) from the
three compiled pieces it supplies, so that no method can leave the policy out.
"""

from __future__ import annotations

import math
from collections import namedtuple

from huntcrossley._compile import generate, helper, loop, occasional
from huntcrossley._state import Layout
from huntcrossley.model.vector import D_MAX, D_MIN, FORCE_MAX, N_MAX, N_MIN, PARAM_MAX, RATE_MAX, export_hc

__all__ = ["ACCEPT", "CHANGE", "GATED", "NON_FINITE", "OUT_OF_CONTACT", "REJECT", "REJECTED",
           "SEPARATION_NOISE", "SEPARATION_SHARE", "STATUS_NAMES", "USED", "bookkeep", "contract_kernels",
           "drop_spikes", "estimator_layout", "export_theta_hc", "gate", "guard_fields", "in_box", "kernel",
           "learn", "project_hc", "screen", "separated", "skipped_prediction"]

#: compile a piece of an estimator's step (its ``predict_kernel``, ``correct_kernel``,
#: ``export_kernel``): the compiled path of every estimator's per-sample code,
#: :func:`huntcrossley._compile.helper` (inlined into the loops that call it, cached on disk)
kernel = helper

USED, NON_FINITE, OUT_OF_CONTACT, GATED, REJECTED = range(5)
STATUS_NAMES = ("used", "non-finite", "out-of-contact", "gated", "rejected")

#: the innovation test: reject beyond KAPPA times the running RMS error; a change after STREAK
#: rejections in a row; the running RMS forgets with ALPHA and starts after WARMUP samples
KAPPA2, STREAK, ALPHA, WARMUP = 100.0, 10, 1.0 / 200.0, 20
ACCEPT, REJECT, CHANGE = 0, 1, 2
#: health bookkeeping: fractions of recent samples (forgetting HEALTH_ALPHA), a checkpoint of the
#: estimate every CHECKPOINT used samples
HEALTH_ALPHA, CHECKPOINT = 1.0 / 500.0, 1000
#: a held sample is a spike where, on each side that has two samples, a channel lies further
#: from their mean than SPIKE_STEPS times the larger of the step between them and the channel's
#: median step (over the last SPIKE_WINDOW held samples: the noise's scale), plus SPIKE_SHARE of
#: their mean's size, in the same direction on both sides: an isolated gross error, not a fast
#: rise or a step, which agree with one side (the held samples set the scales the innovation
#: test judges by, so it cannot judge them)
SPIKE_STEPS, SPIKE_SHARE, SPIKE_WINDOW = 20.0, 0.01, 64
#: the longest glitch dropped as one: a run of held samples, each beyond both sides of the run in
#: the same direction, across which no channel steps (it returns where it left: a glitch, where a
#: fast step of depth, whose rate is a pulse, moves the depth and the force across it)
SPIKE_RUN = 5
#: a sample at the start of the held samples (fewer than two kept before it) is judged by the
#: median of this many after it: more than twice the longest glitch, so that none moves it (a
#: level of up to seven samples at the very start, another after it, is taken for a glitch: six
#: fall to the first pass, the first sample to the pass after the holding refills)
START_AFTER = 2 * SPIKE_RUN + 1


def guard_fields(p):
    """The fields of the innovation test and of the health bookkeeping, merged into each
    estimator's Layout, for a parameter vector of length ``p`` (an int or a size's name), and
    the names among them that are bookkeeping."""
    fields = {"resid_var": (1,), "resid_n": (1,), "force_var": (1,), "resid_last": (1,),
              "resid_lag": (1,), "streak": (1,), "seen": (1,), "frac_used": (1,),
              "frac_rejected": (1,), "frac_gated": (1,), "changes": (1,), "ref": (p,),
              "drift": (1,), "drift_prev": (1,), "since_ref": (1,),
              "counts": (len(STATUS_NAMES),), "last_predicted": (1,), "spike_end": (4,)}
    bookkeeping = ("streak", "seen", "frac_used", "frac_rejected", "frac_gated", "changes", "ref",
                   "drift", "drift_prev", "since_ref", "counts", "last_predicted")
    return fields, bookkeeping


@helper
def gate(s, r2, floor2):
    """The innovation test on a squared prediction error ``r2`` (module docstring): ACCEPT,
    REJECT or CHANGE. ``floor2`` is the smallest error variance the test assumes."""
    if s.resid_n[0] < WARMUP:
        return ACCEPT
    if r2 <= KAPPA2 * max(s.resid_var[0], floor2):
        s.streak[0] = 0.0
        return ACCEPT
    s.streak[0] += 1.0
    if s.streak[0] < STREAK:
        return REJECT
    s.streak[0] = 0.0
    s.changes[0] += 1.0
    return CHANGE


@helper
def learn(s, err, f2, change):
    """After an accepted sample with prediction error ``err``: the running mean squared error and
    the running mean of consecutive errors' product (their lag-1 covariance, for the innovations'
    whiteness: :mod:`~huntcrossley.estimators.consistency`), both restarted after a change, and
    the running mean squared force ``f2``."""
    r2 = err * err
    if change:
        s.resid_var[0] = r2
        s.resid_lag[0] = 0.0
        s.resid_n[0] = WARMUP
    else:
        n = s.resid_n[0] + 1.0
        a = max(1.0 / n, ALPHA)
        s.resid_var[0] += a * (r2 - s.resid_var[0])
        s.resid_lag[0] += a * (err * s.resid_last[0] - s.resid_lag[0])
        s.resid_n[0] = n
    s.resid_last[0] = err
    n = min(s.resid_n[0], 1.0 / ALPHA)
    s.force_var[0] += (f2 - s.force_var[0]) / max(n, 1.0)


@helper
def bookkeep(s, status, theta, predicted):
    """Bookkeeping after each sample: the counts by status and the prediction (kept in the state,
    so that a compiled driver's samples are counted too and ``update`` has nothing to record), the
    recent fractions by status (of the samples in contact: a tool off the material is no fault,
    and health stays what the last contact made it), and every CHECKPOINT used samples the
    relative change of ``theta`` since the last checkpoint."""
    s.counts[status] += 1.0
    s.last_predicted[0] = predicted
    if status == OUT_OF_CONTACT:
        return
    s.seen[0] += 1.0
    a = max(1.0 / s.seen[0], HEALTH_ALPHA)
    s.frac_used[0] += a * ((1.0 if status == USED else 0.0) - s.frac_used[0])
    s.frac_rejected[0] += a * ((1.0 if status == REJECTED else 0.0) - s.frac_rejected[0])
    s.frac_gated[0] += a * ((1.0 if status == GATED else 0.0) - s.frac_gated[0])
    if status != USED:
        return
    s.since_ref[0] += 1.0
    if s.since_ref[0] < CHECKPOINT:
        return
    num = 0.0
    den = 0.0
    for i in range(theta.shape[0]):
        num += (theta[i] - s.ref[i]) ** 2
        den += s.ref[i] ** 2
        s.ref[i] = theta[i]
    s.drift_prev[0] = s.drift[0]
    s.drift[0] = math.sqrt(num / den) if den > 0.0 else math.inf
    s.since_ref[0] = 0.0


@helper
def _value(x, k, exp_of):
    return math.exp(x[k]) if exp_of else x[k]


@helper
def _entry(x, i, exp_of, steps):
    """Sample ``i`` of channel ``x``, or with ``steps`` its step ``|x_i - x_i-1|``."""
    return abs(_value(x, i, exp_of) - _value(x, i - 1, exp_of)) if steps else _value(x, i, exp_of)


@occasional
def _median(x, lo, hi, exp_of, steps):
    """The median of the samples (``steps``: of the steps) ``lo`` to ``hi - 1`` of channel ``x``,
    by rank (no copy; ``(hi - lo)^2`` comparisons)."""
    m = hi - lo
    lower, upper = (m - 1) // 2, m // 2
    found_lower = found_upper = math.nan
    for i in range(lo, hi):
        v = _entry(x, i, exp_of, steps)
        below = equal = 0
        for j in range(lo, hi):
            other = _entry(x, j, exp_of, steps)
            below += other < v
            equal += other == v
        if below <= lower < below + equal:
            found_lower = v
        if below <= upper < below + equal:
            found_upper = v
    return 0.5 * (found_lower + found_upper)


@helper
def _median_step(x, count, exp_of):
    """The median of ``|x_k - x_k-1|`` over the last :data:`SPIKE_WINDOW` of ``count`` samples."""
    return _median(x, max(1, count - SPIKE_WINDOW), count, exp_of, True)


@helper
def _side_deviation(v, near, far, scale):
    """How far ``v`` lies beyond what the side ``near, far`` (the nearer sample first) allows:
    positive above, negative below, 0 within :data:`SPIKE_STEPS` steps (the larger of theirs and
    ``scale``) of their mean."""
    mean = 0.5 * (near + far)
    allowed = SPIKE_STEPS * max(abs(near - far), scale) + SPIKE_SHARE * abs(mean)
    excess = abs(v - mean) - allowed
    return 0.0 if not excess > 0.0 else math.copysign(excess, v - mean)


@occasional
def _is_spike(x, k, count, exp_of, has_left, before2, before1, scale):
    """Whether sample ``k`` of channel ``x`` is a spike (:data:`SPIKE_STEPS`); ``before2`` and
    ``before1`` are the last two samples kept before it (``has_left``: there are two), ``scale``
    the channel's median step."""
    v = _value(x, k, exp_of)
    left = _side_deviation(v, before1, before2, scale) if has_left else 0.0
    right = (_side_deviation(v, _value(x, k + 1, exp_of), _value(x, k + 2, exp_of), scale)
             if k + 2 < count else 0.0)
    if has_left and k + 2 < count:
        return left * right > 0.0  # beyond both sides, the same way
    return left != 0.0 or right != 0.0  # at an end, beyond the one side there is


@occasional
def _is_start_spike(x, k, count, exp_of, scale):
    """Whether sample ``k`` of channel ``x``, with fewer than two samples kept before it (the start
    of the held samples), is a spike: beyond the median of the :data:`START_AFTER` after it (as
    many as there are of the ``count`` held, at least five) by more than :data:`SPIKE_STEPS`
    times the larger of their median step and ``scale``. A glitch of up to :data:`SPIKE_RUN`
    samples among them moves neither median (among fewer it could: a good first sample before it
    would be dropped and the glitch kept); a ramp or a rise lies within a few of its own steps of
    them."""
    end = k + 1 + min(START_AFTER, count - k - 1)
    spread = max(_median(x, k + 2, end, exp_of, True), scale)
    middle = _median(x, k + 1, end, exp_of, False)
    return _side_deviation(_value(x, k, exp_of), middle, middle, spread) != 0.0


@occasional
def _is_run_spike(x, k, length, count, exp_of, has_left, before2, before1, scale):
    """Whether samples ``k`` to ``k + length - 1`` of channel ``x`` are one spike ``length``
    samples long: each beyond the side before them (the last two kept) and the side after them
    (``k+length``, ``k+length+1``; ``k+length`` alone where the held samples end there), all the
    same way."""
    if not has_left or k + length >= count:
        return False
    after1 = _value(x, k + length, exp_of)
    after2 = _value(x, k + length + 1, exp_of) if k + length + 1 < count else after1
    way = 0.0
    for j in range(k, k + length):
        v = _value(x, j, exp_of)
        before = _side_deviation(v, before1, before2, scale)
        after = _side_deviation(v, after1, after2, scale)
        if not before * after > 0.0 or before * way < 0.0:
            return False
        way = before
    return True


@helper
def _returns(x, k, length, exp_of, before1, scale):
    """Whether channel ``x`` after the run ``k .. k+length-1`` lies where it was before it (the
    last sample kept), within what a side allows: no step across the run."""
    return _side_deviation(_value(x, k + length, exp_of), before1, before1, scale) == 0.0


@helper
def _end_direction(dk, vk, fk, d2, d1, v2, v1, f2, f1, scale_d, scale_v, scale_f):
    """Which channel of an end sample lies beyond the side before it, and which way: 1 to 6
    (depth below, above; rate; force), the first that does; 0 if none."""
    x = _side_deviation(dk, d1, d2, scale_d)
    if x != 0.0:
        return 1.0 if x < 0.0 else 2.0
    x = _side_deviation(vk, v1, v2, scale_v)
    if x != 0.0:
        return 3.0 if x < 0.0 else 4.0
    x = _side_deviation(fk, f1, f2, scale_f)
    if x != 0.0:
        return 5.0 if x < 0.0 else 6.0
    return 0.0


@helper
def _step_seen_again(memory, direction):
    """For an end sample beyond the side before it (``direction``, :func:`_end_direction`):
    whether it is the third such arrival in a row beyond it the same way, a step or a rise, which
    is kept. ``memory = [how many in a row, their direction, samples kept after the last call,
    -]``; else the run is counted on and the sample dropped."""
    agrees = memory[0] > 0.0 and memory[1] == direction
    if agrees and memory[0] >= 2.0:
        memory[0] = 0.0
        return True
    memory[0] = memory[0] + 1.0 if agrees else 1.0
    memory[1] = direction
    return False


@occasional
def drop_spikes(counts, end_memory, depth, rate, force, count, log_depth):
    """Drop the spikes (:data:`SPIKE_STEPS`) among the first ``count`` held samples, by channel
    ``depth`` (logarithms when ``log_depth``), ``rate``, ``force``: the rest move down in order,
    each dropped one before the last recounted as rejected in the status ``counts`` (the last,
    this step's sample, is counted by the caller). Returns ``(how many remain, whether the last
    was dropped)``. Called, not inlined, like its channel tests: it runs only while samples are
    held, and one compiled copy serves every family (every caller passes contiguous rows).

    Each sample is judged against the last two kept before it and the two after it; with fewer
    than two kept before it, against the :data:`START_AFTER` after it (:func:`_is_start_spike`).
    A glitch of two to :data:`SPIKE_RUN` samples is caught as one: each beyond both sides of the
    run (:func:`_is_run_spike`). The last two samples have no second side yet: one beyond the side
    before it may be a spike or the start of a step or a rise. It is dropped and counted in
    ``end_memory`` (the state's ``spike_end``); the third arrival in a row beyond that side the
    same way (a step or a rise, seen three times) is kept, and an arrival within its side ends
    the run (else every sample after a step or a knee that fell on the last held places would be
    dropped in turn)."""
    if count < 3:
        return count, False
    scale_d = _median_step(depth, count, log_depth)
    scale_v, scale_f = _median_step(rate, count, False), _median_step(force, count, False)
    d2 = d1 = v2 = v1 = f2 = f1 = math.nan  # the last two samples kept
    kept = 0
    spike = False
    run_left = 0  # samples of a run found before this one still to drop
    arrived = int(end_memory[2])  # the samples from here on arrived since the last call
    for k in range(count):
        dk, vk, fk = _value(depth, k, log_depth), rate[k], force[k]
        raw = depth[k]
        left = kept >= 2
        run_start = False
        if run_left > 0:
            spike, run_left = True, run_left - 1
        elif kept < 2 and k + 6 <= count:  # the start: no side before it to judge by
            spike = (_is_start_spike(depth, k, count, log_depth, scale_d)
                     or _is_start_spike(rate, k, count, False, scale_v)
                     or _is_start_spike(force, k, count, False, scale_f))
        else:
            spike = (_is_spike(depth, k, count, log_depth, left, d2, d1, scale_d)
                     or _is_spike(rate, k, count, False, left, v2, v1, scale_v)
                     or _is_spike(force, k, count, False, left, f2, f1, scale_f))
            for length in range(2, SPIKE_RUN + 1):
                if spike:
                    break
                if ((_is_run_spike(depth, k, length, count, log_depth, left, d2, d1, scale_d)
                     or _is_run_spike(rate, k, length, count, False, left, v2, v1, scale_v)
                     or _is_run_spike(force, k, length, count, False, left, f2, f1, scale_f))
                        and (length == 2 or (_returns(depth, k, length, log_depth, d1, scale_d)
                                             and _returns(rate, k, length, False, v1, scale_v)
                                             and _returns(force, k, length, False, f1, scale_f)))):
                    spike, run_start, run_left = True, True, length - 1
            if left and k + 2 >= count:  # an end sample: the side before it alone
                if spike and not run_start:
                    spike = not _step_seen_again(end_memory, _end_direction(
                        dk, vk, fk, d2, d1, v2, v1, f2, f1, scale_d, scale_v, scale_f))
                elif not spike and k >= arrived:  # an arrival within its side ends a run
                    end_memory[0] = 0.0
        if spike and k < count - 1:
            counts[USED] -= 1.0
            counts[REJECTED] += 1.0
        if not spike:
            depth[kept], rate[kept], force[kept] = raw, vk, fk
            kept += 1
            d2, d1, v2, v1, f2, f1 = d1, dk, v1, vk, f1, fk
    end_memory[2] = kept
    return kept, spike


@helper
def screen(d, dd, force):
    """Status of a sample before any method looks at it: USED, NON_FINITE, OUT_OF_CONTACT (a depth
    at or below ``D_MIN``, a picometre: a subnormal depth is not contact, and its ``d^n`` would
    poison a regression) or REJECTED (implausible magnitude). A finite depth out of contact is
    out of contact whatever the other channels hold (an instrument may leave the force blank off
    the material)."""
    if math.isfinite(d) and not d > D_MIN:
        return OUT_OF_CONTACT
    if not (math.isfinite(d) and math.isfinite(dd) and math.isfinite(force)):
        return NON_FINITE
    if d > D_MAX or abs(dd) > RATE_MAX or abs(force) > FORCE_MAX:
        return REJECTED
    return USED


#: a sample whose force reads within this many running RMS errors of zero, and within this share of
#: the running RMS force, where the estimate's law pulls is taken as the surface having left the
#: probe (:func:`separated`; the share keeps an estimate far off, whose errors are large, learning)
SEPARATION_NOISE, SEPARATION_SHARE = 3.0, 0.05


@helper
def separated(s, predicted, force):
    """Whether a sample in contact by its depth is out of contact in fact: the estimate's law, eq.
    (1), pulls there (``predicted < 0``: the probe retracts faster than the material recovers,
    ``B dd < -K``) and the force reads within :data:`SEPARATION_NOISE` running RMS errors of zero and within
    :data:`SEPARATION_SHARE` of the running RMS force (at most zero before they are learned). A
    material cannot pull on a probe it has let go: the law's force is zero there
    (:class:`~huntcrossley.model.contact.HuntCrossley`'s clipped force), and fitting the raw,
    pulling law to it would bias K, B and n (a deviation from the paper, listed in
    ``docs/paper-notes.md``). A force clearly away from zero where the law pulls is the estimate's
    error, and is learned from (or rejected)."""
    return predicted < 0.0 and abs(force) <= min(SEPARATION_NOISE * math.sqrt(s.resid_var[0]),
                                                 SEPARATION_SHARE * math.sqrt(s.force_var[0]))


@helper
def in_box(K, B, n, bound):
    """Whether ``K``, ``B`` lie within ``+-bound`` and ``n`` within ``[N_MIN, N_MAX]`` (False on NaN)."""
    return abs(K) <= bound and abs(B) <= bound and N_MIN <= n <= N_MAX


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


def estimator_layout(name, module, *, bookkeeping=(), scratch=(), settings=(), **fields):
    """The :class:`~huntcrossley._state.Layout` of an estimator's state: its own ``fields`` (a
    ``theta`` among them: the estimate the bookkeeping checkpoints), with the fields of the
    innovation test and the health bookkeeping (:func:`guard_fields`) merged in.

    Examples
    --------
    >>> layout = estimator_layout("MyState", __name__, theta=(3,), P=(2, 2), settings=("n",))
    >>> state = layout.allocate()
    >>> state.views.theta.shape, state.views.counts.shape
    ((3,), (5,))
    """
    if "theta" not in fields:
        raise TypeError("an estimator's state needs a field 'theta' (its estimate)")
    guard, book = guard_fields(fields["theta"][0])
    return Layout(name, module, bookkeeping=tuple(bookkeeping) + book, scratch=scratch,
                  settings=settings, **fields, **guard)


@helper
def export_theta_hc(s, g, model):
    """The default export of a contract estimator: ``theta = [K, B, n]`` as a Hunt-Crossley model
    vector."""
    export_hc(model, s.theta[0], s.theta[1], s.theta[2])


#: the compiled functions :func:`contract_kernels` returns; each takes the state's buffer first
ContractKernels = namedtuple("ContractKernels", ["step", "run", "predict", "export"])


#: the standard loops of a contract estimator, one source for all (``{tag}`` names them apart)
_CONTRACT_LOOPS = """
def step_{tag}(buf, d, dd, force):
    s, g = unpack(buf)
    status = screen(d, dd, force)
    if status != USED:
        predicted = skipped_prediction(status)
    else:
        predicted = predict(s, g, d, dd)
        if separated(s, predicted, force):
            status, predicted = OUT_OF_CONTACT, 0.0
        else:
            r2 = (force - predicted) ** 2
            decision = gate(s, r2, 1e-12 * max(s.force_var[0], force * force))
            if decision == REJECT:
                status = REJECTED
            elif correct(s, g, d, dd, force, decision == CHANGE):
                learn(s, force - predicted, force * force, decision == CHANGE)
            else:
                status = REJECTED
    bookkeep(s, status, s.theta, predicted)
    return status, predicted


def run_{tag}(buf, d, dd, force, theta_hist, predicted, status):
    s, _ = unpack(buf)
    for k in range(d.shape[0]):
        status[k], predicted[k] = step_{tag}(buf, d[k], dd[k], force[k])
        for i in range(s.theta.shape[0]):
            theta_hist[k, i] = s.theta[i]


def predict_{tag}(buf, d, dd):
    s, g = unpack(buf)
    return predict(s, g, d, dd)


def export_{tag}(buf, model):
    s, g = unpack(buf)
    export(s, g, model)
"""


def contract_kernels(unpack, predict, correct, export=export_theta_hc, *, origin=None):
    """The standard loops of an estimator written to the contract, generated around its pieces.

    Parameters
    ----------
    unpack : dispatcher
        Its layout's ``unpack`` (a layout without symbolic sizes: ``unpack(buffer)``).
    predict : compiled function
        ``predict(s, g, d, dd) -> force`` of the current estimate at a sample in contact (``s`` the
        state's views, ``g`` its settings).
    correct : compiled function
        ``correct(s, g, d, dd, force, change) -> bool``: learn from a sample the policy accepted
        (``change``: the innovation test took a persistent disagreement as a new material: reopen).
        Returns False, the state untouched, to refuse the sample (counted as rejected).
    export : compiled function
        ``export(s, g, model)``: the current estimate as a model vector (default
        :func:`export_theta_hc`).
    origin : type, optional
        The estimator's class: the loops are compiled as if written in the file that defines it,
        named after its module and class, and so cached on disk
        (:func:`huntcrossley._compile.generate`). Without it, or where the file does not exist
        (an estimator defined in an interactive session), they are compiled once per process.

    Returns
    -------
    ContractKernels
        ``step(buf, d, dd, force) -> (status, predicted)``, the same sample by sample over a record
        ``run(buf, d, dd, force, theta_hist, predicted, status)``, ``predict(buf, d, dd)`` and
        ``export(buf, model)``, compiled (``huntcrossley._compile.loop``).

    The step is the policy of ``_base``: the screen, then the prediction (a sample where the law
    pulls and the force reads zero is out of contact: :func:`separated`), the innovation test on
    its error (a floor of 1e-12 of the larger of the running mean squared force and this force
    squared), the method's correction, the running statistics, the bookkeeping.
    """
    namespace = {"unpack": unpack, "predict": predict, "correct": correct, "export": export,
                 "screen": screen, "skipped_prediction": skipped_prediction, "gate": gate,
                 "learn": learn, "bookkeep": bookkeep, "separated": separated, "USED": USED,
                 "REJECT": REJECT, "REJECTED": REJECTED, "CHANGE": CHANGE, "OUT_OF_CONTACT": OUT_OF_CONTACT}
    # step first: the record loop calls it compiled
    made = generate(_CONTRACT_LOOPS, namespace, [(key, loop) for key in ContractKernels._fields],
                    module=getattr(origin, "__module__", None),
                    name=getattr(origin, "__qualname__", "contract"))
    return ContractKernels(**made)
