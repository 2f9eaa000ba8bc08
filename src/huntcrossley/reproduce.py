"""One command reproduces the paper: every experiment, one self-contained HTML report.

``run_all`` runs the experiments of sections II, III, IV and VI on the built-in defaults, each
isolated (a failure is recorded in the report and the exit status, and the others still run), and
writes ``report.html`` (figures embedded, no network needed), ``results.json`` (every number) and
the figure files. Every row of the report sets ours beside the paper's value and says in one line
where and why they differ.
"""

from __future__ import annotations

import base64
import html
import json
import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from huntcrossley import paper
from huntcrossley._json import jsonable

__all__ = ["Experiment", "EXPERIMENTS", "run_all", "write_report"]


@dataclass
class Experiment:
    """What one experiment produced."""

    key: str
    title: str
    rows: list = field(default_factory=list)  # one list of cells per row, as ``columns``
    columns: tuple = ("quantity", "ours", "paper", "where and why they differ")
    figures: list = field(default_factory=list)  # paths of PNG files
    numbers: dict = field(default_factory=dict)
    error: str | None = None
    seconds: float = 0.0


def _fmt(value):
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float | np.floating):
        v = float(value)
        if not math.isfinite(v):
            return "-"
        return f"{v:.5g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def exp_chebyshev(out, quick):
    """Section II: the projection check value and Fig. 1."""
    from huntcrossley import figures
    from huntcrossley.chebyshev import ChebyshevBasis
    from huntcrossley.contact import HuntCrossley

    ex = Experiment("chebyshev", "Section II: Chebyshev approximation (Fig. 1)")
    theta = ChebyshevBasis(terms=3, n_delta=20.0).project(HuntCrossley(300.0, 122.0, 1.5))
    ex.numbers["theta"] = theta
    ex.rows.append(["theta, 3 terms, N_d = 20", [round(v, 4) for v in theta], list(paper.THETA_PROJECTION),
                    "agrees to the paper's printed digits (it truncates; 4.8316 prints as 4.831)"])
    paths = figures.save(figures.figure_1(), out, "figure1_chebyshev")
    ex.figures.append(paths[0])
    return ex


def exp_comparison(out, quick):
    """Section III: Table I and Figs. 2 and 3."""
    from huntcrossley import figures
    from huntcrossley.comparison import compare, paper_row
    from huntcrossley.estimators import ESTIMATORS
    from huntcrossley.scenarios import COMPARISON

    setup = COMPARISON.with_(duration=5.0) if quick else COMPARISON
    traj, results = compare(setup)
    ex = Experiment("comparison", f"Section III: estimator comparison, Table I ({setup.duration:g} s, "
                                  f"default noise, seed {setup.seed}) and Figs. 2-3")
    ex.columns = ("method", "converged (t_c s): ours / paper", "K, B, n or theta: ours (mean)",
                  "K, B, n: paper", "force MSE (N^2): ours / paper", "where and why they differ")
    for name, r in results.items():
        ex.numbers[name] = r.as_dict()
        theirs = paper_row(name) or {}
        if "K" in r.stats:
            ours = [round(r.stats[k]["mean"], 4) for k in ("K", "B", "n")]
            their_hc = [theirs[k][0] for k in ("K", "B", "n")] if "K" in theirs else None
        else:
            ours, their_hc = [round(v, 4) for v in r.stats["theta"]["mean"]], None
        converged = (f"{_fmt(r.converged)} ({_fmt(r.convergence_time)}) / "
                     f"{_fmt(theirs.get('converged'))}")
        mse = f"{_fmt(r.force_mse)} / {_fmt(theirs.get('force_mse'))}"
        paper_converged = theirs.get("converged")
        conv = ("converges" if r.converged else "does not converge in this run") + (
            ", where the paper's did not" if r.converged and paper_converged is False else
            ", as the paper found" if not r.converged and paper_converged is False else "")
        note = ESTIMATORS[name].study_note.format(floor=r.floor or math.nan, conv=conv,
                                                  terms=setup.terms)
        ex.rows.append([name, converged, ours, their_hc, mse, note])
    for stem, fig in (("figure2_nonlinear", figures.figure_2(traj, results, setup)),
                      ("figure3_linearised", figures.figure_3(traj, results, setup))):
        ex.figures.append(figures.save(fig, out, stem)[0])
    return ex


