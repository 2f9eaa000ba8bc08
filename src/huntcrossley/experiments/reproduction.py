"""The studies the reproduction report lays out: each runs one of the paper's experiments (or one
beyond it) on the built-in defaults and derives every number its section quotes.

One function per report section, each returning a :class:`Study`: the setup it ran, the runs the
figures draw (``runs``) and the numbers the tables and captions quote (``numbers``), so that
:mod:`huntcrossley.report.sections` only lays them out and no caption carries a number of its own.

>>> study = chebyshev_study()
>>> [round(float(v), 4) for v in study.numbers["theta"]]
[4.0263, 4.8316, 0.6902, 1.6374, 1.9649, 0.2807]
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from huntcrossley import paper

__all__ = ["AHEAD_FIRST", "FULL", "QUICK", "QUICK_BATTERY", "QUICK_TELEOP", "Study", "battery_study",
           "chebyshev_reference", "chebyshev_study", "compile_ahead", "comparison_study", "coverage_study",
           "first_contact", "guape_study", "monte_carlo_study", "shortened", "teleop_study"]


@dataclass
class Study:
    """What one study ran and found.

    Attributes
    ----------
    setup : object
        The scenario it ran (a setup dataclass), or None.
    runs : dict
        The simulated records and results the figures draw, by name.
    numbers : dict
        Every number the section quotes (tables and captions), by name.
    """

    setup: object = None
    runs: dict = field(default_factory=dict)
    numbers: dict = field(default_factory=dict)


#: what :func:`compile_ahead` compiles first: the joint filters, the costliest to compile, which
#: the reproduction's comparison comes to after six others (their paper forms share their kernels)
AHEAD_FIRST = ("ukf", "ekf", "bayes")
#: the estimators a quick reproduction runs on the teleoperator's follower (a full one: all)
QUICK_TELEOP = ("chebyshev_kf", "lm")
#: what a quick reproduction (``reproduce --quick``) shortens beyond those two, its value against
#: a full run's: the studies take them from here and the report lists them (:func:`shortened`)
QUICK = {"comparison_s": 5.0, "coverage_seeds": 3, "guape_s": 3.0, "step_s": 10.0, "step_at_s": 5.0,
         "monte_carlo_seeds": 4}
FULL = {"coverage_seeds": 10, "step_s": 20.0, "step_at_s": 8.0, "monte_carlo_seeds": 10}


def compile_ahead(quick=False):
    """Compile the kernels a reproduction uses into the disk cache, ahead of it: first what it
    comes to late in its comparison, the joint filters and bayes (:data:`AHEAD_FIRST`; each
    estimator's run, prediction and health, whose summaries bayes compiles too), then every
    other estimator with its defaults (the material battery's, which the run comes to right after
    its comparison, and the predictions of those the comparison compiled itself by then), then the
    teleoperator's loop with GuAPE (GuAPE's step with it), GuAPE alone, and the teleoperator's
    loop with each estimator on its follower (:data:`QUICK_TELEOP` only, with ``quick``). On a
    first run (:func:`huntcrossley._compile.cache_is_empty`) ``huntcrossley reproduce`` runs this
    in a second process while it works, so that two cores compile at once: whichever comes to a
    kernel second loads it from the cache instead of compiling it, and one that comes to it while
    the other compiles it waits for it (:func:`huntcrossley._compile.take_turns`). The order follows
    the run's: each piece is meant to be ready before the run comes to it (the other estimators in
    reverse kept the two apart worse, timed on an empty cache with
    ``benchmarks/compile_time.py``)."""
    from huntcrossley.estimators import ESTIMATORS, make
    from huntcrossley.experiments.scenarios import GUAPE
    from huntcrossley.experiments.simulate import simulate_guape
    from huntcrossley.teleop.loop import simulate_teleop
    from huntcrossley.teleop.setup import TELEOP

    d = np.linspace(0.01, 0.02, 60)

    def estimator(name):
        est = make(name)
        est.update(0.05, 0.01, 1.0)
        est.run(d, np.full_like(d, 0.01), 300.0 * d**1.5)
        est.predict_force(0.015, 0.0)
        est.health  # noqa: B018  (its summaries: bayes's posterior kernels)

    first = [name for name in AHEAD_FIRST if name in ESTIMATORS]
    for name in first:
        estimator(name)
    for name in ESTIMATORS:
        if name not in first:
            estimator(name)
    simulate_teleop(TELEOP.with_(duration=0.05))
    simulate_guape(GUAPE.with_(duration=0.05))
    on_follower = QUICK_TELEOP if quick else dict.fromkeys([*QUICK_TELEOP, *ESTIMATORS])
    for name in on_follower:
        simulate_teleop(TELEOP.with_(estimator=name, duration=0.05), monitor=False)


def chebyshev_study():
    """Section II: the projection of the paper's material on 3 terms, N_d = 20 (eq. 9)."""
    from huntcrossley.model.chebyshev import ChebyshevBasis
    from huntcrossley.model.contact import HuntCrossley

    material = HuntCrossley(**paper.MATERIAL)
    basis = ChebyshevBasis(terms=paper.TERMS, n_delta=paper.N_DELTA)
    return Study(basis, {"material": material},
                 {"theta": basis.project(material), "terms": paper.TERMS,
                  "n_delta": paper.N_DELTA, "L_delta": basis.L_delta})


