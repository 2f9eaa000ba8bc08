"""State declared once: named fields and their shapes give one buffer and named views of it.

An estimator (or controller) declares its state as a :class:`Layout`::

    LINEAR_STATE = Layout("LinearState", __name__, theta=("p",), P=("p", "p"), ...)

Shapes name their sizes symbolically (``"p"``, ``"window"``). ``settings`` names the scalars the
kernels read but do not change (a forgetting factor, a sample period), stored in the same buffer.
From the declaration the layout generates one function, ``unpack(buffer, *sizes)``, that lays the
fields out one after another in a single float64 buffer and returns ``(views, settings)``: named
views (a :class:`~typing.NamedTuple` of NumPy arrays sharing the buffer) and the settings' values
(a NamedTuple of floats). Python calls it once, to give the estimator its attributes
(:class:`StateField`); the compiled kernels call the very same function, compiled and inlined, on
the buffer they receive. A kernel call from Python then carries one array, however many fields
the state has (numba unboxes each array argument at about 0.1 us, so passing the views themselves
would cost several microseconds per sample), and a view made inside a kernel costs next to
nothing. So there is one state, and setting an attribute sets what the kernels read.

Compiled, the views are laid out by one call (:func:`_views_kernel`, one per layout): C-contiguous
views at their offsets in the buffer, a pointer and constants each, where numba's slicing clamps
every bound against the buffer's length and its ``reshape`` calls into numba's C helpers. A
kernel called from Python unpacks the state at every call (the EKF's 57 fields), and the slicing
was a large part of a filter's step (``huntcrossley bench``: the EKF's and UKF's steps against
filterpy). The buffer's length is checked once instead. It is one call, not one per field,
because numba's IR-level inlining (``huntcrossley._compile.helper``) costs compile time per
statement it copies, and ``unpack`` is inlined into every loop (``benchmarks/compile_time.py
stages``). It is built on numba's array-building internals (``numba.np.arrayobj``, no public
name): if a numba release moves them, ``unpack`` slices and reshapes as before (slower, the same
views) and a warning says so.
"""

from __future__ import annotations

import collections
import importlib
import math
import warnings

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from huntcrossley._validate import InputError

__all__ = ["Layout", "State", "StateField", "symmetric_positive_definite"]


def _array_internals():
    """numba's array-building functions :func:`_views_kernel` needs, or None (module docstring)."""
    try:
        from numba.core import cgutils
        from numba.core.imputils import impl_ret_borrowed
        from numba.np.arrayobj import make_array, populate_array
    except ImportError as exc:
        warnings.warn(f"huntcrossley: numba's array internals are not as expected ({exc!r}); the "
                      "kernels unpack their state by slicing (slower, same results)", stacklevel=2)
        return None
    return cgutils, impl_ret_borrowed, make_array, populate_array


_INTERNALS = _array_internals()


