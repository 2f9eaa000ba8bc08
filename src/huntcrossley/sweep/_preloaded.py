"""The last module the local workers' forkserver imports (:mod:`huntcrossley.sweep.workers`): it
readies the forkserver, whose state every worker is forked with.

- numba's code generator is set up (:func:`huntcrossley._compile.warm_up`), which every worker
  would otherwise do at its first point.
- What the imports created is frozen out of the garbage collector's reach, as Python's
  documentation advises for a process that forks workers (``gc.freeze``): the workers never walk
  those objects in a collection, nor spend their last collections on them (0.4 s with dask and
  numba loaded).
- Standard output becomes standard error, in the forkserver and so in every worker: a point that
  prints cannot garble the command's JSON on standard output, and that output closes when the
  command ends, not when the forkserver does.
- At its exit the forkserver skips the interpreter's teardown (``os._exit``), as its forked
  workers do: it has nothing to flush or close, and tearing dask's and numba's modules down took
  0.1 s after the command had ended, with the command's standard error still open.
"""

import atexit
import gc
import os
import sys


def in_forkserver():
    """Whether this process is a multiprocessing forkserver (its command line is the ``-c`` code
    that runs one). Imported anywhere else (a doctest run collects every module), this module
    does nothing."""
    return sys.orig_argv[-1].startswith("from multiprocessing.forkserver import main")


def ready_forkserver():
    """What this module's docstring lists, in this process."""
    from huntcrossley import _compile

    try:
        _compile.warm_up()
    except Exception:  # the forkserver must start; a worker then meets the error at its first point
        pass
    gc.freeze()
    sys.stdout.flush()
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    atexit.register(os._exit, 0)  # registered last, so run first


if in_forkserver():
    ready_forkserver()