def chebyshev_reference(traj, setup):
    """The theta an online Chebyshev estimator converges to on ``traj``: the least-squares fit of
    the section II regression (eq. 10) to the noise-free in-contact samples (not the projection,
    which weights all of ``[0, L_d]``; docs/paper-notes.md)."""
    from huntcrossley.model.chebyshev import ChebyshevBasis

    basis = ChebyshevBasis(terms=setup.terms, L_delta=setup.L_delta)
    inside = traj.d > 0
    A = basis.regressor(traj.d[inside], traj.dd[inside])
    return np.linalg.lstsq(A, traj.force[inside], rcond=None)[0]


def comparison_study(quick=False):
    """Section III: every registered estimator on the paper's record (Table I, Figs. 2 and 3)."""
    from huntcrossley.experiments.comparison import compare
    from huntcrossley.experiments.scenarios import COMPARISON

    setup = COMPARISON.with_(duration=QUICK["comparison_s"]) if quick else COMPARISON
    traj, results = compare(setup)
    return Study(setup, {"trajectory": traj, "results": results},
                 {"reference_theta": chebyshev_reference(traj, setup)})


#: the quick report's battery: the paper's material, a stiff shallow fast one, soft tissue under
#: noise, and the paper's with a hold, a spike and a tenfold change
QUICK_BATTERY = ("paper", "stiff-25", "soft-tissue+noise", "paper+hold", "paper+spike",
                 "paper+change")


def battery_study(quick=False):
    """Beyond section III: every estimator with its defaults over the material battery, and the
    summary its section quotes: per method, per kind of event, and the tightest cells."""
    from huntcrossley.experiments.battery import CASES, run_battery, select_cases

    cases = select_cases(QUICK_BATTERY) if quick else list(CASES)
    jobs = 1 if quick else max(1, min(2, len(os.sched_getaffinity(0))))
    results = run_battery(None, cases, jobs=jobs)
    methods = list(dict.fromkeys(r.method for r in results))
    numbers = {"cases": [c.name for c in cases], "all_cases": len(CASES), "scope": _scope(cases),
               "passed": sum(r.passed for r in results), "total": len(results), "jobs": jobs,
               "methods": {}, "events": {}, "errors": {}}
    ratio = lambda worst: worst[1] / worst[2]  # noqa: E731  (the judged error against its limit)
    for m in methods:
        mine = [r for r in results if r.method == m]
        ranked = [(r, r.worst()) for r in mine if r.worst() is not None]
        tight = max(ranked, key=lambda x: ratio(x[1]), default=None)
        numbers["methods"][m] = {
            "passed": sum(r.passed for r in mine), "total": len(mine),
            "failed": [r.case for r in mine if not r.passed],
            "not_converged": [r.case for r in mine if r.health != "converged"],
            "not_converged_health": sorted({r.health for r in mine if r.health != "converged"}),
            "tightest": None if tight is None else {"case": tight[0].case, "quantity": tight[1][0],
                                                    "error": tight[1][1], "limit": tight[1][2]}}
    for kind, check in (("hold", "rejected_after_hold"), ("spike", "spike_move"), ("change", None)):
        rows = [r for r in results if r.case.endswith("+" + kind)]
        if rows:
            numbers["events"][kind] = {"passed": sum(r.passed for r in rows), "total": len(rows),
                                       "worst_check": (max(r.checks[check] for r in rows)
                                                       if check else None)}
    for noisy, label in ((False, "noise-free"), (True, "with noise")):
        errs = [max(r.errors[k] for k in judged) for r in results
                if r.case.endswith("+noise") == noisy
                and (judged := [k for k in r.checks.get("limits", {}) if k in ("K", "B", "n")])]
        if errs:
            numbers["errors"][label] = {"median": float(np.median(errs)), "worst": max(errs)}
    linear = [r for r in results if "optimum_rms" in r.checks]
    if linear:
        worst = max(linear, key=lambda r: r.errors["force_rel"])
        numbers["regression_worst"] = {
            "method": worst.method, "case": worst.case, "n": worst.truth["n"],
            "force_rel": worst.errors["force_rel"],
            "to_optimum": worst.errors["force_rms"] / max(worst.checks["optimum_rms"], 1e-300)}
    ranked = [(r, r.worst()) for r in results if r.worst() is not None]
    if ranked:
        r_tight, (q, err, lim) = max(ranked, key=lambda x: ratio(x[1]))
        numbers["tightest"] = {"method": r_tight.method, "case": r_tight.case, "quantity": q,
                               "error": err, "limit": lim}
    numbers["results"] = [r.as_dict() for r in results]
    return Study(None, {"results": results}, numbers)


