"""The paper's figures, drawn with matplotlib (Agg backend, no screen needed).

Each ``figure_*`` function takes the numbers it plots (computed elsewhere) and returns a
``matplotlib.figure.Figure``; :func:`save` writes it as PNG and SVG.
"""

from __future__ import annotations

import contextlib
import itertools

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from huntcrossley._files import atomic_path, output_dir  # noqa: E402
from huntcrossley._validate import InputError  # noqa: E402
from huntcrossley.experiments.reproduction import chebyshev_reference  # noqa: E402, F401  (its old path)
from huntcrossley.model.chebyshev import ChebyshevBasis  # noqa: E402
from huntcrossley.model.contact import HuntCrossley  # noqa: E402
from huntcrossley.report.fit_figure import figure_fit  # noqa: E402, F401  (kept at its old path)

__all__ = ["ROUND_OFF_RELATIVE", "check_targets", "figure_1", "methods_in", "percent", "save"]

#: a relative error below this (one part in a billion, far below any sensor's) is round-off: said
#: as such, not as a number of the run
ROUND_OFF_RELATIVE = 1e-9


def percent(value, space=" "):
    """A relative error as a percentage (two significant figures), round-off said as such."""
    if not np.isfinite(value):
        return "not finite"
    if 0.0 <= value < ROUND_OFF_RELATIVE:
        return f"0{space}% to round-off"
    return f"{100 * value:.2g}{space}%"


def save(fig, out_dir, stem, formats=("png", "svg")):
    """Write ``fig`` to ``out_dir/stem.<fmt>`` for each format; return the paths written.

    ``out_dir`` is created if missing (:func:`huntcrossley._files.output_dir`); every format is
    written under a temporary name (:func:`huntcrossley._files.atomic_path`), and they are renamed
    only once all are written, so an interrupted or failed save leaves the previous files whole,
    none replaced by the new run's. The figure is closed afterwards, also on failure.
    """
    try:
        out = check_targets(out_dir, [stem], formats)
        paths = [out / f"{stem}.{fmt}" for fmt in formats]
        with contextlib.ExitStack() as renames:
            temps = [renames.enter_context(atomic_path(path)) for path in paths]
            for fmt, tmp in zip(formats, temps, strict=True):
                fig.savefig(tmp, format=fmt, dpi=150, bbox_inches="tight")
    finally:
        plt.close(fig)
    return paths


def check_targets(out_dir, stems, formats=("png", "svg")):
    """The figure directory (created if missing), once no ``stem.<fmt>`` in it is a directory:
    checked before a figure is drawn, or before the run that draws it, so that a name taken by a
    directory is refused before any work or any file is written. Returns the directory."""
    out = output_dir(out_dir, "figure directory")
    for stem in stems:
        for fmt in formats:
            if (out / f"{stem}.{fmt}").is_dir():
                raise InputError(f"cannot write {out / f'{stem}.{fmt}'}: a directory has that name")
    return out


