"""The teleoperator on materials from a soft gel to a near-rigid one, with its defaults.

For each material and follower (GuAPE, and ``lm``, ``ukf``, ``chebyshev_kf`` under the baseline
controller) one run of 15 s with the 2 s round trip and the channels' seed 0, judged by the
criterion of ``docs/teleoperation.md`` ("Any material"): status ok (the hand-over completed), the
force MSE over the last 2 s at most (5 % of the environment's RMS force over the last 2 s)^2, and
the largest contact force at most 2.5 times the operator's peak force (the master's own
first-contact transient reaches 2.1 times it on the n = 2.5 material). Prints one row per material
and exits 1 if any cell fails. About 10 s once compiled (each estimator's loop compiles once per
session, 1-3 s).
Usage: ``python benchmarks/teleop_materials.py [--duration S] [--seed N] [--estimators a,b]
[--peak-force N] [--all]`` (``--all``: five materials more, the softest and stiffest at each
exponent, docs/teleoperation.md's table).
"""

import argparse
import sys

from huntcrossley.experiments.teleop_report import teleop_result
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.scale import PEAK_FORCE
from huntcrossley.teleop.setup import TELEOP

#: (name, K, B, n): soft gel, soft tissue, silicone, stiff rubber, near-rigid (K in N/m^n)
MATERIALS = [
    ("soft gel", 10.0, 2.0, 1.5),
    ("the paper's", 300.0, 122.0, 1.5),
    ("silicone", 2e3, 300.0, 1.5),
    ("rubber", 2e4, 800.0, 1.3),
    ("stiff rubber", 4e5, 8e3, 1.2),
    ("near-rigid", 1e6, 1e4, 1.0),
    ("near-rigid", 1e6, 1e4, 1.5),
    ("stiff, n = 2.5", 5e3, 200.0, 2.5),
]
#: with --all, also these (docs/teleoperation.md's table: each exponent at the softest and stiffest)
MORE_MATERIALS = [
    ("soft gel", 10.0, 2.0, 1.0),
    ("soft gel", 10.0, 2.0, 2.5),
    ("soft tissue", 150.0, 30.0, 1.4),
    ("rubber", 2e4, 800.0, 2.5),
    ("near-rigid", 1e6, 1e4, 2.5),
]
ESTIMATORS = ("guape", "lm", "ukf", "chebyshev_kf")
#: the force MSE over the last 2 s may be at most (this share of the environment's RMS force)^2
SHARE = 0.05
#: the largest contact force may be at most this many times the operator's peak force
PEAK_RATIO = 2.5


def cell(K, B, n, estimator, duration=15.0, seed=0, peak_force=None):
    """``(passed, text, result)`` of one material and follower (module docstring)."""
    run = simulate_teleop(TELEOP.with_(K=K, B=B, n=n, duration=duration, estimator=estimator,
                                       seed=seed, peak_force=peak_force), monitor=False)
    r = teleop_result(run)
    mse, rms = r["force_mse_last_2s"], r["environment_force_rms"]
    bound = (SHARE * rms) ** 2 if rms is not None else None
    peak, push = r["peak_contact_force"], r["peak_force"] or PEAK_FORCE  # None: the paper's 3 N
    held = peak is not None and peak <= PEAK_RATIO * push
    close = r["status"] == "ok" and mse is not None and bound is not None and mse <= bound
    if r["status"] != "ok":
        text = r["status"]
    else:
        text = f"{mse:.1e}" + ("" if close else f" > {bound:.1e}")
    text += f" ({peak:.3g} N" + ("" if held else f" > {PEAK_RATIO:g} x {push:g}") + ")"
    return close and held, text, r


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--estimators", default=",".join(ESTIMATORS))
    parser.add_argument("--peak-force", type=float, default=None,
                        help="the operator's peak force (N; default 3 N, the paper's operator's)")
    parser.add_argument("--all", action="store_true",
                        help=f"{len(MORE_MATERIALS)} materials more (docs/teleoperation.md's table)")
    args = parser.parse_args(argv)
    materials = sorted(MATERIALS + MORE_MATERIALS, key=lambda m: (m[1], m[3])) if args.all else MATERIALS
    estimators = args.estimators.split(",")
    print("force MSE over the last 2 s (N^2), or the status; in brackets the largest contact force")
    print("| material (K, B, n) | " + " | ".join(estimators) + " |")
    print("|---|" + "---|" * len(estimators))
    failed = 0
    for name, K, B, n in materials:
        texts = []
        for estimator in estimators:
            passed, text, _ = cell(K, B, n, estimator, args.duration, args.seed, args.peak_force)
            failed += not passed
            texts.append(text if passed else f"**{text}**")
        print(f"| {name} ({K:g}, {B:g}, {n:g}) | " + " | ".join(texts) + " |", flush=True)
    total = len(materials) * len(estimators)
    print(f"{total - failed} of {total} cells pass (status ok, force MSE over the last 2 s at most "
          f"({100 * SHARE:g} % of the environment's RMS force)^2, contact force at most "
          f"{PEAK_RATIO:g} x the operator's peak force)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
