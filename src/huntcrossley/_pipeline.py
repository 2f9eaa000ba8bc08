"""The compiler every kernel is compiled with (:data:`huntcrossley._compile.PIPELINE`): numba's
nopython pipeline with two changes, both for a first compile's sake; the kernels compute the same
(what LLVM may inline from one kernel into another changes: "What that gives up", below).

The inliner. numba's pass that inlines ``inline="always"`` functions translates the callee afresh
at every call site, then deep-copies that translation twice before splicing it in, block by block,
and each block's copy copies the callee's whole scope again: the copies grow with the square of a
helper's size, and they cost a quarter to a third of a first compile here. (numba issue 8989,
https://github.com/numba/numba/issues/8989, reported inlining's copies dominating compile time; its
redundant copy was removed, these two remain.) The translation is the call site's own, so the
copies protect nothing; the swapped pass splices it in uncopied, as numba-cuda's open pull request
689 (https://github.com/NVIDIA/numba-cuda/pull/689) proposes. ``tests/test_compile.py`` compares a
kernel with numba's own pipeline; ``benchmarks/compile_time.py`` times the first compile. The pass
is registered as ``huntcrossley_inline_inlinables``, the name numba's debugging options and pass
timings show.

Calls between cached kernels. numba links a callee's whole compiled module into every caller
(``CPUCodeLibrary.add_linking_library``), so that LLVM may inline it, and then optimises the
caller's module and turns it into machine code with all of it, the callee's own callees included:
a record's loop that calls its one-sample loop, which calls the estimator's start, had LLVM
optimise and emit the start three times, and most of what LLVM optimised in a first
``huntcrossley reproduce`` was such copies. Here a kernel's call to a cached kernel (a
:func:`~huntcrossley._compile.loop` or :func:`~huntcrossley._compile.occasional` with a disk cache;
helpers are inlined into their callers) is left to the JIT's linker: numba compiles (or loads) the
callee to type the call, so it is in this process's JIT already, and the caller's code calls its
symbol. Two things make that hold in the next process, which loads the caller from the disk cache:

- the caller's cache entry carries a step numba runs before it loads a cached kernel
  (``reload_init``), one per callee, that loads or compiles the callee first
  (:class:`LoadCallee`); where it cannot (:class:`StaleCallee`), the caller's entry is not used
  and the caller is compiled afresh, with a warning;
- a cached kernel's symbol is the same in every process: numba names a kernel with a count of the
  functions this process compiled (``FunctionIdentity.unique_id``), here replaced by a digest of
  the kernel's module and name (:func:`stable_uid`), so that a callee compiled afresh (its cache
  entry gone) defines the symbol its callers' code calls. The symbol does not change with the
  callee's code: a callee whose return type changed since its caller was compiled is refused with
  an error, and one whose cache entry carries another symbol (written by numba's own pipeline, or
  by the module under another name) is given the caller's as a second name (:class:`LoadCallee`).

What that gives up: LLVM can no longer inline a called loop or occasional function into its
caller. Neither is meant to be inlined (a loop calls another once per sample at most, an occasional
function runs now and then); ``huntcrossley bench``'s batch rows time the record loops that call
them. A numba function of a user's own that calls a kernel links it as numba does, and inherits the
steps that load the kernel's callees; its own cache entry is the user's, which
:func:`huntcrossley._compile.refresh_cache` does not drop when the package changes.

The pieces used are numba's without public names: the pass, its worker and the pipeline's builder,
the cache's reload steps and a code library's linking hook (their signatures checked on import,
:data:`SIGNATURES`), the compiler state's ``func_id`` and ``library``, and a library's
``_reload_init`` (without it, a kernel links its callees as numba does). Where the signatures are
otherwise, :func:`build` returns None and the kernels compile with numba's own pipeline (slower
to compile, the same kernels), with a warning; ``tests/test_compile.py`` fails on such a release so
that it is noticed. Should a release hand the inliner a translation it has spliced before (a cache
of callees' translations), that call site is inlined by numba's own copying path, with a warning.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import importlib
import re
import threading
import warnings
import weakref

__all__ = ["LoadCallee", "Registered", "StaleCallee", "build", "register", "restore", "stable_uid"]

#: the signatures of numba's private pieces the inliner and the calls through the linker rely on
#: (module docstring)
SIGNATURES = {
    "InlineInlinables._do_work": "(self, state, work_list, block, i, expr, inline_worker)",
    "InlineWorker.__init__": ("(self, typingctx=None, targetctx=None, locals=None, pipeline=None, "
                              "flags=None, validator=<function callee_ir_validator>, "
                              "typemap=None, calltypes=None)"),
    "InlineWorker.inline_function": "(self, caller_ir, block, i, function, arg_typs=None)",
    "InlineWorker.inline_ir": ("(self, caller_ir, block, i, callee_ir, callee_freevars, "
                               "arg_typs=None)"),
    "InlineWorker.run_untyped_passes": "(self, func, enable_ssa=False)",
    # what a call through the JIT's linker relies on: the cache's reload steps, the linking hook
    "CompileResult._rebuild": ("(target_context, libdata, fndesc, env, signature, objectmode, "
                               "lifted, typeann, reload_init, referenced_envs)"),
    "CPUCodeLibrary.add_linking_library": "(self, library)",
}


def _signature(fn):
    import inspect

    return re.sub(r"<function (\w+) at 0x[0-9a-f]+>", r"<function \1>", str(inspect.signature(fn)))


def build():
    """The ``pipeline_class`` of every kernel: numba's nopython compiler with the pass that inlines
    ``inline="always"`` functions swapped for one whose worker splices each callee in uncopied
    (module docstring, "The inliner"; the class's ``worker`` is that worker's class), and the
    calls to cached kernels left to the JIT's linker ("Calls between cached kernels"). None, with
    a warning, where this numba's inliner is not as expected."""
    try:
        from numba.core import compiler
        from numba.core.codegen import CPUCodeLibrary
        from numba.core.compiler_machinery import register_pass
        from numba.core.inline_closurecall import InlineWorker
        from numba.core.untyped_passes import InlineInlinables

        pieces = {"InlineInlinables._do_work": InlineInlinables._do_work,
                  **{f"InlineWorker.{k}": getattr(InlineWorker, k) for k in
                     ("__init__", "inline_function", "inline_ir", "run_untyped_passes")},
                  "CompileResult._rebuild": compiler.CompileResult._rebuild,
                  "CPUCodeLibrary.add_linking_library": CPUCodeLibrary.add_linking_library}
        differ = [k for k, fn in pieces.items() if _signature(fn) != SIGNATURES[k]]
        if differ:
            raise LookupError(f"{', '.join(differ)} not as expected")
    except Exception as exc:  # a numba release whose inliner is built otherwise
        warnings.warn(f"huntcrossley: numba's inliner is not as expected ({exc}); the kernels "
                      "compile with numba's own (a slower first compile, the same kernels)",
                      stacklevel=2)
        return None

    handed = weakref.WeakSet()  # every translation spliced in uncopied, to tell one reused

    def swapped(pm):
        pm.passes = [(SplicingInliner if cls is InlineInlinables else cls, why)
                     for cls, why in pm.passes]
        pm._finalized = False
        pm.finalize()
        return pm

    class SplicingWorker(InlineWorker):
        """numba's inline worker, splicing each callee's fresh translation in uncopied."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            # a callee's own helpers are inlined so too
            self._compiler_pipeline = lambda state: swapped(
                compiler.DefaultPassBuilder.define_untyped_pipeline(state))

        def inline_function(self, caller_ir, block, i, function, arg_typs=None):
            """numba's, less the copies: ``run_untyped_passes`` translates ``function`` afresh
            for this call site, so no one else holds the blocks spliced in (the first item
            returned is that translation, spliced, not an unmutated copy)."""
            callee_ir = self.run_untyped_passes(function)
            blocks = []  # those to splice uncopied: none of a translation used before
            if callee_ir in handed:  # not fresh after all: numba's copying path
                warnings.warn("huntcrossley: numba handed its inliner a translation used before; "
                              "inlining it with numba's copies", stacklevel=2)
            else:
                handed.add(callee_ir)
                blocks = list(callee_ir.blocks.values())
            for b in blocks:  # copy.deepcopy asks the instance: each block copies as itself
                b.__deepcopy__ = lambda memo, b=b: b
            try:
                return self.inline_ir(caller_ir, block, i, callee_ir,
                                      function.__code__.co_freevars, arg_typs=arg_typs)
            finally:
                for b in blocks:
                    b.__dict__.pop("__deepcopy__", None)

    @register_pass(mutates_CFG=True, analysis_only=False)
    class SplicingInliner(InlineInlinables):
        """numba's ``InlineInlinables``, its call sites inlined by :class:`SplicingWorker`."""

        _name = "huntcrossley_inline_inlinables"

        def _do_work(self, state, work_list, block, i, expr, inline_worker):
            worker = getattr(inline_worker, "splicing", None)
            if worker is None:  # one per run of the pass, as numba's own worker
                worker = inline_worker.splicing = SplicingWorker(
                    inline_worker.typingctx, inline_worker.targetctx, inline_worker.locals,
                    inline_worker.pipeline, inline_worker.flags, inline_worker.validator)
            return super()._do_work(state, work_list, block, i, expr, worker)

    class Compiler(compiler.CompilerBase):
        """numba's compiler (``numba.core.compiler.Compiler``) with the splicing inliner, calling
        cached kernels through the JIT's linker."""

        worker = SplicingWorker

        def define_pipelines(self):
            if self.state.flags.force_pyobject:  # numba's object mode, as numba's own compiler
                return [compiler.DefaultPassBuilder.define_objectmode_pipeline(self.state)]
            _prepare(self.state)
            return [swapped(compiler.DefaultPassBuilder.define_nopython_pipeline(self.state))]

    return Compiler


