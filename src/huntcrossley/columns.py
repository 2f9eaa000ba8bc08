"""The columns of a CSV export: which is which, by name, and the units their headers carry.

A unit is read from the header, bracketed (``depth (mm)``, ``Fz [N]``, ``rate (mm/s)``) or as the
name's last word when that is a unit this reads (``depth_mm``, ``time ms``); case is ignored
(``MN``, meganewtons as written, is refused rather than read as millinewtons) and ``µ`` or ``μ``
reads as ``u``. A bracketed unit this does not read, or a last word that is a common unit it does
not read (``depth_in``, ``load_lbf``), is refused with an :class:`~huntcrossley.InputError`
naming it, never read as SI. A rate column's unit is a length over a time (``mm/s``); without
one, the rate is in the position's unit per second.
"""

from __future__ import annotations

import re

from huntcrossley._validate import InputError
from huntcrossley.timestamps import nanoseconds_of

__all__ = ["FORCE_NAMES", "FORCE_UNITS", "IMPLIED_UNITS", "POSITION_NAMES", "RATE_NAMES", "TIME_NAMES",
           "TIME_UNITS", "SI_UNIT", "UNITS", "column_scale", "column_unit", "pick_columns",
           "folded", "position_unit_of", "rate_scale", "unit_of", "written"]

#: length units a header, ``position_unit`` or a length's suffix may name, in metres
UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "nm": 1e-9}
#: time and force units a header (or ``time_unit``, ``force_unit``) may name, in seconds and newtons
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "min": 60.0, "h": 3600.0}
FORCE_UNITS = {"n": 1.0, "kn": 1e3, "mn": 1e-3, "un": 1e-6}
#: units this knows and does not read (a column name's last word, or bracketed): refused, never
#: read as SI nor as a unit an option gives
FOREIGN_SUFFIXES = {"in", "inch", "inches", "ft", "km", "lbf", "lb", "kgf", "gf", "dn", "day", "days",
                    "hr", "hrs", "msec", "pct"}
#: the SI unit of each kind of column, the one read where neither header nor option names one
SI_UNIT = {"position": "m", "time": "s", "force": "n"}
TIME_NAMES = ("time", "t", "timestamp", "stamp", "elapsed time", "sim time", "%time")
POSITION_NAMES = ("compression", "depth", "penetration", "position", "displacement", "extension",
                  "indentation", "compressive extension", "x", "z")
FORCE_NAMES = ("load", "force", "fz", "f", "contact force", "normal force", "normal load", "compressive load",
               "contact normal force")
#: a time column so named without a unit is in this unit by convention: ``rostopic echo -p``'s
#: nanoseconds since the epoch
IMPLIED_UNITS = {"%time": "ns", "field.header.stamp": "ns"}
#: the column names taken as the depth rate when no ``rate_col`` is given (compared without their
#: bracketed unit, ignoring case, with ``_`` and ``-`` read as spaces)
RATE_NAMES = ("depth rate", "penetration rate", "rate", "velocity", "speed")

_SUFFIXES = {*UNITS, *TIME_UNITS, *FORCE_UNITS}


def folded(text):
    """``text`` lower case, ``µ`` and ``μ`` as ``u``: a unit as this compares it."""
    return text.lower().replace("µ", "u").replace("μ", "u")


def unit_of(name, known=()):
    """The unit a column name carries, lower case, ``µ`` as ``u``, or None: in brackets, the
    bracket's one word (``(mm)``, ``[µN]``, ``(mm/s)``, ``(%)``) or the first of several before a
    comma (``(N, filtered)``; several words otherwise, ``(ch 1)``, or a number, ``[1]``, are no
    unit);
    else a last word that is one of the ``known`` units or of :data:`FOREIGN_SUFFIXES`
    (``depth_mm``, ``depth µm``), or a length over a time (``velocity mm/s``, ``velocity_mm_s``)."""
    m = re.search(r"[\(\[]\s*([^\(\)\[\]]*?)\s*[\)\]]", name)
    if m and not re.fullmatch(r"[\d\s.]*", m.group(1)):
        words = m.group(1).split(",")[0].split()
        return folded(words[0]) if len(words) == 1 else None
    words = [folded(w) for w in re.split(r"[\s_\-]+", name.strip()) if w]
    if len(words) > 1 and (words[-1] in known or words[-1] in FOREIGN_SUFFIXES or "/" in words[-1]):
        return words[-1]
    if len(words) > 2 and words[-2] in UNITS and words[-1] in TIME_UNITS:
        return f"{words[-2]}/{words[-1]}"
    return None


def _meganewtons(text):
    """Whether ``text`` writes MN, meganewtons as written, which a case-blind read takes for mN."""
    return re.search(r"(?<![a-zA-Z])MN(?![a-zA-Z])", text) is not None


#: a unit as it is written, where this reads it case-blind (the force units)
_WRITTEN = {"n": "N", "kn": "kN", "mn": "mN", "un": "uN"}


