"""How long does compiling take? A first run against the same run warm, each estimator's compile,
and where one estimator's compile time goes, stage by stage.

Every measurement runs in fresh subprocesses on an empty numba cache of its own (a temporary
``NUMBA_CACHE_DIR``), so it reruns the same way however warm the source tree's cache is:

``reproduce``
    ``huntcrossley reproduce --quick`` twice, one after the other on the same empty cache: the
    first compiles, the second loads; reports both wall times and their ratio (``full``: the same
    for the whole ``reproduce``, the README's first command). With ``--runs N``, N such pairs one
    after the other, each on an empty cache of its own: the medians, and the ratios' range (a
    first run varies by several seconds from one to the next on a busy machine).
``estimators``
    for each registered estimator, a fresh process on an empty cache: import, then build it, one
    ``update`` and one ``run`` timed (what bench's compile rows time), then the same again warm;
    reports both and how many specialisations numba compiled.
``stages``
    one estimator (``--estimator``, default ekf) on an empty cache, its compile split by where the
    time goes, exclusive of nested work: numba's passes by name (type inference, IR-level inlining,
    lowering to LLVM IR, ...), LLVM's per-function and whole-module optimisation and its machine
    code generation, and the cache writes (which emit object code once more). Timed through
    numba's own event hooks (``numba.core.event``, ``numba:run_pass``) and by wrapping its code
    library's and cache's methods (names without a public guarantee: a numba release that moves
    them loses that row, not the run).

``suite``
    the README's test command, timed once on an empty cache (a fresh checkout's first run).

Usage: ``python benchmarks/compile_time.py [reproduce] [full] [estimators] [stages] [suite]
[--runs 1] [--estimator ekf] [--json]``; reproduce, estimators and stages by default. On two cores:
``reproduce`` a few minutes, ``full`` about twice that, ``estimators`` about 15 s per estimator,
``stages`` under half a minute, ``suite`` a quarter of an hour. On a loaded machine quote ratios
measured in the same run, not the absolute times.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD_ESTIMATOR = """
import json, sys, time
t0 = time.perf_counter()
from numba.core import event
compiles = []
class Count(event.Listener):
    def on_start(self, ev):
        compiles.append(1)
    def on_end(self, ev):
        pass
event.register("numba:compile", Count())
import huntcrossley.estimators as e
t1 = t2 = time.perf_counter()
est = e.make(sys.argv[1])  # a filter compiles (or loads) its step here
est.update(0.05, 0.01, 1.0)
est.run([0.05], [0.01], [1.0])
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_step_s": t3 - t2, "total_s": t3 - t0,
                  "specialisations": len(compiles)}))
"""


def _env(cache):
    return dict(os.environ, NUMBA_CACHE_DIR=str(cache))


def _run(args, cache, **kw):
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, env=_env(cache), **kw)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"{' '.join(map(str, args))} failed:\n{proc.stderr}")
    return wall, proc


def measure_reproduce(quick=True, runs=1):
    """``reproduce --quick`` (or the whole ``reproduce``) on an empty cache, then again on the
    cache it filled; ``runs`` such pairs, one after the other, each on a cache of its own: the
    medians of the first runs, of the warm runs and of each pair's ratio, and the ratios' range."""
    pairs = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            pair = {}
            for label in ("first", "warm"):
                wall, proc = _run([sys.executable, "-m", "huntcrossley.cli", "reproduce",
                                   *(["--quick"] if quick else []), "--out", str(tmp / label)],
                                  tmp / "cache")
                pair[f"{label}_s"] = wall
                pair[f"{label}_notice"] = [ln for ln in proc.stderr.splitlines() if "compil" in ln]
            pairs.append(pair)
    ratios = [p["first_s"] / p["warm_s"] for p in pairs]
    return {"runs": runs, "first_s": statistics.median(p["first_s"] for p in pairs),
            "warm_s": statistics.median(p["warm_s"] for p in pairs),
            "ratio": statistics.median(ratios), "ratio_range": (min(ratios), max(ratios)),
            "first_notice": all(p["first_notice"] for p in pairs),
            "warm_notice": [ln for p in pairs for ln in p["warm_notice"]]}


def measure_suite():
    """The README's test command, ``python -m pytest -q``, in the repository, on an empty kernel
    cache, as on a fresh checkout (and in CI)."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfE"],
                              cwd=root, capture_output=True, text=True, env=_env(Path(tmp) / "cache"))
        wall = time.perf_counter() - t0
    lines = proc.stdout.strip().splitlines() or ["(no output)"]
    failed = [line.split(" - ")[0] for line in lines if line.startswith(("FAILED ", "ERROR "))]
    return {"wall_s": wall, "summary": lines[-1].strip("= "), "returncode": proc.returncode,
            "failed": failed}


