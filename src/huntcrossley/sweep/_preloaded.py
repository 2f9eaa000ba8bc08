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
  command ends, not when the forkserver does. Only where both are open as they should be: with
  standard output closed (``>&-``), descriptor 1 may be the forkserver's own socket.
- SIGINT is ignored, in the forkserver and so in every worker: Ctrl-C at the terminal reaches
  the command, which says in one line what is stored, and not each worker with a traceback.
- At its exit the forkserver skips the interpreter's teardown (``os._exit``), as its forked
  workers do: it has nothing to flush or close, and tearing dask's and numba's modules down took
  0.1 s after the command had ended, with the command's standard error still open.
"""

import atexit
import gc
import os
import signal
import sys
import warnings

from huntcrossley.sweep.workers import FORKSERVER_CODE, in_forkserver


def _standard_streams_open():
    """Whether descriptors 1 and 2 are this process's standard output and error, open, and not the
    descriptors the forkserver was handed (which take 1 or 2 when the command's are closed)."""
    handed = {int(fd) for fd in FORKSERVER_CODE.match(sys.orig_argv[-1]).groups()}
    try:
        for stream, fd in ((sys.stdout, 1), (sys.stderr, 2)):
            if stream is None or stream.fileno() != fd or fd in handed:
                return False
            os.fstat(fd)
    except (OSError, ValueError):
        return False
    return True


def ready_forkserver():
    """What this module's docstring lists, in this process."""
    from huntcrossley import _compile

    try:
        _compile.warm_up()
    except Exception as exc:  # the forkserver must start; a worker then sets numba up itself
        warnings.warn(f"the sweep's workers start without numba set up: {type(exc).__name__}: "
                      f"{exc}", RuntimeWarning, stacklevel=1)
    gc.freeze()
    # Ctrl-C is the command's to handle (it stores what it has and closes the cluster, which ends
    # its workers): the forkserver restores in each worker the handlers it found after this
    # preload, so the workers ignore SIGINT too and a Ctrl-C prints no traceback from each
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _standard_streams_open():
        sys.stdout.flush()
        os.dup2(2, 1)
    atexit.register(os._exit, 0)  # registered last, so run first


if in_forkserver():
    ready_forkserver()
