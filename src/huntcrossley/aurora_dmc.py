"""Aurora Scientific DMC data files (``.ddf``, the lever systems' export): their calibration.

Such a file opens with a preamble: the sample frequency, then per analog channel its unit, its
scale (units per volt) and offset (volts), the protocol, and then, after a line ``Test Data in
Volts:``, the samples in volts under a header ``Sample AI0 AI1 ...``.
:func:`huntcrossley.io.read_csv` reads the samples as it reads any CSV export; :func:`dmc_calibration`
reads the preamble and :func:`dmc_scaled` turns the volts into the channels' units,
``(V - offset) * scale``, and the sample number into seconds. The position and force channels
are, unless named, the first channels in a length unit and in a force unit with a non-zero scale
(the measured inputs, AI, come before the commanded outputs, AO).
"""

from __future__ import annotations

import math

import numpy as np

from huntcrossley._validate import InputError
from huntcrossley.columns import written

__all__ = ["MAX_FREQUENCY", "dmc_calibration", "dmc_scaled", "dmc_unit"]

#: the highest sample frequency read (Hz): beyond it the sample times cannot be told apart
MAX_FREQUENCY = 1e9


def _numbers(path, row, cells, count):
    """The first ``count`` cells of a calibration ``row`` as finite numbers."""
    out = []
    for cell in cells[:count]:
        try:
            value = float(cell)
        except ValueError:
            raise InputError(f"{path}: the {row} row holds {cell.strip()[:20]!r}, not a number") from None
        if not math.isfinite(value):
            raise InputError(f"{path}: the {row} row holds {cell.strip()}: must be finite")
        out.append(value)
    if len(out) < count:
        raise InputError(f"{path}: the {row} row has {len(out)} values for {count} channels")
    return out


def dmc_calibration(path, opening, lengths, forces):
    """An Aurora Scientific DMC data file's sample frequency and per-channel unit, scale (units per
    volt) and offset (volts), read from its opening lines ``opening``, its first channels in a
    unit of ``lengths`` and of ``forces`` (lower-case names), and the index of its ``Test Data``
    line; None for any other file."""
    texts = [line for line in opening if line.strip()]
    if not texts or not texts[0].startswith("DMC") or "Data File" not in texts[0]:
        return None
    rows, frequency, data_line = {}, None, None
    for i, line in enumerate(opening):
        if line.startswith("Test Data"):
            data_line = i
            break
        key, _, rest = line.rstrip("\r\n").partition("\t")
        rows.setdefault(key.strip(), [c for c in rest.split("\t")])
        if key.startswith("Sample Frequency"):
            frequency = line.partition(":")[2].strip()
    if data_line is None:
        raise InputError(f"{path}: an Aurora DMC data file without its 'Test Data in Volts:' line "
                         f"in its first {len(opening)} lines")
    missing = [k for k in ("Channel", "Units", "Scale (units/V)", "Offset (volts)") if k not in rows]
    if frequency is None or missing:
        raise InputError(f"{path}: an Aurora DMC data file without its "
                         f"{', '.join(missing) or 'Sample Frequency'} row(s)")
    try:
        fs = float(frequency)
    except ValueError:
        raise InputError(f"{path}: sample frequency {frequency[:20]!r} is not a number") from None
    if not (math.isfinite(fs) and 0 < fs <= MAX_FREQUENCY):
        raise InputError(f"{path}: sample frequency {fs:g} Hz: must be positive and at most "
                         f"{MAX_FREQUENCY:g} Hz")
    names = [n.strip() for n in rows["Channel"] if n.strip()]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"{path}: channel {repeated[0]!r} is named twice in the Channel row")
    units = [u.strip() for u in rows["Units"]] + [""] * len(names)
    scales = _numbers(path, "Scale (units/V)", rows["Scale (units/V)"], len(names))
    offsets = _numbers(path, "Offset (volts)", rows["Offset (volts)"], len(names))
    channels = {n: (units[i], scales[i], offsets[i]) for i, n in enumerate(names)}

    def first(known, what):
        found = [n for n, (u, sc, _) in channels.items() if u.lower() in known and sc != 0.0]
        if not found:
            raise InputError(f"{path}: no channel in a {what} unit ({written(known)}) with a "
                             "non-zero scale")
        return found[0]  # the measured inputs (AI) come before the commands (AO)

    return {"fs": fs, "channels": channels, "position": first(lengths, "length"),
            "force": first(forces, "force"), "lengths": set(lengths), "forces": set(forces),
            "data_line": data_line}


def dmc_unit(path, dmc, name, role):
    """The unit of channel ``name``, refused unless it is a ``role`` ("position" or "force") unit."""
    known = dmc["lengths"] if role == "position" else dmc["forces"]
    unit = dmc["channels"].get(name, ("", 0.0, 0.0))[0]
    if unit.lower() not in known:
        raise InputError(f"{path}: channel {name!r} is in {unit or 'no unit'}, not a {role} unit "
                         f"({written(sorted(known))})")
    return unit


def dmc_scaled(path, dmc, data, names):
    """The DMC columns (sample, position, force in volts) as time (s) and the channels' units,
    ``(V - offset) * scale``, with the header naming them."""
    out, header = [data[0] / dmc["fs"]], ["time (s)"]
    for name, volts, role in zip(names[1:3], data[1:3], ("position", "force"), strict=True):
        unit = dmc_unit(path, dmc, name, role)
        _, scale, offset = dmc["channels"][name]
        with np.errstate(over="ignore", invalid="ignore"):
            values = (volts - offset) * scale
        if not np.all(np.isfinite(values)):
            raise InputError(f"{path}: channel {name!r} scaled by {scale:g} {unit}/V overflows")
        out.append(values)
        header.append(f"{name} ({unit})")
    return out + data[3:], header
