"""Why the section III study uses 4 Chebyshev terms: the best fixed fit of each basis size.

For 2 to 7 terms over the study's noise-free record (``ComparisonSetup``, its other settings as
they are), the force MSE of the best fixed fit of the Chebyshev regression (the approximation
floor of ``huntcrossley compare``) beside the paper's Chebyshev KF force MSE of Table I: an
estimator of a basis whose floor is above the paper's figure cannot reach it.

Usage: ``python benchmarks/chebyshev_terms.py``; a few seconds.
"""

import argparse

from huntcrossley import paper
from huntcrossley.experiments.comparison import approximation_floor, build_estimator
from huntcrossley.experiments.scenarios import COMPARISON, comparison_trajectory

TERMS = range(2, 8)


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    clean = COMPARISON.with_(noise_force=0.0, noise_position=0.0, noise_velocity=0.0)
    traj = comparison_trajectory(clean)
    target = paper.TABLE_I["Chebyshev KF"]["force_mse"]
    print(f"Chebyshev basis size on the section III record (noise-free, L_d = {clean.L_delta:g} m):")
    print(f"  {'terms':>5s}  {'floor (N^2)':>11s}  below the paper's Chebyshev KF {target:.3g} N^2")
    for terms in TERMS:
        floor = approximation_floor(build_estimator("chebyshev_kf", clean.with_(terms=terms)), traj)
        print(f"  {terms:5d}  {floor:11.2e}  {'yes' if floor < target else 'no'}")


if __name__ == "__main__":
    main()
