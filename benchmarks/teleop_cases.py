"""The numbers docs/teleoperation.md quotes about the follower on stiff materials, changing
materials, rendering without a pull and the render limits, each from its own run of the
teleoperator (2 s round trip, the ideal channel, the channels' seed 0; the paper's setup unless a
table says otherwise; on a material other than the paper's, what ``for_material`` chooses from it,
as ``teleop --material`` runs it).

Four groups of tables (``--group``, repeatable; all four by default):

``controller`` (a 15 s run, as ``benchmarks/teleop_materials.py``): ``chebyshev_kf`` on the stiff
rubber (4e5, 8e3, 1.2) under the baseline controller, its prediction not fed back: the largest of
its rate coefficients (the betas, N s/m) against the projection's, and the velocity gain
``b dt |dF_hat/dv|`` (``b = 1 / mass``) its model has at the follower's state, the gain it would
add to the follower's explicitly stepped loop if it were compensated.

``materials`` (15 s runs, as ``benchmarks/teleop_materials.py``):

- tracking margin: for the paper's material and every material whose gains ``for_material``
  raises, the static depth ``d_p`` at the operator's 3 N, the law's slope there ``k`` (N/m),
  ``b e k`` (1/s^2, ``e = prior_scale - 1``), the paper's gains' margin ``(1 + 20^2) / (b e k)``,
  and the chosen ``c`` (= c1 = c2), ``c dt`` and forgetting sigma (1/s);
- the paper's gains: GuAPE on four stiff materials with the chosen gains and with the paper's run's
  (c1 = c2 = 20, sigma = 0.8 /s, passed as ``gains=TELEOP.gains``): the outcome, the largest
  contact force (N), the follower's deepest penetration (mm), how long it was out of contact after
  its first touch (s), and the force MSE over the last 2 s (N^2);
- forgetting: on the same materials as the margin's but the paper's, the force MSE over the last
  2 s (N^2) and the largest error of the rendered force there (N), with the chosen gains and the
  chosen forgetting, and with the chosen gains and 0.8 /s;
- first contact: on the 13 materials of ``teleop_materials.py --all``, the largest environment
  force at the master before an estimate can reach it (the first backward delay, N) and when;
  the largest contact force at the follower (N) with GuAPE and with ``lm``, and its lag behind
  the master's (s).

``changes`` (20 s runs, the paper's material, GuAPE unless a row names another follower):

- the outcome, the hand-over's start (s) and the force MSE over the last 2 s (N^2) when the
  material stiffens threefold at 8 s (K 300 -> 900 N/m^n, B and n kept), for GuAPE at its default
  forgetting and at 2 /s (the memory ``1/sigma`` in brackets) and for ``lm``, ``ukf`` and
  ``chebyshev_kf``; the same change ramped over 2 s; a layer of the stiffer material below 40 mm;
  the surface moving 2 mm at 1 rad/s;
- the rendered force around the step (N): from the change to one backward delay later (the
  rendered force's range and mean; the environment's largest force at the master), then the
  largest rendered force after the change, the largest excess of the rendered over the
  environment's force at the master after the change and when, and how long the master was out of
  contact after the change (s).

``rendering`` (the paper's material, basis and 10 s run):

- the 3-term projection's force at the surface at rest and the a-priori set's (N), the depth up to
  which it is negative and the one where it first meets the law (mm, on a 1 um grid), and its MSE
  against the law over 0-5 mm at rest (N^2): raw, tapered and clipped as the master renders it,
  clipped alone;
- the default run against the raw blend (``no_pull=False``): the smallest rendered force (N), the
  master's periods within the 5 mm taper and their force MSE (N^2), the transparency (N) and the
  force MSE after the hand-over (N^2), and the change of the last two (%);
- render limits: the default run's largest rendered force and rate (N, N/s), the defaults' limits
  as multiples of them, and the periods clamped.

Usage: ``python benchmarks/teleop_cases.py [--group controller|materials|changes|rendering]``.
About 15 s once compiled, most of it compiling the loops of ``lm``, ``ukf`` and ``chebyshev_kf``
in memory (once per session each).
"""

import argparse
import textwrap

import numpy as np

from huntcrossley.model.chebyshev import ChebyshevBasis
from huntcrossley.model.contact import HuntCrossley
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.outcome import outcome
from huntcrossley.teleop.scale import PEAK_FORCE, for_material, peak_depth
from huntcrossley.teleop.setup import TELEOP

