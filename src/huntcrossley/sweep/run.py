"""Running a sweep on dask.distributed: batches as tasks, each completed batch stored at once."""

from __future__ import annotations

import gc
import logging
import os
import time
from pathlib import Path

from huntcrossley._validate import InputError
from huntcrossley.sweep.experiments import compute_batch
from huntcrossley.sweep.spec import Spec, read_spec
from huntcrossley.sweep.store import Store
from huntcrossley.sweep.workers import FORKSERVER, start_worker_server

__all__ = ["default_workers", "run_sweep"]

#: failed points listed in the summary (all are counted, and all are in the store)
MAX_ERRORS = 20


def default_workers():
    """Worker processes of the default LocalCluster: the cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _duration(seconds):
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds // 60:.0f} min {seconds % 60:.0f} s"
    return f"{seconds // 3600:.0f} h {seconds % 3600 // 60:.0f} min"


class _Progress:
    """Progress lines on a stream: points done, the rate of this run, the time left."""

    def __init__(self, stream, total, reused, interval=0.5):
        self.stream, self.total, self.reused, self.interval = stream, total, reused, interval
        self.computed = self.failed = 0
        self.not_ok = None  # points whose run completed with an outcome other than "ok"
        self.start = self.last = time.perf_counter()

    def say(self, text):
        if self.stream is not None:
            print(f"sweep: {text}", file=self.stream, flush=True)

    def add(self, points, failed):
        self.computed += points
        self.failed += failed
        now = time.perf_counter()
        done = self.reused + self.computed
        if now - self.last < self.interval and done < self.total:
            return
        self.last = now
        rate = self.computed / max(now - self.start, 1e-9)
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        self.say(f"{done}/{self.total} points ({self.computed} computed, {self.reused} reused, "
                 f"{self.failed} failed), {rate:.3g} points/s, ETA {_duration(eta)}")


#: the scheduler address schemes a sweep connects with: dask's TCP (its TLS needs certificates this
#: command does not take, and UCX a package it does not install)
SCHEMES = ("tcp",)


def check_scheduler(address):
    """The scheduler address ``address`` (``tcp://HOST:PORT``, or ``HOST:PORT`` for TCP) if it is
    one a sweep can connect with; InputError (one line) otherwise."""
    if not isinstance(address, str) or not address.strip():
        raise InputError(f"scheduler address must be tcp://HOST:PORT, got {address!r}")
    scheme, sep, rest = address.strip().rpartition("://")
    if sep and scheme.lower() not in SCHEMES:
        raise InputError(f"scheduler address {address!r}: the scheme {scheme + '://'!r} is not supported; "
                         "give tcp://HOST:PORT")
    host, colon, port = rest.rpartition(":")
    if not colon:
        host, port = rest, ""
    if not host.strip("[]") or "/" in rest or any(c.isspace() for c in rest):
        raise InputError(f"scheduler address {address!r}: expected tcp://HOST:PORT")
    if port and not (port.isdigit() and 1 <= int(port) <= 65535):
        raise InputError(f"scheduler address {address!r}: the port must be a number from 1 to 65535")
    return f"tcp://{rest}"


def _count_not_ok(report, rows):
    """Add the rows whose ``outcome`` (an experiment's own verdict on a run that completed, the
    teleoperator's status) is not ``"ok"`` to ``report.not_ok``."""
    outcomes = [r["outcome"] for r in rows if "outcome" in r]
    if outcomes:
        report.not_ok = (report.not_ok or 0) + sum(1 for v in outcomes if v not in (None, "ok"))


def _stored_not_ok(st, batches):
    """Points of the stored ``batches`` whose ``outcome`` is not ``"ok"`` (None if the
    experiment gives no outcome)."""
    from huntcrossley.sweep.store import batch_name, read_batch

    counter = _Progress(None, 0, 0)
    for b in batches:
        table, _ = read_batch(st.batch_dir / batch_name(b))
        if "outcome" in table.column_names:
            _count_not_ok(counter, [{"outcome": v} for v in table.column("outcome").to_pylist()])
    return counter.not_ok


def _batch_points(spec, b):
    size = spec.resolved_batch_size
    return min((b + 1) * size, spec.points) - b * size


def run_sweep(spec, store, *, workers=None, scheduler=None, client=None, processes=True,
              progress=None):
    """Run a sweep, computing only the points the store does not hold yet.

    Parameters
    ----------
    spec : Spec, str or Path
        The spec, or the path of its TOML file.
    store : str or Path
        Store directory: created for this spec, or an existing store of the same spec (resumed);
        a store of another spec is refused (InputError).
    workers : int, optional
        Worker processes of the LocalCluster started for this sweep (default: the cores this
        process may use, at most one per batch to compute).
    scheduler : str, optional
        Address of an existing dask scheduler (``tcp://host:8786``; TCP is the one scheme taken,
        :func:`check_scheduler`) to use instead: its workers run the batches (they need
        huntcrossley installed, at the same version).
    client : distributed.Client, optional
        An existing client to use (neither cluster nor connection is made).
    processes : bool
        Whether the LocalCluster's workers are processes (default) or threads of this process;
        threads start at no cost, which suits a sweep of a few seconds, but share the GIL.
    progress : file-like, optional
        Where progress lines go (stderr in the CLI); None for silence.

    Returns
    -------
    dict
        ``points``, ``computed`` (points computed by this run), ``reused`` (taken from the
        store), ``failed`` (points whose run raised, counted among ``computed``), ``wall_s``,
        ``not_ok`` (points that ran but whose ``outcome`` is not ``"ok"``: a teleoperator that
        diverged or never handed over; None for an experiment without an outcome), ``store``,
        plus ``batches``, ``batch_size``, ``workers`` and ``errors`` (the first
        failed points with their error).

    Notes
    -----
    Batches are tasks; each completed batch is written to the store as it arrives, so a run
    killed at any moment loses only the batches in flight. A point that raises is stored with its
    error; a batch holding failed points is computed again by the next run (its file replaced),
    so a rerun retries failures and keeps everything else.
    """
    start = time.perf_counter()
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)
    if scheduler is None and client is None and processes:
        start_worker_server()
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InputError(f"workers must be a whole number >= 1, got {workers!r}")
    if workers is not None and (scheduler is not None or client is not None):
        raise InputError("workers sets the size of the local cluster; with a scheduler, its own "
                         "workers run the sweep")
    spec = spec if isinstance(spec, Spec) else read_spec(spec)
    report = _Progress(progress, spec.points, 0)
    own = []
    if client is None and scheduler is not None and not Path(store).exists():
        # before a new store is made: an unreachable scheduler leaves none (an existing store is
        # opened first, and the scheduler reached only if some of its points are still to compute)
        client = _connect(scheduler, report, own)
    try:
        return _run(spec, store, start=start, report=report, workers=workers, scheduler=scheduler,
                    client=client, processes=processes, own=own)
    finally:
        for made in own:
            made.close()


def _connect(scheduler, report, own):
    """A client of the dask scheduler at ``scheduler`` (added to ``own``, the clients to close);
    InputError (one line) if unreachable."""
    from dask.distributed import Client

    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the dask scheduler at {scheduler}: "
                         f"{' '.join(str(exc).split())}") from None
    own.append(client)
    n = len(client.scheduler_info().get("workers", {}))
    report.say(f"connected to {scheduler} ({n} workers now)")
    return client


