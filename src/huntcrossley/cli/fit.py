"""``huntcrossley fit FILE [FILE ...]``: K, B, n of recorded CSV, Aurora DMC files or ROS bags
(several fitted as one record), with identifiability and what the law misses."""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys

from huntcrossley._validate import InputError
from huntcrossley.cli.common import PROG, _length, emit_json


def cmd_fit(args):
    from pathlib import Path

    from huntcrossley.fit import fit_record
    from huntcrossley.io import UNITS, concatenate, is_bag

    options = dict(time_col=args.time_col, position_col=args.position_col, force_col=args.force_col,
                   rate_col=args.rate_col, position_unit=args.position_unit, time_unit=args.time_unit,
                   force_unit=args.force_unit, force_topic=args.force_topic,
                   position_topic=args.position_topic, axis=args.axis)
    files = [str(path) for path in args.file]
    offsets = args.contact_offset
    if offsets is not None and len(offsets) not in (1, len(files)):
        raise InputError(f"--contact-offset gives {len(offsets)} lengths for {len(files)} file"
                         f"{'s' if len(files) > 1 else ''}: "
                         "give one for all, or one per file")
    if len({Path(f).resolve() for f in files}) < len(files):
        raise InputError("a file is given twice: each record would count twice in the fit")
    kinds = {is_bag(f) for f in files}
    records = []
    for i, path in enumerate(files):
        own = options
        if len(kinds) > 1:  # bags fitted with CSV files: each takes its own kind's options
            other = _CSV_ONLY if is_bag(path) else _BAG_ONLY
            own = {k: v for k, v in options.items() if k not in other}
        try:
            records.append(_read(path, args, own,
                                 None if offsets is None else offsets[min(i, len(offsets) - 1)]))
        except InputError as exc:
            if len(files) == 1 or str(exc).startswith(path):
                raise
            raise InputError(f"{path}: {exc}") from None
    units = {r.position_unit for r in records}
    lengths = {"--contact-offset": offsets or (), "--max-depth": (args.max_depth,),
               "--reference-depth": (args.reference_depth,)}
    bare = [flag for flag, given in lengths.items()
            if any(v is not None and v.unit is None for v in given)]
    if len(units) > 1 and bare:
        raise InputError(f"the files' positions are in {' and '.join(sorted(units))}: give {bare[0]} "
                         "with its unit (5mm, 0.005m)")
    record = records[0] if len(records) == 1 else concatenate(records)
    given = {0.0} if offsets is None else {o.metres(r.position_unit) for o, r in
                                          zip(offsets * len(records) if len(offsets) == 1 else offsets,
                                              records, strict=True)}
    result = fit_record(record, method=args.method, max_depth=args.max_depth,
                        invert_force=args.invert_force, invert_position=args.invert_position,
                        find_contact=args.contact_offset is None, reference_depth=args.reference_depth,
                        geometry=args.geometry, radius=args.radius,
                        contact_offset=given.pop() if len(given) == 1 else None,
                        force_offset=args.force_offset)
    if len(records) > 1 and offsets is None:  # one contact point was sought for all: do they share one?
        from huntcrossley.fit_contact import contact_points_differ

        differ = contact_points_differ(records, None if args.max_depth is None else
                                       args.max_depth.metres(record.position_unit),
                                       args.invert_force, result.inverted["position"])
        if differ:
            result.warnings.insert(0, differ)
    estimate = record.rate_estimate
    out = result.as_dict()
    out["file"] = " + ".join(files)
    out["files"] = files
    out["position_unit"] = record.position_unit
    out["columns"] = dict(record.columns)  # which column played which role: check them
    out["rate_derived"] = record.rate_derived
    if estimate is not None:
        out["rate"] = {"window_samples": 2 * estimate.half_width + 1, "step_s": estimate.step,
                       "estimated_error": estimate.error, "trusted": estimate.trusted,
                       "reason": estimate.reason or None, "resampled": estimate.resampled,
                       "stretches": estimate.stretches}
    if args.out:
        from huntcrossley.report import figures

        stem = "fit_" + Path(files[0]).stem + (f"_and_{len(files) - 1}_more" if len(files) > 1 else "")
        out["figures"] = [str(p) for p in figures.save(figures.figure_fit(result), args.out, stem)]
        if result.posterior is not None:  # a Bayesian method: its posterior, marginals and pairs
            from huntcrossley.report.posterior import figure_posterior

            out["figures"] += [str(p) for p in figures.save(figure_posterior(result), args.out,
                                                            "posterior_" + stem[len("fit_"):])]
    for warning in result.warnings:
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    if args.json:
        emit_json(out)
        return 0
    unit = record.position_unit
    lo, hi = (v / UNITS[unit] for v in result.depth_range)
    print(f"{out['file']}: {result.samples_used} samples in contact, depth {lo:.3g}-{hi:.3g} {unit}")
    if record.columns:
        print("  columns: " + ", ".join(f"{role} {name!r}" for role, name in record.columns.items()))
    print("  rate: " + (estimate.describe() if estimate is not None
                        else f"from the column {record.columns['rate']!r}" if "rate" in record.columns
                        else "from the files' rate columns"))
    units = result.units()
    for name in ("K", "B", "n"):
        value = out[name]
        unit_text = "" if name == "n" else f" {units[name]}"
        if value is None:
            print(f"  {name} = not identified ({result.reasons[name]})" if result.method != "batch"
                  else f"  {name} = not identifiable: {result.reasons[name]}")
            continue
        ci = out["ci95"][name]
        interval = (f"95% CI [{ci[0]:.6g}, {ci[1]:.6g}]" if ci is not None
                    else f"no 95% CI: {result.reasons.get('ci95_' + name, 'not available')}")
        flag = (f"  (not identifiable: {result.reasons[name]})" if not result.identifiable[name]
                else f"  ({result.reasons[name]})" if name in result.reasons else "")
        print(f"  {name} = {value:.6g}{unit_text}   {interval}{flag}")
    ref = result.reference_force
    ci = ref["ci95"]
    if not result.determined:
        print(f"  force RMSE: no law determined ({result.method} identified none of K, B, n)")
        print(f"  force at {ref['depth'] / UNITS[unit]:.6g} {unit} = not determined (no law)")
    else:
        print(f"  force RMSE = {result.force_rmse:.4g} N, R^2 = {result.r2:.5f}")
        print(f"  force at {ref['depth'] / UNITS[unit]:.6g} {unit} = {ref['force']:.6g} N   "
              + (f"95% CI [{ci[0]:.6g}, {ci[1]:.6g}]" if ci is not None else "no 95% CI")
              + f"  (at the mean rate in contact, {ref['rate']:.3g} m/s)")
    modulus = result.equivalent_modulus
    if modulus is not None:
        ci = modulus["ci95"]
        print(f"  equivalent modulus E* = {modulus['value']:.6g} Pa   "
              + (f"95% CI [{ci[0]:.6g}, {ci[1]:.6g}]" if ci is not None else "no 95% CI")
              + f"  ({modulus['geometry']}, radius {modulus['radius'] / UNITS[unit]:.6g} {unit}, "
                f"at {modulus['depth'] / UNITS[unit]:.6g} {unit})")
    contact = result.contact_point
    if contact is not None:
        sign = -1.0 if result.inverted["position"] else 1.0
        ci = contact["ci95"]
        scale = UNITS[unit]
        interval = "no 95% CI"
        if ci is not None:
            lo, hi = sorted((sign * ci[0] / scale, sign * ci[1] / scale))
            interval = f"95% CI [{lo:.6g}, {hi:.6g}]"
        state = "applied" if contact["applied"] else "not applied: the depths as given fit as well"
        print(f"  contact point (found from the data) at {sign * contact['depth'] / scale:.6g} {unit}   "
              f"{interval}  ({state})")
    for p in out.get("figures", []):
        print(p)
    return 0


