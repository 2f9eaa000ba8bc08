"""The last module the local workers' forkserver imports (:mod:`huntcrossley.sweep.workers`): it
freezes what the imports before it created out of the garbage collector's reach, as Python's
documentation advises for a process that forks workers (``gc.freeze``). The workers forked from it
never walk those objects in a collection, and neither the forkserver's exit nor theirs spends
its last collections on them (about 0.4 s each with dask and numba loaded)."""

import gc

gc.freeze()