#: (name, K, B, n): the materials of ``benchmarks/teleop_materials.py --all`` (K in N/m^n)
MATERIALS = [
    ("soft gel", 10.0, 2.0, 1.0), ("soft gel", 10.0, 2.0, 1.5), ("soft gel", 10.0, 2.0, 2.5),
    ("soft tissue", 150.0, 30.0, 1.4), ("the paper's", 300.0, 122.0, 1.5),
    ("silicone", 2e3, 300.0, 1.5), ("stiff, n = 2.5", 5e3, 200.0, 2.5),
    ("rubber", 2e4, 800.0, 1.3), ("rubber", 2e4, 800.0, 2.5), ("stiff rubber", 4e5, 8e3, 1.2),
    ("near-rigid", 1e6, 1e4, 1.0), ("near-rigid", 1e6, 1e4, 1.5), ("near-rigid", 1e6, 1e4, 2.5),
]
STIFF_RUBBER = ("stiff rubber", 4e5, 8e3, 1.2)
#: the materials the paper's gains are tried on
PAPERS_GAINS_ON = [("rubber", 2e4, 800.0, 1.3), STIFF_RUBBER, ("near-rigid", 1e6, 1e4, 1.0),
                   ("near-rigid", 1e6, 1e4, 1.5)]
MATERIAL_RUN = 15.0
CHANGE_RUN = 20.0
STIFFER = (900.0, 122.0, 1.5)
CHANGE_AT = 8.0
STEP = {"duration": CHANGE_RUN, "material_step": (*STIFFER, CHANGE_AT)}
#: (label, changes to the paper's setup)
CHANGES = [
    ("step, guape", STEP),
    ("step, guape, forgetting 2", {**STEP, "forgetting": 2.0}),
    ("step, lm", {**STEP, "estimator": "lm"}),
    ("step, ukf", {**STEP, "estimator": "ukf"}),
    ("step, chebyshev_kf", {**STEP, "estimator": "chebyshev_kf"}),
    ("ramp over 2 s, guape", {**STEP, "material_ramp": 2.0}),
    ("layer below 40 mm, guape", {"duration": CHANGE_RUN, "layer": (*STIFFER, 0.04)}),
    ("surface 2 mm at 1 rad/s, guape", {"duration": CHANGE_RUN, "surface_motion": (0.002, 1.0)}),
]
#: the grid (m) the projection is judged on at rest
GRID = 1e-6


def _g(x):
    return "-" if x is None else f"{x:.3g}"


def _name(material):
    name, K, B, n = material
    return f"{name} ({K:g}, {B:g}, {n:g})"


_RUNS = {}


def run_of(setup, gains=None):
    """The run of ``setup`` (with GuAPE's ``gains``), made once per session."""
    key = (setup, gains)
    if key not in _RUNS:
        _RUNS[key] = simulate_teleop(setup, gains=gains, monitor=False)
    return _RUNS[key]


def material_run(material, gains=None, **changes):
    """A run of ``material`` (name, K, B, n) for :data:`MATERIAL_RUN` s."""
    _, K, B, n = material
    return run_of(TELEOP.with_(K=K, B=B, n=n, duration=MATERIAL_RUN, **changes), gains)


def chosen(material):
    """The setup ``for_material`` runs ``material`` with."""
    _, K, B, n = material
    return for_material(TELEOP.with_(K=K, B=B, n=n, duration=MATERIAL_RUN))


def raised(material):
    return chosen(material).c1 > TELEOP.c1


def last_2s(run):
    return run.t >= run.t[-1] - 2.0


def rate_coefficients():
    run = material_run(STIFF_RUBBER, estimator="chebyshev_kf")
    s = run.setup
    basis = ChebyshevBasis(terms=s.terms, n_delta=s.n_delta)
    betas = run.theta_hat[:, s.terms:]
    projected = basis.project(HuntCrossley(s.K, s.B, s.n))[s.terms:]
    d = run.x_f - s.x_e
    dfdv = np.sum(basis.polynomials(d) * betas, axis=1)  # 0 out of contact
    gain = s.dt / s.mass * np.abs(dfdv)
    k = int(np.argmax(gain))
    return [f"chebyshev_kf on the {_name(STIFF_RUBBER)}, {MATERIAL_RUN:g} s, prediction not fed back:",
            f"  largest |rate coefficient| {_g(np.abs(betas).max())} N s/m (the projection's "
            f"largest {_g(np.abs(projected).max())})",
            f"  b dt |dF_hat/dv| at the follower's state: largest {_g(gain[k])} (at {run.t[k]:.3g} s), "
            f"{_g(gain[-1])} at the end",
            f"  force MSE over the last 2 s {_g(run.summary()['force_mse_last_2s'])} N^2, largest "
            f"contact force {_g(run.F_e.max())} N",
            "  (a velocity feedback stepped by explicit Euler, v' = (1 - g) v, is stable only for "
            "0 < g < 2)"]


