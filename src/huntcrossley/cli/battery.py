"""``huntcrossley battery``: every estimator on the material battery, judged pass or fail."""

from __future__ import annotations

import sys

from huntcrossley.cli.common import _method_names, _whole, emit_json, method_list


def cmd_battery(args):
    from huntcrossley._files import write_text
    from huntcrossley._json import dumps
    from huntcrossley.experiments.battery import (
        CASES,
        battery_methods,
        format_table,
        run_battery,
        select_cases,
    )
    from huntcrossley.report import figures

    methods = method_list(args.methods)
    methods = battery_methods(methods)
    cases = list(CASES) if args.cases is None else select_cases(args.cases)
    if args.out:  # before the run: names the outputs cannot take are refused at once
        figures.check_targets(args.out, ["battery"], ("txt", "png", "svg", "json"))
    print(f"battery: {len(cases)} cases x {len(methods)} methods, {args.jobs} process"
          + ("es" if args.jobs > 1 else ""), file=sys.stderr, flush=True)
    results = run_battery(methods, cases, jobs=args.jobs, progress=sys.stderr)
    table = format_table(results)
    failed = [r for r in results if not r.passed]
    summary = {m: {"passed": sum(r.passed for r in results if r.method == m),
                   "total": sum(r.method == m for r in results)} for m in methods}
    out = {"passed": len(results) - len(failed), "total": len(results), "methods": summary,
           "cases": [c.name for c in cases], "results": [r.as_dict() for r in results],
           "files": []}
    if args.out:
        paths = [write_text(args.out / "battery.txt", table + "\n")]
        paths += figures.save(figures.figure_battery(results), args.out, "battery")
        out["files"] = [str(p) for p in paths]
        json_path = args.out / "battery.json"
        out["files"].append(str(json_path))
        write_text(json_path, dumps(out) + "\n")
    if args.json:
        emit_json(out)
    else:
        print(table)
        for r in failed:
            print(f"FAIL {r.method} on {r.case}: {r.why}")
        for p in out["files"]:
            print(p)
    return 1 if failed else 0


def _battery_arguments(p):
    p.add_argument("--methods", default=None,
                   help="comma-separated subset (default: all but the paper-form variants): "
                        + ", ".join(_method_names()))
    p.add_argument("--cases", default=None, metavar="PATTERNS",
                   help="comma-separated case names or shell patterns, e.g. 'paper,*+hold' "
                        "(default: all 42; the names are in huntcrossley.experiments.battery.CASES)")
    p.add_argument("--jobs", type=_whole(1, 256), default=1,
                   help="worker processes (default 1); the results do not depend on it")
    p.add_argument("--out", default=None,
                   help="directory for the table (battery.txt, battery.json) and the pass/fail "
                        "figure (battery.png, .svg)")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.set_defaults(func=cmd_battery)
