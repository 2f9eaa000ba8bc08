"""Reading the CSV tables the testbed replays (delay traces, recorded user forces), streamed.

A table is a regular file of UTF-8 text (a byte-order mark is accepted), at most
:data:`MAX_BYTES`: a header naming the columns, then one row per line with as many fields as the
header (comment lines ``#...`` and blank lines skipped, but in a one-column table, where a blank
line between rows is its empty cell: a delay trace's lost packet), at most :data:`MAX_ROWS` rows and
:data:`MAX_LINE_CHARS` characters a line. It is read a line at a time, so memory follows what is
kept, not the file's size. A file that breaks any of this is refused in one line naming the line,
and nothing of its content is echoed but short printable names and numbers (:func:`shown`).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

from huntcrossley._validate import InputError

#: the largest table read (bytes)
MAX_BYTES = 64 * 2**20
#: the most rows read: as many as a run has control periods (``scenarios.MAX_SAMPLES``), so a
#: delay trace has a row for every packet of the longest run and a force trace a sample per period
MAX_ROWS = 1_000_000
#: the longest line read (characters)
MAX_LINE_CHARS = 65_536

_SHOWN = re.compile(r"^[A-Za-z0-9_.+\- ()\[\]/%]{1,32}$")


def shown(text, quote=True):
    """``text`` (quoted, or not with ``quote=False``) if it is short and printable (a column
    name, a number), else a mark that it is not shown: a file that is not a table must not reach
    the terminal or a store."""
    if not _SHOWN.match(text):
        return "(a value not shown)"
    return repr(text) if quote else text


def _lines(fh, path, what, where):
    """The lines of ``fh`` but comments, a blank one as ``"\n"`` (:func:`iter_rows` decides what
    it means); ``where[0]`` is the number of the last line read."""
    while True:
        try:
            line = fh.readline(MAX_LINE_CHARS + 1)
        except UnicodeDecodeError:
            raise InputError(f"{what} {str(path)!r} line {where[0] + 1} is not UTF-8 text; a "
                             f"{what} is a CSV file") from None
        except OSError as exc:
            raise InputError(f"{what} {str(path)!r}: cannot read: {exc.strerror or exc}") from None
        if not line:
            return
        where[0] += 1
        if len(line) > MAX_LINE_CHARS:
            raise InputError(f"{what} {str(path)!r} line {where[0]} is longer than "
                             f"{MAX_LINE_CHARS:,} characters; not a CSV table")
        if "\0" in line:
            raise InputError(f"{what} {str(path)!r} line {where[0]} holds NUL bytes; a binary file, "
                             "not a CSV table")
        if not line.strip():
            yield "\n"
        elif not line.startswith("#"):
            yield line


def iter_rows(path, what, max_bytes=None):
    """Yield the rows of the CSV table ``path`` (module docstring) as ``(line number, fields)``,
    the header first, lower-cased and stripped; ``what`` names the file in errors.

    Refuses anything but a regular file, a file larger than ``max_bytes`` (default
    :data:`MAX_BYTES`), a row whose number of fields is not the header's, and more than
    :data:`MAX_ROWS` rows.
    """
    from huntcrossley._files import open_regular

    path = Path(path)
    limit = MAX_BYTES if max_bytes is None else max_bytes
    import io
    import os

    raw = open_regular(path, what)
    with raw:
        if os.fstat(raw.fileno()).st_size > limit:
            size = f"{limit >> 20} MB" if limit >= 2**20 else f"{limit:,} bytes"
            raise InputError(f"{what} {str(path)!r} is larger than {size}")
        fh = io.TextIOWrapper(raw, encoding="utf-8-sig", errors="strict", newline="")
        where = [0]
        reader = csv.reader(_lines(fh, path, what, where))
        width = None
        rows = blanks = 0
        try:
            for fields in reader:
                if not fields:  # between a one-column table's rows, a blank line is its empty cell
                    blanks += width == 1 and rows > 0
                    continue
                if width is None:
                    width = len(fields)
                    yield where[0], [h.strip().lower() for h in fields]
                    continue
                for _ in range(blanks):  # between rows (not trailing): each an empty row
                    yield where[0], [""]
                rows += blanks
                blanks = 0
                if len(fields) != width:
                    raise InputError(f"{what} {str(path)!r} line {where[0]} has {len(fields)} "
                                     f"field{'s' if len(fields) != 1 else ''}, the header {width}")
                rows += 1
                if rows > MAX_ROWS:
                    raise InputError(f"{what} {str(path)!r} has more than {MAX_ROWS:,} rows")
                yield where[0], fields
        except csv.Error:
            raise InputError(f"{what} {str(path)!r} line {where[0]} is not a CSV row") from None
        finally:
            fh.detach()

