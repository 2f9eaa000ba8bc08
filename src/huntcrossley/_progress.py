"""The progress line a long command writes while it works (``[2/6] Table I ... 12.3 s``), and the
notices that may come in the middle of it (the first compile's, :mod:`huntcrossley._compile`).

A notice printed while a progress line is open would land after its ``...``; :func:`notice` ends
the line first and begins it again after the notice, so each stays on a line of its own.
"""

import sys

__all__ = ["finish", "notice", "start"]

_open = None  # (stream, text) of the progress line begun and not yet finished


def start(stream, text):
    """Begin a progress line: ``text`` on ``stream``, no newline (:func:`finish` ends it)."""
    global _open
    print(text, end="", file=stream, flush=True)
    _open = (stream, text)


def finish(stream, text=""):
    """End the progress line begun by :func:`start` with ``text``."""
    global _open
    print(text, file=stream, flush=True)
    _open = None


def notice(text, stream=None):
    """Print ``text`` on a line of its own on ``stream`` (standard error by default), ending an
    open progress line on the same stream first and beginning it again after."""
    stream = sys.stderr if stream is None else stream
    if _open is not None and _open[0] is stream:
        print(file=stream)
        print(text, file=stream)
        print(_open[1], end="", file=stream, flush=True)
    else:
        print(text, file=stream, flush=True)