#: the options of only one kind of file (load refuses them given for the other kind)
_BAG_ONLY = {"force_topic", "position_topic", "axis"}
_CSV_ONLY = {"time_col", "position_col", "force_col", "rate_col", "time_unit", "force_unit"}


def _lengths(text):
    """argparse type: one length or several, comma-separated (``1.2mm,0.9mm``)."""
    parse = _length("finite")
    return tuple(parse(part) for part in text.split(","))


_FORCE = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(N|kN|mN|uN|µN)?\s*")


def _force(text):
    """argparse type: a force in N, ``0.05``, ``0.05N`` or ``50mN``."""
    from huntcrossley.columns import FORCE_UNITS

    m = _FORCE.fullmatch(text)
    if m is None:
        raise argparse.ArgumentTypeError(f"not a force: {text!r} (a number, optionally followed by N, "
                                         "kN, mN or uN)")
    unit = (m.group(2) or "N").replace("µ", "u").lower()
    value = float(m.group(1)) * FORCE_UNITS[unit]
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite force: {text!r}")
    return value


_force.__name__ = "force"


def _read(path, args, options, contact_offset):
    """One file's record, ``contact_offset`` (a Length or None) applied; with --invert-position,
    read so that the reader's check for samples in contact does not refuse it."""
    from huntcrossley.io import Length, load

    try:
        return load(path, contact_offset=contact_offset, **options)
    except InputError as exc:
        if not (args.invert_position and str(exc).startswith("no sample is in contact")):
            raise
    # every position is at or past the offset, where inverted they may all be in contact; the
    # reader refuses a record with no positive depth, so read it shifted 100 m and shift back
    record = load(path, contact_offset=Length(-100.0, "m"), **options)
    offset = 0.0 if contact_offset is None else contact_offset.metres(record.position_unit)
    return dataclasses.replace(record, d=record.d - 100.0 - offset)


