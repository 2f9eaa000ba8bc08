"""JSON for every output: NumPy values made plain, NaN and infinities as null."""

from __future__ import annotations

import json
import math
import sys

__all__ = ["dumps", "emit", "jsonable"]


def jsonable(obj):
    """``obj`` with NumPy arrays and scalars as lists and floats, non-finite floats as None."""
    np = sys.modules.get("numpy")  # no NumPy value can exist before NumPy is imported
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if np is not None and isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if np is not None and isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj):
    """``obj`` as indented JSON text (see :func:`jsonable`)."""
    return json.dumps(jsonable(obj), indent=2)


def emit(obj, stream=None):
    """Print ``obj`` as JSON on ``stream`` (default stdout)."""
    stream = stream or sys.stdout
    stream.write(dumps(obj) + "\n")
