"""The text of a CSV export, before its columns are read: its encoding, its lines, its field
separator and its column header, each refused with an :class:`~huntcrossley.InputError` in one line
when it is not what a CSV export holds (:mod:`huntcrossley.io` reads the rows).
"""

from __future__ import annotations

import csv

from huntcrossley._validate import InputError

__all__ = ["DELIMITERS", "MAX_LINE_CHARS", "MAX_PREAMBLE_LINES", "delimiter_of", "is_number", "text_lines",
           "not_utf8", "read_header", "refuse_wide_text", "shown"]

#: field separators of a CSV export, tried in this order; with ';' or tabs between the fields the
#: decimal point may be a comma (an export made under a European locale)
DELIMITERS = (",", ";", "\t")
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


def _find_header(reader):
    """``(header, (line number, first data row), why)``: the header is the first line of two or
    more fields, none of them a number, followed by a line with as many fields. Without one,
    header is None and ``why`` says what the opening lines held: ``"empty"`` (no line with text),
    ``"end"`` (the file ended) or ``"limit"`` (:data:`MAX_PREAMBLE_LINES` lines read)."""
    previous = None
    for _ in range(MAX_PREAMBLE_LINES + 1):
        row = next(reader, None)
        if row is None:
            return None, None, "empty" if previous is None else "end"
        if not any(c.strip() for c in row):
            continue
        if previous is not None and _is_header(previous) and len(row) == len(previous):
            return previous, (reader.line_num, row), None
        previous = row
    return None, None, "limit"


def delimiter_of(opening):
    """The first of :data:`DELIMITERS` under which the file's ``opening`` lines hold a column
    header followed by a row of as many fields (',' if none does: the error then says why)."""
    for delimiter in DELIMITERS:
        try:
            if _find_header(csv.reader(opening, delimiter=delimiter))[0] is not None:
                return delimiter
        except csv.Error:
            continue
    return ","


def read_header(path, reader):
    """``(header, first data row and its line number, columns)``, found by :func:`_find_header`."""
    try:
        header, first, why = _find_header(reader)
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
