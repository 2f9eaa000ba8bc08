"""The paper's figures, drawn with matplotlib (Agg backend, no screen needed).

Each ``figure_*`` function takes the numbers it plots (computed elsewhere) and returns a
``matplotlib.figure.Figure``; :func:`save` writes it as PNG and SVG.
"""

from __future__ import annotations

import itertools

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from huntcrossley._files import atomic_path, output_dir  # noqa: E402
from huntcrossley.chebyshev import ChebyshevBasis  # noqa: E402
from huntcrossley.contact import HuntCrossley  # noqa: E402

__all__ = ["figure_1", "save"]


def save(fig, out_dir, stem, formats=("png", "svg")):
    """Write ``fig`` to ``out_dir/stem.<fmt>`` for each format; return the paths written.

    ``out_dir`` is created if missing (:func:`huntcrossley._files.output_dir`); each file is
    written under a temporary name and renamed (:func:`huntcrossley._files.atomic_path`), so an
    interrupted save leaves the previous file whole. The figure is closed afterwards, also on
    failure.
    """
    try:
        out = output_dir(out_dir, "figure directory")
        paths = []
        for fmt in formats:
            path = out / f"{stem}.{fmt}"
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt, dpi=150, bbox_inches="tight")
            paths.append(path)
    finally:
        plt.close(fig)
    return paths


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


def chebyshev_reference(traj, setup):
    """The theta an online Chebyshev estimator converges to on ``traj``: the least-squares fit of
    the section II regression to the noise-free in-contact samples (not the projection, which
    weights all of ``[0, L_d]``; docs/paper-notes.md)."""
    basis = ChebyshevBasis(terms=setup.terms, L_delta=setup.L_delta)
    inside = traj.d > 0
    A = basis.regressor(traj.d[inside], traj.dd[inside])
    return np.linalg.lstsq(A, traj.force[inside], rcond=None)[0]


def _coefficient_label(j, p):
    return f"alpha_{j}" if j < p // 2 else f"beta_{j - p // 2}"


def figure_3(traj, results, setup):
    """Fig. 3: the linearised estimators' parameters over time and their force error (section III).

    The Chebyshev panel shows each coefficient in its own colour, one line style per method, and
    dashed the least-squares theta of the noise-free record (:func:`chebyshev_reference`).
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
        reference = chebyshev_reference(traj, setup)
        for j, value in enumerate(reference):
            ax.axhline(value, color=f"C{j}", ls="--", lw=0.8)
        settled = [results[n].history.theta[len(traj.t) // 4:] for n in cheb]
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
    ax.set_ylabel("theta_hat (alpha: N, beta: N s/m)\ndashed: projection")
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
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(f"GuAPE (section IV): K={setup.K:g}, B={setup.B:g}, n={setup.n:g}, x_e={setup.x_e:g} m")
    fig.tight_layout()
    return fig


def figure_5(run):
    """Fig. 5: the teleoperator's positions, forces and the blended force at the hand-over."""
    s = run.setup
    t = run.t
    sl = _thin(len(t))
    fig, axes = plt.subplots(3, 1, figsize=(9, 9.5), sharex=True)
    ax = axes[0]
    ax.plot(t[sl], 1e3 * run.x_m[sl], label="master x_m (= user x_u)")
    ax.plot(t[sl], 1e3 * run.x_f[sl], label="follower x_f")
    ax.plot(t[sl], 1e3 * run.r[sl], ":", label="delayed master (follower reference)")
    ax.axhline(1e3 * s.x_e, color="k", ls="--", lw=1, label="contact x_e")
    ax.set_ylabel("position (mm)")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(t[sl], run.F_u[sl], label="user F_u")
    ax.plot(t[sl], run.F_render[sl], label="rendered (Smith model)")
    ax.plot(t[sl], run.F_e[sl], label="environment at follower F_e")
    ax.plot(t[sl], run.F_corrected[sl], lw=0.8, alpha=0.7, label="corrected Smith (not rendered)")
    ax.set_ylabel("force (N)")
    ax.set_ylim(-0.5, 1.5 * max(np.nanmax(run.F_u), 1.0))
    ax.legend(fontsize=8, ncol=2)
    ax = axes[2]
    ax.plot(t[sl], run.F1[sl], "--", label="F1 = theta_1^T phi (a priori)")
    ax.plot(t[sl], run.F2[sl], "--", label="F2 = theta_2^T phi (received)")
    ax.plot(t[sl], run.F_render[sl], "k", lw=1.5, label="F = a F2 + (1 - a) F1")
    ax.plot(t[sl], run.F_env_master[sl], ":", color="C3", label="HC law at master")
    ax.set_ylabel("force (N)")
    ax.set_xlabel("time (s)")
    twin = ax.twinx()
    twin.plot(t[sl], run.alpha[sl], color="0.5", lw=1)
    twin.set_ylabel("blend a", color="0.5")
    twin.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8, loc="lower right")
    for a in axes:
        a.grid(alpha=0.3)
    if run.switch_time is not None:
        for a in axes:
            a.axvline(run.switch_time, color="0.7", lw=0.8)
    fig.suptitle(f"Fig. 5: {s.rtt:g} s RTT teleoperation with GuAPE and a Smith predictor")
    fig.tight_layout()
    return fig


def figure_6(run):
    """Fig. 6: the follower's theta_hat against the projected theta, and M's smallest eigenvalue."""
    t = run.t
    sl = _thin(len(t))
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True, height_ratios=(2, 1))
    _theta_panel(axes[0], t, run.theta_hat, run.theta_true)
    lam = run.lambda_min
    if np.any(np.isfinite(lam)):
        axes[1].semilogy(t[sl], np.maximum(lam[sl], 1e-12))
    axes[1].set_ylabel("smallest eigenvalue of M")
    axes[1].set_xlabel("time (s)")
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(f"Fig. 6: parameter convergence for {run.setup.rtt:g} s RTT using GuAPE")
    fig.tight_layout()
    return fig


def figure_fit(result, title=""):
    """Recorded force against depth with the fitted law, and the residuals."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True, height_ratios=(2, 1))
    order = np.argsort(result.d)
    d, f = result.d[order], result.force[order]
    model = result.predict(d, result.dd[order])
    axes[0].plot(1e3 * d, f, ".", ms=3, color="0.4", label=f"data ({result.samples_used} samples)")
    units = hc_units(result.n)
    label = (f"K = {result.K:.4g} {units['K']}, n = {result.n:.4g}"
             + (f", B = {result.B:.4g} {units['B']}" if result.B is not None
                else ", B not identifiable"))
    axes[0].plot(1e3 * d, model, "C3", lw=2, label=label)
    axes[0].set_ylabel("force (N)")
    axes[0].legend(fontsize=9)
    axes[1].plot(1e3 * d, f - model, ".", ms=3)
    axes[1].axhline(0, color="0.5", lw=0.8)
    axes[1].set_ylabel("residual (N)")
    axes[1].set_xlabel("depth (mm)")
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(title or f"Hunt-Crossley fit: RMSE {result.force_rmse:.3g} N, R^2 {result.r2:.4f}")
    fig.tight_layout()
    return fig