def _run(spec, store, *, start, report, workers, scheduler, client, processes, own):
    """The sweep on ``client`` (or a local cluster it starts), once the spec is read."""
    with Store.open(store, spec, warn=report.say) as st:
        stored = st.complete_batches(warn=report.say)
        todo = [b for b in range(spec.batches) if stored.get(b, 1) > 0]
        reused = spec.points - sum(_batch_points(spec, b) for b in todo)
        report.reused = reused
        report.not_ok = _stored_not_ok(st, [b for b in stored if b not in todo])
        summary = {"points": spec.points, "computed": 0, "reused": reused, "failed": 0,
                   "not_ok": None, "wall_s": 0.0, "store": str(Path(store)), "batches": spec.batches,
                   "batch_size": spec.resolved_batch_size, "workers": None, "errors": []}
        if todo:
            retry = sum(1 for b in todo if b in stored)
            report.say(f"{spec.points} points in {spec.batches} batches of up to "
                       f"{spec.resolved_batch_size}; {reused} points in the store, "
                       f"{spec.points - reused} to compute"
                       + (f" ({retry} batches again, for their failed points)" if retry else ""))
            if client is None and scheduler is not None:
                client = _connect(scheduler, report, own)
            _compute(spec, st, todo, summary, report, workers, client, processes)
    summary["computed"] = report.computed
    summary["failed"] = report.failed
    summary["not_ok"] = report.not_ok
    summary["wall_s"] = time.perf_counter() - start
    return summary


