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
    captions: dict = field(default_factory=dict)  # figure path -> what it shows, what to notice
    tables: list = field(default_factory=list)  # further tables: (title, columns, rows)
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
    """Sections V-VI: the 2 s round-trip teleoperator (Figs. 5 and 6), then the testbed beyond the
    paper: a degraded channel, every estimator in the loop, a material that changes."""
    from huntcrossley import figures
    from huntcrossley.estimators import ESTIMATORS
    from huntcrossley.scenarios import TELEOP
    from huntcrossley.simulate import pd_since
    from huntcrossley.teleop import simulate_teleop

    run = simulate_teleop(TELEOP)
    s = run.summary()
    s["M_pd_since"] = pd_since(run.t, run.lambda_min)
    raw = simulate_teleop(TELEOP.with_(no_pull=False), monitor=False).summary()
    ex = Experiment("teleop", f"Section VI: teleoperation, {TELEOP.rtt:g} s round trip "
                              f"({TELEOP.duration:g} s), and the testbed beyond the paper")
    ex.numbers = s

    def figure(fig, stem, caption):
        path = figures.save(fig, out, stem)[0]
        ex.figures.append(path)
        ex.captions[str(path)] = caption

    ex.numbers["raw_rendering"] = {k: raw[k] for k in ("force_mse", "min_rendered_force",
                                                       "switch_time")}
    ex.rows += [
        ("theta_hat after 10 s", s["theta_hat"], list(paper.TELEOP["theta_hat"]),
         "same pattern (alpha near, beta above the projection); device values are ours"),
        ("hand-over (sigmoid midpoint, s)", s["switch_time"], 2.5,
         "triggered by the follower's 0.01 N RMS criterion, then one-way delay and 0.5 s offset"),
        ("force MSE after the hand-over (N^2)", s["force_mse"], 4.425e-7,
         "the final estimate over the same states: "
         + (f"{s['final_estimate_force_mse']:.2g}" if s["final_estimate_force_mse"] is not None
            else "none (no hand-over)") + " (docs/teleoperation.md)"),
        ("minimum rendered force (N)", s["min_rendered_force"], None,
         f"rendered as the paper does (raw blend) it dips to {raw['min_rendered_force']:.3g} N at "
         f"first contact, and the force MSE after the hand-over is {raw['force_mse']:.4g} N^2; here "
         "the Chebyshev models are tapered in over 5 mm and the force clipped at 0 "
         "(docs/paper-notes.md)"),
        ("corrected Smith output MSE (N^2)", s["force_mse_corrected"], None,
         "much worse, as the paper found; not rendered"),
        ("M positive definite since (s)", s["M_pd_since"], "throughout",
         "M = 0 until the follower first touches (about 1.1 s); positive definite soon after"),
    ]
    figure(figures.figure_5(run), "figure5_teleoperation", (
        "Fig. 5: positions (top), forces (middle) and the hand-over at the master (bottom), 2 s "
        "round trip. Notice the follower repeating the master's motion 1 s later, the rendered "
        "force following the a-priori model F1 until the blend, then the received estimate F2, "
        "which lies on the environment's force at the master; and the corrected Smith output, "
        "which is worse."))
    figure(figures.figure_6(run), "figure6_parameters", (
        "Fig. 6: GuAPE's estimate against the projection of the true law (dashed), and the "
        "smallest eigenvalue of M. Notice the estimate settling within a second of the first "
        "touch (1.1 s) near, not on, the projection (it fits the depths visited), and M, zero "
        "before any contact (drawn at the floor), positive definite from then on."))

    # a degraded channel: 50 ms jitter and 5 % loss each way
    noisy = TELEOP.with_(jitter=0.05, loss=0.05)
    degraded = simulate_teleop(noisy, monitor=False)
    d = degraded.summary()
    fwd, bwd = d["channel"]["forward"], d["channel"]["backward"]
    ex.numbers["jitter_loss"] = d
    ex.rows.append(("force MSE after the hand-over, 50 ms jitter, 5 % loss (N^2)", d["force_mse"],
                    None, f"hand-over at {_fmt(d['switch_time'])} s; lost {fwd['lost']} of "
                    f"{fwd['sent']} forward and {bwd['lost']} of {bwd['sent']} backward packets, "
                    f"{fwd['late_dropped']} and {bwd['late_dropped']} dropped as older than one held"))
    figure(figures.figure_teleop_channel(run, degraded), "teleop_channel", (
        "2 s round trip over a channel with 50 ms (normal) jitter and 5 % loss each way, the "
        "ideal channel's run dashed. Notice that the follower's reference is a staircase of the "
        "newest packets, that the packets held are younger than the nominal 1 s (the newest of many "
        "jittered packets is one that came early), and that the rendered force is that of the "
        "ideal channel to the eye: the model renders at the master's own position, whatever the "
        "channel does."))

    # every estimator in the loop
    names = ["guape"] + (["chebyshev_kf", "lm"] if quick else list(ESTIMATORS))
    runs = {name: simulate_teleop(TELEOP.with_(estimator=name), monitor=False) for name in names}
    rows = []
    for name, r in runs.items():
        e = r.summary()
        ex.numbers[f"estimator_{name}"] = {k: e[k] for k in (
            "force_mse", "force_mse_last_2s", "transparency_rmse", "handover_start", "switch_time",
            "min_rendered_force", "tracking_rmse", "model_kind", "completed")}
        rows.append([name, e["model_kind"], e["handover_start"], e["force_mse"],
                     e["force_mse_last_2s"], e["transparency_rmse"], e["min_rendered_force"],
                     "GuAPE (paper)" if name == "guape" else "baseline controller"])
    ex.tables.append((
        "Estimators in the loop, 2 s round trip (docs/teleoperation.md)",
        ("estimator", "model sent", "hand-over starts (s)", "force MSE after the hand-over (N^2)",
         "force MSE, last 2 s (N^2)", "transparency: RMS rendered - environment (N)",
         "minimum rendered force (N)", "follower"), rows))
    figure(figures.figure_teleop_estimators(runs), "teleop_estimators", (
        "Each estimator on the follower, 2 s round trip: the error of the force rendered at the "
        "master (100 ms RMS), its hand-over marked, and the force MSE after the hand-over. Before "
        "the hand-over every run renders the same a-priori model; notice which estimators hand "
        "over, how soon, and how far below 1e-4 N^2 their error falls."))

    # a material that changes under the tool
    step = TELEOP.with_(duration=10.0 if quick else 20.0,
                        material_step=(900.0, TELEOP.B, TELEOP.n, 5.0 if quick else 8.0))
    changing = {"GuAPE, forgetting 0.5 /s": simulate_teleop(step, monitor=False),
                "GuAPE, forgetting 1 /s": simulate_teleop(step.with_(forgetting=1.0), monitor=False),
                "lm": simulate_teleop(step.with_(estimator="lm"), monitor=False)}
    for label, r in changing.items():
        m = r.summary()
        ex.numbers[f"material_step_{label}"] = {k: m[k] for k in ("force_mse_last_2s",
                                                                  "min_rendered_force")}
        ex.rows.append((f"material 300 -> 900 N/m^n at {step.material_step[3]:g} s, {label}: force "
                        "MSE over the last 2 s (N^2)", m["force_mse_last_2s"], None,
                        "the HC law is the material's own model" if label == "lm" else
                        "forgetting sets the memory, 1/sigma s: the change must be that far back"))
    figure(figures.figure_teleop_material(changing), "teleop_material", (
        "The material stiffens threefold under the tool (each run's environment force at its own "
        "master dotted). The master renders the old model until the follower's new estimate has "
        "crossed the channel; notice how fast each estimator forgets the old material (GuAPE with "
        f"its default 2 s memory still errs {step.duration - step.material_step[3]:g} s later, "
        "with 1 s less, LM not at all once its window holds only the new material), and the "
        "transient model LM renders while its window straddles the change: a peak of "
        f"{changing['lm'].F_render.max():.3g} N."))
    return ex


EXPERIMENTS = [
    ("chebyshev", "Chebyshev projection and Fig. 1", exp_chebyshev),
    ("comparison", "Table I and Figs. 2-3", exp_comparison),
    ("guape", "GuAPE", exp_guape),
    ("teleop", "teleoperation, Figs. 5-6", exp_teleop),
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
            for title, columns, rows in ex.tables:
                head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
                parts.append(f"<h3>{html.escape(title)}</h3><table><tr>{head}</tr>")
                parts += ["<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in row) + "</tr>"
                          for row in rows]
                parts.append("</table>")
            for p in ex.figures:
                caption = ex.captions.get(str(p))
                parts.append(f"<figure>{_img(p)}" + (f"<figcaption>{html.escape(caption)}</figcaption>"
                                                     if caption else "") + "</figure>")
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
