"""The one compilation path: what it relies on in numba, and a cache that never runs stale code."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from huntcrossley._compile import helper, loop, occasional, static_size

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "huntcrossley"


@loop
def _sum_rows(a, out):
    for i in range(a.shape[0]):
        acc = 0.0
        for j in range(a.shape[1]):
            acc += a[i, j]
        out[i] = acc


@loop
def _length(size):
    return len(size)


def uncached(dispatcher):
    """The same function compiled with the same options, minus the disk cache (numba does not
    show the LLVM of cached code)."""
    from numba import njit

    options = {k: v for k, v in dispatcher.targetoptions.items() if k not in ("cache", "nopython")}
    return njit(**options)(dispatcher.py_func)


def test_loops_compile_without_reference_counting():
    # the kernels rely on numba's _nrt=False: no atomic increments and decrements of the arrays'
    # reference counts. If a numba release drops the option, this fails instead of the kernels
    # silently slowing down.
    a = np.arange(6.0).reshape(2, 3)
    out = np.empty(2)
    _sum_rows(a, out)
    np.testing.assert_array_equal(out, a.sum(axis=1))
    fresh = uncached(_sum_rows)
    fresh(a, out)
    ir = "\n".join(fresh.inspect_llvm().values())
    assert "NRT_incref" not in ir and "NRT_decref" not in ir
    # and the same function compiled the ordinary way does count references
    from numba import njit

    counted = njit(_sum_rows.py_func)
    counted(a, out)
    assert "NRT_decref" in "\n".join(counted.inspect_llvm().values())


def test_static_size_is_a_compile_time_constant():
    # the linear estimators get their parameter count as the length of a tuple type, so that each
    # size compiles with constant loop bounds: len() of such a tuple must fold to a constant
    assert _length(static_size(6)) == 6 and _length(static_size(3)) == 3
    fresh = uncached(_length)
    fresh(static_size(6)), fresh(static_size(3))
    assert len(fresh.signatures) == 2  # one specialisation per size
    for sig in fresh.signatures:
        size = len(sig[0])
        # the result is stored as a literal, not read from the tuple at run time
        assert f"store i64 {size}, ptr %retptr" in fresh.inspect_llvm(sig)


def test_helpers_inline_into_loops():
    @helper
    def twice(x):
        return 2.0 * x

    assert twice.targetoptions["inline"] == "always"
    assert twice.targetoptions["error_model"] == "numpy"
    assert _sum_rows.targetoptions["_nrt"] is False


@helper
def _scaled(x, k):
    return k * x if x > 0.0 else -x


@helper
def _twice_scaled(x, k):
    y = _scaled(x, k)
    return y + _scaled(y - 1.0, k)


def _nested(a, out):
    for i in range(a.shape[0]):
        out[i] = _twice_scaled(a[i], 3.0) if i % 2 else _scaled(a[i], 0.5)


def test_the_kernels_inline_through_the_splicing_inliner_to_the_same_results(monkeypatch):
    """Every kernel compiles through the package's pipeline, whose inliner splices each callee's
    own translation in uncopied (``_compile`` module docstring, "The inliner"): nested helpers
    inlined at each call site (four here: two direct, two within the outer helper), the blocks
    spliced in the very ones translated, none left marked, and the same numbers as numba's own
    pipeline. On a numba release whose inliner is built otherwise PIPELINE is None: this fails,
    so that it is noticed."""
    from numba import njit

    from huntcrossley import _compile

    assert _compile.PIPELINE is not None
    assert _sum_rows._compiler.pipeline_class is _compile.PIPELINE
    worker = _compile.PIPELINE.worker
    translated, spliced = {}, []
    run_untyped_passes, inline_ir = worker.run_untyped_passes, worker.inline_ir

    def translate(self, func, enable_ssa=False):
        ir = run_untyped_passes(self, func, enable_ssa)
        translated[func.__name__] = translated.get(func.__name__, []) + list(ir.blocks.values())
        return ir

    def splice(self, *args, **kwargs):
        got = inline_ir(self, *args, **kwargs)
        spliced.extend(b for _, b in got[3][1:])  # the first is the caller's block split off
        return got

    monkeypatch.setattr(worker, "run_untyped_passes", translate)
    monkeypatch.setattr(worker, "inline_ir", splice)
    a = np.linspace(-2.0, 2.0, 41)
    ours, numbas = np.empty_like(a), np.empty_like(a)
    loop(_nested, cache=False)(a, ours)
    njit(error_model="numpy")(_nested)(a, numbas)  # numba's own pipeline and inliner
    assert sorted(len(v) > 0 and k for k, v in translated.items()) == ["_scaled", "_twice_scaled"]
    fresh = {id(b) for blocks in translated.values() for b in blocks}
    assert spliced and all(id(b) in fresh for b in spliced)  # not copies
    assert not any("__deepcopy__" in vars(b) for blocks in translated.values() for b in blocks)

    def scaled(x, k):
        return k * x if x > 0.0 else -x

    expected = [scaled(x, 3.0) + scaled(scaled(x, 3.0) - 1.0, 3.0) if i % 2 else scaled(x, 0.5)
                for i, x in enumerate(a)]
    np.testing.assert_array_equal(ours, numbas)
    np.testing.assert_array_equal(ours, expected)


def _weighted(a, n, flag):
    return a[0] * n + (1.0 if flag else 0.0)


def _calls_with_constants(a):
    return _one_for_all(a, 50, False) + _one_for_all(a, 40, True)


_one_for_all = occasional(_weighted, cache=False)


def test_an_occasional_function_compiles_once_for_callers_passing_different_constants():
    """Constants passed from compiled code (50 and 40, False and True) are typed as a plain
    integer and bool: one compiled copy, not one per value (``_compile`` module docstring)."""
    a = np.array([2.0])
    assert loop(_calls_with_constants, cache=False)(a) == 2.0 * 50 + 2.0 * 40 + 1.0
    assert [tuple(str(t) for t in sig[1:]) for sig in _one_for_all.signatures] == [("int64", "bool")]


STALE_PROBE = """
from huntcrossley.estimators import make
est = make("chebyshev_rls", terms=2)
est.theta = [1.0, 0.0, 0.0, 0.0]
print(est.predict(0.05, 0.0))
"""


@pytest.mark.parametrize("cache_dir", [False, True])
def test_a_changed_helper_is_recompiled(tmp_path, cache_dir):
    # the linear estimators' loops (estimators/linear.py) inline the regressor of model/chebyshev.py:
    # change it in a copy of the package and the loops must pick it up, whether numba caches
    # next to the sources or under NUMBA_CACHE_DIR (numba's own cache key sees only linear.py)
    pkg = tmp_path / "site" / "huntcrossley"
    shutil.copytree(PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "site"))
    env.pop("NUMBA_CACHE_DIR", None)  # next to the sources means: numba's default, whatever the caller set
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")

    def probe():
        out = subprocess.run([sys.executable, "-c", textwrap.dedent(STALE_PROBE)], env=env,
                             capture_output=True, text=True, check=True)
        return float(out.stdout.split()[-1])

    assert probe() == 1.0  # theta_0 T_0, T_0 = 1
    cached = list((tmp_path / "cache").rglob("*.nbi")) if cache_dir else list(pkg.rglob("*.nbi"))
    assert cached, "the kernels should have been cached"
    basis = pkg / "model" / "chebyshev.py"
    source = basis.read_text()
    changed = source.replace("    out[0] = 1.0\n", "    out[0] = 2.0\n")
    assert changed != source
    basis.write_text(changed)
    assert probe() == 2.0


def test_warm_up_sets_numba_up_in_a_fresh_process():
    """warm_up (run by the sweep workers' forkserver) loads numba's lowering registries, which a
    process otherwise loads at its first compiled call: afterwards they are in place."""
    code = ("import sys\n"
            "from huntcrossley import _compile\n"
            "before = 'numba.np.arraymath' in sys.modules\n"
            "_compile.warm_up()\n"
            "print(before, 'numba.np.arraymath' in sys.modules, len(_compile._smallest.signatures))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "True", "1"]


NO_LOCATORS = """
import warnings
from numba.core import caching
del caching.CacheImpl._locator_classes  # as if a numba release had renamed it
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from huntcrossley import _compile
print(_compile.CACHE, any("cache locators" in str(w.message) for w in caught))
_compile.warm_up()
print(len(_compile._smallest.signatures))
"""

NO_NRT = """
import warnings
import numba
original = numba.njit
def njit(*args, **options):  # as if a numba release refused the option
    if "_nrt" in options:
        raise KeyError("_nrt")
    return original(*args, **options)
numba.njit = njit
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from huntcrossley import _compile
print(_compile.NO_REFCOUNT == {}, any("_nrt" in str(w.message) for w in caught))
_compile.warm_up()
print(len(_compile._smallest.signatures))
"""


NO_INLINER = """
import warnings
import numba.core.untyped_passes as passes
def _do_work(self, state, work_list, block, i, expr, inline_worker, *, more):
    raise AssertionError("called")
passes.InlineInlinables._do_work = _do_work  # as if a numba release built its inliner otherwise
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from huntcrossley import _compile
print(_compile.PIPELINE is None, any("inliner" in str(w.message) for w in caught))
_compile.warm_up()
print(len(_compile._smallest.signatures))
"""


@pytest.mark.parametrize("probe", [NO_LOCATORS, NO_NRT, NO_INLINER],
                         ids=["cache-locators", "nrt-option", "inliner"])
def test_a_numba_without_its_private_names_costs_speed_not_the_import(probe):
    """The private numba names the compile path uses: without any of them, the package still
    imports and compiles (without a disk cache, with reference counting, or with numba's own
    inliner), with a warning."""
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == (["False", "True", "1"] if probe is NO_LOCATORS else
                                ["True", "True", "1"])


FIRST_USE = """
import numpy as np
from huntcrossley import _compile
from huntcrossley.model.law import hc_force_array
def fill(x):
    x[0] = 1.0
_compile.loop(fill, cache=False)(np.zeros(1))  # compiled in every session: no notice
_compile.warm_up()
out = np.empty(2)
hc_force_array(np.full(2, 0.01), np.zeros(2), 100.0, 0.0, 2.0, False, out)
print(out[0])
"""


def test_a_first_compile_says_so_once_and_a_cached_run_says_nothing(tmp_path):
    """Two small cached kernels on an empty cache: one notice on stderr; the same again on the
    cache they filled: none (numba sends ``numba:compile`` only when it compiles), although an
    uncached kernel compiles in both runs."""
    from huntcrossley._compile import NOTICE

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def run():
        r = subprocess.run([sys.executable, "-c", FIRST_USE], capture_output=True, text=True,
                           env=env, timeout=600)
        assert r.returncode == 0, r.stderr
        assert float(r.stdout) == pytest.approx(100.0 * 0.01**2, rel=1e-15)  # K d^n
        return r.stderr.count(NOTICE)

    assert run() == 1
    assert list((tmp_path / "cache").rglob("*.nbi")), "the kernels should have been cached"
    assert run() == 0


def test_the_notice_interrupting_a_progress_line_gets_a_line_of_its_own():
    """A notice printed while a command's progress line is open ends that line first and begins
    it again after, so neither lands inside the other."""
    import io

    from huntcrossley import _progress

    out = io.StringIO()
    _progress.start(out, "[2/6] Table I ...")
    _progress.notice("huntcrossley: compiling", out)
    _progress.finish(out, " 12.3 s")
    _progress.notice("later", out)  # no line open: printed as it is
    assert out.getvalue().splitlines() == ["[2/6] Table I ...", "huntcrossley: compiling",
                                           "[2/6] Table I ... 12.3 s", "later"]


def test_compiled_views_are_the_python_views():
    """The compiled unpack lays each field at the offset the Python one slices it from: the same
    numbers, shapes and memory, for vectors, matrices grouped into blocks and a symbolic size."""
    from numba import njit

    from huntcrossley._state import Layout

    layout = Layout("ProbeState", __name__, a=(3,), M=(2, "p"), b=("p",), N=(4, "p"), s=(1,),
                    W=(2, 3), scratch=("W", "s"), bookkeeping=("b",), settings=("dt", "mu"))
    unpack = layout.unpack

    @njit
    def views(buf, p):
        return unpack(buf, p)

    state = layout.allocate(p=5)
    buf = state.buffer
    buf[:] = np.arange(buf.size)
    state.configure(dt=0.25, mu=7.0)
    compiled, settings = views(buf, 5)
    assert tuple(settings) == (0.25, 7.0)
    for name, got, want in zip(layout.fields, compiled, state.views, strict=True):
        assert got.shape == want.shape and got.flags.c_contiguous, name
        np.testing.assert_array_equal(got, want)
        assert np.shares_memory(got, buf) and got.ctypes.data == want.ctypes.data, name
    assert buf.size == 3 + 2 * 5 + 5 + 4 * 5 + 1 + 2 * 3 + 2
    with pytest.raises(ValueError, match="shorter than its layout"):
        views(buf[:-1].copy(), 5)


NO_ARRAY_INTERNALS = """
import warnings
import numba.np.arrayobj as arrayobj
kept = arrayobj.populate_array
del arrayobj.populate_array  # as if a numba release had moved it (numba's own slicing needs it back)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from huntcrossley import _state
arrayobj.populate_array = kept
print(_state._INTERNALS is None, any("array internals" in str(w.message) for w in caught))
import numpy as np
from numba import njit
layout = _state.Layout("P", "p", x=(2,), M=(2, 2))
unpack = layout.unpack
@njit
def corner(buf):
    s, g = unpack(buf)
    return s.M[1, 1]
print(corner(np.arange(layout.size(), dtype=float)))
"""


def test_a_numba_without_its_array_internals_unpacks_by_slicing():
    r = subprocess.run([sys.executable, "-c", NO_ARRAY_INTERNALS], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True", "5.0"]  # x = [0, 1], M = [[2, 3], [4, 5]]


#: a script's first lines: the names of the kernels numba compiles, in ``compiled``
COUNT_COMPILES = """
from numba.core import event
compiled = []
class Count(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__name__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Count())
"""

CONTRACT_USE = COUNT_COMPILES + """
import importlib.util, sys
spec = importlib.util.spec_from_file_location(sys.argv[2], sys.argv[1])
module = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = module
spec.loader.exec_module(module)
from huntcrossley.estimators import make
for name in ("bayes", "known_exponent"):
    est = make(name)
    est.update(0.05, 0.01, 1.0)
    est.run([0.05, 0.051], [0.01, 0.01], [1.0, 1.01])
    print(name, est.counts["used"])
print(" ".join(compiled) or "-")
"""


def test_a_contract_estimators_loops_load_from_the_disk_cache_in_the_next_process(tmp_path):
    """bayes (built in) and the example (a user's file, loaded under a module name of its own):
    their generated loops compile in the first process and load in the next; the same file
    loaded under another module name compiles its own and does not load the other's."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    example = str(PACKAGE.parents[1] / "examples" / "custom_estimator.py")

    def run(module_name):
        r = subprocess.run([sys.executable, "-c", CONTRACT_USE, example, module_name],
                           capture_output=True, text=True, env=env, timeout=900)
        assert r.returncode == 0, r.stderr
        lines = r.stdout.split("\n")
        assert lines[:2] == ["bayes 3", "known_exponent 3"]
        return lines[2].split()

    first = run("user_estimators")
    assert {"step_huntcrossley_estimators_bayes_Bayes", "run_user_estimators_KnownExponent"} <= {
        name.rsplit("_", 1)[0] for name in first}
    assert run("user_estimators") == ["-"]  # nothing compiled: every loop loaded
    other = {name.rsplit("_", 1)[0] for name in run("other_name")}
    assert "step_other_name_KnownExponent" in other
    assert not any("Bayes" in name for name in other)


TELEOP_USE = COUNT_COMPILES + """
import sys
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.setup import TELEOP
for name in sys.argv[1].split(","):
    print(len(simulate_teleop(TELEOP.with_(estimator=name, duration=0.05), monitor=False).t))
print(" ".join(sorted(set(compiled))) or "-")
"""


def test_the_teleoperators_loop_with_an_estimator_loads_from_the_disk_cache_in_the_next_process():
    """With a registered estimator on the follower the loop is generated for its steps and cached:
    the next process compiles no loop (the first, run in the kernels' default cache, compiles only
    what that cache lacks), also for another estimator that steps with the same kernels
    (chebyshev_rls, chebyshev_kf's: the loop is named after the class that owns them)."""

    def run(names):
        r = subprocess.run([sys.executable, "-c", TELEOP_USE, names], capture_output=True,
                           text=True, timeout=900)
        assert r.returncode == 0, r.stderr
        lines = r.stdout.split("\n")
        assert lines[:2] == ["50", "50"]
        return lines[2]

    run("chebyshev_kf,lm")
    assert run("chebyshev_rls,lm") == "-"


EMPTY_PROBE = """
import tempfile
from pathlib import Path
from huntcrossley import _compile
from huntcrossley.report import reproduce
empty = _compile.cache_is_empty()
with tempfile.TemporaryDirectory() as scratch:
    ahead = reproduce._compile_ahead(True, Path(scratch) / "turns")
    print(empty, ahead is not None)
    if ahead is not None:
        reproduce._stop(ahead)
        assert ahead.returncode is not None and _compile._TURNS is None
"""

TAKE_TURNS = """
import sys, time
from pathlib import Path
import numpy as np
from numba.core import event
from huntcrossley import _compile
from huntcrossley.model.law import hc_force_array
compiled = []
class Count(event.Listener):
    def on_start(self, ev):
        if ev.data["dispatcher"] is hc_force_array:
            compiled.append(1)
    def on_end(self, ev):
        pass
event.register("numba:compile", Count())
_compile.take_turns(sys.argv[1])
me, other = Path(sys.argv[2]), Path(sys.argv[3])
me.touch()
while not other.exists():  # both imported: the two first calls come together
    time.sleep(0.001)
out = np.empty(2)
hc_force_array(np.full(2, 0.01), np.zeros(2), 100.0, 0.0, 2.0, False, out)
print(len(compiled), out[0])
"""


TURNS_KERNELS = """
from huntcrossley._compile import loop


@loop
def x(a):
    a[0] += 1.0


@loop
def y(a):
    x(a)
"""

THREADS_TAKING_TURNS = """
import faulthandler, sys, threading, time
import numpy as np
from numba.core.compiler_lock import global_compiler_lock
from huntcrossley import _compile
sys.path.insert(0, sys.argv[1])
import turns_kernels as k
_compile.take_turns(sys.argv[2])
faulthandler.dump_traceback_later(120, exit=True)
global_compiler_lock.acquire()  # this thread compiling y, which holds numba's lock, ...
a = np.zeros(1)
first = threading.Thread(target=lambda: k.x(a))  # ... while another calls x first
first.start()
time.sleep(0.5)
k.y(a)  # y's typing compiles x
global_compiler_lock.release()
first.join(120)
print(first.is_alive(), a[0])
"""


@pytest.mark.skipif(sys.platform == "win32", reason="turns are taken with fcntl")
def test_threads_taking_turns_do_not_wait_on_each_other(tmp_path):
    """A thread that calls a kernel first while another, holding numba's compiler lock, compiles
    a kernel that calls it: the turns are taken after numba's lock, so both finish."""
    (tmp_path / "turns_kernels.py").write_text(TURNS_KERNELS)
    (tmp_path / "turns").mkdir()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-c", THREADS_TAKING_TURNS, str(tmp_path), str(tmp_path / "turns")],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "2.0"]


@pytest.mark.skipif(sys.platform == "win32", reason="turns are taken with fcntl")
def test_two_processes_taking_turns_compile_a_kernel_once(tmp_path):
    """Two processes calling a cached kernel at the same moment on an empty cache, taking turns:
    one compiles it, the other waits and loads it from the cache (without turns both compile it,
    as a first run and its compile-ahead process did; not asserted: that depends on timing)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    (tmp_path / "turns").mkdir()
    ready = [tmp_path / "a", tmp_path / "b"]
    procs = [subprocess.Popen([sys.executable, "-c", TAKE_TURNS, str(tmp_path / "turns"), str(ready[i]),
                               str(ready[1 - i])], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=env) for i in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    assert all(float(o[0].split()[1]) == pytest.approx(100.0 * 0.01**2, rel=1e-15) for o in outs)
    assert sorted(int(o[0].split()[0]) for o in outs) == [0, 1]


def test_a_first_run_is_told_from_the_cache_and_compiles_ahead_only_then(tmp_path):
    """``cache_is_empty`` on an empty ``NUMBA_CACHE_DIR``: True, and reproduce's compile-ahead
    process starts (on two or more cores); once a kernel is cached (the notice test's two): False,
    and no process starts."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def probe():
        r = subprocess.run([sys.executable, "-c", EMPTY_PROBE], capture_output=True, text=True,
                           env=env, timeout=600)
        assert r.returncode == 0, r.stderr
        return r.stdout.split()

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert probe() == ["True", str(cores >= 2)]
    r = subprocess.run([sys.executable, "-c", FIRST_USE], capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    assert probe() == ["False", "False"]


CALLS_MODULE = """
from numba import njit

from huntcrossley._compile import loop, occasional


@occasional
def scaled(x, a):
    for i in range(x.shape[0]):
        x[i] *= a


@loop
def row_sum(row, work):
    for i in range(row.shape[0]):
        work[i] = row[i]
    scaled(work, 2.0)
    acc = 0.0
    for i in range(work.shape[0]):
        acc += work[i] * work[i]
    return acc


@loop
def all_rows(a, work, out):
    for k in range(a.shape[0]):
        out[k] = row_sum(a[k], work)


@njit(cache=True)
def users(a, work, out):  # a numba function of a user's own, calling a kernel
    all_rows(a, work, out)
    return out.sum()
"""

CALLS_PROBE = """
import importlib, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import calls
a, work, out = np.arange(12.0).reshape(3, 4), np.empty(4), np.empty(3)
if sys.argv[2] == "foreign":  # the callee's cache entry written by numba's own pipeline
    from numba import njit
    foreign = njit(cache=True, nogil=True, error_model="numpy", _nrt=False)(calls.row_sum.py_func)
    print(repr(float(foreign(a[0], work))))
    sys.exit()
if sys.argv[2] == "lost":  # as if the callee were no longer defined: its caller's entry unusable
    from huntcrossley import _pipeline
    _pipeline._KERNELS.clear()
if sys.argv[2] == "reload_first":  # the module's second kernels compile and load, not the first
    calls = importlib.reload(calls)
for _ in range(2 if sys.argv[2] == "reload" else 1):
    if sys.argv[2] == "users":
        total = calls.users(a, work, out)
    else:
        calls.all_rows(a, work, out)
        total = out.sum()
    if not calls.row_sum.signatures:  # reloaded: its code is the first module's
        print(repr(float(total)))
        continue
    callee = calls.row_sum.overloads[calls.row_sum.signatures[0]].fndesc.mangled_name
    called = "-"  # how the caller's code holds the callee: "declared" (a call through the linker)
    if calls.all_rows.signatures:  # not where a cached users() carries its code
        caller = calls.all_rows.overloads[calls.all_rows.signatures[0]]
        held = {f.name: f.is_declaration for f in caller.library._final_module.functions}
        steps = any(type(step).__name__ == "LoadCallee" for step in caller.reload_init)
        called = ("declared" if held.get(callee) else "defined" if callee in held else "none") + (
            "+step" if steps else "")
    print(repr(float(total)), callee, called)
    if sys.argv[2] == "reload":
        calls = importlib.reload(calls)  # its kernels again, under the same names
"""


def test_a_kernel_calls_a_cached_kernel_through_the_linker_in_this_process_and_the_next(tmp_path):
    """A loop calling a cached loop (which calls an occasional function) does not carry the
    callee's code (huntcrossley._pipeline, "Calls between cached kernels"); the next process
    loads the caller first and its callee with it, or compiles the callee afresh if its cache
    files are gone, under the same symbol, or loads one written under another symbol (by numba's
    own pipeline); a caller whose callee cannot be loaded is compiled afresh; a user's own cached
    numba function calling the loop loads too; a module reloaded in the same process still
    computes, and its caller loads in the next process. The expected sum is the
    closed form: each row doubled and squared, 4 * sum(k^2 for k < 12) = 2024."""
    (tmp_path / "calls.py").write_text(CALLS_MODULE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def probe(mode, told=None):
        r = subprocess.run([sys.executable, "-c", CALLS_PROBE, str(tmp_path), mode],
                           capture_output=True, text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stderr  # an unresolved symbol would abort the process
        assert told is None or told in r.stderr, r.stderr
        return [line.split() for line in r.stdout.splitlines()]

    [[total, symbol, called]] = probe("all_rows")  # compiled afresh
    assert (float(total), called) == (4.0 * sum(k * k for k in range(12)), "declared+step")
    # loaded, the caller first (a loaded library shows no code of its own: numba keeps none)
    assert probe("all_rows") == [[total, symbol, "none+step"]]
    for cached in (tmp_path / "cache").rglob("calls.row_sum*"):
        cached.unlink()
    assert probe("all_rows") == [[total, symbol, "none+step"]]  # the callee compiled afresh
    # a step that cannot load its callee makes the caller's entry a cache miss: compiled afresh
    assert probe("lost", told="compiling all_rows afresh")[0][0] == total
    assert list((tmp_path / "cache").rglob("calls.row_sum*.nbi"))
    assert probe("users")[0][:2] == [total, symbol]  # compiled afresh
    for cached in [*(tmp_path / "cache").rglob("calls.row_sum*"),
                   *(tmp_path / "cache").rglob("calls.all_rows*")]:
        cached.unlink()
    assert probe("users")[0][:2] == [total, symbol]  # loaded: the kernel it calls with it
    assert [line[0] for line in probe("reload")] == [total, total]
    for cached in (tmp_path / "cache").rglob("calls.row_sum*"):
        cached.unlink()
    assert probe("foreign") == [[repr(4.0 * sum(k * k for k in range(4)))]]
    foreign = probe("all_rows")  # the caller calls the callee under the symbol it was compiled for
    assert foreign[0][0] == total and foreign[0][1] != symbol
    for cached in (tmp_path / "cache").rglob("calls.all_rows*"):
        cached.unlink()
    assert probe("reload_first")[0][0] == total  # the caller compiled by the module's second kernels
    assert probe("all_rows")[0][0] == total  # and loaded with what it calls
