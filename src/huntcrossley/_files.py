"""Writing output files so that an interrupted or failed write never loses what was there.

Every file the package writes (figures, the report, results.json) goes through
:func:`atomic_path`: the content is written to a temporary name in the target's own directory,
flushed to disk, and renamed onto the target, which POSIX makes atomic. A kill, a full disk or an
exception mid-write leaves the previous file as it was (and at most a hidden ``.NAME.*.tmp`` file
if the process is killed outright); no reader ever sees a truncated file.

:func:`output_dir` checks an output directory before any work starts, so that ``--out`` naming a
file, or a directory that cannot be created or written, is refused at once with
:class:`~huntcrossley.InputError`. :func:`replace_dir` swaps a freshly written directory in for an
old one, so that a directory of outputs is always from a single run.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
import uuid
from pathlib import Path

from huntcrossley._validate import InputError

__all__ = ["atomic_path", "describe_os_error", "open_regular", "output_dir", "read_capped", "replace_dir",
           "write_text"]


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: permissions of a newly written file: what ``open(path, "w")`` would give under this umask
_FILE_MODE = 0o666 & ~_umask()


def describe_os_error(exc):
    """One line for an operating-system error: what failed, and on which file if it names one."""
    where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
    return f"{exc.strerror or exc}{where}"


def _cannot(action, path, exc):
    """The InputError of a failed file operation; its ``errno`` is the OSError's (a full disk:
    ``errno.ENOSPC``), so that a caller can tell a fault of the output from bad input."""
    reason = exc.strerror or str(exc)
    error = InputError(f"cannot {action} {path}: {reason}")
    error.errno = exc.errno
    return error


def output_dir(path, option="--out"):
    """The directory ``path``, created (with its parents) if missing.

    Parameters
    ----------
    path : str or Path
    option : str
        How the user named it, for the message.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        If ``path`` (or one of its parents) exists and is not a directory, or cannot be created
        or written to.
    """
    if not str(path).strip():  # Path("") is the working directory: an empty option is a slip
        raise InputError(f"{option} is empty; give a directory")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {p} is a file, not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise InputError(f"{option} {p}: a part of the path is a file, not a directory") from None
    except OSError as exc:
        raise _cannot("create directory", p, exc) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{option} {p}: the directory is not writable")
    return p


@contextlib.contextmanager
def atomic_path(path):
    """Context manager: a temporary path to write ``path``'s new content to.

    On a normal exit the temporary file is flushed to disk and renamed onto ``path``. On any
    exception (a full disk, Ctrl-C) it is removed and ``path`` is left as it was; an
    :class:`OSError` is raised again as :class:`~huntcrossley.InputError` naming the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "numbers.txt"
    >>> with atomic_path(target) as tmp:
    ...     _ = tmp.write_text("1 2 3")
    >>> target.read_text()
    '1 2 3'
    """
    path = Path(path)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise _cannot("write", path, exc) from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise _cannot("write", path, exc) from None
        raise


def write_text(path, text):
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_path`); returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def replace_dir(new, target):
    """Put the directory ``new`` in place of ``target`` (which may not exist), then delete the
    old one. ``target`` never holds a mix of both (between the two renames it is briefly
    absent)."""
    new, target = Path(new), Path(target)
    old = target.with_name(f".{target.name}.old-{uuid.uuid4().hex[:8]}")
    try:
        if target.exists():
            os.rename(target, old)
        os.rename(new, target)
    except OSError as exc:
        if old.exists() and not target.exists():
            os.rename(old, target)
        raise _cannot("replace", target, exc) from None
    shutil.rmtree(old, ignore_errors=True)
    return target


def open_regular(path, what):
    """Open ``path`` for reading as a binary file, refusing anything but a regular file.

    The file is opened without blocking (a named pipe would otherwise wait for a writer), then
    checked by its descriptor, so that what is read is what was checked. Errors are one line
    naming the file, never its content.

    Parameters
    ----------
    path : str or Path
    what : str
        How the file is named in errors (``"delay trace"``).

    Returns
    -------
    file object (binary)

    Raises
    ------
    InputError
        If the file is missing, a directory, a pipe, device or socket, or cannot be opened.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise InputError(f"{what} {str(path)!r}: no such regular file") from None
    except IsADirectoryError:
        raise InputError(f"{what} {str(path)!r} is a directory, not a file") from None
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r}: cannot open: {exc.strerror or exc}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file (a pipe, device or socket)"
        raise InputError(f"{what} {str(path)!r} is {kind}; only regular files are read")
    return os.fdopen(fd, "rb")


def read_capped(path, max_bytes, what):
    """The bytes of the regular file ``path`` (:func:`open_regular`), refusing one larger than
    ``max_bytes`` in one line before reading it (and if it grows while read)."""
    with open_regular(path, what) as fh:
        if os.fstat(fh.fileno()).st_size > max_bytes:
            raise InputError(f"{what} {str(path)!r} is larger than {_size(max_bytes)}")
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise InputError(f"{what} {str(path)!r}: cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise InputError(f"{what} {str(path)!r} is larger than {_size(max_bytes)}")
    return data


def _size(n):
    """``n`` bytes for a message: in MB from 1 MB on."""
    return f"{n / 2**20:g} MB" if n >= 2**20 else f"{n:,} bytes"
