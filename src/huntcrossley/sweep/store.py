"""The sweep store: a manifest and one Parquet file per completed batch, written atomically.

Layout of a store directory::

    manifest.json                 the spec (canonical form), its SHA-256, the batch size
    batches/batch-000000.parquet  one file per completed batch: one row per result row
    batches/batch-000001.parquet
    .lock                         held (flock) by the sweep writing to the store

Every file is written under a temporary name in its own directory (``.NAME.PID.tmp``), flushed
and fsynced, then renamed over its final name, and the directory fsynced: a file is complete or
absent, whenever the writer is killed. Temporary files a killed writer left are removed by the
next sweep and ignored by :func:`load`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from huntcrossley._validate import InputError
from huntcrossley.sweep.spec import FORMAT, parse_spec

__all__ = ["Store", "atomic_write", "load"]

MANIFEST = "manifest.json"
BATCHES = "batches"
BATCH_FILE = re.compile(r"^batch-(\d{6,})\.parquet$")


def atomic_write(path, write):
    """Write ``path`` atomically: ``write(fh)`` fills a temporary file in the same directory, which
    is fsynced and renamed over ``path`` (the directory fsynced too)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)
    return path


def _fsync_dir(directory):
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def batch_name(b):
    """File name of batch ``b``."""
    return f"batch-{b:06d}.parquet"


class Store:
    """A store directory opened for one spec (see the module docstring).

    ``Store.open(path, spec)`` creates the store for ``spec`` or checks that an existing one holds
    the same spec (InputError otherwise), and takes its lock for as long as the object lives (use
    it as a context manager).
    """

    def __init__(self, path, manifest, lock_fh=None):
        self.path = Path(path)
        self.manifest = manifest
        self._lock_fh = lock_fh

    @property
    def batch_dir(self):
        return self.path / BATCHES

    @classmethod
    def open(cls, path, spec):
        """Open (creating if needed) the store at ``path`` for ``spec``; takes its lock."""
        path = Path(path)
        manifest_path = path / MANIFEST
        if path.exists() and not path.is_dir():
            raise InputError(f"store {path} exists and is not a directory")
        if path.is_dir() and not manifest_path.exists() and any(path.iterdir()):
            raise InputError(f"{path} is not a sweep store (no {MANIFEST}) and is not empty; "
                             "give a new or empty directory")
        path.mkdir(parents=True, exist_ok=True)
        lock_fh = _lock(path)
        try:
            if manifest_path.exists():
                manifest = read_manifest(path)
                if manifest["spec_hash"] != spec.hash:
                    raise InputError(
                        f"store {path} holds a different spec (hash {manifest['spec_hash'][:12]}, "
                        f"this spec {spec.hash[:12]}); give another --store, or the spec it holds "
                        f"(in {manifest_path})")
            else:
                manifest = {
                    "format": FORMAT,
                    "spec_hash": spec.hash,
                    "spec": spec.canonical(),
                    "experiment": spec.experiment,
                    "points": spec.points,
                    "batch_size": spec.resolved_batch_size,
                    "batches": spec.batches,
                    "dims": list(spec.dims),
                    "row_dims": spec.row_coords(),
                }
                from huntcrossley import __version__

                manifest["huntcrossley_version"] = __version__
                data = (json.dumps(manifest, indent=2, allow_nan=False) + "\n").encode()
                atomic_write(manifest_path, lambda fh: fh.write(data))
            (path / BATCHES).mkdir(exist_ok=True)
            store = cls(path, manifest, lock_fh)
            store._remove_temporaries()
            return store
        except BaseException:
            lock_fh.close()
            raise

    def close(self):
        """Release the lock."""
        if self._lock_fh is not None:
            self._lock_fh.close()
            self._lock_fh = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _remove_temporaries(self):
        for directory in (self.path, self.batch_dir):
            for tmp in directory.glob(".*.tmp"):
                with contextlib.suppress(OSError):
                    tmp.unlink()

    def complete_batches(self, warn=None):
        """Batch index -> number of failed points, for every readable batch file.

        An unreadable file (damaged outside this program) is reported through ``warn`` and left
        out, so that its batch is computed again and the file replaced.
        """
        import pyarrow.parquet as pq

        out = {}
        for path in sorted(self.batch_dir.glob("batch-*.parquet")):
            m = BATCH_FILE.match(path.name)
            if not m or int(m.group(1)) >= self.manifest["batches"]:
                continue
            try:
                errors = pq.read_table(path, columns=["point", "error"])
            except Exception as exc:
                if warn is not None:
                    warn(f"unreadable batch file {path.name} ({type(exc).__name__}); computing it again")
                continue
            failed = {p for p, e in zip(errors.column("point").to_pylist(),
                                        errors.column("error").to_pylist(), strict=True) if e}
            out[int(m.group(1))] = len(failed)
        return out

    def write_batch(self, b, rows):
        """Write batch ``b``'s rows as one Parquet file, atomically."""
        import pyarrow.parquet as pq

        table = _table(rows)
        atomic_write(self.batch_dir / batch_name(b), lambda fh: pq.write_table(table, fh))


