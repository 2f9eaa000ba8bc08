"""Public names imported on first use (PEP 562), for a package whose ``__init__`` should not
import its heavy modules (scipy, numba, dask) before they are needed."""

from __future__ import annotations

import importlib

__all__ = ["lazy_exports"]


def lazy_exports(package, exports, namespace):
    """The module-level ``__getattr__`` and ``__dir__`` of ``package``: ``exports`` maps each
    public name to the module it lives in; a name is imported on its first use and kept in
    ``namespace`` (the package's ``globals()``), so later uses are plain lookups."""

    def __getattr__(name):
        if name in exports:
            value = getattr(importlib.import_module(exports[name]), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted([*namespace, *exports])

    return __getattr__, __dir__
