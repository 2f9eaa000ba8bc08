"""Does a sweep scale with workers? One worker against two, whole command, side by side.

Runs ``huntcrossley sweep`` on a 24-point compare sweep of the two slowest methods
(gradient descent and LM, 24 seeds) with ``--workers 1`` and ``--workers 2``, each a fresh store,
the whole command timed (interpreter start, imports, cluster start, the points, cluster
shutdown), the two interleaved run by run so that both see the same machine, and reports the
median of each and their ratio against the target (two workers at least 1.6x faster), and the
machine's own ceiling: what two cores give two CPU-bound processes that share nothing.
One warm-up run of each comes first (it also fills numba's on-disk cache).
Usage: ``python benchmarks/sweep_scaling.py [--runs 5] [--points 24] [--duration 20]``; about
2 minutes on two cores with the defaults (3 runs of each). ``--spec FILE`` times a spec of yours
instead, against the target for the shipped examples (two workers at least 1.8x one):
``python benchmarks/sweep_scaling.py --spec examples/table1_monte_carlo.toml`` (about 15 minutes).
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPEC = """experiment = "compare"
[grid]
seed = {{ start = 0, stop = {points} }}
[fixed]
duration = {duration}
methods = ["gradient_descent", "lm"]
"""
TARGET = 1.6
#: the target for a shipped example's sweep, whose points are longer than the default's
SPEC_TARGET = 1.8


#: a CPU-bound loop of a few seconds, no imports: what two cores give two such processes
SPIN = "x = 0\nfor i in range(20_000_000):\n    x += i * i\n"


def ceiling():
    """The machine's own ratio for two CPU-bound processes: twice the time of one alone over that
    of two started together (until the slower ends). No sweep can scale beyond it; the machine's
    speed swings within minutes, so it is measured between the sweep's runs."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", SPIN], check=True)
    alone = time.perf_counter() - start
    start = time.perf_counter()
    pair = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(2)]
    for proc in pair:
        proc.wait()
    return 2.0 * alone / (time.perf_counter() - start)


def run(spec, store, workers):
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "huntcrossley.cli", "sweep", str(spec), "--store",
                           str(store), "--workers", str(workers), "--json"],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"sweep failed: {proc.stderr}")
    summary = json.loads(proc.stdout)
    assert summary["computed"] == summary["points"], summary
    return wall, summary["wall_s"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="timed runs of each (default 3)")
    parser.add_argument("--duration", type=float, default=20.0,
                        help="simulated seconds per point (default 20, Table I's record)")
    parser.add_argument("--points", type=int, default=24, help="points (default 24)")
    parser.add_argument("--spec", type=Path, help="time this spec file instead (--points and "
                        "--duration then do not apply)")
    args = parser.parse_args()
    target = SPEC_TARGET if args.spec else TARGET
    if args.spec is not None and not args.spec.is_file():
        parser.error(f"--spec {args.spec}: no such file")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = args.spec
        if spec is None:
            spec = tmp / "spec.toml"
            spec.write_text(SPEC.format(points=args.points, duration=args.duration))
        times = {1: [], 2: []}
        inner = {1: [], 2: []}
        ceilings = []
        for i in range(args.runs + 1):
            for workers in (1, 2) if i % 2 == 0 else (2, 1):
                wall, sweep_wall = run(spec, tmp / f"store-{i}-{workers}", workers)
                if i > 0:  # run 0 is the warm-up
                    times[workers].append(wall)
                    inner[workers].append(sweep_wall)
                print(f"run {i}{' (warm-up)' if i == 0 else ''}: {workers} worker(s) {wall:6.2f} s "
                      f"(sweep {sweep_wall:.2f} s)", file=sys.stderr, flush=True)
            if i > 0:
                ceilings.append(ceiling())
    med = {w: statistics.median(t) for w, t in times.items()}
    ratio = med[1] / med[2]
    what = (f"{args.spec}" if args.spec else f"{args.points}-point compare sweep (gradient_descent, "
            f"lm; {args.duration:g} s per point)")
    print(f"{what}, whole command, median of {args.runs} runs each, interleaved")
    for w in (1, 2):
        print(f"  {w} worker{'s' if w > 1 else ' '}: {med[w]:6.2f} s   (runs: "
              + ", ".join(f"{t:.2f}" for t in times[w]) + f"; inside run_sweep "
              f"{statistics.median(inner[w]):.2f} s)")
    print(f"  ratio 1 / 2 workers: {ratio:.2f}x  (target >= {target}x: "
          f"{'met' if ratio >= target else 'NOT met'})")
    print(f"  this machine's ceiling, two CPU-bound processes against one, between the runs: "
          f"{statistics.median(ceilings):.2f}x (" + ", ".join(f"{c:.2f}" for c in ceilings) + ")")


if __name__ == "__main__":
    main()
