"""How often the fit's adequacy checks name an effect (docs/fitting.md, "When the law does not
fit"; ``huntcrossley.adequacy``): on seeded records of the Hunt-Crossley law with noise (several
materials and motions, half of the smooth ones with the rate derived from a noisy depth), where a
named effect is a false alarm, and on seeded viscoelastic records at two rates (a Maxwell arm
beside the law, or beside its spring alone: a standard linear solid), where rate dependence and
relaxation or creep should be named. The records are the adequacy tests' own
(``tests/adequacy_records.py``); the tests run the first 40 and 20 of them.

Usage: ``python benchmarks/fit_adequacy.py [--hc 120] [--ve 60]``; about ten seconds on two cores.
"""

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the records' generator
from adequacy_records import hc_record, ve_record  # noqa: E402
from huntcrossley.fit import fit_record  # noqa: E402


def _creeps(effect):
    return "relaxation" in effect or "creep" in effect


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--hc", type=int, default=120, help="records of the law (default 120)")
    p.add_argument("--ve", type=int, default=60, help="viscoelastic records (default 60)")
    args = p.parse_args(argv)
    if args.hc < 1 or args.ve < 1:
        p.error("--hc and --ve need at least one record each")

    alarms = Counter()
    fired = 0
    for seed in range(args.hc):
        effects = [f["effect"] for f in fit_record(hc_record(seed)[0]).adequacy]
        fired += bool(effects)
        alarms.update(effects)
    named_rate = named_creep = named_either = 0
    for seed in range(args.ve):
        effects = [f["effect"] for f in fit_record(ve_record(seed)[0]).adequacy]
        rate, creep = "rate dependence" in effects, any(_creeps(e) for e in effects)
        named_rate += rate
        named_creep += creep
        named_either += rate or creep
    which = ", ".join(f"{e} {k}" for e, k in sorted(alarms.items())) or "none"
    print(f"records of the law: {args.hc}; a check fired in {fired} "
          f"({100.0 * fired / args.hc:.1f} %; effects named: {which})")
    print(f"viscoelastic records: {args.ve}; rate dependence named in {named_rate}, relaxation or "
          f"creep in {named_creep}, either in {named_either} ({100.0 * named_either / args.ve:.1f} %)")


if __name__ == "__main__":
    main()
