"""The operator: the force the user's hand applies to the master (section VI).

Scripted, the paper's ``F_u = bias + amplitude sin(omega t)`` (2.5 + 0.5 sin 6t N), or recorded: a
table of times and forces, interpolated linearly and held at its ends. Either way the component is
a compiled function of time, :func:`user_force`, reading a parameter vector and a table; the
master calls it once per control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huntcrossley._compile import helper
from huntcrossley._validate import InputError
from huntcrossley.teleop.tables import iter_rows

__all__ = ["Operator", "operator_for", "read_force_trace", "user_force"]


@helper
def user_force(params, table, t):
    """``F_u(t)`` (N): ``params = [bias, amplitude, omega]`` when ``table`` is empty, else ``table``
    (``[times; forces]``, times increasing) interpolated linearly, held beyond its ends."""
    n = table.shape[1]
    if n == 0:
        return params[0] + params[1] * math.sin(params[2] * t)
    if t <= table[0, 0]:
        return table[1, 0]
    if t >= table[0, n - 1]:
        return table[1, n - 1]
    lo, hi = 0, n - 1  # bisection: table[0, lo] < t < table[0, hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if table[0, mid] <= t:
            lo = mid
        else:
            hi = mid
    w = (t - table[0, lo]) / (table[0, hi] - table[0, lo])
    return table[1, lo] + w * (table[1, hi] - table[1, lo])


@dataclass(frozen=True)
class Operator:
    """The user's force: scripted (``bias``, ``amplitude``, ``omega``) or a recorded ``table``
    (times s, forces N), which then takes precedence."""

    bias: float = 2.5
    amplitude: float = 0.5
    omega: float = 6.0
    table: np.ndarray | None = None

    @property
    def params(self):
        return np.array([self.bias, self.amplitude, self.omega])

    @property
    def table_array(self):
        """The table as the kernel reads it: shape (2, N), N = 0 when scripted."""
        return np.zeros((2, 0)) if self.table is None else np.ascontiguousarray(self.table, dtype=float)

    def force(self, t):
        """``F_u(t)`` from Python."""
        return float(user_force(self.params, self.table_array, float(t)))


def read_force_trace(path, max_bytes=None):
    """Read a recorded user force (CSV with a header naming ``t`` or ``time`` (s) and ``force``
    or ``F_u`` (N)); returns the (2, N) table.

    The file is streamed as a delay trace is (:func:`huntcrossley.teleop.tables.iter_rows`: a
    regular UTF-8 file of at most ``max_bytes``, default 64 MB, and a million rows); only the
    times and forces are kept."""
    from array import array

    header_rows = iter_rows(path, "force trace", max_bytes)
    header = next(header_rows, (0, []))[1]
    t_col = next((header.index(h) for h in ("t", "time", "t_s", "time_s") if h in header), None)
    f_col = next((header.index(h) for h in ("force", "f_u", "force_n") if h in header), None)
    needs = (f"force trace {str(path)!r}: needs a header with 't' and 'force' and at least two "
             "rows")
    if t_col is None or f_col is None:
        raise InputError(needs)
    times, forces = array("d"), array("d")
    for line, row in header_rows:
        try:
            times.append(float(row[t_col]))
            forces.append(float(row[f_col]))
        except ValueError:
            raise InputError(f"force trace {str(path)!r} line {line}: every row needs a time and a "
                             "force") from None
    if len(times) < 2:
        raise InputError(needs)
    table = np.stack([np.frombuffer(times, dtype=float), np.frombuffer(forces, dtype=float)])
    if not np.all(np.isfinite(table)) or np.any(np.diff(table[0]) <= 0):
        raise InputError(f"force trace {str(path)!r}: times must increase and values be finite")
    return table


def operator_for(setup):
    """The operator of a :class:`~huntcrossley.teleop.setup.TeleopSetup` (its
    :class:`~huntcrossley.teleop.settings.OperatorSettings`)."""
    return setup.operator.operator()
