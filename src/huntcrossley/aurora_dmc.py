"""Aurora Scientific DMC data files (``.ddf``, the lever systems' export): their calibration.

Such a file opens with a preamble: the sample frequency, then per analog channel its unit, its
scale (units per volt) and offset (volts), the protocol, and then the samples in volts under a
header ``Sample AI0 AI1 ...``. :func:`huntcrossley.io.read_csv` reads the samples as it reads any
CSV export; :func:`dmc_calibration` reads the preamble and :func:`dmc_scaled` turns the volts into
the channels' units, ``(V - offset) * scale``, and the sample number into seconds. The position
and force channels are, unless named, the first channels in a length unit and in a force unit
(the measured inputs, AI, come before the commanded outputs, AO).
"""

from __future__ import annotations

import math

from huntcrossley._validate import InputError

__all__ = ["dmc_calibration", "dmc_scaled"]


def dmc_calibration(path, opening, lengths, forces):
    """An Aurora Scientific DMC data file's sample frequency and per-channel unit, scale (units per
    volt) and offset (volts), read from its opening lines ``opening``, and its first channels in a
    unit of ``lengths`` and of ``forces`` (lower-case names); None for any other file."""
    if not opening or not opening[0].startswith("DMC") or "Data File" not in opening[0]:
        return None
    rows = {}
    for line in opening:
        key, _, rest = line.rstrip("\r\n").partition("\t")
        rows.setdefault(key.strip(), rest.split("\t"))
        if key.startswith("Sample Frequency"):
            rows["fs"] = [line.partition(":")[2]]
    try:
        fs = float(rows["fs"][0])
        names, units = rows["Channel"], rows["Units"]
        scales = [float(x) for x in rows["Scale (units/V)"]]
        offsets = [float(x) for x in rows["Offset (volts)"]]
    except (KeyError, ValueError):
        raise InputError(f"{path}: an Aurora DMC data file without a readable sample frequency "
                         "and calibration (Channel, Units, Scale, Offset rows)") from None
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"{path}: sample frequency {fs:g} Hz: must be positive")
    channels = {n.strip(): (u.strip(), sc, off)
                for n, u, sc, off in zip(names, units, scales, offsets, strict=False)}

    def first(known, what):
        found = [n for n, (u, sc, _) in channels.items() if u.lower() in known and sc != 0.0]
        if not found:
            raise InputError(f"{path}: no channel in a {what} unit ({', '.join(known)})")
        return found[0]  # the measured inputs (AI) come before the commands (AO)

    return {"fs": fs, "channels": channels, "position": first(lengths, "length"),
            "force": first(forces, "force"), "known": {*lengths, *forces}}


def dmc_scaled(path, dmc, data, names):
    """The DMC columns (sample, position, force in volts) as time (s) and the channels' units,
    ``(V - offset) * scale``, with the header naming them."""
    out, header = [data[0] / dmc["fs"]], ["time (s)"]
    for name, volts in zip(names[1:3], data[1:3], strict=True):
        unit, scale, offset = dmc["channels"].get(name, ("", 0.0, 0.0))
        if unit.lower() not in dmc["known"]:
            raise InputError(f"{path}: channel {name!r} has no length or force unit ({unit or 'none'})")
        out.append((volts - offset) * scale)
        header.append(f"{name} ({unit})")
    return out + data[3:], header
