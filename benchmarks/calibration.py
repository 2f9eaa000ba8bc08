"""The calibration study of every K, B, n estimator's intervals (huntcrossley.experiments.calibration):
how often each 95 % interval covered the truth, over its materials and noise seeds, with the
fraction's Wilson 95 % interval, and how often "converged" came with a truth outside the 99.9 %
interval. Deterministic (seeded); about a minute on two cores.

    python benchmarks/calibration.py [--seeds 10]
"""

from __future__ import annotations

import argparse

from huntcrossley.experiments.calibration import (
    HC_METHODS,
    MATERIALS,
    coverage_rows,
    coverage_table,
    format_coverage,
)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=10, help="noise seeds per method and material")
    a = p.parse_args(argv)
    if a.seeds < 1:
        p.error("--seeds must be at least 1")
    rows = coverage_rows(HC_METHODS, tuple(MATERIALS), a.seeds)
    print(f"{len(rows)} runs: {len(HC_METHODS)} methods x {len(MATERIALS)} materials "
          f"({', '.join(MATERIALS)}) x {a.seeds} seeds")
    print(format_coverage(coverage_table(rows)))


if __name__ == "__main__":
    main()
