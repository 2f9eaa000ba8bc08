"""How the section VI device and follower-loop values were chosen (the paper gives none).

Runs the teleoperator over a grid of device mass and damping, backstepping gain and reference
bandwidth, each at round trips of 2, 0.5 and 0 s, and prints the settings with the lowest
worst-case force MSE after the hand-over. Usage: ``python benchmarks/teleop_sweep.py``.
"""

import itertools

from huntcrossley.guape import GuapeGains
from huntcrossley.scenarios import TELEOP
from huntcrossley.teleop import simulate_teleop


def main():
    rows = []
    grid = itertools.product([0.5, 1.0, 1.5, 2.0], [1.0, 2.0, 4.0], [10.0, 20.0, 40.0], [10.0, 20.0, 40.0])
    for mass, damping, c, omega in grid:
        gains = GuapeGains(c1=c, c2=c, omega=omega)
        mses = []
        for rtt in (2.0, 0.5, 0.0):
            run = simulate_teleop(TELEOP.with_(mass=mass, damping=damping, rtt=rtt), gains=gains,
                                  monitor=False)
            mse = run.summary()["force_mse"]
            mses.append(float("inf") if (mse is None or not run.completed) else mse)
        rows.append((max(mses), mass, damping, c, omega, mses))
    rows.sort()
    print("worst MSE   mass  damping  c1=c2  omega   MSE at rtt 2 / 0.5 / 0 s")
    for worst, mass, damping, c, omega, mses in rows[:10]:
        print(f"{worst:9.2e}  {mass:5.2f}  {damping:7.2f}  {c:5.1f}  {omega:5.1f}   "
              + " / ".join(f"{m:.2e}" for m in mses))


if __name__ == "__main__":
    main()