def exp_guape(out, quick):
    """Section IV: the follower alone under GuAPE."""
    from huntcrossley import figures
    from huntcrossley.scenarios import GUAPE
    from huntcrossley.simulate import simulate_guape

    setup = GUAPE.with_(duration=3.0) if quick else GUAPE
    run = simulate_guape(setup)
    s = run.summary()
    ex = Experiment("guape", f"Section IV: GuAPE, the follower alone ({setup.duration:g} s)")
    ex.numbers = s
    ex.rows += [
        ("theta_hat (final)", s["theta_hat"], None, "the paper gives no standalone run; projection: "
         + _fmt(s["theta_true"])),
        ("M positive definite since (s)", s["M_pd_since"], None, "once contact has excited every "
         "direction; the paper: 'positive definite for the entire duration'"),
        ("force MSE, second half (N^2)", s["force_mse"], None, "3-term fit to the visited depths"),
        ("tracking RMSE (m)", s["tracking_rmse"], None, ""),
    ]
    ex.figures.append(figures.save(figures.figure_guape(run, setup), out, "guape")[0])
    return ex


def exp_teleop(out, quick):
    """Section VI: the 2 s round-trip teleoperator, Figs. 5 and 6."""
    from huntcrossley import figures
    from huntcrossley.scenarios import TELEOP
    from huntcrossley.simulate import pd_since
    from huntcrossley.teleop import simulate_teleop

    run = simulate_teleop(TELEOP)
    s = run.summary()
    s["M_pd_since"] = pd_since(run.t, run.lambda_min)
    ex = Experiment("teleop", f"Section VI: teleoperation, {TELEOP.rtt:g} s round trip "
                              f"({TELEOP.duration:g} s)")
    ex.numbers = s
    ex.rows += [
        ("theta_hat after 10 s", s["theta_hat"], list(paper.TELEOP["theta_hat"]),
         "same pattern (alpha near, beta above the projection); device values are ours"),
        ("hand-over (sigmoid midpoint, s)", s["switch_time"], 2.5,
         "triggered by the follower's 0.01 N RMS criterion, then one-way delay and 0.5 s offset"),
        ("force MSE after the hand-over (N^2)", s["force_mse"], 4.425e-7,
         "issue target 1e-5; the final estimate over the same states: "
         + (f"{s['final_estimate_force_mse']:.2g}" if s["final_estimate_force_mse"] is not None
            else "none (no hand-over)") + " (docs/teleoperation.md)"),
        ("corrected Smith output MSE (N^2)", s["force_mse_corrected"], None,
         "much worse, as the paper found; not rendered"),
        ("M positive definite since (s)", s["M_pd_since"], "throughout",
         "M = 0 until the follower first touches (about 1.1 s); positive definite soon after"),
    ]
    ex.figures.append(figures.save(figures.figure_5(run), out, "figure5_teleoperation")[0])
    ex.figures.append(figures.save(figures.figure_6(run), out, "figure6_parameters")[0])
    return ex


def exp_monte_carlo(out, quick):
    """Section III over many seeds (a sweep on a local dask cluster): mean and spread of Table I."""
    from huntcrossley.comparison import paper_row
    from huntcrossley.scenarios import COMPARISON
    from huntcrossley.sweep import monte_carlo_table
    from huntcrossley.sweep.plots import write_figures

    seeds, setup = (4, COMPARISON.with_(duration=5.0)) if quick else (10, COMPARISON)
    table = monte_carlo_table(seeds, setup, processes=not quick)  # threads: no start-up cost
    ex = Experiment("monte_carlo", f"Section III over {seeds} seeds: Table I's mean and the central "
                                   f"95 % of single runs ({setup.duration:g} s each, default noise)")
    ex.numbers = table.as_dict()
    ex.columns = ("method", "runs converged", "K, B, n: mean [95 % of runs]",
                  "force MSE (N^2): mean [95 % of runs]", "paper's force MSE (one run)",
                  "the paper's run against ours")

    def spread(entry):
        if not entry or not entry["runs"]:
            return "-"
        lo, hi = entry["range95"]
        return f"{entry['mean']:.5g} [{lo:.5g}, {hi:.5g}]"

    for name, row in table.rows.items():
        theirs = paper_row(name)
        paper = theirs["force_mse"] if theirs else None
        conv = row["converged"]
        lo, hi = row["force_mse"]["range95"]
        where = ("-" if paper is None else "within" if lo <= paper <= hi else
                 "below" if paper < lo else "above")
        ex.rows.append([name, f"{round(conv['mean'] * conv['runs'])} of {conv['runs']}",
                        "; ".join(spread(row.get(k)) for k in ("K", "B", "n")) if "K" in row
                        and row["K"]["runs"] else "-", spread(row["force_mse"]), paper,
                        f"its force MSE is {where} the central 95 % of our runs"])
    ex.figures += write_figures(table.dataset, out, prefix="monte_carlo_", formats=("png",))
    return ex


