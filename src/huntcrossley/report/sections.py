"""The report's sections: each lays out one study of :mod:`huntcrossley.experiments.reproduction`
(which runs it and derives every number quoted) as rows beside the paper's values, figures and
their captions; a section computes nothing of its own.

One function per section (:data:`EXPERIMENTS`, in the report's order), each returning an
:class:`Experiment`; :mod:`huntcrossley.report.reproduce` runs them, isolated, and writes the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from huntcrossley import paper
from huntcrossley.experiments import reproduction
from huntcrossley.experiments.reproduction import QUICK_BATTERY  # noqa: F401  (kept at its old path)

__all__ = ["EXPERIMENTS", "Experiment", "Spanning", "exp_battery", "exp_chebyshev", "exp_comparison",
           "exp_coverage", "exp_guape", "exp_monte_carlo", "exp_teleop"]


@dataclass(frozen=True)
class Spanning:
    """A table cell across ``columns`` columns (a regression's theta across K's, B's and n's)."""

    text: str
    columns: int


@dataclass
class Experiment:
    """What one experiment produced."""

    key: str
    title: str
    rows: list = field(default_factory=list)  # one list of cells per row, as ``columns``
    columns: tuple = ("quantity", "ours", "paper", "where and why they differ")
    figures: list = field(default_factory=list)  # paths of PNG files
    captions: dict = field(default_factory=dict)  # figure stem -> what it shows, what to notice
    tables: list = field(default_factory=list)  # further tables: (title, columns, rows)
    numbers: dict = field(default_factory=dict)
    intro: str = ""  # a paragraph above the table: what was run
    warnings: list = field(default_factory=list)  # lines the report shows as warnings
    error: str | None = None
    seconds: float = 0.0  # wall time, compilation included
    compile_seconds: float = 0.0  # of which compiling kernels (first use only; cached after)


def _fmt(value):
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float | np.floating):
        v = float(value)
        if not math.isfinite(v):
            return f"{v} (not finite)"
        return f"{v:.5g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


#: a force MSE below this (N^2: an RMS error of 1e-10 N, far below any force sensor) is round-off
#: (an exact model on a noise-free record), shown as such rather than as a result
ROUND_OFF_MSE = 1e-20


def _mse(value):
    """A force MSE as the report shows it: round-off said as such."""
    if value is not None and 0.0 <= value < ROUND_OFF_MSE:
        return f"0 to round-off ({float(value):.1e}: the model is exact on a noise-free record)"
    return value


def _mean_var(stats, digits):
    return f"{stats['mean']:.{digits}f} ({stats['var']:.3g})"


def exp_chebyshev(out, quick):
    """Section II: the projection check value and Fig. 1."""
    from huntcrossley.report import figures

    study = reproduction.chebyshev_study()
    m, num = study.runs["material"], study.numbers
    ex = Experiment("chebyshev", "Section II: Chebyshev approximation (Fig. 1)")
    theta = num["theta"]
    ex.numbers["theta"] = theta
    ex.rows.append([f"theta, {num['terms']} terms, N_d = {num['n_delta']:g}",
                    [round(v, 4) for v in theta], list(paper.THETA_PROJECTION),
                    "agrees to the paper's printed digits (it truncates; 4.8316 prints as 4.831)"])
    paths = figures.save(figures.figure_1(m, n_delta=num["n_delta"]), out, "figure1_chebyshev")
    ex.figures.append(paths[0])
    ex.captions["figure1_chebyshev"] = (
        "Fig. 1. Top: the elastic part K d^n (left, N) and the damping part B d^n (right, force per "
        f"unit rate, N s/m) of the Hunt-Crossley law with K = {m.K:g}, B = {m.B:g}, n = {m.n:g} "
        "(black), and their Chebyshev projections with 3, 4 and 5 terms (dashed) over 0 to L_d = "
        f"{1e3 * num['L_delta']:g} mm. "
        "Bottom: approximation minus law. Notice that each added term shrinks the error, and that it "
        "is largest at the ends of the range, near d = 0 above all, where d^1.5 is least like a "
        "polynomial.")
    return ex


def exp_comparison(out, quick):
    """Section III: Table I and Figs. 2 and 3."""
    from huntcrossley.estimators import ESTIMATORS
    from huntcrossley.experiments.comparison import paper_row
    from huntcrossley.report import figures

    study = reproduction.comparison_study(quick)
    setup, traj, results = study.setup, study.runs["trajectory"], study.runs["results"]
    units = figures.hc_units(setup.n)
    ex = Experiment("comparison", f"Section III: estimator comparison, Table I ({setup.duration:g} s) "
                                  "and Figs. 2-3")
    ex.intro = (
        f"Every estimator on one simulated record: {setup.duration:g} s at {1 / setup.dt:g} Hz of "
        f"x_d = {setup.offset:g} + {setup.amplitude:g} sin({setup.omega:g} t) m into K = {setup.K:g}, "
        f"B = {setup.B:g}, n = {setup.n:g}, with white Gaussian sensor noise sigma_F = "
        f"{setup.noise_force:g} N, sigma_x = {setup.noise_position:g} m and sigma_v = "
        f"{setup.noise_velocity:g} m/s (seed {setup.seed}). Mean and variance are taken from the "
        "convergence time t_c to the end (the final quarter if the estimate did not converge); the "
        "force MSE over the second half, against the noise-free force (docs/estimators.md). "
        "Converged is the paper's test (the 1 s trailing average within 5 % of the reference "
        "from t_c to the end); an estimator's own health, in the warnings above the table, judges "
        "otherwise (how well the data excite it, its intervals) and may differ: an estimate can "
        "settle on a record its health calls unexcited. The paper's row sits beside ours.")
    ex.columns = ("method", "converged (t_c s): ours / paper",
                  f"K ({units['K']}), mean (var): ours / paper",
                  f"B ({units['B']}), mean (var): ours / paper",
                  "n, mean (var): ours / paper", "force MSE (N^2): ours / paper",
                  "where and why they differ")
    for name, r in results.items():
        ex.numbers[name] = r.as_dict()
        if r.warning():
            ex.warnings.append(r.warning())
        theirs = paper_row(name) or {}
        cells = []
        for key, digits in (("K", 3), ("B", 3), ("n", 4)):
            ours = _mean_var(r.stats[key], digits) if r.stats.get(key) is not None else None
            their = f"{theirs[key][0]:.{digits}f} ({theirs[key][1]:.3g})" if key in theirs else "-"
            cells.append(f"{ours} / {their}" if ours else None)
        if r.stats.get("theta") is not None:  # a regression: no K, B, n, its theta across them
            mean, var = r.stats["theta"]["mean"], r.stats["theta"]["var"]
            cells = [Spanning("theta = [" + ", ".join(f"{v:.4f}" for v in mean) + "], variance of "
                              f"each entry at most {max(var):.3g} (no K, B, n: a regression's "
                              "coefficients)", 3)]
        converged = (f"{_fmt(r.converged)} ({_fmt(r.convergence_time)}) / "
                     f"{_fmt(theirs.get('converged'))}")
        mse = f"{_fmt(r.force_mse)} / {_fmt(theirs.get('force_mse'))}"
        paper_converged = theirs.get("converged")
        conv = ("converges" if r.converged else "does not converge in this run") + (
            ", where the paper's did not" if r.converged and paper_converged is False else
            ", as the paper found" if not r.converged and paper_converged is False else "")
        note = ESTIMATORS[name].study_note.format(floor=r.floor or math.nan, conv=conv,
                                                  terms=setup.terms)
        ex.rows.append([name, converged, *cells, mse, note])
    reference_theta = study.numbers["reference_theta"]
    reference = ", ".join(f"{v:.3g}" for v in reference_theta)
    captions = {
        "figure2_nonlinear": (
            "Fig. 2. The nonlinear estimators' K, B and n over time (each panel spans 0.5 to 1.5 "
            "times the truth, dashed), and below, the 50 ms RMS error of each one's force "
            "prediction against the noise-free force (log scale). Notice how fast each settles on "
            "the truth, and that B, whose term B d^n dd carries the least of the force, settles "
            "last and stays noisiest; the force errors end at the level the sensor noise allows."),
        "figure3_linearised": (
            f"Fig. 3. Haddadi's and Quad Poly's K, B and n (truth dashed), the Chebyshev RLS and "
            f"KF coefficients ({setup.terms} terms, L_d = {setup.L_delta:g} m; one colour per "
            f"coefficient, one line style per method, dashed the least-squares theta of the "
            f"noise-free record, [{reference}], which is what they converge to, not the "
            "projection; the panel is scaled to the record's second half, so the start's larger "
            "swings may leave it), and the 50 ms RMS force error. Notice that Quad Poly's K, B, n wander "
            "with the depth range visited, and that the Chebyshev estimators settle on the "
            "dashed values within a few seconds."),
    }
    for stem, fig in (("figure2_nonlinear", figures.figure_2(traj, results, setup)),
                      ("figure3_linearised", figures.figure_3(traj, results, setup,
                                                              reference=reference_theta))):
        ex.figures.append(figures.save(fig, out, stem)[0])
        ex.captions[stem] = captions[stem]
    return ex


def _plain(value):
    """A number in a sentence: ``10``, ``2.5``, ``1e6``."""
    return f"{value:g}".replace("e+0", "e").replace("e+", "e")


def _length(metres):
    """A depth in a sentence, in mm below a centimetre, else in cm."""
    return f"{metres * 1e3:g} mm" if metres < 0.01 else f"{metres * 1e2:g} cm"


def _percent(value):
    from huntcrossley.report.figures import percent

    return percent(value)


def _whole_percent(value):
    return f"{100 * value:.0f} %"


def exp_battery(out, quick):
    """Beyond section III: the material battery (every estimator with its defaults on materials,
    depths, motions and events that are not the paper's), pass or fail against fixed criteria."""
    from huntcrossley.experiments.battery import HOLD_S, LABELS, NOISE_FORCE, NOISE_RATE, SPIKE
    from huntcrossley.report import figures

    study = reproduction.battery_study(quick)
    results, num = study.runs["results"], study.numbers
    cases = num["cases"]
    ex = Experiment("battery", f"Beyond section III: the material battery ({len(cases)} cases"
                               + (", a subset" if quick else "") + ")")
    scope = num["scope"]
    events = [what for what, present in (
        (f"sensor noise ({100 * NOISE_FORCE:g} % of the RMS force, {100 * NOISE_RATE:g} % of the RMS "
         "rate)", scope["noisy"]),
        (f"a {HOLD_S:g} s hold at constant depth", scope["hold"]),
        (f"one sample of {SPIKE:g}x the RMS force", scope["spike"]),
        (f"a change of the material's K and B by a factor of {scope['change']:g}",
         scope["change"] is not None)) if present]
    ex.intro = (
        f"Every estimator with its defaults on {len(cases)} prescribed contacts "
        + (f"(a subset of the battery's {num['all_cases']}) " if quick else "")
        + f"that are not the paper's: materials with K from {_plain(scope['K'][0])} to "
        f"{_plain(scope['K'][1])} N/m^n and n from {_plain(scope['n'][0])} to {_plain(scope['n'][1])}, "
        f"depths from {_length(scope['depth'][0])} to {_length(scope['depth'][1])}, motion from "
        f"{_plain(scope['hz'][0])} to {_plain(scope['hz'][1])} Hz"
        + "".join(f", {e}" for e in events[:-1]) + (f" and {events[-1]}" if events else "")
        + " (huntcrossley.experiments.battery, "
        "`huntcrossley battery`). Criteria, on the estimate at the end (10 s after a change): "
        "noise-free, K and B "
        "within 2 % and n within 1 % for gradient descent, LM, EKF and UKF, 5 % and 2 % for "
        "Haddadi where its linearisation holds (where it does not, its health must not say "
        "converged); with noise, K within 5 %, n within 2 %, B within 10 % where the damping is at "
        "least 5 % of the force, else B's force error within the noise; the Chebyshev estimators "
        "and Quad Poly within 3x the force error of the least-squares optimum of their regressor "
        "(numpy lstsq over the final material); at most 200 samples rejected after the hold; the "
        "spike moves no estimate.")
    ex.columns = ("method", "passed", "tightest case: the judged error nearest its limit",
                  "ended not 'converged' (its own health)", "failed cases")
    for m, row in num["methods"].items():
        tight = row["tightest"]
        tight_text = "-" if tight is None else (
            f"{tight['case']}: {LABELS.get(tight['quantity'], tight['quantity'])} "
            f"{_percent(tight['error'])} (limit {_percent(tight['limit'])})")
        unhealthy = row["not_converged"]
        ex.rows.append([m, f"{row['passed']} of {row['total']}", tight_text,
                        f"{len(unhealthy)} of {row['total']}" + (
                            " (" + ", ".join(row["not_converged_health"]) + ")" if unhealthy else ""),
                        ", ".join(row["failed"]) or "-"])
    ex.numbers = num
    for r in results:
        if not r.passed:
            ex.warnings.append(f"{r.method} fails {r.case}: {r.why}")
    ex.figures.append(figures.save(figures.figure_battery(results), out, "battery",
                                   formats=("png",))[0])
    notes = []
    for kind, what in (("hold", "at most {:.0f} samples rejected once the motion resumes"),
                       ("spike", "the largest move of an estimate at the spike {:.2g} (relative)"),
                       ("change", "")):
        event = num["events"].get(kind)
        if event is None:
            continue
        text = f"the {kind} rows, {event['passed']} of {event['total']} passed"
        if event["worst_check"] is not None:
            text += ", " + what.format(event["worst_check"])
        notes.append(text)
    for label, errs in num["errors"].items():
        notes.append(f"the largest judged error of K, B and n {label}: median "
                     f"{_percent(errs['median'])}, worst {_percent(errs['worst'])}")
    worst = num.get("regression_worst")
    if worst:
        notes.append(f"the regressions' largest force error is {worst['method']}'s on {worst['case']} "
                     f"(n = {worst['n']:g}), {_percent(worst['force_rel'])} of the RMS "
                     f"force and {worst['to_optimum']:.3g}x the least-squares optimum of its regressor"
                     + (": there the basis, not the estimator, sets the error"
                        if worst["to_optimum"] < 1.5 else ""))
    tight = num["tightest"]
    ex.captions["battery"] = (
        f"The material battery, {num['passed']} of {num['total']} passed: a row per "
        "case, a column per estimator, green where every criterion held, red where one failed. "
        "Each cell holds the judged error nearest its limit: K, B or n relative to the truth for "
        "the methods that estimate them, F (the force error over the last 2 s, relative to the RMS "
        "force) for the Chebyshev estimators and Quad Poly, which estimate a regression, and B F "
        "(the force of B's error, relative to the RMS force) where B barely shows under noise. "
        "Notice " + "; ".join(notes) + f". The tightest cell is {tight['method']} on {tight['case']}, "
        f"{LABELS.get(tight['quantity'], tight['quantity'])} at {_percent(tight['error'])} against a "
        f"limit of {_percent(tight['limit'])}.")
    return ex


def exp_coverage(out, quick):
    """Beyond section III: how often each estimator's 95 % intervals of K, B, n and of the mean
    force cover the truth, and how often its "converged" is wrong (the calibration study)."""
    from huntcrossley.experiments.calibration import judged, z_rms_text
    from huntcrossley.report import figures
    from huntcrossley.report.coverage_figure import figure_coverage

    study = reproduction.coverage_study(quick)
    num = study.numbers
    table, seeds = num["table"], num["seeds"]
    runs = sum(e["runs"] for e in table.values())
    ex = Experiment("coverage", f"Beyond section III: calibration of the intervals ({runs} runs)")
    ex.numbers = num
    materials = "; ".join(f"{name} K = {K:g}, B = {B:g}, n = {n:g} at {1e3 * c:g} +- {1e3 * a:g} mm, "
                          f"{hz:g} Hz" for name, (K, B, n, c, a, hz) in num["materials"].items())
    ex.intro = (
        f"Every K, B, n estimator and force regression with its defaults on {len(num['materials'])} "
        f"materials over {seeds} noise seeds (huntcrossley.experiments.calibration, the sweep "
        "experiment `coverage`, examples/coverage.toml): 5 s sinusoidal indentations at 1 kHz with "
        "white Gaussian noise on the force (1 % of its peak), the depth (10 um) and the rate "
        f"(1 mm/s); {materials}. A parameter counts where the estimator marked it identified; "
        "where B is not, K's interval is judged against K + B v, the rate it weighed. F is the "
        "95 % interval of the mean force against the law's force at one point of the motion, its "
        "phase drawn from the seed; the force regressions, which give no K, B, n intervals, "
        "are judged on F alone. Each fraction carries its Wilson 95 % interval over the runs.")
    ex.columns = ("method", "K: covered / identified (fraction [95 %])", "B: covered / identified",
                  "n: covered / identified", "F: covered / with an interval", "ended 'converged'",
                  "'converged' with the truth outside the 99.9 % interval",
                  "RMS of error / sd, K, B, n, F (1: intervals of the right width; below, too wide), "
                  "in brackets the range right widths give by chance over as many runs")

    def cell(c, e):
        if c["fraction"] is None:
            return f"not identified in any of the {e['runs']} runs"
        lo, hi = c["fraction_interval"]
        return (f"{c['covered']} / {c['identified']} ({_whole_percent(c['fraction'])} "
                f"[{_whole_percent(lo)}, {_whole_percent(hi)}])")

    own = "no K, B, n intervals"
    for m, e in table.items():
        widths = ", ".join(z_rms_text(e[k]) if judged(e, k) else "-" for k in "KBnF")
        ex.rows.append([m, *(cell(e[k], e) if judged(e, k) else own for k in "KBn"), cell(e["F"], e),
                        f"{e['converged']} of {e['runs']}",
                        f"{e['converged_wrong']} of {e['converged']}" if judged(e, "K") else "-", widths])
        for k in ("K", "B", "n", "F"):
            c = e[k]
            if c["fraction"] is None or c["identified"] < 20 or not judged(e, k):
                continue
            if c["fraction"] < 0.85 or (k != "F" and c["fraction"] > 0.995):
                what = "the mean force" if k == "F" else k
                ex.warnings.append(f"{m}'s 95 % interval of {what} covers the truth in "
                                   f"{_whole_percent(c['fraction'])} of {c['identified']} runs")
    ex.figures.append(figures.save(figure_coverage(table), out, "coverage", formats=("png",))[0])
    worst = min(((m, k, e[k]) for m, e in table.items() for k in ("K", "B", "n", "F")
                 if e[k]["fraction"] is not None and judged(e, k)),
                key=lambda x: x[2]["fraction"], default=None)
    wrong = sum(e["converged_wrong"] for e in table.values() if judged(e, "K"))
    converged = sum(e["converged"] for e in table.values() if judged(e, "K"))
    ex.captions["coverage"] = (
        "Per estimator (a group) and quantity (a colour: K, B, n and the mean force F), the fraction "
        "of the runs that identified it whose 95 % interval covered the truth, whiskers its Wilson "
        "95 % interval, the nominal 95 % dashed and 85-99.5 % shaded; the count in each bar. "
        + ("" if worst is None else
           f"Notice the lowest, {worst[0]}'s {worst[1]} at {_whole_percent(worst[2]['fraction'])} of "
           f"{worst[2]['identified']}, ")
        + f"and that 'converged' came with a truth outside the 99.9 % interval in {wrong} of "
        f"{converged} converged runs of the K, B, n estimators.")
    return ex


#: what the unit of M's eigenvalue is (section IV: M = W_x^T Gamma_x W_x + Q^T Gamma_psi Q)
_M_UNIT = ("The eigenvalue has no single unit: M's entries pair the coefficients alpha (N) and beta "
           "(N s/m) with each other, weighted by gains the paper gives without units. ")


def exp_guape(out, quick):
    """Section IV: the follower alone under GuAPE."""
    from huntcrossley.report import figures

    study = reproduction.guape_study(quick)
    setup, run, s = study.setup, study.runs["run"], study.numbers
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
    ex.captions["guape"] = (
        "GuAPE alone (section IV). Top: the six Chebyshev coefficients theta_hat over time, each "
        "against its projection (dashed), from a start 1.5 times too large. Middle: the smallest "
        "eigenvalue of M (log scale; drawn at 1e-12 while M is singular, before contact has "
        "excited every direction); once it is positive the estimate is guaranteed to converge. "
        + _M_UNIT +
        "Bottom: tracking error x1 - y_r and the 50 ms RMS force error (right axis, log scale). "
        "Notice that theta_hat settles near, not on, the projection: it fits the depths the "
        "motion visits.")
    return ex


def exp_teleop(out, quick):
    """Sections V-VI: the 2 s round-trip teleoperator (Figs. 5 and 6), then the testbed beyond the
    paper: a degraded channel, every estimator in the loop, a material that changes."""
    from huntcrossley.report import figures

    study = reproduction.teleop_study(quick)
    setup, s = study.setup, study.numbers
    run, raw = study.runs["paper"], s["raw_rendering"]
    touch = "never" if s["first_contact"] is None else f"at {s['first_contact']:.2g} s"
    ex = Experiment("teleop", f"Sections V-VI: teleoperation, {setup.rtt:g} s round trip "
                              f"({setup.duration:g} s), and the testbed beyond the paper")
    ex.numbers = s
    ex.intro = (
        "Section V's master: a Smith predictor rendering the a-priori model until the follower's "
        "estimate arrives, then blending to it with its sigmoid alpha, F = alpha F2 + (1 - alpha) "
        "F1 (Fig. 4 is the paper's block diagram of this system, a drawing rather than a result: "
        "not redrawn). "
        "Section VI's simulation of it: the rows and figures below. Each run is one deterministic "
        "simulation (no sensor noise, as the paper's); the jittered channel's is one draw of its "
        "seed.")

    def figure(fig, stem, caption):
        path = figures.save(fig, out, stem)[0]
        ex.figures.append(path)
        ex.captions[Path(path).stem] = caption

    ex.rows += [
        (f"theta_hat after {setup.duration:g} s", s["theta_hat"], list(paper.TELEOP["theta_hat"]),
         "same pattern (alpha near, beta above the projection); device values are ours"),
        ("hand-over (sigmoid midpoint, s)", s["switch_time"], paper.TELEOP["switch_time"],
         f"triggered by the follower's {setup.handover_tol:g} N RMS criterion, then one-way delay "
         f"and {setup.beta_offset:g} s offset"),
        ("force MSE after the hand-over (N^2)", s["force_mse"], paper.TELEOP["force_mse"],
         "the final estimate over the same states: "
         + (f"{s['final_estimate_force_mse']:.2g}" if s["final_estimate_force_mse"] is not None
            else "none (no hand-over)") + " (docs/teleoperation.md)"),
        ("minimum rendered force (N)", s["min_rendered_force"], None,
         f"rendered as the paper does (raw blend) it dips to {raw['min_rendered_force']:.3g} N at "
         f"first contact, and the force MSE after the hand-over is {raw['force_mse']:.4g} N^2; here "
         f"the Chebyshev models are tapered in over {1e3 * setup.taper_depth:g} mm and the force "
         "clipped at 0 (docs/paper-notes.md)"),
        ("corrected Smith output MSE (N^2)", s["force_mse_corrected"], None,
         "much worse, as the paper found; not rendered"),
        ("M positive definite since (s)", s["M_pd_since"], "throughout",
         f"M = 0 until the follower first touches ({touch}); positive definite soon after"),
    ]
    figure(figures.figure_5(run), "figure5_teleoperation", (
        f"Fig. 5: positions (top), forces (middle) and the hand-over at the master (bottom), "
        f"{setup.rtt:g} s round trip. Notice the follower repeating the master's motion "
        f"{setup.rtt / 2:g} s later, the rendered force following the a-priori model F1 until the "
        "blend, then the received estimate F2, which lies on the environment's force at the master; "
        "and the corrected Smith output, which is worse."))
    figure(figures.figure_6(run), "figure6_parameters", (
        "Fig. 6: GuAPE's estimate against the projection of the true law (dashed), and the "
        f"smallest eigenvalue of M. Notice the estimate settling after the first touch ({touch}) "
        "near, not on, the projection (it fits the depths visited), and M, zero before any contact "
        f"(drawn at the floor), positive definite from {_fmt(s['M_pd_since'])} s on. " + _M_UNIT))

    d = s["jitter_loss"]
    fwd, bwd = d["channel"]["forward"], d["channel"]["backward"]
    jitter_ms, loss_pct = 1e3 * d["setting"]["jitter"], 100 * d["setting"]["loss"]
    ex.rows.append((f"force MSE after the hand-over, {jitter_ms:g} ms jitter, {loss_pct:g} % loss "
                    "(N^2)", d["force_mse"],
                    None, f"one draw of the channel (seed {d['setting']['seed']}; "
                    "docs/teleoperation.md gives the spread over seeds); "
                    f"hand-over at {_fmt(d['switch_time'])} s; lost {fwd['lost']} of "
                    f"{fwd['sent']} forward and {bwd['lost']} of {bwd['sent']} backward packets, "
                    f"{fwd['late_dropped']} and {bwd['late_dropped']} dropped as older than one held"))
    figure(figures.figure_teleop_channel(run, study.runs["jitter_loss"]), "teleop_channel", (
        f"{setup.rtt:g} s round trip over a channel with {jitter_ms:g} ms (normal) jitter and "
        f"{loss_pct:g} % loss each way, the ideal channel's run dashed. Notice that the follower's "
        "reference is a staircase of the newest packets, that the packets held are younger than "
        f"the nominal {setup.rtt / 2:g} s (the newest of many jittered packets is one that came "
        "early), and that the rendered force is that of the ideal channel to the eye: the model "
        "renders at the master's own position, whatever the channel does."))

    runs = study.runs["estimators"]
    rows = []
    for name in runs:
        e = s[f"estimator_{name}"]
        rows.append([name, e["model_kind"], e["handover_start"], _mse(e["force_mse"]),
                     _mse(e["force_mse_last_2s"]), e["transparency_rmse"], e["min_rendered_force"],
                     "GuAPE (paper)" if name == "guape" else "baseline controller"])
    ex.tables.append((
        f"Estimators in the loop, {setup.rtt:g} s round trip (docs/teleoperation.md)",
        ("estimator", "model sent", "hand-over starts (s)", "force MSE after the hand-over (N^2)",
         "force MSE, last 2 s (N^2)", "transparency: RMS rendered - environment (N)",
         "minimum rendered force (N)", "follower"), rows))
    figure(figures.figure_teleop_estimators(runs), "teleop_estimators", (
        f"Each estimator on the follower, {setup.rtt:g} s round trip: the error of the force "
        "rendered at the master (100 ms RMS), its hand-over marked, and the force MSE after the "
        "hand-over. Before the hand-over every run renders the same a-priori model; notice which "
        "estimators hand over, how soon, and how far below 1e-4 N^2 their error falls."))

    step = s["material_step"]
    changing = study.runs["material_step"]
    for label, changed in changing.items():
        ex.rows.append((f"material {step['from_K']:g} -> {step['to_K']:g} N/m^n at "
                        f"{step['time']:g} s of a {changed.setup.duration:g} s run, {label}: force MSE "
                        "over the last 2 s (N^2)",
                        _mse(s[f"material_step_{label}"]["force_mse_last_2s"]), None,
                        "the HC law is the material's own model; its innovation test restarts it"
                        if label == "lm" else
                        "forgetting sets the memory, 1/sigma s: the change must be that far back"))
    fold = step["to_K"] / step["from_K"]
    figure(figures.figure_teleop_material(changing), "teleop_material", (
        f"The material stiffens {fold:g}-fold under the tool (each run's environment force at its "
        "own master dotted). The master renders the old model until the follower's new estimate has "
        "crossed the channel; notice how fast each estimator forgets the old material: GuAPE "
        f"with a memory of about 1/sigma s ({1 / setup.forgetting:.3g} s by default, "
        f"{1 / step['fast_forgetting']:.3g} s at {step['fast_forgetting']:g} /s), "
        "LM at once, since its innovation test takes the persistent error as a change and restarts "
        f"its window on the new material (its largest rendered force: "
        f"{step['lm_max_rendered_force']:.3g} N)."))
    return ex


def exp_monte_carlo(out, quick):
    """Section III over many seeds (a sweep on a local dask cluster): mean and spread of Table I."""
    from huntcrossley.experiments.comparison import paper_row
    from huntcrossley.sweep.plots import FEW_RUNS, write_figures
    from huntcrossley.sweep.table import RANGE_RUNS

    study = reproduction.monte_carlo_study(quick)
    setup, table, seeds = study.setup, study.runs["table"], len(study.numbers["seeds"])
    if seeds >= RANGE_RUNS:
        spread_of, which, ours = ("the central 95 % of single runs", "95 % of runs",
                                  "the central 95 % of our runs")
    else:  # too few runs for a central 95 % (sweep.table): their smallest and largest
        spread_of = f"the smallest and largest of the {seeds} runs (too few for a central 95 %)"
        which, ours = f"min, max of {seeds} runs", f"all {seeds} of our runs"
    ex = Experiment("monte_carlo", f"Section III over {seeds} seeds: Table I's mean and {spread_of} "
                                   f"({setup.duration:g} s each, default noise)")
    ex.numbers = study.numbers
    ex.columns = ("method", "runs converged", f"K, B, n: mean [{which}]",
                  f"force MSE (N^2): mean [{which}]", "paper's force MSE (one run)",
                  "the paper's run against ours")

    def spread(entry):
        if not entry or not entry["runs"]:
            return "-"
        lo, hi = entry["range95"]
        return f"{entry['mean']:.5g} [{lo:.5g}, {hi:.5g}]"

    for name, row in table.rows.items():
        theirs = paper_row(name)
        where = study.numbers["paper_against_ours"].get(name)
        conv = row["converged"]
        ex.rows.append([name, f"{round(conv['mean'] * conv['runs'])} of {conv['runs']}",
                        "; ".join(spread(row.get(k)) for k in ("K", "B", "n")) if "K" in row
                        and row["K"]["runs"] else "-", spread(row["force_mse"]),
                        theirs["force_mse"] if theirs else None,
                        "-" if where is None else
                        f"its force MSE is {where} {ours}"])
    paths = write_figures(table.dataset, out, prefix="monte_carlo_", formats=("png",))
    ex.figures += paths
    if seeds < FEW_RUNS:
        drawn = ("Each run is a circle and the line their median (too few runs for a box). ",
                 "spread of runs", "runs away from it are a bias")
    else:
        drawn = ("A box spans the middle half of the runs and its line is the median; the whiskers "
                 "reach the furthest run within 1.5 box lengths of the box, and points mark runs "
                 f"beyond (a panel of fewer than {FEW_RUNS} runs, where some runs gave no value, shows "
                 "its runs as circles and their median instead). ", "box", "a box away from it is a bias")
    for path in paths:
        ex.captions[Path(path).stem] = (
            f"Table I over {seeds} seeds: for each estimator (a row), the spread over the seeds of "
            "K, B and n, each the mean of the estimate from its convergence time t_c to the end "
            "(the final quarter if it did not converge), and of the force MSE over the second "
            "half against the noise-free force; each panel on its own scale, the truth dashed. "
            f"{drawn[0]}A dash marks a quantity the estimator does not have (the Chebyshev estimators "
            "estimate a regression's theta, not K, B and n). Notice where the dashed truth "
            f"falls against each {drawn[1]}: {drawn[2]}, not noise.")
    return ex


EXPERIMENTS = [
    ("chebyshev", "Chebyshev projection and Fig. 1", exp_chebyshev),
    ("comparison", "Table I and Figs. 2-3", exp_comparison),
    ("battery", "the material battery", exp_battery),
    ("coverage", "calibration of the intervals", exp_coverage),
    ("guape", "GuAPE", exp_guape),
    ("teleop", "teleoperation, Figs. 5-6", exp_teleop),
    ("monte_carlo", "Table I over seeds (a dask sweep)", exp_monte_carlo),
]