def _fit_arguments(p):
    from huntcrossley.fit import fit_methods
    from huntcrossley.io import RATE_NAMES, TIME_UNITS, UNITS

    p.add_argument("file", nargs="+", metavar="FILE",
                   help="CSV file (instrument export or plain), Aurora DMC .ddf, ROS 1 .bag or ROS 2 "
                        "bag; several are fitted as one record, each its own segment in time")
    p.add_argument("--method", default="batch", metavar="NAME",
                   help="batch (nonlinear least squares, default) or an online estimator of K, B, n: "
                        + ", ".join(fit_methods()[1:]))
    p.add_argument("--time-col", default=None, help="time column (default: found by name)")
    p.add_argument("--position-col", default=None,
                   help="position or depth column (default: found by name)")
    p.add_argument("--force-col", default=None, help="force column (default: found by name)")
    p.add_argument("--rate-col", default=None,
                   help="depth-rate column (default: the first column named "
                        + ", ".join(RATE_NAMES) + " (or depth_rate; case, unit and _ or - ignored); "
                        "without one the rate is derived from the depth by a local polynomial "
                        "fit, docs/fitting.md)")
    p.add_argument("--position-unit", choices=tuple(UNITS), default=None,
                   help="unit of position (default: the column's own, else m)")
    p.add_argument("--time-unit", choices=tuple(TIME_UNITS), default=None,
                   help="CSV: unit of time (default: the column's own, else s)")
    p.add_argument("--force-unit", choices=("N", "kN", "mN", "uN"), default=None,
                   help="CSV: unit of force (default: the column's own, else N)")
    p.add_argument("--contact-offset", type=_lengths, default=None,
                   help="surface position, depth = position - offset (default: the contact point found "
                        "from the data where they call for it, else 0): a length such as 12, 12mm or "
                        "0.012m, a bare number in the position's unit; with several files one for all "
                        "or one per file, comma-separated")
    p.add_argument("--max-depth", type=_length("positive"), default=None,
                   help="use depths up to this: a length such as 5, 5mm or 0.005m; a bare number is "
                        "in the position's unit")
    p.add_argument("--invert-force", action="store_true",
                   help="the load cell reads compression as negative: use the force's negative")
    p.add_argument("--force-offset", type=_force, default=0.0,
                   help="the force the load cell reads at no load, subtracted from every sample (a zero "
                        "that is off): a force such as 0.05, 0.05N or 50mN, compression positive as "
                        "the fit reads it (after --invert-force); default 0")
    p.add_argument("--invert-position", action="store_true",
                   help="the position decreases into the sample: depth = offset - position")
    p.add_argument("--reference-depth", type=_length("positive"), default=None,
                   help="depth of the reported force (default: half the deepest, rounded down to one "
                        "significant figure in the position's unit; in a record shallower nowhere "
                        "than that, the median depth)")
    p.add_argument("--geometry", choices=("sphere", "flat-punch"), default=None,
                   help="with --radius: the equivalent modulus of the force at the reference depth")
    p.add_argument("--radius", type=_length("positive"), default=None,
                   help="the sphere's R* or the flat punch's radius, a length like --max-depth")
    p.add_argument("--force-topic", default=None, help="bag: geometry_msgs/WrenchStamped topic")
    p.add_argument("--position-topic", default=None, help="bag: PointStamped or PoseStamped topic")
    p.add_argument("--axis", choices=("x", "y", "z"), default=None, help="bag: axis (default z)")
    p.add_argument("--out", default=None, help="directory for the data-against-model figure")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=cmd_fit)