def margin(setup):
    """``(d_p, k, b e k)`` of a setup as it runs: the static depth at the operator's force, the
    law's slope there, and the stiffness GuAPE's a-priori excess pushes the follower in with."""
    depth = peak_depth(setup.K, setup.n, PEAK_FORCE)
    k = setup.n * PEAK_FORCE / depth
    return depth, k, (setup.prior_scale - 1.0) * k / setup.mass


def tracking_margin():
    lines = [f"Tracking margin (the operator's {PEAK_FORCE:g} N; paper's gains c1 = c2 = {TELEOP.c1:g}):",
             f"  {'material':32s} {'d_p (mm)':>9s} {'k (N/m)':>8s} {'b e k':>8s} {'margin':>7s} "
             f"{'c':>6s} {'c dt':>6s} {'sigma':>6s}"]
    paper = 1.0 + TELEOP.c1 * TELEOP.c2
    for material in MATERIALS:
        if not (raised(material) or material[0] == "the paper's"):
            continue
        s = chosen(material)
        depth, k, bek = margin(s)
        lines.append(f"  {_name(material):32s} {_g(1e3 * depth):>9s} {_g(k):>8s} {_g(bek):>8s} "
                     f"{_g(paper / bek):>7s} {_g(s.c1):>6s} {_g(s.c1 * s.dt):>6s} "
                     f"{_g(s.forgetting):>6s}")
    lines.append("  (margin: (1 + c1 c2) / (b e k) with the paper's gains; c, c dt, sigma: chosen)")
    return lines


def _contact_stats(run):
    """Largest contact force, deepest penetration (mm), time out of contact after the first
    touch (s)."""
    s = run.setup
    d = run.x_f - s.x_e
    touched = np.flatnonzero(d > 0)
    out = float(np.count_nonzero(d[touched[0]:] <= 0) * s.dt) if touched.size else None
    return run.F_e.max(), 1e3 * d.max(), out


def papers_gains():
    lines = [f"The paper's gains on stiff materials ({MATERIAL_RUN:g} s; GuAPE):",
             f"  {'material':32s} {'gains':7s} {'outcome':9s} {'contact (N)':>11s} {'depth (mm)':>10s} "
             f"{'off (s)':>7s} {'last 2 s':>9s}"]
    cut = []
    for material in PAPERS_GAINS_ON:
        for label, gains in (("chosen", None), ("paper's", TELEOP.gains)):
            run = material_run(material, gains=gains)
            peak, depth, off = _contact_stats(run)
            lines.append(f"  {_name(material):32s} {label:7s} {outcome(run)['status']:9s} {_g(peak):>11s} "
                         f"{_g(depth):>10s} {_g(off):>7s} {_g(run.summary()['force_mse_last_2s']):>9s}")
            if not run.completed:
                cut.append(f"  {_name(material)}, {label} gains: the record is cut at {run.t[-1]:.4g} s")
    lines.append(f"  (paper's: c1 = c2 = {TELEOP.c1:g}, sigma {TELEOP.forgetting:g} /s; contact: the "
                 "largest contact force; depth: the")
    lines.append("  follower's deepest; off: out of contact after its first touch; last 2 s: the "
                 "force MSE there,")
    lines.append("  N^2)")
    return lines + cut


def forgetting_stiff():
    lines = [f"Forgetting on the stiffer materials ({MATERIAL_RUN:g} s; GuAPE, chosen gains):",
             f"  {'material':32s} {'c':>6s} {'sigma':>6s} {'last 2 s':>9s} {'max err':>8s}   "
             f"{'at 0.8 /s':>9s} {'max err':>8s}"]
    for material in MATERIALS:
        if not raised(material):
            continue
        s = chosen(material)
        cells = []
        for gains in (None, s.with_(forgetting=TELEOP.forgetting).gains):
            run = material_run(material, gains=gains)
            err = (run.F_render - run.F_env_master)[last_2s(run)]
            cells.append(f"{_g(run.summary()['force_mse_last_2s']):>9s} {_g(np.abs(err).max()):>8s}")
        lines.append(f"  {_name(material):32s} {_g(s.c1):>6s} {_g(s.forgetting):>6s} "
                     + "   ".join(cells))
    lines.append("  (force MSE over the last 2 s in N^2; max err: the largest |rendered - environment| "
                 "there, N)")
    return lines