def figure_1(model=None, *, terms=(3, 4, 5), n_delta=20.0, samples=400):
    """Fig. 1: the HC law against its Chebyshev approximations, and the approximation error.

    The elastic part ``K d^n`` and the damping part ``B d^n`` share the shape ``d^n``, so both are
    shown over the penetration range ``[0, L_d]``; the lower panels show the error of each.

    Parameters
    ----------
    model : HuntCrossley, optional
        Material; default K = 300, B = 122, n = 1.5 (paper section II).
    terms : sequence of int
        Numbers of Chebyshev terms to compare.
    n_delta : float
        ``N_d = 2 / L_d``.
    samples : int
        Depth samples.
    """
    model = model or HuntCrossley(300.0, 122.0, 1.5)
    L = 2.0 / n_delta
    d = np.linspace(L / samples, L, samples)
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    panels = [
        ("elastic part K d^n", "force (N)", "N", model.K, False),
        ("damping part B d^n", "force per unit rate (N s/m)", "N s/m", model.B, True),
    ]
    for col, (title, label, unit, scale, damping) in enumerate(panels):
        exact = scale * d**model.n
        ax[0, col].plot(d * 1e3, exact, "k", lw=2.5, label="Hunt-Crossley")
        for m in terms:
            basis = ChebyshevBasis(terms=m, n_delta=n_delta)
            theta = basis.project(model)
            approx = basis.polynomials(d) @ (theta[m:] if damping else theta[:m])
            ax[0, col].plot(d * 1e3, approx, "--", label=f"{m} terms")
            ax[1, col].plot(d * 1e3, approx - exact, label=f"{m} terms")
        ax[0, col].set_title(title)
        ax[0, col].set_ylabel(label)
        ax[1, col].set_ylabel(f"approximation error ({unit})")
        ax[1, col].set_xlabel("penetration d (mm)")
        ax[1, col].axhline(0.0, color="0.6", lw=0.8)
        ax[0, col].legend(fontsize=8)
        for a in ax[:, col]:
            a.grid(alpha=0.3)
    fig.suptitle(
        f"Fig. 1: Chebyshev approximation of the HC model, K={model.K:g}, B={model.B:g}, "
        f"n={model.n:g}, L_d={L * 1e3:g} mm"
    )
    fig.tight_layout()
    return fig


