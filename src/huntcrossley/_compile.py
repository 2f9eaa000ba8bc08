"""How the compiled kernels are compiled (numba, cached on disk).

:func:`helper` marks a piece of a loop (a regressor, a factorisation, one filter step). It is
inlined into its callers at numba IR level, because a compiled call boundary costs an atomic
reference-count pair per array argument: that measured a third of the teleoperator's time.

:func:`loop` marks an entry point called from Python that runs a record or a simulation. It
allocates nothing (its caller passes the scratch space), so it is compiled without numba's
reference counting (``_nrt=False``, as numba compiles its own hot string kernels). Division
follows IEEE (``error_model="numpy"``): a zero divisor gives inf or NaN, which the kernels'
finiteness checks turn into a rejected sample rather than an exception.

numba keys each cached kernel on its own source file only, so a loop that inlined a helper from
another file would keep the helper's old code after that file changed (a ``git pull`` into an
editable install). :func:`refresh_cache` therefore drops the package's cache files whenever any of
its sources changed since they were written; it runs when this module is first imported.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit

__all__ = ["helper", "loop", "refresh_cache"]

STAMP = "kernel-sources.sha256"


def refresh_cache(package_dir):
    """Delete the numba cache files (``__pycache__/*.nbi``, ``*.nbc``) below ``package_dir`` if its
    Python sources differ from those they were compiled from; True if it deleted them.

    Only the in-tree cache is handled (where numba writes next to writable sources); a read-only
    install, whose sources cannot change, is left alone.
    """
    package_dir = Path(package_dir)
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(path.read_bytes())
    stamp = package_dir / "__pycache__" / STAMP
    try:
        if stamp.exists() and stamp.read_text() == digest.hexdigest():
            return False
        for cached in list(package_dir.rglob("*.nbi")) + list(package_dir.rglob("*.nbc")):
            if cached.parent.name == "__pycache__":
                cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return False
    return True


refresh_cache(Path(__file__).parent)


def helper(fn):
    """Compile ``fn`` as an inlined piece of the compiled loops (module docstring)."""
    return njit(cache=True, nogil=True, inline="always", error_model="numpy")(fn)


def loop(fn):
    """Compile ``fn`` as an allocation-free entry point without reference counting (module
    docstring)."""
    return njit(cache=True, nogil=True, error_model="numpy", _nrt=False)(fn)