def _views_kernel(views_class, order):
    """A compiled ``views(buf, sizes)`` -> the NamedTuple ``views_class`` of C-contiguous views of
    the C-contiguous vector ``buf``, one per ``(name, dims)`` of ``order`` laid one after another
    (``dims`` ints, or ``("size", i)`` for ``sizes[i]``), with no per-field checks: it raises
    ValueError once if ``buf`` is shorter than the fields. One call in numba's IR, however many
    fields (IR-level inlining costs compile time per IR statement it copies)."""
    cgutils, impl_ret_borrowed, make_array, populate_array = _INTERNALS
    names = list(views_class._fields)

    @intrinsic
    def views(typingctx, buf, sizes):
        if not (isinstance(buf, types.Array) and buf.ndim == 1 and buf.layout == "C"
                and isinstance(sizes, types.BaseTuple)
                and all(isinstance(t, types.Integer) for t in sizes)):
            return None
        by_name = {name: buf.copy(ndim=len(dims), layout="C") for name, dims in order}
        out_type = types.NamedTuple([by_name[n] for n in names], views_class)

        def codegen(context, builder, sig, args):
            ary = make_array(sig.args[0])(context, builder, args[0])
            given = [context.cast(builder, v, t, types.intp) for v, t in
                     zip(cgutils.unpack_tuple(builder, args[1]), sig.args[1], strict=True)]
            intp = context.get_value_type(types.intp)
            made, offset = {}, intp(0)
            for name, dims in order:
                shape = [given[d[1]] if isinstance(d, tuple) else intp(d) for d in dims]
                strides, stride = [], ary.itemsize
                for dim in reversed(shape):  # C order
                    strides.insert(0, stride)
                    stride = builder.mul(stride, dim)
                view = make_array(by_name[name])(context, builder)
                populate_array(view, data=cgutils.gep_inbounds(builder, ary.data, offset),
                               shape=shape, strides=strides, itemsize=ary.itemsize,
                               meminfo=ary.meminfo, parent=ary.parent)
                made[name] = impl_ret_borrowed(context, builder, by_name[name], view._getvalue())
                size = shape[0]
                for dim in shape[1:]:
                    size = builder.mul(size, dim)
                offset = builder.add(offset, size)
            short = builder.icmp_signed("<", builder.extract_value(ary.shape, 0), offset)
            with cgutils.if_unlikely(builder, short):
                context.call_conv.return_user_exc(builder, ValueError,
                                                  ("state buffer shorter than its layout",))
            return context.make_tuple(builder, out_type, [made[n] for n in names])

        return out_type(buf, sizes), codegen

    return views


class State:
    """An allocated layout: the buffer and its named views.

    ``persistent`` is the part of the buffer that holds the state proper (the estimate and the
    settings); the bookkeeping (counters a rejected sample may advance) and the scratch fields lie
    after it, and nothing carries over in the scratch from one call to the next.
    """

    __slots__ = ("buffer", "views", "persistent", "_names", "_memos", "_layout", "_sizes")

    def __init__(self, buffer, views, persistent, names, layout=None, sizes=()):
        self.buffer = buffer
        self.views = views
        self.persistent = buffer[:persistent]
        self._names = names
        self._memos = {}
        self._layout, self._sizes = layout, tuple(sizes)

    def __reduce__(self):
        # the views are rebuilt on the buffer (pickled, they would be copies sharing nothing);
        # the layout is named by its module and name, which make it again when imported
        if self._layout is None:
            raise TypeError("a State made without its Layout cannot be pickled")
        return _restore_state, (self._layout.key, self._sizes, self.buffer, self._layout.fingerprint)

    def remember(self, name, extra, compute):
        """``compute()``, worked out once while the whole buffer and ``extra`` (anything else the
        result depends on) stay as they were: what Python derives from the state and reads
        several times a sample (health, its reason, intervals) costs a comparison, not a
        recomputation. Any change to the buffer, by a kernel or by setting a state field, shows
        (compared bit for bit: -0.0 is not 0.0, a NaN is itself)."""
        got = self._memos.get(name)
        if got is not None and got[1] == extra and np.array_equal(got[0].view(np.int64),
                                                                  self.buffer.view(np.int64)):
            return got[2]
        before = self.buffer.copy()
        value = compute()
        self._memos[name] = (before, extra, value)
        return value

    @property
    def settings(self):
        """The settings as a dict of name -> value."""
        return dict(zip(self._names, self.views.settings.tolist(), strict=True))

    def configure(self, **values):
        """Write the settings (every one of them, by name)."""
        if set(values) != set(self._names):
            raise TypeError(f"settings are {self._names}, got {sorted(values)}")
        self.views.settings[:] = [float(values[k]) for k in self._names]

    def snapshot(self):
        """A copy of the state proper, scratch left out (for undo and for tests)."""
        return self.persistent.copy()

    def restore(self, snapshot):
        """Put back a :meth:`snapshot`."""
        self.persistent[:] = snapshot