def _lock(path):
    """Hold an exclusive lock on ``path/.lock`` (released when the file closes, or the process
    dies); InputError if another sweep holds it."""
    fh = open(path / ".lock", "a+b")  # noqa: SIM115 (held open for the store's lifetime)
    try:
        import fcntl
    except ImportError:  # no flock on this platform: no lock
        return fh
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise InputError(f"store {path} is in use by another sweep") from None
    return fh


def _table(rows):
    """A pyarrow Table of ``rows`` (dicts), every row given every column (missing: null)."""
    import pyarrow as pa

    names = []
    for row in rows:
        for k in row:
            if k not in names:
                names.append(k)
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        if name == "error":
            columns[name] = pa.array(values, type=pa.string())
            continue
        arr = pa.array(values)
        if pa.types.is_null(arr.type):
            arr = arr.cast(pa.float64())
        columns[name] = arr
    return pa.table(columns)


def read_manifest(path):
    """The manifest of the store at ``path`` (InputError if it is missing or unreadable)."""
    path = Path(path)
    try:
        manifest = json.loads((path / MANIFEST).read_text())
    except FileNotFoundError:
        raise InputError(f"{path} is not a sweep store (no {MANIFEST})") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path / MANIFEST}: unreadable manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or "spec" not in manifest:
        raise InputError(f"{path / MANIFEST}: not a manifest of this store format ({FORMAT})")
    return manifest


def _coord(values):
    """A coordinate array from a parameter's values (tuples kept whole, as objects)."""
    if any(isinstance(v, list | tuple) for v in values):
        out = np.empty(len(values), dtype=object)
        for i, v in enumerate(values):
            out[i] = tuple(v)
        return out
    return np.asarray(values)


