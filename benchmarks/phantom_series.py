"""The online estimators against the batch fit on a series of constant-speed compressions.

For every CSV file in a folder (by default the 0T series of the open Tissue Phantom Material
Database, github.com/abubakardawood/tissue-phantom-material-database, CC BY 4.0: clone it and
give its ``data`` folder; three of its files ship in ``data/phantoms``), ``huntcrossley fit
--max-depth 5mm`` with the batch fit and with each online method, and whether each method gives
K and n (B not identified: the speed is constant), its n and its force at 3 mm within 5 % of the
batch fit's. Prints one row per file and a count per method; exits 1 if any cell misses.

Usage: ``python benchmarks/phantom_series.py [FOLDER] [--pattern '*_0T_*.csv'] [--methods ...]``
(FOLDER default ``data/phantoms``); a few seconds per file.
"""

import argparse
import sys
from pathlib import Path

from huntcrossley.fit import fit_record
from huntcrossley.io import Length, load

METHODS = ("lm", "ekf", "ukf", "haddadi", "bayes")
TOLERANCE = 0.05


def verdict(res, batch):
    """"ok", or what the method missed against the batch fit."""
    if not (res.identifiable["K"] and res.identifiable["n"]):
        return "no K, n"
    if res.B is not None:
        return "B given"
    if abs(res.n / batch.n - 1) > TOLERANCE:
        return f"n {res.n / batch.n - 1:+.1%}"
    force, reference = res.reference_force["force"], batch.reference_force["force"]
    if abs(force / reference - 1) > TOLERANCE:
        return f"F {force / reference - 1:+.1%}"
    return "ok"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path,
                        default=Path(__file__).resolve().parents[1] / "data" / "phantoms")
    parser.add_argument("--pattern", default="*_0T_*.csv", help="file names to fit (searched below "
                        "the folder)")
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    args = parser.parse_args(argv)
    files = sorted(args.folder.rglob(args.pattern))
    if not files:
        sys.exit(f"no file matches {args.pattern} under {args.folder}")
    fit = {"max_depth": Length(5.0, "mm"), "reference_depth": Length(3.0, "mm"), "find_contact": True}
    print(f"{'file':16s} {'batch n':>8s} {'F(3 mm) N':>10s}  " + " ".join(f"{m:>9s}" for m in args.methods))
    missed = dict.fromkeys(args.methods, 0)
    for path in files:
        record = load(path)
        batch = fit_record(record, **fit)
        cells = []
        for method in args.methods:
            cell = verdict(fit_record(record, method=method, **fit), batch)
            missed[method] += cell != "ok"
            cells.append(f"{cell:>9s}")
        print(f"{path.stem:16s} {batch.n:8.4g} {batch.reference_force['force']:10.4g}  " + " ".join(cells))
    print(f"{len(files)} files; within {TOLERANCE:.0%} of the batch fit (n, force at 3 mm), K and n given, "
          "B not: " + ", ".join(f"{m} {len(files) - k}/{len(files)}" for m, k in missed.items()))
    return 1 if any(missed.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
