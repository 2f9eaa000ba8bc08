"""How the compiled kernels are compiled (numba, cached on disk).

:func:`helper` marks a piece of a loop (a regressor, a factorisation, one filter step). It is
inlined into its callers at numba IR level, because a compiled call boundary costs an atomic
reference-count pair per array argument: that measured a third of the teleoperator's time.

:func:`loop` marks an entry point called from Python that runs a record or a simulation. It
allocates nothing (its caller passes the scratch space), so it is compiled without numba's
reference counting (``_nrt=False``, as numba compiles its own hot string kernels). Division
follows IEEE (``error_model="numpy"``): a zero divisor gives inf or NaN, which the kernels'
finiteness checks turn into a rejected sample rather than an exception.
"""

from __future__ import annotations

from numba import njit

__all__ = ["helper", "loop"]


def helper(fn):
    """Compile ``fn`` as an inlined piece of the compiled loops (module docstring)."""
    return njit(cache=True, nogil=True, inline="always", error_model="numpy")(fn)


def loop(fn):
    """Compile ``fn`` as an allocation-free entry point without reference counting (module
    docstring)."""
    return njit(cache=True, nogil=True, error_model="numpy", _nrt=False)(fn)