def _restore_state(key, sizes, buffer, fingerprint):
    """A pickled :class:`State` again: its layout's :meth:`Layout.allocate`, the buffer put in,
    once the layout is the one it was pickled with (its fields, sizes, order: ``fingerprint``)."""
    module, name = key
    if key not in _LAYOUTS:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise InputError(f"state layout {name!r}: its module {module} cannot be imported "
                             f"here ({exc})") from None
    layout = _LAYOUTS.get(key)
    if layout is None:
        raise InputError(f"no state layout {name!r} in {module}: the state was pickled by another "
                         "version of the code")
    state = layout.allocate(**dict(zip(layout.sizes, sizes, strict=True)))
    if state.buffer.shape != np.shape(buffer) or fingerprint != layout.fingerprint:
        raise InputError(f"state layout {name!r} of {module} is not the one the state was pickled "
                         "with (another version of the code: its fields or their order differ)")
    state.buffer[:] = buffer
    return state


#: every layout made, by (module, name): what a pickled state names
_LAYOUTS = {}


def _dims(shape):
    return [d if isinstance(d, str) else str(int(d)) for d in shape]


class Layout:
    """Names and shapes of a state; see the module docstring.

    Parameters
    ----------
    name : str
        Name of the generated NamedTuple class of views.
    module : str
        The module that defines it (so that compiled kernels using it can be cached).
    scratch : tuple of str
        Fields that are scratch space for the kernels, not state (laid out last).
    bookkeeping : tuple of str
        Fields that count what happened (laid out after the state proper, before the scratch).
    settings : tuple of str
        Names of the scalar settings (stored in a field ``settings``).
    **fields : tuple
        Field name -> shape, each dimension an int or the name of a size.

    Attributes
    ----------
    views : type
        The NamedTuple class of the views.
    settings : type
        The NamedTuple class of the settings' values.
    sizes : tuple of str
        The size names, in the order ``unpack`` takes them.
    unpack : numba dispatcher
        ``unpack(buffer, *sizes)`` -> ``(views, settings)``, compiled for the kernels (inlined
        where called).
    """

    def __init__(self, name, module, *, scratch=(), bookkeeping=(), settings=(), **fields):
        unknown = (set(scratch) | set(bookkeeping)) - set(fields)
        if unknown:
            raise TypeError(f"scratch or bookkeeping names unknown fields {sorted(unknown)}")
        self.fields = {k: tuple(v) for k, v in fields.items()}
        self.setting_names = tuple(settings)
        self.fields["settings"] = (len(self.setting_names),)
        self.scratch = tuple(scratch)
        self.bookkeeping = tuple(bookkeeping)
        self.views = collections.namedtuple(name, list(self.fields), module=module)
        self.settings = collections.namedtuple(name + "Settings", list(self.setting_names) or ["none"],
                                               module=module)
        self.sizes = tuple(dict.fromkeys(d for s in self.fields.values() for d in s
                                         if isinstance(d, str)))
        self._unpack_python, self.persistent = self._generate()
        kernel = self._generate(compiled=_INTERNALS is not None)[0]
        self.unpack = njit(inline="always", error_model="numpy")(kernel)
        self.key = (module, name)
        self.fingerprint = repr((self.fields, self.setting_names, self.bookkeeping, self.scratch))
        _LAYOUTS[self.key] = self

    def _generate(self, compiled=False):
        """Source of ``unpack``. The state proper comes first, then the bookkeeping, then the
        scratch; in each, the vectors, then the matrices with the same number of columns as one
        block. In Python the vectors are slices of the buffer and the matrices row ranges of
        their block reshaped once; compiled, :func:`_views_kernel` lays each field at the same
        offset (module docstring)."""
        lines, views, offset = [], {}, "0"
        starts = {}  # name -> (offset, shape) of each field, in the buffer's order
        persistent = "0"
        proper = [k for k in self.fields if k not in self.scratch and k not in self.bookkeeping]
        for part in (proper, list(self.bookkeeping), list(self.scratch)):
            blocks = {}
            for name in part:
                dims = _dims(self.fields[name])
                if len(dims) > 2:
                    raise TypeError(f"field {name}: at most 2 dimensions")
                if len(dims) == 2:
                    blocks.setdefault(dims[1], []).append((name, dims[0]))
                    continue
                end = f"({offset} + {dims[0] if dims else '1'})"
                views[name] = f"buf[{offset}:{end}]"
                starts[name] = (offset, (dims[0] if dims else "1",))
                offset = end
            for b, (cols, members) in enumerate(blocks.items()):
                rows = " + ".join(f"({r})" for _, r in members)
                end = f"({offset} + ({rows}) * ({cols}))"
                block = f"block_{len(lines)}_{b}"
                lines.append(f"    {block} = buf[{offset}:{end}].reshape(({rows}, {cols}))")
                start = "0"
                for name, r in members:
                    views[name] = f"{block}[{start}:{start} + ({r})]"
                    starts[name] = (f"({offset} + {start} * ({cols}))", (r, cols))
                    start = f"({start} + ({r}))"
                offset = end
            if part is proper:
                persistent = offset
        body = ", ".join(views[k] for k in self.fields)
        namespace_views = None
        if compiled:  # one call lays every field out (module docstring)
            order = [(name, tuple(int(d) if d.isdigit() else ("size", self.sizes.index(d))
                                  for d in shape))
                     for name, (_, shape) in starts.items()]
            lines, body = [], None
            namespace_views = _views_kernel(self.views, order)
        # the settings' offset worked out once (each value indexing by the whole sum would put it
        # in the compiled IR once per setting, in every kernel unpack is inlined into)
        lines.append(f"    _settings_at = {starts['settings'][0]}")
        values = ", ".join(f"buf[_settings_at + {i}]" for i in range(len(self.setting_names))) or "0.0"
        made = (f"views({body})" if body is not None
                else f"_views(buf, ({''.join(f'{k}, ' for k in self.sizes)}))")
        source = (f"def unpack(buf, {', '.join(self.sizes)}):\n" + "".join(f"{ln}\n" for ln in lines)
                  + f"    return {made}, settings({values})\n")
        namespace = {"views": self.views, "settings": self.settings,
                     "_views": namespace_views if compiled else None}
        exec(compile(source, f"<layout {self.views.__name__}>", "exec"), namespace)
        return namespace["unpack"], persistent

    def size(self, **sizes):
        """Length of the buffer for the given sizes."""
        return sum(math.prod(sizes[d] if isinstance(d, str) else d for d in shape)
                   for shape in self.fields.values())

    def allocate(self, **sizes):
        """A zeroed :class:`State` for the given sizes (keyword arguments named as ``sizes``)."""
        missing = set(self.sizes) - set(sizes)
        if missing:
            raise TypeError(f"layout {self.views.__name__} needs sizes {sorted(missing)}")
        values = [int(sizes[k]) for k in self.sizes]
        buffer = np.zeros(self.size(**sizes))
        persistent = eval(self.persistent, {}, dict(zip(self.sizes, values, strict=True)))
        return State(buffer, self._unpack_python(buffer, *values)[0], persistent, self.setting_names,
                     self, values)


class StateField:
    """A public attribute that is a view of the kernel state: reading it gives the live array,
    assigning to it writes the state in place (never rebinding, so the kernels see the change).

    Parameters
    ----------
    doc : str
        What the field holds.
    check : callable, optional
        ``check(owner, array)`` raising :class:`InputError` when the value would be an invalid state
        (for instance a covariance that is not positive definite).
    """

    def __init__(self, doc, check=None):
        self.__doc__ = doc
        self.check = check

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return getattr(obj._state.views, self.name)

    def __set__(self, obj, value):
        view = getattr(obj._state.views, self.name)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{self.name} must be numbers, got {value!r}") from None
        if arr.shape != view.shape:
            raise InputError(f"{self.name} must have shape {view.shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{self.name} must be finite")
        if self.check is not None:
            self.check(obj, arr)
        view[...] = arr


def symmetric_positive_definite(owner, value, name="P"):
    """A :class:`StateField` check: ``value`` must be a symmetric positive definite matrix."""
    if not np.allclose(value, value.T, rtol=1e-12, atol=0.0):
        raise InputError(f"{name} must be symmetric")
    try:
        np.linalg.cholesky(value)
    except np.linalg.LinAlgError:
        raise InputError(f"{name} must be positive definite") from None