def _finish(fig, axes, title):
    """Grid every panel, title the figure and lay it out; the figure."""
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _thin(n, max_points=4000):
    return slice(None, None, max(1, n // max_points))


def _legend_outside(ax, **options):
    """A legend to the right of ``ax``, where it covers no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8,
              frameon=False, **options)


def hc_units(n):
    """Units of K, B and n for the exponent ``n``: N/m^n, N s/m^(n+1) and none.

    >>> hc_units(1.5)
    {'K': 'N/m^1.5', 'B': 'N s/m^2.5', 'n': 'dimensionless'}
    """
    return {"K": f"N/m^{n:.4g}", "B": f"N s/m^{n + 1:.4g}", "n": "dimensionless"}


def _hc_panels(axes, t, results, names, truth):
    """K, B, n against time for the named methods, with the truth dashed (each panel spans
    0.5 to 1.5 times the truth)."""
    sl = _thin(len(t))
    labels = {key: f"{key} ({unit})" for key, unit in hc_units(truth[2]).items()}
    for row, (key, true) in enumerate(zip(("K", "B", "n"), truth, strict=True)):
        ax = axes[row]
        for name in names:
            h = results[name].history
            ax.plot(t[sl], getattr(h, key)[sl], label=name, lw=1.2)
        ax.axhline(true, color="k", ls="--", lw=1, label="truth")
        ax.set_ylabel(labels[key])
        lo, hi = (0.5 * true, 1.5 * true)
        ax.set_ylim(lo, hi)
        ax.grid(alpha=0.3)
    _legend_outside(axes[0])


def moving_rms(x, width):
    """Trailing root-mean-square of ``x`` over ``width`` samples (NaN samples ignored)."""
    sq = np.where(np.isfinite(x), x * x, 0.0)
    ok = np.isfinite(x).astype(float)
    c, m = np.concatenate([[0.0], np.cumsum(sq)]), np.concatenate([[0.0], np.cumsum(ok)])
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(idx - width, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt((c[idx] - c[lo]) / (m[idx] - m[lo]))


def _error_panel(ax, t, traj, results, names):
    sl = _thin(len(t))
    width = max(1, int(round(0.05 / (t[1] - t[0]))))
    for name in names:
        rms = moving_rms(results[name].history.predicted - traj.force, width)
        ax.semilogy(t[sl], np.maximum(rms[sl], 1e-15), label=name, lw=1.0)
    ax.set_ylabel("force error, 50 ms RMS (N)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    _legend_outside(ax)


def methods_in(number, results):
    """The methods of ``results`` that the paper's figure ``number`` (2 or 3) shows."""
    return _in_figure(number, results)


def _in_figure(number, results, *, hc=None):
    """The methods of ``results`` that the registry places in the paper's figure ``number``
    (``hc``: only those estimating K, B, n (True) or only theta (False))."""
    from huntcrossley.estimators import ESTIMATORS

    return [m for m in results if m in ESTIMATORS and ESTIMATORS[m].figure == number
            and (hc is None or ESTIMATORS[m].estimates_hc == hc)]


def figure_2(traj, results, setup):
    """Fig. 2: the nonlinear estimators' K, B, n over time and their force error (section III)."""
    names = _in_figure(2, results)
    fig, axes = plt.subplots(4, 1, figsize=(10.5, 10), sharex=True, layout="constrained")
    if names:
        _hc_panels(axes, traj.t, results, names, (setup.K, setup.B, setup.n))
        _error_panel(axes[3], traj.t, traj, results, names)
    fig.suptitle("Fig. 2: nonlinear Hunt-Crossley parameter identification, "
                 f"K={setup.K:g}, B={setup.B:g}, n={setup.n:g}")
    return fig


def _coefficient_label(j, p):
    return f"alpha_{j}" if j < p // 2 else f"beta_{j - p // 2}"


def figure_3(traj, results, setup, *, reference=None):
    """Fig. 3: the linearised estimators' parameters over time and their force error (section III).

    The Chebyshev panel shows each coefficient in its own colour, one line style per method, and
    dashed ``reference``, by default the least-squares theta of the noise-free record
    (:func:`huntcrossley.experiments.reproduction.chebyshev_reference`).
    """
    hc_names = _in_figure(3, results, hc=True)
    cheb = _in_figure(3, results, hc=False)
    fig, axes = plt.subplots(5, 1, figsize=(10.5, 12), sharex=True, layout="constrained")
    if hc_names:
        _hc_panels(axes[:3], traj.t, results, hc_names, (setup.K, setup.B, setup.n))
    sl = _thin(len(traj.t))
    ax = axes[3]
    styles = dict(zip(cheb, itertools.cycle(("-", ":", "-.")), strict=False))
    for name in cheb:
        th = results[name].history.theta
        for j in range(th.shape[1]):
            ax.plot(traj.t[sl], th[sl, j], styles[name], color=f"C{j}", lw=1.2)
    if cheb:
        p = results[cheb[0]].history.theta.shape[1]
        if reference is None:
            reference = chebyshev_reference(traj, setup)
        reference = np.asarray(reference, float)
        for j, value in enumerate(reference):
            ax.axhline(value, color=f"C{j}", ls="--", lw=0.8)
        # scaled to the second half, where they have settled: the start's swings, tens of times
        # the coefficients, leave the panel rather than flatten the rest of it
        settled = [results[n].history.theta[len(traj.t) // 2:] for n in cheb]
        ax.set_ylim(*_robust_limits(np.concatenate(settled + [reference[None, :]])))
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color="k", ls=styles[n], label=n) for n in cheb]
        handles.append(Line2D([], [], color="k", ls="--", lw=0.8, label="least-squares theta"))
        handles += [Line2D([], [], color=f"C{j}", label=_coefficient_label(j, p)) for j in range(p)]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  fontsize=8, frameon=False)
    ax.set_ylabel("Chebyshev theta\n(alpha: N, beta: N s/m)")
    ax.grid(alpha=0.3)
    _error_panel(axes[4], traj.t, traj, results, hc_names + cheb)
    fig.suptitle(f"Fig. 3: linearised HC identification, K={setup.K:g}, B={setup.B:g}, n={setup.n:g}")
    return fig


def _robust_limits(values):
    lo, hi = np.nanmin(values), np.nanmax(values)
    pad = 0.1 * (hi - lo + 1e-12)
    return lo - pad, hi + pad


def _theta_panel(ax, t, theta_hat, theta_true):
    """theta_hat(t), each entry against its projection (dashed, same colour)."""
    sl = _thin(len(t))
    p = theta_hat.shape[1]
    for j in range(p):
        ax.plot(t[sl], theta_hat[sl, j], color=f"C{j}", label=_coefficient_label(j, p))
        ax.axhline(theta_true[j], color=f"C{j}", ls="--", lw=0.8)
    ax.set_ylabel("theta_hat: alpha (N), beta (N s/m)\n(dashed: projection)")
    ax.legend(fontsize=8, ncol=6)


def figure_guape(run, setup):
    """GuAPE alone (section IV): theta_hat against theta, M's smallest eigenvalue, tracking error."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    t = run.t
    sl = _thin(len(t))
    _theta_panel(axes[0], t, run.theta_hat, run.theta_true)
    axes[1].semilogy(t[sl], np.maximum(run.lambda_min[sl], 1e-12))
    axes[1].set_ylabel("smallest eigenvalue of M\n(gain-weighted, no single unit)")
    axes[2].plot(t[sl], 1e3 * (run.x[sl, 0] - run.y_r[sl]), label="x1 - y_r")
    axes[2].set_ylabel("tracking error (mm)")
    axes[2].set_xlabel("time (s)")
    ax2 = axes[2].twinx()
    width = max(1, int(round(0.05 / (t[1] - t[0]))))
    ax2.semilogy(t[sl], moving_rms(run.force_hat - run.force, width)[sl], color="C3", lw=0.8)
    ax2.set_ylabel("force error, 50 ms RMS (N)", color="C3")
    return _finish(fig, axes, f"GuAPE (section IV): K={setup.K:g}, B={setup.B:g}, n={setup.n:g}, "
                   f"surface x_e = {setup.x_e:g} m")


def _follower_name(setup):
    return "GuAPE" if setup.estimator == "guape" else setup.estimator


def _channel_text(setup):
    text = f"{setup.rtt:g} s RTT"
    if setup.jitter:
        text += f", {1e3 * setup.jitter:g} ms {setup.jitter_dist} jitter"
    if setup.loss:
        text += f", {100 * setup.loss:g} % loss" + (f" (bursts of {setup.burst:g})" if setup.burst > 1
                                                    else "")
    return text


def _force_limits(*series):
    """y limits that show every value of the given force series, with a margin."""
    values = np.concatenate([np.asarray(v)[np.isfinite(v)] for v in series])
    lo, hi = min(float(values.min()), 0.0), float(values.max())
    pad = 0.08 * (hi - lo + 1e-9)
    return lo - pad, hi + pad


def _handover_lines(axes, run):
    """The sigmoid midpoint as a vertical line on every panel, labelled in the first's legend."""
    if run.switch_time is None:
        return
    for i, a in enumerate(axes):
        a.axvline(run.switch_time, color="0.55", lw=1.0, ls="-.",
                  label="hand-over (sigmoid midpoint)" if i == 0 else None)


def _teleop_panels(run, height):
    """Three panels over a teleoperator run, the hand-over marked: its time, the slice that thins
    it, the figure and the axes."""
    t = run.t
    sl = _thin(len(t))
    fig, axes = plt.subplots(3, 1, figsize=(9, height), sharex=True)
    _handover_lines(axes, run)
    return t, sl, fig, axes


def figure_5(run, kind=None):
    """Fig. 5: the teleoperator's positions, forces and the blended force at the hand-over;
    ``kind`` (``"live"``, ``"offline"``) says in the title which run it is."""
    s = run.setup
    t, sl, fig, axes = _teleop_panels(run, 10)
    ax = axes[0]
    ax.plot(t[sl], 1e3 * run.x_m[sl], label="master x_m (= user x_u)")
    ax.plot(t[sl], 1e3 * run.x_f[sl], label="follower x_f")
    ax.plot(t[sl], 1e3 * run.r[sl], ":", label="delayed master (follower reference)")
    ax.axhline(1e3 * s.x_e, color="k", ls="--", lw=1, label="contact x_e")
    ax.set_ylabel("position (mm)")
    ax.legend(fontsize=8, loc="lower right")
    ax = axes[1]
    ax.plot(t[sl], run.F_u[sl], label="user F_u")
    ax.plot(t[sl], run.F_render[sl], label="rendered (Smith model)")
    ax.plot(t[sl], run.F_e[sl], label="environment at follower F_e")
    lo, hi = _force_limits(run.F_u, run.F_render, run.F_e)
    corrected = run.F_corrected
    clipped = bool(np.any((corrected < lo) | (corrected > hi)))
    ax.plot(t[sl], corrected[sl], lw=0.8, alpha=0.7,
            label="corrected Smith (not rendered" + ("; clipped to the axis)" if clipped else ")"))
    ax.set_ylim(lo, hi)
    ax.set_ylabel("force (N)")
    ax.legend(fontsize=8, ncol=2, loc="upper right")
    ax = axes[2]
    ax.plot(t[sl], run.F1[sl], "--", label="F1 = theta_1^T phi (a priori)")
    ax.plot(t[sl], run.F2[sl], "--", label="F2 (received estimate)")
    ax.plot(t[sl], run.F_render[sl], "k", lw=1.5, label="rendered F = a F2 + (1 - a) F1")
    ax.plot(t[sl], run.F_env_master[sl], ":", color="C3", label="environment at master")
    ax.set_ylim(*_force_limits(run.F1, run.F2, run.F_render, run.F_env_master))
    ax.set_ylabel("force (N)")
    ax.set_xlabel("time (s)")
    twin = ax.twinx()
    twin.plot(t[sl], run.alpha[sl], color="0.5", lw=1, label="blend a (right axis)")
    twin.set_ylabel("blend a (dimensionless)", color="0.5")
    twin.set_ylim(-0.05, 1.05)
    lines = ax.get_legend_handles_labels()
    extra = twin.get_legend_handles_labels()
    ax.legend(lines[0] + extra[0], lines[1] + extra[1], fontsize=8, loc="lower right")
    return _finish(fig, axes, f"Fig. 5{' (' + kind + ')' if kind else ''}: {_channel_text(s)} "
                   f"teleoperation with {_follower_name(s)} and a Smith predictor")


def figure_6(run):
    """Fig. 6: the follower's estimate against the truth, and GuAPE's smallest eigenvalue of M."""
    t = run.t
    sl = _thin(len(t))
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True, height_ratios=(2, 1))
    if run.model_kind == "chebyshev":
        _theta_panel(axes[0], t, run.theta_hat, run.theta_true)
    else:
        truth = (run.setup.K, run.setup.B, run.setup.n)
        for j, (name, true) in enumerate(zip(("K", "B", "n"), truth, strict=True)):
            axes[0].plot(t[sl], run.theta_hat[sl, j] / true, color=f"C{j}", label=f"{name} / {true:g}")
        axes[0].axhline(1.0, color="k", ls="--", lw=0.8, label="truth")
        axes[0].set_ylim(0, 2)
        axes[0].set_ylabel("estimate / truth (dimensionless)")
        axes[0].legend(fontsize=8, ncol=4)
    lam = run.lambda_min
    floor = 1e-12
    ax = axes[1]
    if np.any(np.isfinite(lam)):
        shown = np.where(lam > floor, lam, np.nan)
        ax.semilogy(t[sl], shown[sl], label="smallest eigenvalue of M")
        zero = np.isfinite(lam) & (lam <= floor)
        if zero.any():
            ax.semilogy(t[zero], np.full(int(zero.sum()), floor), ".", ms=1.5, color="0.5",
                        label="M = 0 (no contact yet, so no data): drawn at 1e-12")
        ax.legend(fontsize=8, loc="lower right")
    else:
        ax.text(0.5, 0.5, f"{_follower_name(run.setup)} has no M (GuAPE's)", ha="center",
                va="center", transform=ax.transAxes)
    ax.set_ylabel("smallest eigenvalue of M\n(gain-weighted, no single unit)")
    ax.set_xlabel("time (s)")
    return _finish(fig, axes, f"Fig. 6: parameter convergence for {_channel_text(run.setup)} using "
                   f"{_follower_name(run.setup)}")


