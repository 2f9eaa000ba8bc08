"""The text of a CSV export, before its columns are read: its encoding, its lines, its field
separator and its column header, each refused with an :class:`~huntcrossley.InputError` in one line
when it is not what a CSV export holds (:mod:`huntcrossley.io` reads the rows).
"""

from __future__ import annotations

import csv
import re

from huntcrossley._validate import InputError
from huntcrossley.columns import FORCE_UNITS, FOREIGN_SUFFIXES, TIME_UNITS, UNITS, folded, unit_of

__all__ = ["DELIMITERS", "MAX_LINE_CHARS", "MAX_PREAMBLE_LINES", "delimiter_of", "fits", "is_number",
           "text_lines", "not_utf8", "read_header", "reader_of", "refuse_wide_text", "shown"]

#: field separators of a CSV export, tried in this order; with ';', tabs or spaces between the
#: fields the decimal point may be a comma (an export made under a European locale); spaces last
#: (numpy's ``savetxt``, MATLAB's ``save -ascii``: a run of them is one separator)
DELIMITERS = (",", ";", "\t", " ")
#: the longest line read, in characters (a CSV export's lines are far shorter)
MAX_LINE_CHARS = 65_536
#: the most lines before the column header
MAX_PREAMBLE_LINES = 1000


def text_lines(path, fh):
    """The lines of ``fh``, refusing one longer than :data:`MAX_LINE_CHARS` or with NUL bytes."""
    number = 0
    while True:
        line = fh.readline(MAX_LINE_CHARS + 1)
        if not line:
            return
        number += 1
        if len(line) > MAX_LINE_CHARS and line[-1] not in "\r\n":
            raise InputError(f"{path}: line {number} is longer than {MAX_LINE_CHARS:,} characters; "
                             "not a CSV export")
        if "\0" in line:
            raise InputError(f"{path}: line {number} holds NUL bytes; a binary file, not CSV text")
        yield line


def refuse_wide_text(path, head):
    """Refuse a file whose first bytes ``head`` are UTF-16 or UTF-32 text (by its byte-order mark,
    or a NUL byte beside each character of ASCII text), which would read as NUL bytes."""
    boms = ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"), (b"\xff\xfe", "UTF-16"),
            (b"\xfe\xff", "UTF-16"))
    kind = next((name for bom, name in boms if head.startswith(bom)), None)
    pairs = head[:len(head) & ~1]
    if kind is None and len(pairs) >= 8:
        low, high = pairs[0::2], pairs[1::2]
        if (low.count(0) == 0) != (high.count(0) == 0) and max(low.count(0), high.count(0)) == len(low):
            kind = "UTF-16"
    if kind is not None:
        raise InputError(f"{path} is {kind} text; save it as UTF-8 (or ASCII) to read it")


def not_utf8(text):
    """Whether ``text`` holds bytes that were not UTF-8 (read as lone surrogates)."""
    return any("\udc80" <= c <= "\udcff" for c in text)


def shown(text):
    """``text`` with the bytes that were not UTF-8 as U+FFFD, safe to print."""
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _is_header(row):
    return len(row) >= 2 and not any(is_number(c) for c in row)


def fits(row, header):
    """Whether ``row`` has the header's fields, or one more that is empty (a separator ending each
    data row, as MATLAB's ``fprintf('%f,%f,\\n')`` writes)."""
    return len(row) == len(header) or (len(row) == len(header) + 1 and not row[-1].strip())


#: a units row's cell: a unit, bare or bracketed, of at most this many characters
_UNIT_CELL = re.compile(r"[\(\[]?\s*([^\s\d\(\)\[\]][^\s\(\)\[\]]{0,11})?\s*[\)\]]?")
_KNOWN_UNITS = {*UNITS, *TIME_UNITS, *FORCE_UNITS, *FOREIGN_SUFFIXES}


def _units_row(row):
    """The units of a row that an instrument writes under its header (``s, mm, N`` or ``(s), (mm),
    (N)``: one short word per field, or none, at least one a time, length or force unit this
    knows), lower case but as written, or None where the row is no such row."""
    found = [_UNIT_CELL.fullmatch(cell.strip()) for cell in row]
    if not all(found) or any(is_number(cell) for cell in row):
        return None
    units = [(m.group(1) or "").strip() for m in found]
    known = [u for u in units if folded(u) in _KNOWN_UNITS
             or ("/" in u and u.split("/")[0].lower() in UNITS)]
    return units if known else None


