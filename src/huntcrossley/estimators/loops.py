"""The standard loops of the built-in estimating families, written once: each method's step from
Python, its record loop and its prediction, generated around the method's own compiled pieces
(:func:`huntcrossley._compile.generate`), so that every method of a family goes through the same
screen, start and bookkeeping and no method can leave them out.

:func:`linear_kernels`
    the regressions of :mod:`~huntcrossley.estimators.regression` (Haddadi, Quad Poly, the
    Chebyshev RLS and KF): the screen, the held samples, the method's learning, the bookkeeping;
:func:`window_kernels`
    the tapped delay line of :mod:`~huntcrossley.estimators.window` (gradient descent, mini-batch
    LM): the window's policy around the method's solve;
:func:`kalman_kernels`
    the joint filters of :mod:`~huntcrossley.estimators.kalman_common` (EKF, UKF): the filter's
    update, the bookkeeping, and the step that :meth:`~huntcrossley.estimators.Estimator.update`
    calls.

An estimator written to the contract gets its loops the same way, from
:func:`~huntcrossley.estimators.policy.contract_kernels`.
"""

from __future__ import annotations

import math
from functools import partial

from huntcrossley._compile import generate, helper, loop, occasional
from huntcrossley.estimators.policy import REJECTED, USED, bookkeep, screen, skipped_prediction
from huntcrossley.estimators.regression import hold_back, robust_depth_range, unpack_linear
from huntcrossley.estimators.window import unpack_window, window_begin, window_finish, window_push

__all__ = ["kalman_kernels", "linear_kernels", "window_kernels"]


_LINEAR_LOOPS = """
def initialise_{tag}(s, g, p):
    initialise(s, g, p)


def update_{tag}(s, g, d, dd, force, p):
    status = screen(d, dd, force)
    predicted = skipped_prediction(status)
    live = 1 if status == USED else 0  # this sample to learn from
    replay = 0  # the held samples to learn from first: the bootstrap, once they are all in
    if live and s.ready[0] == 0.0:
        live = 0
        predicted = math.nan  # no estimate yet
        done, dropped = hold_back(s, d, dd, force)
        if dropped:
            status = REJECTED
        if done:
            initialise_{tag}(s, g, s.theta.shape[0])  # a run-time p: one compile for all
            replay = int(s.boot_n[0])
    # one call site of the method's learning for held and live samples alike (the loops inline
    # it: a second would compile the method twice)
    for j in range(replay + live):
        if j < replay:
            dj, ddj, fj = s.boot[0, j], s.boot[1, j], s.boot[2, j]
        else:
            dj, ddj, fj = d, dd, force
        learned, prediction = learn(s, g, dj, ddj, fj, p)
        if j >= replay:
            status, predicted = learned, prediction
    bookkeep(s, status, s.theta, predicted)
    return status, predicted


def step_{tag}(buf, size, d, dd, force):
    p = len(size)
    s, g = unpack_linear(buf, p)
    return update_{tag}(s, g, d, dd, force, p)


def run_{tag}(buf, size, d, dd, force, theta_hist, predicted, status, range_hist):
    p = len(size)
    s, g = unpack_linear(buf, p)
    for k in range(d.shape[0]):
        status[k], predicted[k] = step_{tag}(buf, size, d[k], dd[k], force[k])  # compiled once, called
        for i in range(p):
            theta_hist[k, i] = s.theta[i]
        if k < range_hist.shape[0]:
            range_hist[k, 0], range_hist[k, 1] = robust_depth_range(s.depth_stats)


def predict_{tag}(buf, size, d, dd):
    p = len(size)
    s, _ = unpack_linear(buf, p)
    if not d > 0.0:
        return 0.0
    return predict(s, d, dd, p)
"""


def linear_kernels(initialise, learn_sample, predict, export, *, module, name):
    """The standard loops of a method of this engine, generated around its pieces
    (:func:`huntcrossley._compile.generate`): the same screen, bootstrap and bookkeeping for all.

    Parameters
    ----------
    initialise : compiled function
        ``initialise(s, g, p)``: from the held samples, the record's scales (``learn_scales``),
        the method's prior ``P0`` and ``start_prior`` (:mod:`~huntcrossley.estimators.regression`).
    learn_sample : compiled function
        ``learn_sample(s, g, d, dd, force, p) -> (status, predicted)``: one screened sample in
        contact, its regressor and prediction, then :func:`~huntcrossley.estimators.regression.correct`.
    predict : compiled function
        ``predict(s, d, dd, p) -> force`` of the current estimate at a depth in contact.
    export : compiled loop
        ``export(buf, size, model)``: the current estimate as a model vector.
    module, name : str
        The method's module and name (its loops' cache).

    Returns
    -------
    tuple
        ``(step, run, predict, export)`` as ``LinearRegression`` takes them (``_kernels``):
        ``step(buf, size, d, dd, force) -> (status, predicted)``, ``run(buf, size, d, dd, force,
        theta_hist, predicted, status, range_hist)`` (``range_hist`` N x 2, or no rows, gets the
        depth range after each sample), ``predict(buf, size, d, dd)``.
    """
    namespace = {"initialise": initialise, "learn": learn_sample, "predict": predict,
                 "screen": screen, "skipped_prediction": skipped_prediction, "hold_back": hold_back,
                 "bookkeep": bookkeep, "unpack_linear": unpack_linear,
                 "robust_depth_range": robust_depth_range, "USED": USED, "REJECTED": REJECTED,
                 "math": math}
    made = generate(_LINEAR_LOOPS, namespace,
                    [("initialise", occasional), ("update", helper), ("step", loop),
                     ("run", loop), ("predict", loop)],
                    module=module, name=name)
    return made["step"], made["run"], made["predict"], export


