"""What a sweep's second worker cannot share: its start-up and end, timed in fresh processes.

Prints the medians over ``--runs`` fresh processes each (seconds of wall time):

- a bare interpreter's start (``python -c pass``), the floor under every process;
- the imports the workers' forkserver makes (:data:`huntcrossley.sweep.workers.WORKER_MODULES`
  but its last, dask's worker and what the experiments import), beyond the bare start: one
  core's work before any worker can begin;
- numba's code generator set up in such a process (:func:`huntcrossley._compile.warm_up`), which
  the forkserver does once for all its workers;
- the whole ``huntcrossley sweep`` command on a one-point spec whose point computes in a few
  milliseconds, with one worker and with two: what a sweep costs beyond its points (interpreter,
  imports, cluster start, the worker's fork and connection, the store, the shutdown).

Usage: ``python benchmarks/sweep_startup.py [--runs 3]``; under a minute on two cores.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from huntcrossley.sweep.workers import WORKER_MODULES

#: one point of a compare sweep that computes in milliseconds
SPEC = """experiment = "compare"
[grid]
seed = { start = 0, stop = 1 }
[fixed]
duration = 0.2
methods = ["lm"]
"""
IMPORTS = [m for m in WORKER_MODULES if not m.endswith("_preloaded")]
WARM_UP = ("import time; t = time.perf_counter(); from huntcrossley import _compile; "
           "_compile.warm_up(); print(time.perf_counter() - t)")


def _wall(cmd):
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd[:4])} ... failed: {proc.stderr.strip()}")
    return wall, proc.stdout


def _sweep(spec, workers):
    with tempfile.TemporaryDirectory() as store:
        wall, out = _wall([sys.executable, "-m", "huntcrossley.cli", "sweep", str(spec), "--store",
                           str(Path(store) / "s"), "--workers", str(workers), "--json"])
    summary = json.loads(out)
    assert summary["computed"] == summary["points"] == 1, summary
    return wall


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="fresh processes of each (default 3)")
    args = parser.parse_args(argv)
    imports = "import " + ", ".join(IMPORTS)
    rows = {"bare": [], "imports": [], "warm_up": [], "sweep 1": [], "sweep 2": []}
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "one_point.toml"
        spec.write_text(SPEC)
        _sweep(spec, 1)  # loads (or compiles) the point's kernels once, untimed
        for _ in range(args.runs):  # interleaved, so that each sees the same machine
            bare = _wall([sys.executable, "-c", "pass"])[0]
            rows["bare"].append(bare)
            rows["imports"].append(_wall([sys.executable, "-c", imports])[0] - bare)
            rows["warm_up"].append(float(_wall([sys.executable, "-c", f"{imports}; {WARM_UP}"])[1]))
            rows["sweep 1"].append(_sweep(spec, 1))
            rows["sweep 2"].append(_sweep(spec, 2))
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"Sweep start-up and end, medians of {args.runs} fresh processes each (s):")
    print(f"  bare interpreter start                              {med['bare']:6.2f}")
    print(f"  the forkserver's imports, beyond that (one core)    {med['imports']:6.2f}")
    print(f"  numba's code generator set up (warm_up)             {med['warm_up']:6.2f}")
    print("  whole sweep command, one point of milliseconds:")
    print(f"    1 worker                                          {med['sweep 1']:6.2f}")
    print(f"    2 workers                                         {med['sweep 2']:6.2f}")


if __name__ == "__main__":
    main()
