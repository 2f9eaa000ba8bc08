"""``huntcrossley reproduce``: every experiment of the paper into one HTML report."""

from __future__ import annotations

import sys

from huntcrossley.cli.common import PROG


def cmd_reproduce(args):
    from pathlib import Path

    from huntcrossley.report.reproduce import Interrupted, run_all

    try:
        done = run_all(args.out, quick=args.quick, progress=sys.stderr, compile_ahead=True)
    except Interrupted as exc:
        print(Path(args.out) / "report.html")
        print(Path(args.out) / "results.json")
        print(f"{PROG}: interrupted: the report holds the {len(exc.experiments)} experiment(s) that "
              "finished and is marked incomplete", file=sys.stderr)
        return 130
    print(Path(args.out) / "report.html")
    print(Path(args.out) / "results.json")
    warned = [(e.key, len(e.warnings)) for e in done if e.warnings]
    if warned:  # the report shows them; one line here, so that a run's console does not hide them
        print(f"{PROG}: warning: the report lists {sum(n for _, n in warned)} warning(s), in "
              + ", ".join(f"{key} ({n})" for key, n in warned)
              + f": see {Path(args.out) / 'report.html'}", file=sys.stderr)
    failed = [e.key for e in done if e.error]
    if failed:
        print(f"{PROG}: error: experiment(s) failed: {', '.join(failed)} (see the report)",
              file=sys.stderr)
        return 1
    return 0


def _reproduce_arguments(p):
    p.add_argument("--out", default="out", help="output directory (default ./out)")
    p.add_argument("--quick", action="store_true",
                   help="shorter experiments: about 20 s once the kernels are compiled (the first "
                        "run also compiles them, about three minutes, cached afterwards)")
    p.set_defaults(func=cmd_reproduce)