#: every cached kernel of this process by (its source file, its qualified name): numba's cache
#: key, which a script's kernels keep where their module is ``__main__`` in one process and
#: ``__mp_main__`` in a worker
_KERNELS = {}
#: a compiled library of a cached kernel -> the step that loads it (:class:`LoadCallee`)
_CALLEES = weakref.WeakKeyDictionary()
#: a cached kernel's symbol -> the step that loads it (for libraries that lost their steps)
_SYMBOLS = {}
#: the cached kernels this thread is compiling, innermost last (:class:`Registered`: their stable
#: uid applies to these compiles only, not to another dispatcher of the same function)
_LOCAL = threading.local()


def stable_uid(module, qualname):
    """The number in a cached kernel's symbol (module docstring): a digest of its module and name,
    the same in every process, where numba counts the functions this process compiled."""
    return int(hashlib.sha256(f"{module}:{qualname}".encode()).hexdigest()[:15], 16)


class StaleCallee(RuntimeError):
    """A cached caller's step cannot load its callee as the caller was compiled against it: the
    caller's cache entry is not used (:func:`huntcrossley._compile._in_turn` compiles it afresh)."""


@dataclasses.dataclass(frozen=True)
class LoadCallee:
    """The step a caller's cache entry runs before the caller is loaded (numba's ``reload_init``):
    load or compile one callee, a cached kernel, into this process (module docstring).

    Attributes
    ----------
    module : str
        The module that defines the callee (imported if this process has not yet).
    filename, qualname : str
        The callee's source file and qualified name (numba's cache key).
    argtypes : tuple
        The numba types the caller calls it with.
    restype : numba type
        What the callee returns to the caller: a callee compiled since with another return type
        (another version of its source) is refused, where the call would corrupt memory.
    symbol : str
        The callee's symbol the caller's code calls. Should the callee's cache entry have been
        written under another (by numba's own pipeline, or from a module under another name), that
        symbol is made a name of the callee's code: without it the JIT could not resolve the
        call, which aborts the process.
    """

    module: str
    filename: str
    qualname: str
    argtypes: tuple
    restype: object
    symbol: str

    def __call__(self):
        import llvmlite.binding as ll

        key = (self.filename, self.qualname)
        dispatcher = _KERNELS.get(key)
        if dispatcher is None:
            importlib.import_module(self.module)
            dispatcher = _KERNELS.get(key)
        if dispatcher is None:  # without it, the JIT could not resolve the caller's call
            raise StaleCallee(f"huntcrossley: a cached kernel calls {self.module}.{self.qualname}, "
                              "which this process does not define")
        dispatcher.compile(self.argtypes)
        found = dispatcher.overloads[self.argtypes]
        if found.signature.return_type != self.restype:
            raise StaleCallee(f"huntcrossley: a cached kernel was compiled against another version "
                              f"of {self.module}.{self.qualname}")
        if found.fndesc.mangled_name != self.symbol:
            address = found.library.get_pointer_to_function(found.fndesc.mangled_name)
            if not address:  # a call to nowhere would crash the process
                raise StaleCallee(f"huntcrossley: the cached {self.module}.{self.qualname} defines "
                                  "no code to call")
            ll.add_symbol(self.symbol, address)


