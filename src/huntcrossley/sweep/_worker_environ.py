"""The first module the local workers' forkserver imports (:mod:`huntcrossley.sweep.workers`): the
environment dask gives the workers it spawns, set in the forkserver before NumPy loads.

dask's nanny starts a worker with ``distributed.nanny.pre-spawn-environ`` in its environment: by
default one thread for NumPy's BLAS and OpenMP, since each worker runs its tasks on its own core.
A worker forked from the forkserver has the forkserver's environment instead, and its libraries,
loaded before the nanny asks (dask's documentation warns of this for ``forkserver``). OpenBLAS
then ran a thread pool in every worker, whose threads spin after each call (a linear method's
least squares over its record): on two cores each worker's spin took time from the other's
points. So the forkserver sets that environment itself, here, by dask's rule (its defaults, a
user's dask configuration of it, the variables already set in the environment kept), before
anything imports NumPy; every worker inherits it, and so do the processes a worker starts. The C
allocator's ``MALLOC_TRIM_THRESHOLD_`` among them is read when a process starts, so it does not
reach a forked worker's allocator.
"""

import os

from huntcrossley.sweep.workers import in_forkserver

__all__ = ["DASK_DEFAULTS", "worker_environ"]

#: ``distributed.nanny.pre-spawn-environ`` as distributed's own defaults give it (its
#: ``distributed.yaml``); read here without importing distributed, which imports NumPy
DASK_DEFAULTS = {"MALLOC_TRIM_THRESHOLD_": 65536, "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                 "OPENBLAS_NUM_THREADS": 1}


def worker_environ():
    """The environment a spawned worker would get, by dask's own rule (its nanny's
    ``_get_env_variables``): :data:`DASK_DEFAULTS` updated with the user's dask configuration of
    ``distributed.nanny.pre-spawn-environ``, a variable set in this process's environment keeping
    its value, one configured as None left unset; as strings. A configuration that is not a
    mapping gives nothing here (dask's nanny then refuses it with its own error, and the
    forkserver must start to say so)."""
    import dask.config  # dask's configuration alone: no NumPy

    configured = dask.config.get("distributed.nanny.pre-spawn-environ", default=None) or {}
    if not isinstance(configured, dict):
        return {}
    return {name: os.environ.get(name, str(value))
            for name, value in {**DASK_DEFAULTS, **configured}.items() if value is not None}


if in_forkserver():
    os.environ.update(worker_environ())
