"""How the section VI device, follower-loop and forgetting values were chosen (the paper gives
none of the first two, and has no forgetting).

Runs the teleoperator over a grid of device mass and damping, backstepping gain, reference
bandwidth and the forgetting rate of GuAPE's data accumulation, each at round trips of 2, 0.5 and
0 s, and ranks the settings by their worst-case force MSE after the hand-over over themselves
and their grid neighbours (one step in one value): a setting is only as good as its
neighbourhood, since the paper's devices are unknown. About a minute on two cores.
Usage: ``python benchmarks/teleop_sweep.py``.
"""

import itertools

from huntcrossley.guape import GuapeGains
from huntcrossley.scenarios import TELEOP
from huntcrossley.teleop import simulate_teleop

GRID = {
    "mass": [0.5, 0.75, 1.0, 1.25, 1.5],
    "damping": [2.0, 3.0, 4.0],
    "c": [15.0, 20.0, 30.0],
    "omega": [30.0, 40.0, 60.0],
    "sigma": [0.0, 0.1, 0.2, 0.3, 0.5, 0.7],
}


def worst_mse(mass, damping, c, omega, sigma):
    gains = GuapeGains(c1=c, c2=c, omega=omega, forgetting=sigma)
    mses = []
    for rtt in (2.0, 0.5, 0.0):
        run = simulate_teleop(TELEOP.with_(mass=mass, damping=damping, rtt=rtt), gains=gains,
                              monitor=False)
        mse = run.summary()["force_mse"]
        mses.append(float("inf") if (mse is None or not run.completed) else mse)
    return max(mses), mses


def neighbours(index):
    names = list(GRID)
    for axis, name in enumerate(names):
        for step in (-1, 1):
            j = index[axis] + step
            if 0 <= j < len(GRID[name]):
                yield index[:axis] + (j,) + index[axis + 1:]


def main():
    shape = [range(len(v)) for v in GRID.values()]
    results = {}
    for index in itertools.product(*shape):
        values = [GRID[name][i] for name, i in zip(GRID, index, strict=True)]
        results[index] = (values, *worst_mse(*values))
    def robust(index):
        return max([results[index][1]] + [results[j][1] for j in neighbours(index)])

    ranked = sorted(results, key=robust)
    print("with neighbours  own worst   mass  damping  c1=c2  omega  sigma   MSE at rtt 2 / 0.5 / 0 s")
    for index in ranked[:12]:
        values, worst, mses = results[index]
        print(f"{robust(index):15.2e}  {worst:9.2e}  {values[0]:5.2f}  {values[1]:7.2f}  {values[2]:5.1f}  "
              f"{values[3]:5.1f}  {values[4]:5.2f}   " + " / ".join(f"{m:.2e}" for m in mses))


if __name__ == "__main__":
    main()
