"""How the compiled kernels are compiled: the one path every kernel takes (numba, cached on disk).

Three decorators, and one way to compile a loop written once for many methods (:func:`generate`);
nothing else compiles (a user's own kernel, such as a teleoperation environment, is compiled by the
function the teleoperator offers for it):

:func:`helper`
    a piece of a loop run every sample (the contact law, a regressor, a factorisation, one filter
    step). It is inlined into its callers at numba IR level, so that LLVM optimises it with the
    loop around it (the small linear algebra unrolled, the state kept in registers): compiled as
    functions of their own, the helpers left the estimators' record loops severalfold slower when
    that was tried. A call from one :func:`loop` to another (a record's loop to its one-sample
    loop, the teleoperator's loop to its components' steps) costs the call and nothing more,
    since loops count no references; with reference counting (a numba release without ``_nrt``,
    below) each array argument would cost an atomic increment and decrement per call.
:func:`occasional`
    a piece run now and then (an estimator's start from its first samples, a change of basis
    range): compiled once as a function of its own and called, not inlined, because inlining at
    numba IR level is what compiling costs most (a helper inlined twice is compiled twice), and a
    call per start costs nothing measurable. Like a loop, it runs without reference counting.
    It is compiled once for all its callers: a constant argument (``50``, ``True``) is typed as a
    plain integer or bool, where numba would compile one copy per constant value a caller passes
    (its literal types; ``Dispatcher.get_call_template``, a name without a public promise).
:func:`loop`
    an entry point called from Python that runs one sample, a record or a simulation. It
    allocates nothing (its caller passes the state and the scratch space), so it is compiled
    without numba's reference counting (``_nrt=False``): with no allocation there is nothing to
    count, and the atomic increments and decrements on every array it touches are pure cost.
    ``_nrt`` is a numba option without a public name (numba compiles its own hot string kernels
    with it). Where a numba release no longer accepts it, the loops compile with reference counting
    (slower, same results) and a warning says so; ``tests/test_compile.py`` fails on such a release
    so that it is noticed. A loop over a record calls its method's one-sample loop rather than
    inlining the method again (every family's does: each method is compiled once; what the call
    costs per sample is in ``huntcrossley bench``'s batch rows).

All three follow IEEE division (``error_model="numpy"``): a zero divisor gives inf or NaN, which
the kernels' finiteness checks turn into a rejected sample rather than an exception.

The compiler. All three compile through one ``pipeline_class`` (:data:`PIPELINE`, built by
:mod:`huntcrossley._pipeline`): numba's own nopython pipeline with the pass that inlines
``inline="always"`` functions swapped for one that splices each callee in without numba's copies of
it, and the calls from one kernel to a cached loop or occasional function left to the JIT's linker
rather than linking the callee's compiled code into every caller, which LLVM then optimised and
emitted once per caller (``benchmarks/compile_time.py`` times the compile). Only this package's kernels
use it (a dispatcher pickled to another process comes back with numba's own).

The first run. A process that compiles a cached kernel (none of them in the disk cache yet, or the
sources changed since) says so once on stderr, :data:`NOTICE`: compiling takes seconds per
estimator and a minute or more for all that ``huntcrossley reproduce`` runs, and without a word
the first run would look stuck. It listens to numba's ``numba:compile`` event
(``numba.core.event``), which numba sends only when it compiles, never when it loads a kernel
from the cache, so a warm run prints nothing; kernels compiled without a disk cache (every
session) do not count.

:func:`warm_up` loads one tiny loop, so that a process that forks workers (the sweep's
forkserver) sets numba's code generator up once, before they are forked. :func:`cache_is_empty`
tells a first run, on which ``huntcrossley reproduce`` starts a second process that compiles
ahead of it into the same cache (:func:`huntcrossley.experiments.reproduction.compile_ahead`), so
that two cores compile at once. The two take turns per kernel (:func:`take_turns`): whichever
comes to a kernel the other is compiling waits for it and loads it, where both compiled it at
once (the run's bayes summaries and the ahead's, say: seconds of a first run).

Constant loop bounds. The small linear algebra of the estimators (3 x 3 to 8 x 8) runs about
twice as fast when LLVM knows the size and unrolls. numba compiles one specialisation per argument
*type*, and the length of a tuple is part of its type: :func:`static_size` turns a size into such
a tuple, and ``len()`` of it inside a kernel is a compile-time constant. This is the one place the
trick lives; ``tests/test_compile.py`` checks that ``len()`` of such a tuple still compiles to a
constant.

Cache freshness. numba keys each cached kernel on its own source file only, so a loop that inlined
a helper from another file would keep the helper's old code after that file changed (a ``git
pull`` into an editable install). :func:`refresh_cache` drops the package's cache files wherever
numba keeps them (next to the sources, or under ``NUMBA_CACHE_DIR``) whenever any source changed
since they were written; it runs when this module is first imported. Where numba keeps them is
read from numba's own cache locators, a list without a public name: if a numba release moves it,
the kernels are compiled without a disk cache (correct, slower to start) and a warning says so;
the import never fails on it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import sys
import warnings
from pathlib import Path

from numba import njit
from numba.core import event

from huntcrossley import _pipeline, _progress

__all__ = ["cache_is_empty", "generate", "helper", "loop", "occasional", "refresh_cache", "sources_digest",
           "static_size", "take_turns", "warm_up"]

STAMP = "huntcrossley-sources.sha256"
PACKAGE_DIR = Path(__file__).parent


def _compiled_sources(package_dir):
    """The package's source files that hold compiled code (and so may be inlined elsewhere)."""
    return [p for p in sorted(package_dir.rglob("*.py"))
            if b"huntcrossley._compile import" in p.read_bytes()
            or p.name in ("_compile.py", "_pipeline.py", "_state.py")]