def first_contacts():
    lines = [f"First contact ({MATERIAL_RUN:g} s): the master before an estimate can reach it, "
             "the follower's largest:",
             f"  {'material':32s} {'master (N)':>10s} {'at (s)':>7s} {'guape (N)':>10s} {'lag (s)':>8s} "
             f"{'lm (N)':>7s} {'lag (s)':>8s}"]
    for material in MATERIALS:
        cells = []
        master = None
        for estimator in ("guape", "lm"):
            run = material_run(material, estimator=estimator)
            s = run.setup
            early = run.t < s.delays[1] * s.dt
            f_master = np.where(early, run.F_env_master, 0.0)
            km, kf = int(np.argmax(f_master)), int(np.argmax(run.F_e))
            if master is None:
                master = (f_master[km], run.t[km]) if f_master[km] > 0 else ("-", "-")
            lag = run.t[kf] - run.t[km] if f_master[km] > 0 else None
            cells.append(f"{_g(run.F_e[kf]):>{10 if estimator == 'guape' else 7}s} {_g(lag):>8s}")
        m = [x if isinstance(x, str) else _g(x) for x in master]
        lines.append(f"  {_name(material):32s} {m[0]:>10s} {m[1]:>7s} " + " ".join(cells))
    lines.append("  (master: the environment's largest force at it within the first backward delay; "
                 "lag: behind it)")
    return lines


def _label(label, changes):
    if not label.startswith("step, guape"):
        return label
    sigma = changes.get("forgetting", TELEOP.forgetting)
    return f"{label.replace(', forgetting 2', '')} (sigma {sigma:g}, {1 / sigma:g} s)"


def material_changes():
    lines = [f"Material changes ({CHANGE_RUN:g} s; K {TELEOP.K:g} -> {STIFFER[0]:g} N/m^n at "
             f"{CHANGE_AT:g} s unless a row says otherwise):",
             f"  {'change, follower':38s} {'outcome':13s} {'hand-over (s)':>13s} {'last 2 s (N^2)':>15s}"]
    reasons = []
    for label, changes in CHANGES:
        run = run_of(TELEOP.with_(**changes))
        o = outcome(run)
        lines.append(f"  {_label(label, changes):38s} {o['status']:13s} "
                     f"{_g(run.handover_start):>13s} {_g(run.summary()['force_mse_last_2s']):>15s}")
        if o["status"] != "ok":
            reasons.extend(textwrap.wrap(f"{label}: {o['status_reason']}", 95, initial_indent="  ",
                                         subsequent_indent="    "))
    lines.append("  (layer: the stiffer material in series below 40 mm of penetration)")
    return lines + reasons


def step_rendering():
    lines = [f"Rendered force at the step ({CHANGE_RUN:g} s, K {TELEOP.K:g} -> {STIFFER[0]:g} at "
             f"{CHANGE_AT:g} s; N):",
             f"  {'follower':19s} {'to +1 s: rendered (mean)':>24s} {'env.':>5s} {'largest':>8s} "
             f"{'excess':>9s} {'at (s)':>7s} {'master off (s)':>15s}"]
    for label, changes in CHANGES[:5]:
        run = run_of(TELEOP.with_(**changes))
        s = run.setup
        after = run.t >= CHANGE_AT
        window = after & (run.t < CHANGE_AT + s.delays[1] * s.dt)
        shown = run.F_render[window]
        excess = np.where(after, run.F_render - run.F_env_master, -np.inf)
        k = int(np.argmax(excess))
        off = np.count_nonzero(after & (run.x_m <= s.x_e)) * s.dt
        rendered = f"{_g(shown.min())} to {_g(shown.max())} ({_g(shown.mean())})"
        lines.append(f"  {label.removeprefix('step, '):19s} {rendered:>24s} "
                     f"{_g(run.F_env_master[window].max()):>5s} {_g(run.F_render[after].max()):>8s} "
                     f"{_g(excess[k]):>9s} {run.t[k]:>7.3g} {_g(off):>15s}")
    lines.append("  (to +1 s: from the change to one backward delay later, the rendered force and the "
                 "environment's")
    lines.append("  largest at the master; after the change: the largest rendered force, its largest "
                 "excess over")
    lines.append("  the environment's at the master and when, the master's time out of contact)")
    return lines