def written(units):
    """Units as they are written, comma-separated (``N, kN, mN, uN``: the force units read case-blind)."""
    return ", ".join(_WRITTEN.get(u, u) for u in units)


def column_unit(name, units, what, given=None):
    """The unit (a key of ``units``) of the ``what`` column (``"position"``, ``"time"`` or
    ``"force"``) whose header is ``name``: ``given`` (the user's option), else its header's, else
    SI. A header's unit this does not read is refused: one it knows (:data:`FOREIGN_SUFFIXES`)
    always, another unless a unit is given; a given unit is refused when the header names another
    this reads (one of the two is wrong)."""
    header = unit_of(name, units)
    option, kind = f"--{what}-unit", "length" if what == "position" else what
    if header == "mn" and _meganewtons(name):
        raise InputError(f"column {name.strip()!r}: MN reads as meganewtons (mN is millinewtons); "
                         "name the unit as it is meant (mN, N or kN)")
    if header in FOREIGN_SUFFIXES:
        raise InputError(f"column {name.strip()!r}: unknown {kind} unit {header!r}; this reads "
                         f"{written(units)}: convert the column to one of them")
    if given is None:
        if header is not None and header not in units:
            raise InputError(f"column {name.strip()!r}: unknown {kind} unit {header!r}; this reads "
                             f"{written(units)}: give {option} with the unit it is in")
        return header or IMPLIED_UNITS.get(_bare(name), SI_UNIT[what])
    key = folded(given) if isinstance(given, str) else None
    if key not in units or (key == "mn" and _meganewtons(given)):
        raise InputError(f"{what} unit must be one of {written(units)}, got {given!r}")
    if header in units and units[header] != units[key]:
        raise InputError(f"column {name.strip()!r} is in {_WRITTEN.get(header, header)} but the {what} "
                         f"unit given is {given}")
    return key


def column_scale(name, units, what, given=None):
    """The factor to SI of a time or force column (:func:`column_unit`)."""
    return units[column_unit(name, units, what, given)]


def position_unit_of(name, position_unit):
    """The position column's unit: ``position_unit``, else the header's, else m
    (:func:`column_unit`)."""
    return column_unit(name, UNITS, "position", position_unit)


def rate_scale(name, position_unit):
    """The factor to m/s of a rate column: its header's unit, a length over a time (``mm/s``),
    or, without one, the position's unit per second."""
    unit = unit_of(name, ())
    if unit is None:
        return UNITS[position_unit]
    length, _, time = unit.partition("/")
    if length not in UNITS or time not in TIME_UNITS:
        raise InputError(f"column {name.strip()!r}: unknown rate unit {unit!r}; this reads a length "
                         f"({', '.join(UNITS)}) over a time ({', '.join(TIME_UNITS)}), such as mm/s")
    return UNITS[length] / TIME_UNITS[time]


def _bare(name):
    """A column name without its unit (bracketed, or a known unit as its last word), lower case,
    with ``_`` and ``-`` read as spaces."""
    words = folded(re.sub(r"[_\-\s]+", " ", re.sub(r"[\(\[].*?[\)\]]", "", name))).strip().split()
    if len(words) > 2 and words[-2] in UNITS and words[-1] in TIME_UNITS:  # velocity_mm_s
        words = words[:-2]
    elif len(words) > 1 and (words[-1] in _SUFFIXES | FOREIGN_SUFFIXES or "/" in words[-1]):
        words = words[:-1]
    return " ".join(words)


#: the roles a CSV column plays, in the order they are found by name, with the names each is found by
ROLES = (("time", TIME_NAMES), ("position", POSITION_NAMES), ("force", FORCE_NAMES), ("rate", RATE_NAMES))


def _named(header, wanted):
    """The index of the column ``wanted`` names: the one so named (its unit included), else the one
    named so without its unit; an :class:`InputError` when none is or the name fits several."""
    exact = [i for i, name in enumerate(header) if name.strip() == wanted.strip()]
    found = exact or [i for i, name in enumerate(header) if _bare(name) == _bare(wanted)]
    if not found:
        raise InputError(f"no column {wanted!r}; the columns are: {', '.join(h.strip() for h in header)}")
    if len({header[i].strip().casefold() for i in found}) > 1:  # one name twice: pick_columns says
        raise InputError(f"{wanted!r} fits columns {_numbers(found)} "
                         f"({', '.join(repr(header[i].strip()) for i in found)}); name one in full")
    return found[0]


def _names_of(name):
    """A column's name without its unit (:func:`_bare`), and the tails of a dotted one of three
    characters or more (a flattened message's field: ``field.wrench.force.z`` is ``force.z``)."""
    bare = _bare(name)
    parts = bare.split(".")
    return [bare, *(tail for k in range(1, len(parts)) if len(tail := ".".join(parts[k:])) > 2)]