def _sources_digest(package_dir):
    digest = hashlib.sha256()
    for path in _compiled_sources(package_dir):
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


@functools.cache
def sources_digest():
    """SHA-256 of the package's sources that hold compiled code (what :func:`refresh_cache`
    compares its stamp with), computed once per process."""
    return _sources_digest(PACKAGE_DIR)


def _probe():  # any Python function: numba's locators only read its first line number
    pass


def _cache_locators():
    """numba's list of where a cache may live (``CacheImpl._locator_classes``, no public name)."""
    from numba.core.caching import CacheImpl

    return tuple(CacheImpl._locator_classes)


def cache_directories(package_dir=PACKAGE_DIR):
    """The directories numba caches this package's kernels in, one per source directory, found
    by numba's own cache locators (so ``NUMBA_CACHE_DIR`` and read-only installs are honoured)."""
    locators = _cache_locators()
    found = []
    for src_dir in sorted({p.parent for p in Path(package_dir).rglob("*.py")}):
        py_file = str(next(iter(sorted(src_dir.glob("*.py")))))
        for locator_cls in locators:
            locator = locator_cls.from_function(_probe, py_file)
            if locator is not None:
                found.append(Path(locator.get_cache_path()))
                break
    return found


def refresh_cache(package_dir=PACKAGE_DIR):
    """Delete this package's numba cache files (``*.nbi``, ``*.nbc``) in every directory numba
    keeps them, if the package's sources that hold compiled code differ from those they were
    compiled from.

    Each cache directory carries its own stamp, so switching ``NUMBA_CACHE_DIR`` between runs is
    safe. Returns True if any cache was dropped.
    """
    package_dir = Path(package_dir)
    digest = _sources_digest(package_dir)
    modules = {p.stem for p in package_dir.rglob("*.py")}
    dropped = False
    for cache in cache_directories(package_dir):
        stamp = cache / STAMP
        try:
            if stamp.exists() and stamp.read_text() == digest:
                continue
            # with numba's temporary files, which a process killed while writing leaves behind
            for cached in [*cache.glob("*.nbi"), *cache.glob("*.nbc"), *cache.glob("*.nb?.tmp.*")]:
                if cached.name.split(".", 1)[0] in modules:  # numba names them module.function-...
                    cached.unlink(missing_ok=True)
            cache.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest)
            dropped = True
        except OSError:
            continue  # a cache we cannot write is one numba cannot write either
    return dropped