#: dask's settings for the local cluster, a batch job on this machine's cores. Monitoring slowed:
#: on a machine with as many workers as cores, the scheduler's and nannies' ticks and monitors and
#: each worker's 10 ms stack sampler took a quarter of a core from the workers (measured on two
#: cores; the nanny's memory limit still holds, checked every second instead of every 0.1 s).
#: And once a sweep has more batches than twice the workers' threads, dask keeps the rest on the
#: scheduler and sends a worker one only when it is free (its default, 1.1, sends a second batch
#: to queue behind the running one): the last batches go to whichever worker frees up first,
#: where the end of a sweep waited up to a batch on one worker while the other stood idle.
LOCAL = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "200ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.worker-saturation": 1.0,
}


def _local_config():
    """Dask config of the local cluster: :data:`LOCAL`, and its workers started by forkserver
    where there is one (they start as fast as by spawn, close in 0.05 s instead of 0.8 s, and
    are forked with their imports done, :mod:`huntcrossley.sweep.workers`)."""
    config = dict(LOCAL)
    if FORKSERVER:
        config["distributed.worker.multiprocessing-method"] = "forkserver"
    return config


def _compute(spec, st, todo, summary, report, workers, client, processes):
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = own_client = None
    try:
        if client is None:
            n = min(workers or default_workers(), len(todo))
            with dask.config.set(_local_config()):
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                       dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
            client = own_client = Client(cluster)
            summary["workers"] = n
            kind = ("process", "processes") if processes else ("thread", "threads")
            report.say(f"local cluster of {n} worker {kind[n > 1]}")
        report.start = time.perf_counter()
        fixed = dict(spec.fixed)
        prefix = f"huntcrossley-sweep-{spec.hash[:16]}"
        futures = {}
        for b in todo:
            future = client.submit(compute_batch, spec.experiment, fixed, spec.batch(b),
                                   key=f"{prefix}-{b}", retries=0)
            futures[future] = b
        for future in as_completed(list(futures)):
            b = futures.pop(future)
            if future.status == "finished":
                rows = future.result()
                st.write_batch(b, rows)
                failed_rows = [r for r in rows if r.get("error")]
                _count_not_ok(report, rows)
            else:  # the task itself failed: the cluster lost it (a worker died, ...)
                exc = future.exception() if future.status == "error" else None
                message = (" ".join(f"{type(exc).__name__}: {exc}".split()) if exc is not None
                           else f"task {future.status}")
                failed_rows = [{"point": i, **values, "error": f"batch not computed: {message}"}
                               for i, values in spec.batch(b)]
            future.release()
            for row in failed_rows:
                if len(summary["errors"]) < MAX_ERRORS:
                    summary["errors"].append(
                        {"point": row["point"], "params": {k: row[k] for k in spec.dims},
                         "error": row["error"]})
            report.add(_batch_points(spec, b), len(failed_rows))
    except KeyboardInterrupt:
        # the command says in one line what is stored; the cluster's teardown, cut short, would
        # log its lost connections (the scheduler's CRITICAL "Closed comm") with tracebacks, and
        # tornado a callback of distributed's sync() interrupted before its future was set
        for name in ("distributed", "tornado.application"):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        raise
    finally:
        # the teardown of a cluster of our own: its comms may close under a message in flight
        # (an inproc CommClosedError, logged with its traceback) after every result is stored,
        # and, on a loaded machine, a comm's timed-out future is collected unread (asyncio's
        # "Future exception was never retrieved"); both only after every result is stored
        loggers = [logging.getLogger(name) for name in ("distributed", "asyncio")]
        levels = [logger.level for logger in loggers]
        if cluster is not None:
            for logger in loggers:
                logger.setLevel(logging.CRITICAL + 1)
        try:
            if own_client is not None:
                own_client.close()
            if cluster is not None:
                cluster.close()
                gc.collect()  # the teardown's unread futures reported (silenced) now, not later
        finally:
            for logger, level in zip(loggers, levels, strict=True):
                logger.setLevel(level)
