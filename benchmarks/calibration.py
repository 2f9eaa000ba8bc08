"""The calibration study of every estimator's intervals (huntcrossley.experiments.calibration): how
often each 95 % interval of K, B, n and of the mean force covered the truth, over its materials and
noise seeds, with the fraction's Wilson 95 % interval, and how often "converged" came with a truth
outside the 99.9 % interval. Deterministic (seeded); a few minutes on two cores.

    python benchmarks/calibration.py [--seeds 20] [--duration 5] [--methods ekf,ukf]
"""

from __future__ import annotations

import argparse

from huntcrossley import InputError
from huntcrossley.experiments.calibration import (
    MATERIALS,
    METHODS,
    CoveragePoint,
    coverage_rows,
    coverage_table,
    format_coverage,
)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=20, help="noise seeds per method and material")
    p.add_argument("--duration", type=float, default=5.0, help="seconds of record (0.1 to 600)")
    p.add_argument("--methods", default=",".join(METHODS),
                   help="comma-separated estimators (default: the K, B, n ones and the force regressions)")
    a = p.parse_args(argv)
    if a.seeds < 1:
        p.error("--seeds must be at least 1")
    methods = tuple(dict.fromkeys(m.strip() for m in a.methods.split(",")))  # each once, in order
    try:
        for m in methods:  # every name checked before any runs
            CoveragePoint(method=m, duration=a.duration)
        rows = coverage_rows(methods, tuple(MATERIALS), a.seeds, duration=a.duration)
    except InputError as e:
        p.error(str(e))
    print(f"{len(rows)} runs: {len(methods)} methods x {len(MATERIALS)} materials "
          f"({', '.join(MATERIALS)}) x {a.seeds} seeds"
          + ("" if a.duration == 5.0 else f", {a.duration:g} s each"))
    print(format_coverage(coverage_table(rows)))


if __name__ == "__main__":
    main()