def cache_is_empty(package_dir=PACKAGE_DIR):
    """Whether the disk cache holds none of this package's kernels (a fresh install, or sources
    changed since the last run): where a first run compiles everything. False without a disk
    cache, or where the cache cannot be read."""
    if not CACHE:
        return False
    modules = {p.stem for p in Path(package_dir).rglob("*.py")}
    try:
        caches = cache_directories(package_dir)
        return bool(caches) and not any(cached.name.split(".", 1)[0] in modules
                                        for cache in caches for cached in cache.glob("*.nbi"))
    except Exception:  # numba's locators not as expected: as without a cache
        return False


def _start_cache():
    """Refresh the disk cache (:func:`refresh_cache`); True if the kernels may use it. Any failure
    of numba's private cache locators costs the cache, never the import."""
    try:
        refresh_cache()
    except Exception as exc:  # a numba release without the locators read here
        warnings.warn(f"huntcrossley: numba's cache locators are not as expected ({exc!r}); the "
                      "kernels are compiled without a disk cache in this process", stacklevel=2)
        return False
    return True


def _no_refcount_option():
    """``{"_nrt": False}`` where this numba accepts the option (module docstring), else ``{}``."""
    try:
        njit(_nrt=False)(_probe)
    except Exception:  # a numba release without the option
        warnings.warn("huntcrossley: this numba does not accept _nrt=False; the kernels keep "
                      "reference counting (slower, same results)", stacklevel=2)
        return {}
    return {"_nrt": False}


def _unliteral_option():
    """Whether this numba's dispatchers have the ``get_call_template`` that
    :func:`_typed_without_literals` wraps (module docstring, :func:`occasional`), else a warning."""
    from numba.core.dispatcher import Dispatcher

    if callable(getattr(Dispatcher, "get_call_template", None)):
        return True
    warnings.warn("huntcrossley: numba's dispatchers have no get_call_template; occasional "
                  "kernels compile once per constant a caller passes", stacklevel=2)
    return False


CACHE = _start_cache()
NO_REFCOUNT = _no_refcount_option()
UNLITERAL = _unliteral_option()
#: the compiler every kernel is compiled with (None: numba's own)
PIPELINE = _pipeline.build()
_WITH_PIPELINE = {} if PIPELINE is None else {"pipeline_class": PIPELINE}

#: the line a process prints once when it first compiles a cached kernel (module docstring); the
#: times are benchmarks/compile_time.py's on two cores
NOTICE = ("huntcrossley: compiling the kernels on first use (up to about 20 seconds per estimator, "
          "a minute or so for all of `huntcrossley reproduce`, on 2 cores); later runs load them "
          "from the disk cache")


class _FirstCompile(event.Listener):
    """Prints :data:`NOTICE` at the first compile of one of this package's cached kernels."""

    def __init__(self):
        self.told = False

    def on_start(self, ev):
        if self.told:
            return
        if id(ev.data["dispatcher"]) not in _CACHED:
            return  # compiled in every session, or a user's own kernel: nothing a later run loads
        self.told = True
        _progress.notice(NOTICE)

    def on_end(self, ev):
        pass


_CACHED = set()  # id() of the dispatchers compiled here with a disk cache (they live as long)
if CACHE:
    event.register("numba:compile", _FirstCompile())
#: where this process and another compiling into the same disk cache take turns (:func:`take_turns`)
_TURNS = None


def take_turns(directory):
    """Have this process take turns per kernel with others that compile into the same disk cache
    and were given the same ``directory`` (a first run's compile-ahead process and the run it
    compiles for): whichever comes second to a kernel the other is compiling waits for it, then
    loads it from the cache, where both would compile it at once. A kernel not yet in this
    process's memory is compiled under an exclusive ``flock`` on a file in ``directory`` named by
    the kernel (one per kernel, as numba's cache index is one per kernel), taken after numba's
    own compiler lock, so that this process's threads take the two in one order; nested compiles
    take theirs in call order, which has no cycles, so two processes never wait on each other. A
    lock the system releases when its holder dies; one that cannot be taken (the directory gone,
    a file system without locks) is compiled without. ``None`` stops it. Where ``fcntl`` or
    numba's compiler lock is missing (Windows, another numba), nothing changes."""
    global _TURNS
    _TURNS = None if directory is None else Path(directory)