class Registered:
    """What :func:`register` gives a cached kernel's compile: :meth:`compiling` around it,
    :meth:`compiled` after it."""

    def __init__(self, dispatcher, module):
        self.dispatcher, self.module = dispatcher, module
        self.key = (dispatcher.py_func.__code__.co_filename, dispatcher.py_func.__qualname__)
        self.uid = stable_uid(module, dispatcher.py_func.__qualname__)

    @contextlib.contextmanager
    def compiling(self):
        """This thread's compiles of the kernel's function take its stable uid meanwhile."""
        active = _LOCAL.__dict__.setdefault("active", [])
        active.append(self)
        try:
            yield
        finally:
            active.pop()

    def compiled(self, argtypes):
        """Note a specialisation the kernel compiled or loaded: callers call it through the linker
        from now on, and a library loaded from the cache gets its steps back (a user's function
        that links it inherits them, as from one compiled in this process)."""
        found = self.dispatcher.overloads.get(tuple(argtypes))
        if found is None:
            return
        restore(found)
        load = LoadCallee(self.module, *self.key, tuple(argtypes), found.signature.return_type,
                          found.fndesc.mangled_name)
        _CALLEES[found.library] = load
        _SYMBOLS[load.symbol] = load


def restore(found):
    """Give a library loaded from the disk cache the steps its cache entry ran (numba's rebuilt
    library starts without them)."""
    found.library._reload_init.update(found.reload_init or ())


