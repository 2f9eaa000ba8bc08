"""``huntcrossley compare``: section III, every estimator side by side (Table I, Figs. 2-3)."""

from __future__ import annotations

import dataclasses
import sys

from huntcrossley.cli.common import (
    PROG,
    _bounded,
    _longest,
    _method_names,
    _whole,
    emit_json,
    method_list,
    positive,
)


def cmd_compare(args):
    from huntcrossley.experiments.comparison import compare, format_table
    from huntcrossley.experiments.scenarios import COMPARISON
    from huntcrossley.report import figures

    setup = COMPARISON.with_(
        duration=args.duration, seed=args.seed, noise_force=args.noise_force,
        noise_position=args.noise_position, noise_velocity=args.noise_velocity,
    )
    methods = method_list(args.methods)
    drawn = ((2, "figure2_nonlinear", figures.figure_2), (3, "figure3_linearised", figures.figure_3))
    if args.out:  # before the run: a name the figures cannot take is refused at once
        figures.check_targets(args.out, [stem for _, stem, _ in drawn])
    traj, results = compare(setup, methods, progress=sys.stderr)
    for r in results.values():
        if r.warning():
            print(f"{PROG}: warning: {r.warning()}", file=sys.stderr)
    paths = []
    if args.out:
        for number, stem, draw in drawn:
            if figures.methods_in(number, results):
                paths += figures.save(draw(traj, results, setup), args.out, stem)
            else:  # an empty figure would say nothing
                print(f"{PROG}: note: Fig. {number} not drawn: none of the methods run is in it",
                      file=sys.stderr)
    if args.json:
        emit_json({"setup": dataclasses.asdict(setup),
                   "methods": {k: r.as_dict() for k, r in results.items()},
                   "figures": [str(p) for p in paths]})
        return 0
    print(format_table(results, setup))
    for p in paths:
        print(p)
    return 0


def _compare_arguments(p):
    from huntcrossley.experiments.scenarios import NOISE_LIMITS

    p.add_argument("--duration", type=positive, default=20.0,
                   help=f"simulated seconds (default 20; {_longest()})")
    p.add_argument("--seed", type=_whole(0), default=0, help="noise seed, a whole number >= 0 (default 0)")
    for flag, name, what, default in (("--noise-force", "noise_force", "force", 0.01),
                                      ("--noise-position", "noise_position", "position", 1e-5),
                                      ("--noise-velocity", "noise_velocity", "velocity", 1e-3)):
        limit, unit = NOISE_LIMITS[name]
        p.add_argument(flag, type=_bounded("nonnegative", limit), default=default,
                       help=f"{what} noise sigma, {unit} (default {default:g}; at most {limit:g})")
    p.add_argument("--methods", default=None,
                   help="comma-separated subset (default: all): " + ", ".join(_method_names()))
    p.add_argument("--out", default=None, help="directory for Figs. 2 and 3 (PNG and SVG)")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=cmd_compare)