EXPERIMENTS = [
    ("chebyshev", "Chebyshev projection and Fig. 1", exp_chebyshev),
    ("comparison", "Table I and Figs. 2-3", exp_comparison),
    ("guape", "GuAPE", exp_guape),
    ("teleop", "teleoperation, Figs. 5-6", exp_teleop),
    ("monte_carlo", "Table I over seeds (a dask sweep)", exp_monte_carlo),
]


def run_all(out, *, quick=False, progress=None, experiments=None):
    """Run every experiment into ``out``; returns the list of :class:`Experiment`."""
    out = Path(out)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    todo = experiments or EXPERIMENTS
    done = []
    for i, (key, label, fn) in enumerate(todo, 1):
        if progress is not None:
            print(f"[{i}/{len(todo)}] {label} ...", end="", file=progress, flush=True)
        start = time.perf_counter()
        try:
            ex = fn(fig_dir, quick)
        except Exception as exc:  # one experiment's failure must not lose the others
            ex = Experiment(key, label, error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")
        ex.seconds = time.perf_counter() - start
        done.append(ex)
        if progress is not None:
            print(" FAILED" if ex.error else f" {ex.seconds:.1f} s", file=progress, flush=True)
    write_report(done, out, quick=quick)
    return done


def _img(path):
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(Path(path).stem)}" src="data:image/png;base64,{data}">'


def write_report(experiments, out, *, quick=False):
    """Write ``report.html`` and ``results.json`` for ``experiments`` into ``out``."""
    out = Path(out)
    failed = [e for e in experiments if e.error]
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>huntcrossley: reproduction of the paper</title><style>",
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}",
        "table{border-collapse:collapse;margin:1em 0;width:100%}td,th{border:1px solid #ccc;"
        "padding:4px 8px;text-align:left;vertical-align:top;font-size:14px}th{background:#eee}",
        "img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}.fail{color:#b00}pre{white-space:"
        "pre-wrap;background:#f8f8f8;padding:1em}",
        "</style></head><body>",
        "<h1>Guaranteed parameter estimation of the Hunt-Crossley model: reproduction</h1>",
        f"<p>{'Quick run (shortened experiments). ' if quick else ''}"
        f"{len(experiments) - len(failed)} of {len(experiments)} experiments succeeded. "
        "Each row sets our number beside the paper's and says where and why they differ.</p>",
    ]
    for ex in experiments:
        parts.append(f"<section id='{ex.key}'><h2>{html.escape(ex.title)}</h2>")
        if ex.error:
            parts.append(f"<p class='fail'>This experiment failed.</p><pre>{html.escape(ex.error)}</pre>")
        else:
            head = "".join(f"<th>{html.escape(c)}</th>" for c in ex.columns)
            parts.append(f"<p>{ex.seconds:.1f} s</p><table><tr>{head}</tr>")
            for row in ex.rows:
                cells = "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in row)
                parts.append(f"<tr>{cells}</tr>")
            parts.append("</table>")
            parts += [_img(p) for p in ex.figures]
        parts.append("</section>")
    # a check a browser runs: every embedded figure decoded
    parts.append(
        "<script>window.addEventListener('load',function(){var i=document.images,n=0;"
        "for(var k=0;k<i.length;k++){if(i[k].complete&&i[k].naturalWidth>0)n++;}"
        "document.body.setAttribute('data-images-ok',n+'/'+i.length);});</script>"
    )
    parts.append("</body></html>")
    (out / "report.html").write_text("\n".join(parts), encoding="utf-8")
    results = {ex.key: {"title": ex.title, "ok": ex.error is None, "error": ex.error,
                        "seconds": ex.seconds, "numbers": ex.numbers,
                        "figures": [str(p) for p in ex.figures]} for ex in experiments}
    (out / "results.json").write_text(json.dumps(jsonable(results), indent=2), encoding="utf-8")
    return out / "report.html"