def load(path):
    """Load a sweep store as an :class:`xarray.Dataset`.

    Parameters
    ----------
    path : str or Path
        The store directory (``huntcrossley sweep ... --store DIR``).

    Returns
    -------
    xarray.Dataset
        One dimension per grid parameter, in the spec's order, with its values as coordinates,
        then the experiment's row dimensions (``method`` for ``compare``) and, if any result is a
        vector (theta), ``coefficient``. Every result is a variable: numbers and booleans as
        float64 (booleans 1.0 / 0.0, so that a mean over seeds is a fraction), strings as
        objects; NaN (or "") where a point is missing or failed. ``status`` says which
        ("ok", "failed", "missing") and ``error`` holds a failed point's error. ``attrs`` holds
        the ``experiment``, the canonical ``spec`` (JSON) and its ``spec_hash``.

    The dataset depends only on the store's completed batches, not on how many runs made them:
    a resumed sweep's dataset equals an uninterrupted one's (``Dataset.equals``).
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    import xarray as xr

    path = Path(path)
    manifest = read_manifest(path)
    spec = parse_spec(_spec_data(manifest["spec"]))
    if spec.hash != manifest["spec_hash"]:
        raise InputError(f"{path / MANIFEST}: its spec does not match its hash")
    dims, shape = spec.dims, spec.shape
    row_coords = manifest["row_dims"]
    row_dims = tuple(row_coords)
    full_shape = shape + tuple(len(v) for v in row_coords.values())
    size = manifest["batch_size"]

    tables = []
    for file in sorted((path / BATCHES).glob("batch-*.parquet")):
        m = BATCH_FILE.match(file.name)
        if not m:
            continue
        b = int(m.group(1))
        if b >= manifest["batches"]:
            raise InputError(f"{file}: batch {b} is beyond the spec's {manifest['batches']} batches")
        try:
            table = pq.read_table(file)
        except Exception as exc:
            raise InputError(f"{file}: unreadable batch file ({type(exc).__name__}: {exc}); "
                             "delete it and rerun the sweep to compute it again") from None
        points = np.asarray(table.column("point").to_numpy())
        expected = np.arange(b * size, min((b + 1) * size, spec.points))
        if not np.array_equal(np.unique(points), expected):
            raise InputError(f"{file}: holds points other than batch {b}'s")
        tables.append(table)
    if tables:
        table = pa.concat_tables(tables, promote_options="permissive")
    else:
        table = pa.table({"point": pa.array([], pa.int64()), "error": pa.array([], pa.string())})

    point = table.column("point").to_numpy()
    error = table.column("error").to_pylist()
    failed = np.array([e is not None for e in error], dtype=bool)
    ok = ~failed
    flat_status = np.full(spec.points, "missing", dtype=object)
    flat_errors = np.full(spec.points, "", dtype=object)
    flat_status[point[ok]] = "ok"
    flat_status[point[failed]] = "failed"
    flat_errors[point[failed]] = [e for e in error if e is not None]
    status, errors = flat_status.reshape(shape), flat_errors.reshape(shape)
    grid_index = np.unravel_index(point, shape) if dims else ()

    # index of every successful row in the full array
    ok_rows = np.flatnonzero(ok)
    index = [g[ok_rows] for g in grid_index]
    for dim, values in row_coords.items():
        lookup = {v: i for i, v in enumerate(values)}
        column = table.column(dim).to_pylist()
        index.append(np.array([lookup[column[r]] for r in ok_rows], dtype=np.intp))
    # flat position of every successful row in the (grid + row dims) array
    flat = (np.ravel_multi_index(tuple(index), full_shape) if full_shape
            else np.zeros(len(ok_rows), dtype=np.intp))
    if np.unique(flat).size != flat.size:
        raise InputError(f"store {path}: a result appears more than once")

    skip = {"point", "error", *dims, *row_dims}
    data_vars = {}
    vectors = {}
    size_all = math.prod(full_shape)
    for name in table.column_names:
        if name in skip:
            continue
        column = table.column(name)
        kind = column.type
        if pa.types.is_list(kind) or pa.types.is_large_list(kind):
            vectors[name] = column.to_pylist()
            continue
        if pa.types.is_string(kind) or pa.types.is_large_string(kind):
            values = np.full(size_all, "", dtype=object)
            col = column.to_pylist()
            values[flat] = ["" if col[r] is None else col[r] for r in ok_rows]
        else:
            values = np.full(size_all, np.nan)
            col = pc.cast(column, pa.float64()).to_numpy(zero_copy_only=False)
            values[flat] = col[ok_rows]
        data_vars[name] = (dims + row_dims, values.reshape(full_shape))
    if vectors:
        width = max((len(v) for col in vectors.values() for v in col if v is not None), default=0)
        for name, col in vectors.items():
            values = np.full((size_all, width), np.nan)
            for r, target in zip(ok_rows, flat, strict=True):
                if col[r] is not None:
                    values[target, :len(col[r])] = col[r]
            data_vars[name] = (dims + row_dims + ("coefficient",), values.reshape(full_shape + (width,)))
    data_vars = dict(sorted(data_vars.items()))
    data_vars["status"] = (dims, status)
    data_vars["error"] = (dims, errors)
    coords = {name: _coord(values) for name, values in spec.grid}
    coords.update({dim: np.asarray(values) for dim, values in row_coords.items()})
    return xr.Dataset(data_vars, coords=coords,
                      attrs={"experiment": spec.experiment, "spec": spec.canonical_json(),
                             "spec_hash": spec.hash})


def _spec_data(canonical):
    """A canonical spec back in the form :func:`~huntcrossley.sweep.spec.parse_spec` takes."""
    data = {"experiment": canonical["experiment"],
            "grid": {name: values for name, values in canonical["grid"]},
            "fixed": dict(canonical["fixed"])}
    if "batch_size" in canonical:
        data["batch_size"] = canonical["batch_size"]
    return data