def _moving_error(run, width_s=0.1):
    width = max(1, int(round(width_s / run.setup.dt)))
    return moving_rms(run.F_render - run.F_env_master, width)


def figure_teleop_channel(ideal, degraded):
    """The teleoperator over a degraded channel beside the ideal one: positions, forces, and the
    age of the packets each side holds."""
    t, sl, fig, axes = _teleop_panels(degraded, 9.5)
    ax = axes[0]
    ax.plot(t[sl], 1e3 * degraded.x_m[sl], label="master x_m")
    ax.plot(t[sl], 1e3 * degraded.x_f[sl], label="follower x_f")
    ax.plot(t[sl], 1e3 * degraded.r[sl], lw=0.8, label="follower reference (newest packet)")
    ax.plot(ideal.t[sl], 1e3 * ideal.x_f[sl], "--", color="0.4", lw=0.8, label="follower, ideal channel")
    ax.set_ylabel("position (mm)")
    ax.legend(fontsize=8, loc="lower right", ncol=2)
    ax = axes[1]
    ax.plot(t[sl], degraded.F_render[sl], label="rendered")
    ax.plot(t[sl], degraded.F_env_master[sl], ":", color="C3", label="environment at master")
    ax.plot(ideal.t[sl], ideal.F_render[sl], "--", color="0.4", lw=0.8, label="rendered, ideal channel")
    ax.set_ylim(*_force_limits(degraded.F_render, degraded.F_env_master, ideal.F_render))
    ax.set_ylabel("force (N)")
    ax.legend(fontsize=8, loc="lower right")
    ax = axes[2]
    ax.plot(t[sl], 1e3 * degraded.age_fwd[sl], lw=0.8, label="forward: command held by the follower")
    ax.plot(t[sl], 1e3 * degraded.age_bwd[sl], lw=0.8, label="backward: estimate held by the master")
    ax.axhline(1e3 * degraded.setup.delays[0] * degraded.setup.dt, color="k", ls="--", lw=0.8,
               label="nominal one-way delay")
    ax.set_ylabel("age of the held\npacket (ms)")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=8, loc="lower right")
    return _finish(fig, axes, f"Teleoperation over a degraded channel: {_channel_text(degraded.setup)}")


