"""docs/sweeps.md's Monte Carlo Table I: the section III study over seeds 0 to N - 1 as a sweep
(:func:`huntcrossley.sweep.monte_carlo_table`, the same as ``huntcrossley sweep
examples/table1_monte_carlo.toml`` then ``summarise_seeds``), printed as its table.

Usage: ``python benchmarks/monte_carlo_table.py [--seeds 50] [--workers 2]`` (its time: the
scaling blocks of docs/sweeps.md).
"""

import argparse

from huntcrossley.sweep import monte_carlo_table


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    print(monte_carlo_table(args.seeds, workers=args.workers).format())


if __name__ == "__main__":
    main()