def _in_turn(dispatcher, registered=None):
    """``dispatcher.compile`` (numba's: it loads from the disk cache before it compiles) taken in
    turn (:func:`take_turns`), inside ``registered.compiling()`` and followed by
    ``registered.compiled(argtypes)`` (:func:`huntcrossley._pipeline.register`); without
    ``registered``, each specialisation loaded from the cache gets its library's steps back
    (:func:`huntcrossley._pipeline.restore`)."""
    import contextlib

    from numba.core import sigutils

    try:
        from numba.core.compiler_lock import global_compiler_lock
    except ImportError:  # another numba: each compile takes numba's own lock, if any
        global_compiler_lock = contextlib.nullcontext()
    try:
        import fcntl
    except ImportError:
        fcntl = None
    compile_now = dispatcher.compile
    key = hashlib.sha256(f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}".encode())
    name = key.hexdigest()[:24] + ".lock"

    def in_turn(sig, argtypes):
        if _TURNS is None or fcntl is None or argtypes in dispatcher.overloads:
            return compile_now(sig)
        lock = None
        try:
            lock = open(_TURNS / name, "a")  # noqa: SIM115  (held across the compile)
            fcntl.flock(lock, fcntl.LOCK_EX)
        except OSError:
            if lock is not None:
                lock.close()
            return compile_now(sig)
        try:
            return compile_now(sig)
        finally:
            lock.close()  # releases the lock

    def compile(sig):
        argtypes = tuple(sigutils.normalize_signature(sig)[0])
        with global_compiler_lock:
            if registered is None:
                entry = in_turn(sig, argtypes)
                if PIPELINE is not None and argtypes in dispatcher.overloads:
                    _pipeline.restore(dispatcher.overloads[argtypes])
                return entry
            with registered.compiling():
                entry = in_turn(sig, argtypes)
            registered.compiled(argtypes)
            return entry

    dispatcher.compile = compile
    cache = getattr(dispatcher, "_cache", None)
    load = getattr(cache, "load_overload", None)
    if PIPELINE is not None and load is not None:

        def load_overload(sig, target_context):
            try:
                return load(sig, target_context)
            except _pipeline.StaleCallee as exc:  # the entry's code would call the wrong code
                warnings.warn(f"{exc}: compiling {dispatcher.py_func.__qualname__} afresh", stacklevel=2)
                return None  # a cache miss: numba compiles and saves it over the entry

        cache.load_overload = load_overload


def _cached(dispatcher):
    if CACHE:
        _CACHED.add(id(dispatcher))
        # the module a generated kernel belongs to (generate), else its own
        module = dispatcher.py_func.__globals__.get("__kernel_module__", dispatcher.py_func.__module__)
        _in_turn(dispatcher, None if PIPELINE is None else _pipeline.register(dispatcher, module))
    return dispatcher


def helper(fn, cache=True):
    """Compile ``fn`` as an inlined piece of the compiled loops (module docstring); ``cache=False``
    for one with no source file (:func:`generate`)."""
    compiled = njit(cache=cache and CACHE, nogil=True, inline="always", error_model="numpy",
                    **_WITH_PIPELINE)(fn)
    return _cached(compiled) if cache else compiled


def loop(fn=None, cache=True, *, release_gil=True):
    """Compile ``fn`` as an allocation-free entry point without reference counting (module
    docstring). ``cache=False`` for a loop that takes compiled functions as arguments: numba
    keys such a specialisation on the functions' per-session identity, so a disk cache would
    only grow by one entry per session without ever being hit. ``release_gil=False`` for an
    entry Python calls once per sample (``@loop(release_gil=False)``): letting go of the GIL and
    taking it back is a measurable part of such a call, and no other thread gets anything done
    in the sub-microsecond between."""
    if fn is None:
        return lambda f: loop(f, cache=cache, release_gil=release_gil)
    compiled = njit(cache=cache and CACHE, nogil=release_gil, error_model="numpy",
                    **NO_REFCOUNT, **_WITH_PIPELINE)(fn)
    return _cached(compiled) if cache else compiled