def projection():
    s = TELEOP
    basis = s.basis
    theta = basis.project(HuntCrossley(s.K, s.B, s.n))
    surface = sum((-1) ** i * a for i, a in enumerate(theta[:s.terms]))  # T_i(-1) = (-1)^i
    d = np.arange(1, int(round(0.1 / GRID)) + 1) * GRID
    f = basis.force(theta, d, 0.0)
    law = s.K * d**s.n
    negative = d[np.flatnonzero(f < 0)[-1]]
    above = f > law
    meets = d[np.flatnonzero(above[1:] != above[:-1])[0]]
    zone = d <= s.taper_depth
    z = np.clip(d[zone] / s.taper_depth, 0.0, 1.0)
    fz, lz = f[zone], law[zone]
    raw = np.mean((fz - lz) ** 2)
    tapered = np.mean((np.maximum(fz * z * z * (3.0 - 2.0 * z), 0.0) - lz) ** 2)
    clipped = np.mean((np.maximum(fz, 0.0) - lz) ** 2)
    return ["The 3-term projection of the paper's material, at rest:",
            f"  force at the surface (d -> 0+) {_g(surface)} N; the a-priori set's "
            f"({s.prior_scale:g} x) {_g(s.prior_scale * surface)} N",
            f"  negative up to {_g(1e3 * negative)} mm; first meets the law at {_g(1e3 * meets)} mm",
            f"  MSE against the law over 0-{1e3 * s.taper_depth:g} mm (N^2): raw {_g(raw)}, tapered and "
            f"clipped {_g(tapered)},",
            f"    clipped alone {_g(clipped)} (the taper's cost over the clip alone: "
            f"{_g(tapered - clipped)})"]


def no_pull():
    lines = ["No pull (the paper's 10 s run): the default against the raw blend:",
             f"  {'rendering':26s} {'min (N)':>8s} {'periods':>8s} {'their MSE':>10s} "
             f"{'transparency (N)':>17s} {'force MSE':>10s}"]
    runs, whens = {}, []
    for label, changes in (("tapered, clipped (default)", {}), ("raw blend (no_pull=False)",
                                                                 {"no_pull": False})):
        run = run_of(TELEOP.with_(**changes))
        d = run.x_m - TELEOP.x_e
        zone = (d > 0) & (d < TELEOP.taper_depth)
        err = run.F_render - run.F_env_master
        r = runs[label] = run.summary()
        lines.append(f"  {label:26s} {_g(r['min_rendered_force']):>8s} {np.count_nonzero(zone):>8d} "
                     f"{_g(np.mean(err[zone] ** 2)):>10s} {_g(r['transparency_rmse']):>17s} "
                     f"{_g(r['force_mse']):>10s}")
        whens.append(f"{_g(run.t[zone].min())}-{_g(run.t[zone].max())} s")
    new, old = runs.values()
    change = {k: 100.0 * (new[k] / old[k] - 1.0) for k in ("transparency_rmse", "force_mse")}
    lines.append(f"  default vs raw: transparency {change['transparency_rmse']:+.3g} %, force MSE after "
                 f"the hand-over {change['force_mse']:+.3g} %")
    when = f"{whens[0]} in both runs" if whens[0] == whens[1] else " and ".join(whens)
    lines.append(f"  (periods: the master within 0-{1e3 * TELEOP.taper_depth:g} mm of the surface, at "
                 f"{when},")
    lines.append("  and their force MSE; force MSE: after the hand-over; both in N^2)")
    return lines


def render_limits():
    r = run_of(TELEOP).summary()["render_limit"]
    force, rate = r["max_abs_rendered_force"], r["max_abs_rate"]
    return ["Render limits (the paper's 10 s run):",
            f"  largest rendered force {_g(force)} N (limit {r['force_limit']:g} N: "
            f"{_g(r['force_limit'] / force)} x); largest rate {_g(rate)} N/s (limit "
            f"{r['force_rate_limit']:g} N/s: {_g(r['force_rate_limit'] / rate)} x)",
            f"  periods clamped: {r['force_limited']} at the force limit, {r['rate_limited']} by the "
            f"rate limit, {r['not_a_number']} NaN demands"]


GROUPS = {
    "controller": (rate_coefficients,),
    "materials": (tracking_margin, papers_gains, forgetting_stiff, first_contacts),
    "changes": (material_changes, step_rendering),
    "rendering": (projection, no_pull, render_limits),
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--group", choices=tuple(GROUPS), action="append",
                        help="only this group of tables (repeatable; default: all)")
    args = parser.parse_args(argv)
    tables = [table for group in (args.group or GROUPS) for table in GROUPS[group]]
    for i, table in enumerate(tables):
        if i:
            print()
        print("\n".join(table()), flush=True)


if __name__ == "__main__":
    main()