def _by_name(header, candidates, taken):
    """The first column not ``taken`` named one of ``candidates`` (:func:`_names_of`): an exact name
    first, then a name that begins with one (of three letters or more); None if none is."""
    for cand in candidates:
        for i, name in enumerate(header):
            if i not in taken and cand in _names_of(name):
                return i
    for cand in candidates:
        for i, name in enumerate(header):
            if i not in taken and _begins(name, cand):
                return i
    return None


def _begins(name, cand):
    """Whether the column ``name`` (or a dotted one's tail) begins with the candidate ``cand``,
    of three letters or more."""
    return len(cand) > 2 and any(n.startswith(cand) for n in _names_of(name))


def _rivals(header, candidates, i, taken):
    """The columns besides ``i`` (found by a name beginning with one of ``candidates``, or by a
    dotted name's tail) that begin with the same candidate and are no other role's by name
    (``field.desired.force.z`` beside ``field.actual.force.z``: a set-point beside a measurement);
    none where ``i`` is named exactly."""
    names = _names_of(header[i])
    if any(c in names for c in candidates):
        return []
    cand = next(c for c in candidates if _begins(header[i], c))
    others = {c for role, cs in ROLES for c in cs if cand not in cs}
    return [j for j, name in enumerate(header) if j != i and j not in taken and _begins(name, cand)
            and not others & set(_names_of(name))]


def _axis_siblings(header, i):
    """The columns named as column ``i`` is but for a last axis letter (``force_x``, ``force_y``,
    ``force_z``; ``Force X (N)``; ``pose.position.z``), ``i`` among them; just ``[i]`` where its name
    ends in none or no other column shares its stem."""
    stem = re.fullmatch(r"(.+?)[\s.]?([xyz])", _bare(header[i]))
    if stem is None or len(stem.group(1)) < 2:
        return [i]
    pattern = re.compile(re.escape(stem.group(1)) + r"[\s.]?[xyz]")
    return [j for j, name in enumerate(header) if pattern.fullmatch(_bare(name))]


def _numbers(indices):
    """Column indices as the 1-based numbers a spreadsheet shows, ``2 and 4``, ``1, 2 and 5``."""
    numbers = [str(i + 1) for i in indices]
    return ", ".join(numbers[:-1]) + " and " + numbers[-1] if len(numbers) > 1 else numbers[0]


def pick_columns(header, named):
    """``{role: column index}`` for the :data:`ROLES` (rate only when a column gives it).

    The columns ``named`` (``{role: name}``, a name or None) are taken first; each other role gets
    the first column found by its names (:data:`ROLES`) among those not yet taken. Refused, with an
    :class:`InputError`: one column named for two roles, a role no column is found for (saying
    which role took the column that would have been its), and a column used whose name is in the
    header more than once (a second column of that name could not be picked).
    """
    roles = {}
    for role, _ in ROLES:
        if named.get(role) is None:
            continue
        i = _named(header, named[role])
        other = next((r for r, j in roles.items() if j == i), None)
        if other is not None:
            raise InputError(f"column {header[i].strip()!r} is named as both the {other} and the {role} "
                             "column; each needs a column of its own")
        roles[role] = i
    for role, candidates in ROLES:
        if role in roles:
            continue
        i = _by_name(header, candidates, set(roles.values()))
        if i is not None:
            rivals = [j for j in _rivals(header, candidates, i, set(roles.values()))
                      if j != nanoseconds_of(header, i)]  # a stamp's seconds and nanoseconds are one
            if rivals and role != "rate" and len(_axis_siblings(header, i)) == 1:
                raise InputError(f"columns {', '.join(repr(header[j].strip()) for j in [i, *rivals])} could "
                                 f"each be the {role}: give --{role}-col")
            roles[role] = i
        elif role != "rate":  # without a rate column, the rate is derived from the depth
            held = _by_name(header, candidates, ())
            why = ("" if held is None else f" other than {header[held].strip()!r}, which is the "
                   f"{next(r for r, j in roles.items() if j == held)} column")
            raise InputError(f"no {role} column found{why} (give --{role}-col); the columns are: "
                             f"{', '.join(h.strip() for h in header)}")
    for role in ("position", "force"):
        siblings = _axis_siblings(header, roles[role])
        if named.get(role) is None and len(siblings) > 1:
            raise InputError(f"columns {', '.join(repr(header[j].strip()) for j in siblings)} could each be "
                             f"the {role}, one axis each: give --{role}-col (the axis normal to the surface)")
    axes = [j for j, name in enumerate(header) if _bare(name) in ("x", "y", "z")]
    if named.get("position") is None and len(axes) > 1 and roles.get("position") in axes:
        raise InputError(f"columns {', '.join(repr(header[j].strip()) for j in axes)} could each be the "
                         "position (the axis of the force is not known): give --position-col")
    for role, i in roles.items():
        same = [j for j, name in enumerate(header) if name.strip().casefold() == header[i].strip().casefold()]
        if len(same) > 1:
            raise InputError(f"the column name {header[i].strip()!r} (the {role} column) is in the header "
                             f"{len(same)} times, columns {_numbers(same)}; rename them so that each "
                             "is named once")
    return roles
