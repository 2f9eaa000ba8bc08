"""The local cluster's worker processes, started early and importing once.

dask starts each local worker as a fresh process (by forkserver where there is one, see
:func:`huntcrossley.sweep.run.run_sweep`), which then imports dask and, at its first point, the
estimators, sets numba's code generator up and loads their compiled kernels: two seconds that no
number of workers shares. :func:`start_worker_server` starts the forkserver the workers are forked
from at the start of a sweep, with those modules imported and numba set up in it, so that this
runs once, while this process reads the spec, opens the store and imports dask itself, and every
worker begins with it done. Only the standard library is imported here: the point is to run
before anything heavy (the command line imports neither NumPy nor the estimators before it).
"""

from __future__ import annotations

import multiprocessing
import re
import sys

__all__ = ["FORKSERVER", "WORKER_MODULES", "in_forkserver", "start_worker_server"]

#: whether this platform has a forkserver (not on Windows)
FORKSERVER = "forkserver" in multiprocessing.get_all_start_methods()

#: what a sweep's worker imports, in this order: first the environment dask gives the workers it
#: spawns, set before NumPy loads (:mod:`huntcrossley.sweep._worker_environ`); dask's worker, and
#: what the experiments' points import; then numba is set up and the heap so made is frozen
#: (:mod:`huntcrossley.sweep._preloaded`)
WORKER_MODULES = ("huntcrossley.sweep._worker_environ", "distributed", "huntcrossley.sweep.experiments",
                  "huntcrossley.experiments.comparison", "huntcrossley.teleop",
                  "huntcrossley.experiments.battery", "huntcrossley.sweep._preloaded")

#: the code a forkserver runs (``multiprocessing.forkserver``): ``main(listener_fd, alive_fd, ...)``
FORKSERVER_CODE = re.compile(r"^from multiprocessing\.forkserver import main; main\((\d+), (\d+),")


def in_forkserver():
    """Whether this process is a multiprocessing forkserver: its command line is the ``-c`` code
    that runs one, and it is no multiprocessing child (a worker forked from the forkserver
    inherits that command line). The modules the forkserver preloads act only there: imported
    anywhere else (a doctest run collects every module), they do nothing."""
    return (bool(FORKSERVER_CODE.match(sys.orig_argv[-1] if sys.orig_argv else ""))
            and multiprocessing.parent_process() is None)


def start_worker_server():
    """Start the forkserver that local workers are forked from, importing :data:`WORKER_MODULES`
    in it (in the background: this returns at once). Nothing happens where there is no
    forkserver (Windows) or where one runs already (it keeps the imports it started with)."""
    if not FORKSERVER:
        return
    from multiprocessing import forkserver

    multiprocessing.set_forkserver_preload(list(WORKER_MODULES))
    forkserver.ensure_running()
