"""The numbers docs/teleoperation.md quotes about GuAPE's forgetting, the channels and the round
trip, each from its own run of the teleoperator (the paper's setup unless a row says otherwise:
GuAPE, 2 s round trip, 10 s, the channels' seed 0).

Three tables:

- channels: the force MSE after the hand-over, the switch (the sigmoid's midpoint) and the forward
  channel's counts, for the ideal channel and seven others; the jitter-and-loss row over seeds 0-15
  as well;
- forgetting: GuAPE's forgetting rate sigma against the force MSE after the hand-over on the
  paper's run; for three of them also the worst of seeds 0-15 on 50 ms of normal jitter with 5 %
  loss, and the force MSE over the last 2 s of a 20 s run whose material stiffens threefold at
  8 s (K 300 -> 900 N/m^n);
- round trips: the force MSE after the hand-over at 0, 0.5 and 2 s, and at 2 s over 20 s, and
  that of the final estimate, held fixed, over the master's states after the hand-over.

With ``--estimators``, instead: every registered estimator on the follower (and GuAPE), the
model it sends, when the hand-over starts, the force MSE after it and over the last 2 s, and the
transparency (the RMS of the rendered minus the environment's force over the whole run).

Usage: ``python benchmarks/teleop_findings.py [--estimators]``. Under a minute once compiled
(each estimator's loop compiles once per session).
"""

import argparse

from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.setup import TELEOP

#: (label, changes to the paper's setup)
CHANNELS = [
    ("ideal channel", {}),
    ("50 ms normal jitter, 5 % loss", {"jitter": 0.05, "loss": 0.05}),
    ("50 ms uniform jitter", {"jitter": 0.05, "jitter_dist": "uniform"}),
    ("50 ms Pareto jitter", {"jitter": 0.05, "jitter_dist": "pareto"}),
    ("5 % loss in bursts of 5", {"loss": 0.05, "burst": 5}),
    ("20 % loss", {"loss": 0.2}),
    ("20 % held back 5 ms", {"reorder": 0.2, "reorder_delay": 0.005}),
    ("100 packets/s", {"packet_rate": 100.0}),
]
JITTER_AND_LOSS = {"jitter": 0.05, "loss": 0.05}
SEEDS = range(16)
FORGETTING = (0.0, 0.1, 0.3, 0.5, 0.8, 1.0, 2.0)
#: the forgetting rates also judged on the thin channel and the material step
FORGETTING_JUDGED = (0.5, 0.8, 1.0)
MATERIAL_STEP = {"duration": 20.0, "material_step": (900.0, 122.0, 1.5, 8.0)}
ROUND_TRIPS = [("0 s", {"rtt": 0.0}), ("0.5 s", {"rtt": 0.5}), ("2 s", {}),
               ("2 s, 20 s run", {"duration": 20.0})]


def summary(**changes):
    """The teleoperator's summary of the paper's setup with ``changes``."""
    return simulate_teleop(TELEOP.with_(**changes), monitor=False).summary()


def _g(x):
    return "-" if x is None else f"{x:.3g}"


def _over_seeds(values, span):
    """The largest of ``values`` (with ``span``, the smallest to the largest), and how many are
    None (runs with no hand-over)."""
    done = [v for v in values if v is not None]
    missing = len(values) - len(done)
    text = "-" if not done else (f"{_g(min(done))} to {_g(max(done))}" if span else _g(max(done)))
    return text + (f" ({missing} no hand-over)" if missing else "")


def channels():
    lines = ["Channels (2 s RTT, 10 s, GuAPE):",
             f"  {'channel':32s} {'force MSE (N^2)':>16s} {'switch (s)':>11s}  forward: delivered / "
             "lost / late"]
    for label, changes in CHANNELS:
        r = summary(**changes)
        fwd = r["channel"]["forward"]
        lines.append(f"  {label:32s} {_g(r['force_mse']):>16s} {_g(r['switch_time']):>11s}  "
                     f"{fwd['delivered']} / {fwd['lost']} / {fwd['late_dropped']}")
    mses = [summary(seed=seed, **JITTER_AND_LOSS)["force_mse"] for seed in SEEDS]
    lines.append(f"  50 ms normal jitter, 5 % loss, seeds {SEEDS[0]}-{SEEDS[-1]}: force MSE "
                 f"{_over_seeds(mses, span=True)} N^2")
    return lines


def forgetting():
    lines = ["GuAPE's forgetting sigma (1/s):",
             f"  {'sigma':>6s} {'paper run':>10s} {'jitter+loss worst':>18s} {'material step':>14s}"]
    for sigma in FORGETTING:
        paper = summary(forgetting=sigma)["force_mse"]
        worst, step = "", ""
        if sigma in FORGETTING_JUDGED:
            worst = _over_seeds([summary(forgetting=sigma, seed=seed, **JITTER_AND_LOSS)["force_mse"]
                                 for seed in SEEDS], span=False)
            step = _g(summary(forgetting=sigma, **MATERIAL_STEP)["force_mse_last_2s"])
        lines.append(f"  {sigma:6g} {_g(paper):>10s} {worst:>18s} {step:>14s}".rstrip())
    lines.append("  (force MSE after the hand-over in N^2; material step: over the last 2 s)")
    return lines


def round_trips():
    lines = ["Round trips (N^2):",
             f"  {'RTT':18s} {'force MSE':>10s} {'final estimate':>15s}"]
    for label, changes in ROUND_TRIPS:
        r = summary(**changes)
        lines.append(f"  {label:18s} {_g(r['force_mse']):>10s} "
                     f"{_g(r['final_estimate_force_mse']):>15s}")
    lines.append("  (after the hand-over; the final estimate held fixed over the master's states)")
    return lines


def estimators():
    from huntcrossley.estimators import ESTIMATORS

    lines = ["Estimators on the follower (2 s RTT, 10 s):",
             f"  {'estimator':18s} {'model sent':14s} {'hand-over (s)':>13s} {'force MSE':>10s} "
             f"{'last 2 s':>9s} {'transparency (N)':>17s}"]
    for name in ("guape", *ESTIMATORS):
        r = summary(estimator=name)
        lines.append(f"  {name:18s} {r['model_kind'] or '-':14s} {_g(r['handover_start']):>13s} "
                     f"{_g(r['force_mse']):>10s} {_g(r['force_mse_last_2s']):>9s} "
                     f"{_g(r['transparency_rmse']):>17s}")
    lines.append("  (force MSEs in N^2, after the hand-over and over the last 2 s)")
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estimators", action="store_true",
                        help="the table of estimators on the follower instead")
    args = parser.parse_args(argv)
    tables = (estimators,) if args.estimators else (channels, forgetting, round_trips)
    for i, table in enumerate(tables):
        if i:
            print()
        print("\n".join(table()))


if __name__ == "__main__":
    main()