def _names():
    code = "from huntcrossley.estimators import ESTIMATORS; print(' '.join(ESTIMATORS))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.split()


def measure_estimators(names=None):
    """Each estimator's first use on an empty cache, and the same again warm."""
    rows = {}
    for name in names or _names():
        with tempfile.TemporaryDirectory() as cache:
            cold = json.loads(_run([sys.executable, "-c", CHILD_ESTIMATOR, name], cache)[1].stdout)
            warm = json.loads(_run([sys.executable, "-c", CHILD_ESTIMATOR, name], cache)[1].stdout)
        rows[name] = {"first_step_s": cold["first_step_s"], "warm_first_step_s": warm["first_step_s"],
                      "import_s": cold["import_s"], "warm_import_s": warm["import_s"],
                      "specialisations": cold["specialisations"]}
    return rows


# --- stage by stage (run in a child process: ``--child-stages NAME``) -----------------------------

class _Clock:
    """Exclusive time per category: each timed span's time minus the spans nested inside it."""

    def __init__(self):
        self.stack, self.total, self.count = [], {}, {}

    def enter(self, category):
        self.stack.append([category, time.perf_counter(), 0.0])

    def leave(self):
        category, start, nested = self.stack.pop()
        spent = time.perf_counter() - start
        self.total[category] = self.total.get(category, 0.0) + spent - nested
        self.count[category] = self.count.get(category, 0) + 1
        if self.stack:
            self.stack[-1][2] += spent


def _install(clock):
    from numba.core import event

    class Passes(event.Listener):
        def on_start(self, ev):
            clock.enter("pass: " + ev.data["name"].split(" [", 1)[0])

        def on_end(self, ev):
            clock.leave()

    event.register("numba:run_pass", Passes())
    wrapped = []

    def wrap(owner, attr, category):
        fn = getattr(owner, attr, None)
        if fn is None:
            return

        def timed(*args, **kwargs):
            clock.enter(category)
            try:
                return fn(*args, **kwargs)
            finally:
                clock.leave()

        setattr(owner, attr, timed)
        wrapped.append(category)

    from numba.core import caching, codegen

    lib = codegen.CPUCodeLibrary
    wrap(lib, "add_llvm_module", "llvm: per-function optimisation")
    wrap(lib, "_optimize_final_module", "llvm: module optimisation")
    wrap(codegen.JITCodeLibrary, "_finalize_specific", "llvm: machine code (JIT)")
    wrap(lib, "serialize_using_object_code", "cache: object code for the file")
    wrap(caching.Cache, "save_overload", "cache: write")
    wrap(caching.Cache, "load_overload", "cache: look-up")
    return wrapped


def child_stages(name):
    clock = _Clock()
    t0 = time.perf_counter()
    _install(clock)
    clock.enter("import (python)")
    import huntcrossley.estimators as e

    clock.leave()
    est = e.make(name)
    clock.enter("first step (python)")
    est.update(0.05, 0.01, 1.0)
    est.run([0.05], [0.01], [1.0])
    clock.leave()
    total = time.perf_counter() - t0
    print(json.dumps({"total_s": total, "stages": clock.total, "counts": clock.count}))


def measure_stages(name):
    with tempfile.TemporaryDirectory() as cache:
        _, proc = _run([sys.executable, __file__, "--child-stages", name], cache)
    return json.loads(proc.stdout)