def _scope(cases):
    """What the battery's ``cases`` span, as its section describes them: the materials' K and n,
    the depths (m), the motions' frequencies (Hz), and which events they hold."""
    return {"K": [min(c.K for c in cases), max(c.K for c in cases)],
            "n": [min(c.n for c in cases), max(c.n for c in cases)],
            "depth": [min(c.depth[0] for c in cases), max(c.depth[1] for c in cases)],
            "hz": [min(f for c in cases for f, _ in c.tones), max(f for c in cases for f, _ in c.tones)],
            "noisy": any(c.noisy for c in cases), "hold": any(c.hold for c in cases),
            "spike": any(c.spike for c in cases),
            "change": max((c.change for c in cases if c.change != 1.0), default=None)}


def coverage_study(quick=False):
    """Beyond section III: the calibration of every K, B, n estimator's intervals and of the force
    regressions' force intervals (:mod:`huntcrossley.experiments.calibration`) over its materials
    and noise seeds."""
    from huntcrossley.experiments.calibration import MATERIALS, METHODS, coverage_rows, coverage_table

    seeds = (QUICK if quick else FULL)["coverage_seeds"]
    rows = coverage_rows(METHODS, tuple(MATERIALS), seeds)
    return Study(None, {"rows": rows}, {"seeds": seeds, "materials": {k: list(v) for k, v in
                                                                       MATERIALS.items()},
                                        "table": coverage_table(rows)})


def guape_study(quick=False):
    """Section IV: the follower alone under GuAPE."""
    from huntcrossley.experiments.scenarios import GUAPE
    from huntcrossley.experiments.simulate import simulate_guape

    setup = GUAPE.with_(duration=QUICK["guape_s"]) if quick else GUAPE
    run = simulate_guape(setup)
    return Study(setup, {"run": run}, run.summary())


def first_contact(run):
    """Time (s) of the follower's first touch in a teleoperation run (None if it never touches)."""
    touching = np.flatnonzero(run.x_f > run.setup.x_e)
    return float(run.t[touching[0]]) if touching.size else None