def _same_unit(a, b):
    """Whether two units (lower case) are one: the same, or of one kind and factor (``s``, ``sec``)."""
    return a == b or any(a in table and b in table and table[a] == table[b]
                         for table in (UNITS, TIME_UNITS, FORCE_UNITS))


def _with_units(header, units):
    """The header's names with the units row's units bracketed after them (a name naming a unit
    of its own keeps it, and the row's must agree)."""
    named = []
    for name, unit in zip(header, units, strict=False):
        own = unit_of(name, _KNOWN_UNITS)
        if unit in ("", "-") or (own is not None and _same_unit(own, unit_of(f"x ({unit})", _KNOWN_UNITS))):
            named.append(name)
        elif own is not None:
            raise InputError(f"column {name.strip()!r} names its unit, and the units row under the "
                             f"header says {unit!r}; one of them is wrong")
        else:
            named.append(f"{name.strip()} ({unit})")
    return named + header[len(named):]


def _find_header(reader, numeric=False):
    """``(header, (line number, first data row), why)``: the header is the first line of two or
    more fields, none of them a number, followed by a line with as many fields (:func:`fits`)
    holding a number (``numeric``: of numbers or empty fields only), or by a units row and then
    such a line, whose
    units are bracketed after the names (:func:`_units_row`); a ``#`` before the first name (a
    comment sign, numpy's ``savetxt`` header) is dropped. Without one, header is None and ``why``
    says what the opening lines held: ``"empty"`` (no line with text), ``"end"`` (the file ended)
    or ``"limit"`` (:data:`MAX_PREAMBLE_LINES` lines read)."""
    previous, units = None, None
    for _ in range(MAX_PREAMBLE_LINES + 1):
        row = next(reader, None)
        if row is None:
            return None, None, "empty" if previous is None else "end"
        if not any(c.strip() for c in row):
            continue
        below_header = previous is not None and _is_header(previous)
        if below_header and units is None and len(row) <= len(previous) + 1 and (
                found := _units_row(row)) is not None:
            units = found
            continue
        if below_header and fits(row, previous):
            numbers = [is_number(c.replace(",", ".")) for c in row]  # a decimal comma too
            empty_or_numbers = all(n or not c.strip() for n, c in zip(numbers, row, strict=True))
            if empty_or_numbers if numeric else any(numbers):
                header = list(previous)
                header[0] = re.sub(r"^\s*#\s*", "", header[0])
                return (header if units is None else _with_units(header, units)), (reader.line_num,
                                                                                   row), None
        previous, units = row, None
    return None, None, "limit"


def reader_of(lines, delimiter):
    """A ``csv.reader`` of ``lines`` split at ``delimiter``, a space after it skipped (a quoted
    field may follow ``, ``); with spaces for the separator, a run of spaces or tabs is one and a
    line's leading ``#`` (a comment sign before the header's names) is none."""
    if delimiter == " ":
        lines = (" ".join(line.split()).removeprefix("# ").removeprefix("#") + "\n" for line in lines)
    return csv.reader(lines, delimiter=delimiter, skipinitialspace=True)


def delimiter_of(opening):
    """The first of :data:`DELIMITERS` under which the file's ``opening`` lines hold a column
    header followed by a row of as many fields (',' if none does: the error then says why); with
    spaces, a row of numbers (a line of free text splits into words too)."""
    for delimiter in DELIMITERS:
        try:
            if _find_header(reader_of(opening, delimiter), numeric=delimiter == " ")[0] is not None:
                return delimiter
        except csv.Error:
            continue
    return ","


def read_header(path, reader):
    """``(header, first data row and its line number, columns)``, found by :func:`_find_header`."""
    try:
        header, first, why = _find_header(reader, numeric=reader.dialect.delimiter == " ")
    except csv.Error as exc:
        raise InputError(f"{path}: line {reader.line_num}: {exc}") from None
    if header is not None:
        if any(not_utf8(cell) for cell in header):
            raise InputError(f"{path}: its column header is not UTF-8 text (Latin-1 or another code "
                             "page?); save the file as UTF-8")
        return header, first, len(header)
    if why == "empty":
        raise InputError(f"{path} is empty")
    raise InputError(f"{path}: no column header followed by numeric rows found"
                     + (f" in its first {MAX_PREAMBLE_LINES} lines" if why == "limit" else ""))