def occasional(fn, cache=True):
    """Compile ``fn`` as a piece run now and then, called rather than inlined, once for all its
    callers (module docstring); ``cache=False`` for one with no source file (:func:`generate`)."""
    compiled = njit(cache=cache and CACHE, nogil=True, error_model="numpy", **NO_REFCOUNT,
                    **_WITH_PIPELINE)(fn)
    _typed_without_literals(compiled)
    return _cached(compiled) if cache else compiled


def _typed_without_literals(dispatcher):
    """Have compiled callers type their arguments to ``dispatcher`` without literal types (so an
    occasional function cannot ask for one with ``numba.literally``; none does); where this numba
    has no ``get_call_template`` to wrap (:data:`UNLITERAL`), numba's literal typing."""
    from numba.core.types import unliteral

    if not UNLITERAL:
        return
    resolve = dispatcher.get_call_template

    def get_call_template(args, kws):
        return resolve(tuple(unliteral(a) for a in args), {k: unliteral(v) for k, v in kws.items()})

    dispatcher.get_call_template = get_call_template


def generate(template, namespace, compilers, *, module, name):
    """Compile the functions of a source ``template``, written once for many methods, for one of
    them, as if written in the file of ``module`` (its module name).

    The standard loops of an estimating family (its step, record loop, prediction) are the same
    code around each method's own compiled pieces. numba resolves a kernel's globals when it
    compiles, so they cannot be shared as one function calling different pieces; a closure cannot
    be cached on disk. The template is therefore compiled once per method, its functions' globals
    ``namespace`` (the method's pieces under the names the template uses), and named after the
    method: numba's disk cache keys a kernel by its file, its name and the file's stamp, so it
    finds them again in the next process. Their names also carry :func:`sources_digest`, so a
    change to the template compiles them afresh. Where ``module`` has no file (a method defined in
    an interactive session) they are compiled without a disk cache.

    Parameters
    ----------
    template : str
        Python source whose functions are named ``<key>_{tag}``.
    namespace : dict
        The functions' globals.
    compilers : sequence of (str, callable)
        ``(key, compile)`` in the order to compile (a function another calls compiled first):
        ``compile(fn, cache)`` returns the dispatcher, ``cache`` whether a disk cache applies
        (:func:`helper`, :func:`occasional` and :func:`loop` take it so).
    module : str or None
        The method's module (None: compiled without a disk cache).
    name : str
        The method's name within it (a class's qualified name).

    Returns
    -------
    dict
        key -> compiled function.
    """
    source = getattr(sys.modules.get(module), "__file__", None)
    cached = CACHE and source is not None and os.path.isfile(source)
    tag = re.sub(r"\W", "_", f"{module}.{name}")
    if cached:
        tag = f"{tag}_{sources_digest()[:12]}"
    # a cached kernel's environment is rebuilt by importing its module by this name: one that is
    # always importable (a method's own module may not be, by name)
    globals_ = dict(namespace, __name__=__name__, __kernel_module__=module)
    exec(compile(template.format(tag=tag), source if cached else f"<{name} loops>", "exec"), globals_)
    made = {}
    for key, make in compilers:
        made[key] = globals_[f"{key}_{tag}"] = make(globals_[f"{key}_{tag}"], cached)
    return made


def static_size(n):
    """A tuple whose *type* carries ``n``: pass it to a kernel, and ``len()`` of it there is a
    compile-time constant (module docstring)."""
    return (0,) * int(n)


@loop
def _smallest(x):
    """The smallest kernel (:func:`warm_up`)."""
    x[0] = 0.0


def warm_up():
    """Set numba's code generator up in this process now, not at the first kernel called.

    The first compiled function a process loads makes numba load its typing and lowering
    registries (about half a second, most of a sweep worker's first point); loading this one-line
    kernel does it. The local sweep's workers are forked from a process that has called this
    (:mod:`huntcrossley.sweep.workers`), so that they start with it done.
    """
    import numpy as np

    _smallest(np.zeros(1))