def figure_teleop_estimators(runs):
    """Every estimator in the loop: the rendered force's error at the master over time (100 ms
    RMS), with each hand-over marked, and the force MSE after the hand-over."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 8.5), height_ratios=(3, 2))
    ax = axes[0]
    for i, (name, run) in enumerate(runs.items()):
        sl = _thin(len(run.t))
        err = _moving_error(run)
        style = "-" if i < 10 else "--"
        ax.semilogy(run.t[sl], np.maximum(err[sl], 1e-8), style, lw=1.0, color=f"C{i % 10}", label=name)
        if run.switch_time is not None:
            ax.plot([run.switch_time], [2.0], "v", color=f"C{i % 10}", ms=6)
    ax.set_ylim(1e-8, 5.0)
    ax.set_ylabel("rendered - environment,\n100 ms RMS (N)")
    ax.set_xlabel("time (s); triangles: each hand-over (sigmoid midpoint)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=4, loc="lower left")
    ax = axes[1]
    names = list(runs)
    mse = [runs[n].summary()["force_mse"] for n in names]
    values = [m if m is not None else np.nan for m in mse]
    bars = ax.bar(range(len(names)), np.nan_to_num(values, nan=0.0), color=[f"C{i % 10}" for i in
                                                                             range(len(names))])
    ax.set_yscale("log")
    for b, m in zip(bars, mse, strict=True):
        if m is None:
            ax.text(b.get_x() + b.get_width() / 2, 1e-7, "no\nhand-over", ha="center", fontsize=7)
    ax.axhline(1e-4, color="k", ls="--", lw=0.8, label="1e-4 N^2")
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("force MSE after the\nhand-over (N^2)")
    ax.set_ylim(1e-8, 10.0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    first = next(iter(runs.values())).setup
    fig.suptitle(f"Estimators in the loop, {_channel_text(first)}: the master's rendered force")
    fig.tight_layout()
    return fig


def figure_teleop_material(runs):
    """A material that changes under the tool: the rendered force against the environment's at
    the master, and its error (100 ms RMS), for each run (label -> run)."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True)
    first = next(iter(runs.values()))
    for i, (label, run) in enumerate(runs.items()):
        sl = _thin(len(run.t))
        axes[0].plot(run.t[sl], run.F_render[sl], lw=0.9, color=f"C{i}", label=f"rendered, {label}")
        axes[0].plot(run.t[sl], run.F_env_master[sl], ":", lw=0.9, color=f"C{i}",
                     label="environment at its master" if i == 0 else None)
        axes[1].semilogy(run.t[sl], np.maximum(_moving_error(run)[sl], 1e-8), lw=1.0,
                         color=f"C{i}", label=label)
    step = first.setup.material_step
    for a in axes:
        if step is not None:
            a.axvline(step[3], color="0.5", ls="-.", lw=1.0, label="material changes" if a is axes[0]
                      else None)
        a.grid(alpha=0.3)
    axes[0].set_ylim(*_force_limits(*[r.F_env_master for r in runs.values()],
                                    *[r.F_render for r in runs.values()]))
    axes[0].set_ylabel("force (N)")
    axes[0].legend(fontsize=8, loc="upper left")
    axes[1].set_ylabel("rendered - environment,\n100 ms RMS (N)")
    axes[1].set_xlabel("time (s); the error is drawn at 1e-8 N where below")
    axes[1].legend(fontsize=8, loc="lower left")
    title = "A material that changes under the tool"
    if step is not None:
        title += f": K {first.setup.K:g} -> {step[0]:g} N/m^n at {step[3]:g} s, {_channel_text(first.setup)}"
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_battery(results, title=""):
    """The material battery as a grid: a row per case, a column per estimator, green where every
    criterion held and red where one failed, each cell holding the judged error nearest its
    limit (or furthest beyond it; :meth:`~huntcrossley.experiments.battery.CaseResult.worst`): a parameter's
    relative error (K, B, n), or the force error (F; B F, the force of B's error, where B barely
    shows under noise) relative to the RMS force, in percent. A cell with no judged error (Haddadi
    where its linearisation does not hold) names the estimator's health instead.

    Parameters
    ----------
    results : sequence of CaseResult
        From :func:`huntcrossley.experiments.battery.run_battery`.
    title : str, optional
        Replaces the default title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import ListedColormap

    from huntcrossley.experiments.battery import LABELS

    methods = list(dict.fromkeys(r.method for r in results))
    cases = list(dict.fromkeys(r.case for r in results))
    grid = {(r.method, r.case): r for r in results}
    state = np.full((len(cases), len(methods)), np.nan)
    fig, ax = plt.subplots(figsize=(1.5 + 1.15 * len(methods), 1.3 + 0.24 * len(cases)))
    for i, case in enumerate(cases):
        for j, method in enumerate(methods):
            r = grid.get((method, case))
            if r is None:
                continue
            state[i, j] = 1.0 if r.passed else 0.0
            worst = r.worst()
            if worst is None:
                text = r.health
            else:
                quantity, error, limit = worst
                text = f"{LABELS.get(quantity, quantity)} {percent(error, space='')}"
            ax.text(j, i, text, ha="center", va="center", fontsize=6,
                    color="k" if r.passed else "w")
    cmap = ListedColormap(["#c0392b", "#b7e4b0"]).with_extremes(bad="0.9")
    ax.imshow(np.ma.masked_invalid(state), cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto",
              interpolation="nearest")
    passed = [sum(grid[(m, c)].passed for c in cases if (m, c) in grid) for m in methods]
    totals = [sum((m, c) in grid for c in cases) for m in methods]
    ax.set_xticks(range(len(methods)), [f"{m}\n{p}/{t}" for m, p, t in
                                        zip(methods, passed, totals, strict=True)], fontsize=7)
    ax.set_yticks(range(len(cases)), cases, fontsize=7)
    ax.set_xticks(np.arange(len(methods) + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(len(cases) + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="w", lw=1.0)
    ax.tick_params(which="minor", length=0)
    ax.xaxis.tick_top()
    ax.set_title(title or f"Material battery: {sum(passed)} of {sum(totals)} passed (green)\n"
                 "in each cell the judged error nearest its limit, %", fontsize=9)
    fig.tight_layout()
    return fig