def _group(stage):
    """The stage table's coarse rows."""
    if stage.startswith("pass: "):
        p = stage[6:]
        if "type_inference" in p:
            return "numba type inference"
        if "inline" in p:
            return "numba IR-level inlining"
        if p in ("native_lowering", "nopython_backend", "native_parfor_lowering"):
            return "numba lowering to LLVM IR"
        return "numba other passes"
    if stage.startswith("llvm"):
        return "LLVM optimisation and code generation"
    if stage.startswith("cache"):
        return "cache (object code, writes, look-ups)"
    return "python (imports, set-up, running)"


def format_report(out):
    lines = []
    for key, command in (("reproduce", "reproduce --quick"), ("full", "reproduce")):
        if key in out:
            r = out[key]
            runs = r.get("runs", 1)
            medians = f" (medians of {runs} pairs, each on an empty cache)" if runs > 1 else ""
            spread = (f" ({r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f}x)" if runs > 1
                      else "")
            lines += [f"{command}: first {r['first_s']:.1f} s, warm {r['warm_s']:.1f} s{medians}, "
                      f"first / warm {r['ratio']:.2f}x{spread}",
                      f"  notice on the first run: {'yes' if r['first_notice'] else 'none'}; on the "
                      f"warm run: {'yes' if r['warm_notice'] else 'none'}"]
    if "suite" in out:
        r = out["suite"]
        lines.append(f"test suite (python -m pytest, empty cache): {r['wall_s']:.0f} s, {r['summary']}")
        lines += [f"  {name}" for name in r.get("failed", [])]
    if "estimators" in out:
        lines.append(f"{'estimator':18s} {'first step':>11s} {'warm':>8s} {'ratio':>7s} "
                     f"{'import':>7s} {'warm':>6s} {'specs':>6s}")
        for name, r in out["estimators"].items():
            lines.append(f"{name:18s} {r['first_step_s']:10.2f}s {r['warm_first_step_s']:7.3f}s "
                         f"{r['first_step_s'] / r['warm_first_step_s']:6.0f}x "
                         f"{r['import_s']:6.2f}s {r['warm_import_s']:5.2f}s "
                         f"{r['specialisations']:6d}")
    if "stages" in out:
        s = out["stages"]
        total = s["total_s"]
        groups = {}
        for stage, t in s["stages"].items():
            groups[_group(stage)] = groups.get(_group(stage), 0.0) + t
        lines.append(f"stages of {s['estimator']} on an empty cache, {total:.1f} s in all:")
        for g, t in sorted(groups.items(), key=lambda kv: -kv[1]):
            lines.append(f"  {g:42s} {t:7.2f} s  {100 * t / total:5.1f} %")
        lines.append("  the largest single stages:")
        for stage, t in sorted(s["stages"].items(), key=lambda kv: -kv[1])[:8]:
            lines.append(f"    {stage:48s} {t:7.2f} s  x{s['counts'][stage]}")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", nargs="*", help="reproduce (--quick), full (the whole reproduce), "
                        "estimators, stages, suite (default: reproduce, estimators, stages)")
    parser.add_argument("--estimator", default="ekf", help="the estimator of 'stages' (default ekf)")
    parser.add_argument("--only", nargs="+", help="'estimators' for these names only")
    parser.add_argument("--runs", type=int, default=1, help="'reproduce' and 'full': pairs of a "
                        "first and a warm run, each pair on an empty cache (default 1)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    parser.add_argument("--child-stages", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_stages:
        child_stages(args.child_stages)
        return
    what = args.what or ["reproduce", "estimators", "stages"]
    known = {"reproduce", "full", "estimators", "stages", "suite"}
    if set(what) - known:
        parser.error(f"unknown measurement(s) {sorted(set(what) - known)}")
    if args.runs < 1:
        parser.error(f"--runs must be at least 1, got {args.runs}")
    out = {}
    if "stages" in what:
        out["stages"] = {"estimator": args.estimator, **measure_stages(args.estimator)}
    if "estimators" in what:
        out["estimators"] = measure_estimators(args.only)
    if "reproduce" in what:
        out["reproduce"] = measure_reproduce(runs=args.runs)
    if "full" in what:
        out["full"] = measure_reproduce(quick=False, runs=args.runs)
    if "suite" in what:
        out["suite"] = measure_suite()
    print(json.dumps(out, indent=1) if args.json else format_report(out))


if __name__ == "__main__":
    main()
