"""How often the online estimators' running checks of the model fire (docs/estimators.md,
"Health"; ``huntcrossley.estimators.consistency``): on seeded records of the Hunt-Crossley law with
noise (several materials and motions, half with the rate derived from the depth) and on seeded
viscoelastic records at two rates (a Maxwell arm beside the law, or a standard linear solid), the
records of the fit's adequacy tests (``tests/adequacy_records.py``).

On a record of the law a check that fires is either a false alarm or an estimate its interval
does not cover (the row's "wrong" counts those: a truth outside a 95 % interval of an identified
parameter, against ``K + B v`` where B is not identified); on a viscoelastic record it should
fire. The checks do not judge an estimate whose health says there is none to judge
(``consistency.UNJUDGED``: diverged, unexcited, rejecting): "judged" counts the records where they ran.

Usage: ``python benchmarks/online_adequacy.py [--hc 30] [--ve 15] [--methods lm,ekf,...]``; a few
minutes on two cores once the kernels are compiled.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the records' generator
from adequacy_records import hc_record, ve_record  # noqa: E402
from huntcrossley.estimators import ESTIMATORS, make  # noqa: E402
from huntcrossley.estimators.consistency import UNJUDGED  # noqa: E402
from huntcrossley.experiments.calibration import interval_truth  # noqa: E402


def _run(name, record):
    keep = record.d > 0
    est = make(name)
    est.run(record.d[keep], record.dd[keep], record.force[keep])
    return est


def _wrong(est, truth):
    """Whether a 95 % interval misses the truth it is of (K + B v where B is not identified)."""
    interval = est.interval(0.95)
    target = interval_truth(est, interval, truth)
    return any(interval[k] is not None and not interval[k][0] <= target[k] <= interval[k][1]
               for k in ("K", "B", "n"))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--hc", type=int, default=30, help="records of the law (default 30)")
    p.add_argument("--ve", type=int, default=15, help="viscoelastic records (default 15)")
    p.add_argument("--methods", default=",".join(n for n, c in ESTIMATORS.items()
                                                 if c.estimates_hc and c.variant_of is None))
    args = p.parse_args(argv)
    print(f"{'':18s} {'records of the law':>30s}   {'viscoelastic records':>20s}")
    print(f"{'method':18s} {'judged':>8s} {'fired':>6s} {'of those wrong':>15s}   {'judged':>8s} "
          f"{'fired':>6s}")
    for name in args.methods.split(","):
        judged = fired = wrong = 0
        for seed in range(args.hc):
            record, (K, B, n, _) = hc_record(seed)
            est = _run(name, record)
            judged += est.health not in UNJUDGED
            if est.adequacy:
                fired += 1
                wrong += _wrong(est, (K, B, n))
        ve_judged = ve_fired = 0
        for seed in range(args.ve):
            est = _run(name, ve_record(seed)[0])
            ve_judged += est.health not in UNJUDGED
            ve_fired += bool(est.adequacy)
        print(f"{name:18s} {judged:>8d} {fired:>6d} {wrong:>15d}   {ve_judged:>8d} {ve_fired:>6d}",
              flush=True)
    print(f"({args.hc} records of the law, {args.ve} viscoelastic)")


if __name__ == "__main__":
    main()