def register(dispatcher, module):
    """Have the kernels call the cached kernel ``dispatcher`` (defined in ``module``) through the
    JIT's linker, under a symbol that is the same in every process (module docstring).

    Returns a :class:`Registered`; None where this process has a cached kernel of that file and
    name already (a module reloaded): that one's compiles keep numba's count, and its callers link
    it as numba does.
    """
    registered = Registered(dispatcher, module)
    if registered.key in _KERNELS:
        return None
    _KERNELS[registered.key] = dispatcher
    return registered


def _prepare(state):
    """Before a kernel's passes run: its stable uid, if it is a cached kernel's own compile, and
    its code library's calls to cached kernels left to the JIT's linker (module docstring)."""
    own = [r for r in getattr(_LOCAL, "active", ()) if r.dispatcher.py_func is state.func_id.func]
    if own:
        state.func_id.unique_id = own[-1].uid
        state.func_id.unique_name = f"{state.func_id.func_qualname}${own[-1].uid}"
    if state.library is None:  # as numba's lowering would create it
        state.library = state.targetctx.codegen().create_library(state.func_id.func_qualname)
        state.library.enable_object_caching()
    library = state.library
    if not isinstance(getattr(library, "_reload_init", None), set):  # not numba's library as known
        _warn_once()
        return
    link = library.add_linking_library

    def add_linking_library(callee):
        load = _CALLEES.get(callee)
        if load is None:  # numba's own code, or a kernel without a disk cache: linked
            # with a step for each cached kernel it calls, should it have lost its own (a
            # dispatcher other than the registered one loaded it)
            library._reload_init.update(_SYMBOLS[f.name] for f in callee._get_module_for_linking().functions
                                        if f.is_declaration and f.name in _SYMBOLS)
            return link(callee)
        callee._ensure_finalized()  # in this process's JIT, where the call resolves
        library._reload_init.add(load)
        return None

    library.add_linking_library = add_linking_library


@functools.cache
def _warn_once():
    warnings.warn("huntcrossley: numba's code library is not as expected; kernels link the kernels "
                  "they call as numba does (a slower first compile, the same kernels)", stacklevel=3)
