"""Quad Poly's Table I force MSE against its forgetting factor, beside the paper's value: the
paper gives no forgetting factor, and Table I's value lies between this regressor's with the
default (0.999) and with a shorter memory, which the section III study uses
(docs/paper-notes.md). Deterministic (Table I's seeded record); a few seconds.

    python benchmarks/quadpoly_forgetting.py
"""

from __future__ import annotations

import argparse

import numpy as np

from huntcrossley import paper
from huntcrossley.estimators import make
from huntcrossley.estimators.quadpoly import QuadPoly
from huntcrossley.experiments.scenarios import COMPARISON, comparison_trajectory

FORGETTING = (0.9995, 0.999, 0.9985, 0.998, 0.997)


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)
    traj = comparison_trajectory(COMPARISON)
    half = len(traj.t) // 2  # Table I's force MSE: the second half against the noise-free force
    theirs = paper.TABLE_I["Quad Poly"]["force_mse"]
    print(f"Quad Poly on Table I's record (section III), force MSE over its second half; "
          f"the paper's: {theirs:.3e} N^2")
    print(f"{'forgetting':>10s}  {'force MSE (N^2)':>15s}  against the paper's")
    for forgetting in FORGETTING:
        est = make("quadpoly", forgetting=forgetting)
        history = est.run(traj.d_meas, traj.dd_meas, traj.force_meas)
        mse = float(np.mean((history.predicted[half:] - traj.force[half:]) ** 2))
        mark = {make("quadpoly").forgetting: " (the default)",
                QuadPoly.study_forgetting: " (the section III study's)"}.get(forgetting, "")
        print(f"{forgetting:>10g}  {mse:>15.3e}  {'below' if mse <= theirs else 'above'}{mark}")


if __name__ == "__main__":
    main()
