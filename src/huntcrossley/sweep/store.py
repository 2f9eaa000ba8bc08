"""The sweep store: a manifest and one Parquet file per completed batch, written atomically.

Layout of a store directory::

    manifest.json                 the spec (canonical form), its SHA-256, the batch size, and a
                                  record of every completed batch
    batches/batch-000000.parquet  one file per completed batch: one row per result row
    batches/batch-000001.parquet
    .lock                         held (flock) by the sweep writing to the store

A batch's record (``records`` in the manifest) holds the SHA-256 of its points' parameters (their
indices and grid values, as the spec gives them), its row count and the SHA-256 of its file. A
batch file counts as complete only if it verifies (:func:`verify_batch`): its record matches the
spec and the file, it holds exactly its batch's points with the spec's values, and every point has
one row per row coordinate (one row if it failed), none twice. A rerun computes any batch that does
not verify again (a file that verifies but has no record, a run killed between the two writes,
is recorded), removes stray batch files, and rewrites a manifest whose fields do not follow from
its spec; :func:`load` reads only what verifies, so it never refuses a store a rerun called
complete.

Every file is written under a temporary name in its own directory (``.NAME.PID.tmp``), flushed
and fsynced, then renamed over its final name, and the directory fsynced: a file is complete or
absent, whenever the writer is killed. Temporary files a killed writer left are removed by the
next sweep and ignored by :func:`load`.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import stat
import time
from pathlib import Path

import numpy as np

from huntcrossley._validate import InputError
from huntcrossley.sweep.batches import (  # noqa: F401  (re-exported: the store's checks)
    BATCH_FILE,
    BATCHES,
    _plain_value,
    _record,
    _records,
    _same_value,
    batch_name,
    points_checksum,
    read_batch,
    verify_batch,
)
from huntcrossley.sweep.spec import FORMAT, parse_spec

__all__ = ["Store", "atomic_write", "load", "verify_batch"]

MANIFEST = "manifest.json"
#: the largest manifest read (bytes): a spec's grid and a record per batch
MAX_MANIFEST_BYTES = 256 * 2**20
#: the manifest's records are written at most this often (s) while batches arrive, and always
#: when the store closes; a batch file written since is verified and recorded by the next run
RECORD_INTERVAL = 1.0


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
    def open(cls, path, spec, warn=None):
        """Open (creating if needed) the store at ``path`` for ``spec``; takes its lock.

        A manifest whose spec hash is another spec's is refused (InputError); one that holds this
        spec's hash but whose other fields do not follow from the spec (edited outside this
        program) is rewritten from the spec, which ``warn`` reports, keeping its records.
        """
        path = Path(path)
        manifest_path = path / MANIFEST
        if path.exists() and not path.is_dir():
            raise InputError(f"store {path} exists and is not a directory")
        if path.is_dir() and not manifest_path.exists() and any(path.iterdir()):
            raise InputError(f"{path} is not a sweep store (no {MANIFEST}) and is not empty; "
                             "give a new or empty directory")
        path.mkdir(parents=True, exist_ok=True)
        if (path / BATCHES).exists() and not (path / BATCHES).is_dir():
            raise InputError(f"store {path}: {BATCHES} is not a directory; remove it and rerun")
        lock_fh = _lock(path)
        try:
            expected = _manifest_for(spec)
            if manifest_path.exists() or manifest_path.is_symlink():
                manifest = read_manifest(path)
                if manifest.get("spec_hash") != spec.hash:
                    held = str(manifest.get("spec_hash"))[:12]
                    raise InputError(
                        f"store {path} holds a different spec (hash {held}, "
                        f"this spec {spec.hash[:12]}); give another --store, or the spec it holds "
                        f"(in {manifest_path})")
                edited = [k for k, v in expected.items() if k != "huntcrossley_version"
                          and manifest.get(k) != json.loads(json.dumps(v))]
                records = _records(manifest.get("records"), spec)
                dirty = bool(edited) or records != manifest.get("records")
                if edited and warn is not None:
                    warn(f"the manifest's {', '.join(edited)} do not follow from its spec; "
                         "rewriting them from the spec")
                manifest = {**manifest, **{k: v for k, v in expected.items()
                                           if k != "huntcrossley_version"}, "records": records}
            else:
                manifest = {**expected, "records": {}}
                dirty = True
            (path / BATCHES).mkdir(exist_ok=True)
            store = cls(path, manifest, lock_fh)
            store.spec = spec
            if dirty:
                store.write_manifest()
            store._remove_temporaries()
            return store
        except BaseException:
            lock_fh.close()
            raise

    _dirty = False
    _written = 0.0
    spec = None

    def write_manifest(self):
        """Write the manifest (with every batch's record) atomically."""
        data = (json.dumps(self.manifest, indent=1, allow_nan=False) + "\n").encode()
        atomic_write(self.path / MANIFEST, lambda fh: fh.write(data))
        self._dirty = False
        self._written = time.monotonic()

    def close(self):
        """Write the records not yet written, and release the lock."""
        try:
            if self._dirty and self._lock_fh is not None:
                self.write_manifest()
        finally:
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
        """Batch index -> number of failed points, for every batch whose file verifies
        (:func:`verify_batch`).

        A file that does not verify (damaged or replaced outside this program) is reported
        through ``warn`` and left out, so that its batch is computed again and the file replaced;
        a file that verifies without a record is recorded. Files in the batch directory that are
        no batch of this spec (a stray or misnamed batch file) are removed. A directory in place
        of a batch file is refused (InputError): it is not this program's to delete.
        """
        out = {}
        names = {batch_name(b) for b in range(self.manifest["batches"])}
        for file in sorted(self.batch_dir.glob("batch-*.parquet")):
            if file.name in names:
                continue
            if file.is_dir() and not file.is_symlink():
                raise InputError(f"store {self.path}: {BATCHES}/{file.name} is a directory, and no "
                                 "batch of this spec; remove it and rerun")
            if warn is not None:
                warn(f"removing {BATCHES}/{file.name}: not a batch of this spec")
            with contextlib.suppress(OSError):
                file.unlink()
        for b in range(self.manifest["batches"]):
            file = self.batch_dir / batch_name(b)
            try:
                info = file.lstat()
            except FileNotFoundError:
                continue
            if stat.S_ISDIR(info.st_mode):
                raise InputError(f"store {self.path}: {BATCHES}/{file.name} is a directory, not a "
                                 "batch file; remove it and rerun")
            record = self.manifest["records"].get(str(b))
            try:
                table, digest = read_batch(file)
                failed = verify_batch(self.spec, b, table, record, digest)
            except InputError as exc:
                if warn is not None:
                    warn(f"{exc}; computing it again")
                self.manifest["records"].pop(str(b), None)
                self._dirty = True
                continue
            if record is None:
                self.manifest["records"][str(b)] = _record(self.spec, b, table.num_rows, digest)
                self._dirty = True
            out[b] = failed
        if self._dirty:
            self.write_manifest()
        return out

    def write_batch(self, b, rows):
        """Write batch ``b``'s rows as one Parquet file, atomically, and record it (the manifest
        is written at most every :data:`RECORD_INTERVAL` s, and when the store closes)."""
        import pyarrow.parquet as pq

        table = _table(rows)
        buffer = io.BytesIO()
        pq.write_table(table, buffer)
        data = buffer.getvalue()
        self.manifest["records"].pop(str(b), None)
        atomic_write(self.batch_dir / batch_name(b), lambda fh: fh.write(data))
        self.manifest["records"][str(b)] = _record(self.spec, b, table.num_rows,
                                                   hashlib.sha256(data).hexdigest())
        self._dirty = True
        if time.monotonic() - self._written >= RECORD_INTERVAL:
            self.write_manifest()


def _manifest_for(spec):
    """The manifest's fields that follow from ``spec``."""
    from huntcrossley import __version__

    return {"format": FORMAT, "spec_hash": spec.hash, "spec": spec.canonical(),
            "experiment": spec.experiment, "points": spec.points,
            "batch_size": spec.resolved_batch_size, "batches": spec.batches,
            "dims": list(spec.dims), "row_dims": spec.row_coords(),
            "huntcrossley_version": __version__}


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
    from huntcrossley._files import read_capped

    path = Path(path)
    try:
        manifest = json.loads(read_capped(path / MANIFEST, MAX_MANIFEST_BYTES, "manifest"))
    except InputError as exc:
        if not (path / MANIFEST).exists() and not (path / MANIFEST).is_symlink():
            raise InputError(f"{path} is not a sweep store (no {MANIFEST})") from None
        raise exc from None
    except ValueError as exc:
        raise InputError(f"{path / MANIFEST}: unreadable manifest (not JSON: {type(exc).__name__})"
                         ) from None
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
    import xarray as xr

    path = Path(path)
    manifest = read_manifest(path)
    try:
        spec = parse_spec(_spec_data(manifest["spec"]), files=False)
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        message = str(exc) if isinstance(exc, InputError) else type(exc).__name__
        raise InputError(f"{path / MANIFEST}: its spec is not a valid spec ({message})") from None
    if spec.hash != manifest.get("spec_hash"):
        raise InputError(f"{path / MANIFEST}: its spec does not match its hash; rerun the sweep with "
                         "its spec to rewrite the manifest")
    dims, shape = spec.dims, spec.shape
    row_coords = spec.row_coords()
    row_dims = tuple(row_coords)
    full_shape = shape + tuple(len(v) for v in row_coords.values())
    records = _records(manifest.get("records"), spec)

    tables = []
    for b in range(spec.batches):
        file = path / BATCHES / batch_name(b)
        if not file.exists() and not file.is_symlink():
            continue
        try:
            table, digest = read_batch(file)
            verify_batch(spec, b, table, records.get(str(b)), digest)
        except InputError as exc:
            raise InputError(f"store {path}: {exc}; rerun the sweep to compute it again") from None
        tables.append(table)
    if tables:
        table = pa.concat_tables(_typed_alike(tables), promote_options="permissive")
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


def _typed_alike(tables):
    """The batches with a column that is null throughout one of them given the type another
    batch gives it (a batch stores such a column as float64; beside another batch's booleans or
    strings the concatenation would fail: a coverage sweep whose B was identified in no run of one
    batch but in some of another)."""
    import pyarrow as pa

    types = {}
    for table in tables:
        for field in table.schema:
            if table.column(field.name).null_count < table.num_rows:
                types.setdefault(field.name, field.type)
    out = []
    for table in tables:
        for i, field in enumerate(table.schema):
            want = types.get(field.name, field.type)
            if table.num_rows and table.column(i).null_count == table.num_rows and field.type != want:
                table = table.set_column(i, field.name, pa.nulls(table.num_rows, want))
        out.append(table)
    return out


def _spec_data(canonical):
    """A canonical spec back in the form :func:`~huntcrossley.sweep.spec.parse_spec` takes."""
    if not isinstance(canonical, dict):
        raise TypeError("the spec is not a table")
    data = {"experiment": canonical["experiment"],
            "grid": {name: values for name, values in canonical["grid"]},
            "fixed": dict(canonical["fixed"])}
    if "batch_size" in canonical:
        data["batch_size"] = canonical["batch_size"]
    return data
