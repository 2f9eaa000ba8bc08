"""Input checks shared by the API and the CLI.

Every bad input raises :class:`InputError` (a ``ValueError``) with a one-line message that names the
offending quantity; the CLI turns it into ``huntcrossley: error: ...`` and exit status 2.
"""

from __future__ import annotations

import math
import numbers
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

#: the largest whole number a setting or a spec takes (a seed, say): a 64-bit integer, as a sweep
#: store keeps it
MAX_INT = 2**63 - 1


class InputError(ValueError):
    """A bad argument or data value, with a one-line message naming the problem."""


def _is_bool(value) -> bool:
    """A Python or NumPy bool (``numpy.bool_``, named ``bool`` from NumPy 2)."""
    return isinstance(value, bool) or (type(value).__module__ == "numpy"
                                       and type(value).__name__ in ("bool", "bool_"))


def finite(name: str, value) -> float:
    """Return ``value`` as a float, raising :class:`InputError` if it is not a finite number (a
    bool or a string, ``"500"``, is not one: a string where a number belongs is a caller's slip)."""
    try:
        if _is_bool(value) or isinstance(value, (str, bytes)):
            raise TypeError  # True is no number of a setting's
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}")
    return v


def flag(name: str, value) -> bool:
    """Return ``value`` as a bool: True, False (NumPy's too), 1 or 0; anything else (``"no"``, a
    NaN, a list) raises :class:`InputError`, where ``bool()`` would read it as True."""
    if _is_bool(value):
        return bool(value)
    if hasattr(value, "__index__") and value.__index__() in (0, 1):  # int, NumPy's integers
        return bool(value.__index__())
    raise InputError(f"{name} must be true or false, got {value!r}")


def positive(name: str, value) -> float:
    """Return ``value`` as a float > 0."""
    v = finite(name, value)
    if v <= 0:
        raise InputError(f"{name} must be positive, got {v:g}")
    return v


def nonnegative(name: str, value) -> float:
    """Return ``value`` as a float >= 0."""
    v = finite(name, value)
    if v < 0:
        raise InputError(f"{name} must be non-negative, got {v:g}")
    return v


#: the largest count a setting may take: the compiled loops count in 32-bit-safe integers
MAX_COUNT = 2**31 - 1


def positive_int(name: str, value) -> int:
    """Return ``value`` as an int from 1 to :data:`MAX_COUNT`."""
    try:
        whole = not (_is_bool(value) or isinstance(value, (str, bytes))) and float(value).is_integer()
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise InputError(f"{name} must be a whole number, got {value!r}")
    v = int(value)
    if not 1 <= v <= MAX_COUNT:
        raise InputError(f"{name} must be from 1 to {MAX_COUNT}, got {v}")
    return v


def in_unit_interval(name: str, value, *, open_left: bool = True) -> float:
    """Return ``value`` in (0, 1] (or [0, 1] with ``open_left=False``)."""
    v = finite(name, value)
    if v > 1 or v < 0 or (open_left and v == 0):
        lo = "(0" if open_left else "[0"
        raise InputError(f"{name} must be in {lo}, 1], got {v!r}")  # repr: 1.0000001 is not 1
    return v


#: the normal floats' magnitudes: a result outside overflowed to inf or lost its digits on the way to 0
FLOAT_MIN, FLOAT_MAX = sys.float_info.min, sys.float_info.max


def _normal(x) -> bool:
    return x is not None and FLOAT_MIN <= abs(x) <= FLOAT_MAX


def magnitude(log_value: float) -> str:
    """``exp(log_value)`` as text, also where it is beyond the float range: ``"1.33e-450"``."""
    log10 = log_value / math.log(10.0)
    if not abs(log10) < 1e6:
        return f"10^{log10:.4g}"
    whole = math.floor(log10)
    mantissa = float(f"{10.0 ** (log10 - whole):.3g}")
    if mantissa >= 10.0:  # 9.999 rounds up
        mantissa, whole = mantissa / 10.0, whole + 1
    return f"{mantissa:g}e{whole:+d}"