def teleop_study(quick=False):
    """Sections V-VI: the 2 s round-trip teleoperator (Figs. 5 and 6), then the testbed beyond the
    paper: a degraded channel, every estimator in the loop, a material that changes."""
    from huntcrossley.estimators import ESTIMATORS
    from huntcrossley.experiments.simulate import pd_since
    from huntcrossley.teleop import simulate_teleop
    from huntcrossley.teleop.setup import TELEOP

    study = Study(TELEOP)
    run = study.runs["paper"] = simulate_teleop(TELEOP)
    s = study.numbers = run.summary()
    s["M_pd_since"] = pd_since(run.t, run.lambda_min)
    s["first_contact"] = first_contact(run)
    raw = simulate_teleop(TELEOP.with_(no_pull=False), monitor=False).summary()
    s["raw_rendering"] = {k: raw[k] for k in ("force_mse", "min_rendered_force", "switch_time")}

    # a degraded channel: 50 ms jitter and 5 % loss each way
    degraded_setup = TELEOP.with_(jitter=0.05, loss=0.05)
    degraded = study.runs["jitter_loss"] = simulate_teleop(degraded_setup, monitor=False)
    s["jitter_loss"] = degraded.summary()
    s["jitter_loss"]["setting"] = {"jitter": degraded_setup.jitter, "loss": degraded_setup.loss,
                                   "seed": degraded_setup.seed}

    names = ["guape"] + (list(QUICK_TELEOP) if quick else list(ESTIMATORS))
    study.runs["estimators"] = {name: simulate_teleop(TELEOP.with_(estimator=name), monitor=False)
                                for name in names}
    for name, r in study.runs["estimators"].items():
        e = r.summary()
        s[f"estimator_{name}"] = {k: e[k] for k in (
            "force_mse", "force_mse_last_2s", "transparency_rmse", "handover_start", "switch_time",
            "min_rendered_force", "tracking_rmse", "model_kind", "completed")}

    # a material that changes under the tool: threefold stiffer
    length = QUICK if quick else FULL
    step = TELEOP.with_(duration=length["step_s"],
                        material_step=(3 * TELEOP.K, TELEOP.B, TELEOP.n, length["step_at_s"]))
    fast = 2.0
    changing = study.runs["material_step"] = {
        f"GuAPE, forgetting {TELEOP.forgetting:g} /s": simulate_teleop(step, monitor=False),
        f"GuAPE, forgetting {fast:g} /s": simulate_teleop(step.with_(forgetting=fast), monitor=False),
        "lm": simulate_teleop(step.with_(estimator="lm"), monitor=False)}
    s["material_step"] = {"from_K": TELEOP.K, "to_K": step.material_step[0],
                          "time": step.material_step[3], "fast_forgetting": fast,
                          "lm_max_rendered_force": float(changing["lm"].F_render.max())}
    for label, r in changing.items():
        m = r.summary()
        s[f"material_step_{label}"] = {k: m[k] for k in ("force_mse_last_2s", "min_rendered_force")}
    return study


def shortened():
    """What a quick reproduction shortens, as ``(what, quick, full)`` rows of text: the values the
    studies take (:data:`QUICK`, :data:`FULL`, :data:`QUICK_BATTERY`, :data:`QUICK_TELEOP`, the
    scenarios' own defaults for a full run)."""
    from huntcrossley.estimators import ESTIMATORS
    from huntcrossley.experiments.battery import CASES
    from huntcrossley.experiments.scenarios import COMPARISON, GUAPE

    return [
        ("section III's record (Table I, Figs. 2-3)", f"{QUICK['comparison_s']:g} s",
         f"{COMPARISON.duration:g} s"),
        ("the material battery", f"{len(QUICK_BATTERY)} of its cases ({', '.join(QUICK_BATTERY)})",
         f"all {len(CASES)} cases"),
        ("the calibration of the intervals", f"{QUICK['coverage_seeds']} noise seeds",
         f"{FULL['coverage_seeds']} noise seeds"),
        ("GuAPE alone (section IV)", f"{QUICK['guape_s']:g} s", f"{GUAPE.duration:g} s"),
        ("the estimators on the teleoperator's follower", ", ".join(QUICK_TELEOP),
         f"all {len(ESTIMATORS)}"),
        ("the teleoperated material change", f"{QUICK['step_s']:g} s, the change at "
         f"{QUICK['step_at_s']:g} s", f"{FULL['step_s']:g} s, the change at {FULL['step_at_s']:g} s"),
        ("Table I over seeds", f"{QUICK['monte_carlo_seeds']} seeds of {QUICK['comparison_s']:g} s",
         f"{FULL['monte_carlo_seeds']} seeds of {COMPARISON.duration:g} s"),
    ]


def monte_carlo_study(quick=False):
    """Section III over many seeds (a sweep on a local dask cluster): mean and spread of Table I,
    and where the paper's single run falls against the spread of ours (their central 95 %, or
    with fewer runs than that shows, their smallest and largest: ``range95``)."""
    from huntcrossley.experiments.comparison import paper_row
    from huntcrossley.experiments.scenarios import COMPARISON
    from huntcrossley.sweep import monte_carlo_table

    seeds, setup = ((QUICK["monte_carlo_seeds"], COMPARISON.with_(duration=QUICK["comparison_s"])) if quick
                    else (FULL["monte_carlo_seeds"], COMPARISON))
    table = monte_carlo_table(seeds, setup, processes=not quick)  # threads: no start-up cost
    numbers = table.as_dict()
    numbers["paper_against_ours"] = {}
    for name, row in table.rows.items():
        theirs = paper_row(name)
        if theirs is None or theirs.get("force_mse") is None or not row["force_mse"]["runs"]:
            continue
        lo, hi = row["force_mse"]["range95"]
        mse = theirs["force_mse"]
        numbers["paper_against_ours"][name] = ("within" if lo <= mse <= hi else
                                               "below" if mse < lo else "above")
    return Study(setup, {"table": table}, numbers)