_WINDOW_LOOPS = """
def update_{tag}(s, g, d, dd, h):
    status, predicted, r2, solve = window_begin(s, g, d, dd, h)
    if not solve:
        return status, predicted
    head, old0, old1, old2, old_count = window_push(s, d, dd, h)
    saved0, saved1, saved2 = s.theta[0], s.theta[1], s.theta[2]
    # the window is used as a set: order does not change the least-squares cost
    solve_window(s, g, int(s.ring[1]))
    return window_finish(s, h, r2, predicted, head, old0, old1, old2, old_count, saved0, saved1,
                         saved2)


def step_{tag}(buf, window, d, dd, h):
    s, g = unpack_window(buf, window)
    status, predicted = update_{tag}(s, g, d, dd, h)
    bookkeep(s, status, s.theta, predicted)
    return status, predicted


def run_{tag}(buf, window, d, dd, h, theta_hist, predicted, status):
    s, _ = unpack_window(buf, window)
    for k in range(d.shape[0]):
        status[k], predicted[k] = step_{tag}(buf, window, d[k], dd[k], h[k])  # compiled once
        for i in range(3):
            theta_hist[k, i] = s.theta[i]
"""


def window_kernels(solve, *, module, name):
    """The loops of a method over the window, generated around its solve
    (:func:`huntcrossley._compile.generate`): each sample goes ``window_begin``, then, when it
    says so, ``window_push`` and the method's solve over the window, warm-started from the current
    estimate, then ``window_finish`` (:mod:`~huntcrossley.estimators.window`); then the
    bookkeeping.

    Parameters
    ----------
    solve : compiled function
        ``solve(s, g, count)``: improve ``s.theta`` in place over the window's first ``count``
        samples (``s.window`` rows ln d, dd, h).
    module, name : str
        The method's module and name (its loops' cache).

    Returns
    -------
    tuple
        ``(step, run)`` as :class:`~huntcrossley.estimators.window.WindowEstimator` takes them (``_kernels``).
    """
    namespace = {"solve_window": solve, "window_begin": window_begin, "window_push": window_push,
                 "window_finish": window_finish, "unpack_window": unpack_window,
                 "bookkeep": bookkeep}
    made = generate(_WINDOW_LOOPS, namespace,
                    [("update", helper), ("step", loop), ("run", loop)],
                    module=module, name=name)
    return made["step"], made["run"]


_KALMAN_LOOPS = """
def step_{tag}(buf, d, dd, force):
    s, g = unpack(buf)
    status, predicted = update(s, g, d, dd, force)
    bookkeep(s, status, s.x[2:], predicted)
    return status, predicted


def used_{tag}(buf, d, dd, force):
    return step_{tag}(buf, d, dd, force)[0] == USED


def run_{tag}(buf, d, dd, force, theta_hist, predicted, status):
    s, g = unpack(buf)
    for k in range(d.shape[0]):
        status[k], predicted[k] = step_{tag}(buf, d[k], dd[k], force[k])  # compiled once, called
        record(s, g, theta_hist, k)
"""


def kalman_kernels(unpack, update, record, *, module, name):
    """The loops of a joint filter, generated around its update.

    Parameters
    ----------
    unpack : dispatcher
        The filters' layout's ``unpack`` (``kalman_common.unpack_kalman``).
    update : compiled function
        ``update(s, g, d, dd, force) -> (status, predicted)``: one sample through the filter
        (``kalman_common.begin_sample``, the filter's prediction and measurement, then
        ``kalman_common.measurement_update``).
    record : compiled function
        ``record(s, g, theta_hist, k)``: the estimate [K, B, n] into row ``k``
        (``kalman_common.record_theta``).
    module, name : str
        The filter's module and name (its loops' cache).

    Returns
    -------
    tuple
        ``(step, run, used)`` as :class:`~huntcrossley.estimators.kalman_common.JointKalman` takes
        them (``_kernels``): ``step(buf, d, dd, force) -> (status, predicted)`` with the
        bookkeeping, ``run(buf, d, dd, force, theta_hist, predicted, status)`` over a record, and
        ``used(buf, d, dd, force) -> bool``, the step for ``update`` from Python: whether the
        sample was used, a bool (returning a tuple to Python costs more than a tenth of the
        step), the GIL kept (``huntcrossley._compile.loop``).
    """
    namespace = {"unpack": unpack, "update": update, "record": record, "bookkeep": bookkeep,
                 "USED": USED}
    made = generate(_KALMAN_LOOPS, namespace,
                    [("step", loop), ("used", partial(loop, release_gil=False)), ("run", loop)],
                    module=module, name=name)
    return made["step"], made["run"], made["used"]