def in_float_range(name: str, log_value: float, *steps, unit: str = "", detail: str = "") -> float:
    """A positive result computed directly and in logarithms, refused beyond the float range.

    Parameters
    ----------
    name : str
        The result's name in the message.
    log_value : float
        The natural logarithm of the result, computed from the logarithms of the inputs.
    *steps : float or None
        The direct computation, its intermediate values and the result last (None: overflowed).
    unit, detail : str
        The result's unit and the inputs to name, for the message.

    Returns
    -------
    float
        The last of ``steps`` when every step is a normal float (as exact as the formula), else
        ``exp(log_value)`` when that is one (an intermediate value over- or underflowed).

    Raises
    ------
    InputError
        ``"{name} is beyond the float range (about 1e+400 unit; detail)"`` when the result is
        above ``FLOAT_MAX`` or below ``FLOAT_MIN`` (it would print as inf or as 0, or lose its digits).
    """
    if steps and all(_normal(s) for s in steps):
        return float(steps[-1])
    if math.log(FLOAT_MIN) <= log_value <= math.log(FLOAT_MAX):
        try:
            value = math.exp(log_value)
        except OverflowError:
            value = math.inf
        if _normal(value):
            return value
    about = magnitude(log_value) + (f" {unit}" if unit else "")
    raise InputError(f"{name} is beyond the float range (about {about}" + (f"; {detail})" if detail else ")"))


def finite_array(name: str, values) -> np.ndarray:
    """Return ``values`` as a 1-D float array with no NaN or infinity."""
    import numpy as np  # here, so that the command line starts without NumPy (cli.main)

    try:
        a = np.asarray(values)
        if a.dtype.kind in "USb":
            raise TypeError  # text, or bools, where numbers belong
        a = a.astype(float, copy=False)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be numbers, got {values!r}"[:200]) from None
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise InputError(f"{name} has {bad} non-finite value(s)")
    return a


def real_sample(name: str, value) -> float:
    """Return one sample ``value`` as a float: a real number (NaN and infinity too: the bad-sample
    policy skips them), not a string, None, bool or array."""
    if type(value) is float:
        return value  # first: a 1 kHz loop's case
    import numpy as np

    real = isinstance(value, numbers.Real) and not _is_bool(value)
    if real or (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu"):
        try:
            return float(value)
        except OverflowError:  # an int beyond the float range
            raise InputError(f"{name} is beyond the float range (an integer of about "
                             f"{int(value).bit_length() * 0.30103:.0f} digits)") from None
    raise InputError(f"{name} must be a real number, got {value!r}")


def sample_array(name: str, values) -> np.ndarray:
    """Return a record's ``values`` as a contiguous float array (NaN and infinity kept: the
    bad-sample policy skips them)."""
    import numpy as np

    try:
        raw = np.asarray(values)
        # refused as a sample is (real_sample): complex (float() would drop the imaginary part),
        # booleans, and None (which would pass as NaN, a sample the policy skips)
        if raw.dtype.kind in "cb" or (raw.dtype.kind == "O" and any(v is None for v in raw.flat)):
            raise TypeError
        return np.ascontiguousarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be an array of real numbers") from None


def nonnegative_vector(name: str, values, size: int) -> np.ndarray:
    """Return ``values`` as a new array of ``size`` finite numbers >= 0."""
    import numpy as np

    v = finite_array(name, values)
    if v.shape != (size,) or np.any(v < 0):
        raise InputError(f"{name} must be {size} non-negative numbers")
    return v.copy()


def listed(what: str, value, noun: str, plural: str | None = None) -> list:
    """The entries of ``value``, a comma-separated string or a list of strings, stripped; an
    InputError naming ``what`` where it names none or has an empty entry (``noun``, ``plural``:
    what an entry is, for the message)."""
    items = [e.strip() for e in (value.split(",") if isinstance(value, str) else value)]
    hint = f"give a comma-separated list of {plural or noun + 's'}"
    if not any(items):
        raise InputError(f"{what} names no {noun}; {hint}")
    if not all(items):
        raise InputError(f"{what} has an empty entry in {value!r}; {hint}")
    return items


def known_methods(methods, known) -> list:
    """Return ``methods`` (estimators' names) as a list, each one of ``known`` and given once."""
    methods = list(methods)
    unknown = [m for m in methods if m not in known]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; choose from {', '.join(known)}")
    twice = sorted({m for m in methods if methods.count(m) > 1})
    if twice:
        raise InputError(f"{', '.join(twice)} given twice; each method runs once")
    return methods


def either(name, value, old_name, old, default):
    """A setting given by its own name or by an older one of the same meaning (``default`` where
    neither is): both given is refused."""
    if value is not None and old is not None:
        raise InputError(f"{name} and {old_name} are the same setting; give {name} alone")
    chosen = value if value is not None else old
    return default if chosen is None else chosen
