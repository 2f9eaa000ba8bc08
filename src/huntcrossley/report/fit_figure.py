"""The figure of ``huntcrossley fit``: the record and the fitted law against time, with the
residuals below, and force against depth split into loading and unloading branches.

Against depth, a record that loads and unloads holds two forces at each depth; the law's force,
drawn in depth order across both, would zigzag between them. Each branch is drawn instead as the
runs of consecutive samples that move one way (the rate above or below 2 % of its 95th
percentile; the samples between, holds, are drawn as data only), so that every line is one
stroke of the probe.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["branches", "figure_fit"]


def branches(dd):
    """Masks of the loading (rate > 0), unloading (rate < 0) and held samples (|rate| within 2 %
    of its 95th percentile)."""
    speed = np.abs(dd)
    still = speed <= 0.02 * (np.percentile(speed, 95) if len(dd) else 0.0)
    return {"loading": (dd > 0) & ~still, "unloading": (dd < 0) & ~still, "hold": still}


def _runs(x, y, mask):
    """x and y of the masked samples with a NaN between runs of consecutive samples, so that a
    line joins only neighbours in time."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return np.array([]), np.array([])
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    xs, ys = [], []
    for run in np.split(idx, breaks):
        xs += [x[run], [np.nan]]
        ys += [y[run], [np.nan]]
    return np.concatenate(xs[:-1]), np.concatenate(ys[:-1])


def figure_fit(result, title=""):
    """Measured and fitted force against time with the residuals below (left), and force against
    depth with the loading and unloading branches apart, each with its residuals (right).

    Parameters
    ----------
    result : huntcrossley.fit.FitResult
    title : str, optional
        Replaces the default title (the RMSE, R^2 and any effect the law misses).

    Returns
    -------
    matplotlib.figure.Figure
    """
    d, dd, f = result.d, result.dd, result.force
    t = getattr(result, "t", None)
    if t is None:
        t, time_label = np.arange(len(d), dtype=float), "sample"
    else:
        t, time_label = np.asarray(t, dtype=float), "time (s)"
    determined = getattr(result, "determined", True)
    model = result.predict(d, dd) if determined else np.full(len(d), np.nan)
    resid = f - model
    steps = np.diff(t)
    gap = np.zeros(len(t), dtype=bool)
    if steps.size:
        gap[1:] = steps > 5.0 * float(np.median(steps))
    in_time = np.ones(len(t), dtype=bool)

    fig = plt.figure(figsize=(13, 7), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=(2, 1))
    ax_ft = fig.add_subplot(grid[0, 0])
    ax_rt = fig.add_subplot(grid[1, 0], sharex=ax_ft)
    ax_fd = fig.add_subplot(grid[0, 1])
    ax_rd = fig.add_subplot(grid[1, 1], sharex=ax_fd)

    units = result.units()
    def shown(name):
        value = getattr(result, name)
        return (f"{name} not identified" if value is None else
                f"{name} = {value:.4g}" + (f" {units[name]}" if name != "n" else ""))

    law = "law: " + ", ".join(shown(name) for name in ("K", "n", "B"))
    ax_ft.plot(t, f, ".", ms=2, color="0.45", label=f"measured ({result.samples_used} samples)")
    # a line through consecutive samples only: a NaN where the record has a gap
    tm, fm = _runs(t, np.where(gap, np.nan, model), in_time)
    if determined:
        ax_ft.plot(tm, fm, "C3", lw=1.5, label=law)
    ax_ft.set_ylabel("force (N)")
    ax_ft.set_title("force against time")
    ax_ft.legend(fontsize=8, loc="best")
    ax_rt.plot(t, resid, ".", ms=2, color="C0")
    ax_rt.axhline(0, color="0.5", lw=0.8)
    ax_rt.set_ylabel("residual (N)")
    ax_rt.set_xlabel(time_label)

    depth = 1e3 * d
    masks = branches(dd)
    colours = {"loading": ("C0", "C3"), "unloading": ("C2", "C1"), "hold": ("0.6", None)}
    for name, mask in masks.items():
        if not mask.any():
            continue
        data_colour, model_colour = colours[name]
        ax_fd.plot(depth[mask], f[mask], ".", ms=2, color=data_colour,
                   label=f"{name}: measured ({int(mask.sum())})")
        ax_rd.plot(depth[mask], resid[mask], ".", ms=2, color=data_colour, label=name)
        if model_colour is not None and determined:
            x, y = _runs(depth, model, mask)
            ax_fd.plot(x, y, color=model_colour, lw=1.5, label=f"{name}: law")
    ax_fd.set_ylabel("force (N)")
    ax_fd.set_title("force against depth: loading and unloading")
    ax_fd.legend(fontsize=8, loc="upper left")
    ax_rd.axhline(0, color="0.5", lw=0.8)
    ax_rd.set_ylabel("residual (N)")
    ax_rd.set_xlabel("depth (mm)")
    for ax in (ax_ft, ax_rt, ax_fd, ax_rd):
        ax.grid(alpha=0.3)
    for ax in (ax_ft, ax_fd):  # the panel below, sharing the axis, names it
        ax.tick_params(labelbottom=False)
    if not title and not determined:
        title = f"{result.method} determined none of K, B, n: the data alone, no law"
    elif not title:
        title = f"Hunt-Crossley fit: RMSE {result.force_rmse:.3g} N, R^2 {result.r2:.4f}"
        effects = [a["effect"] for a in getattr(result, "adequacy", [])]
        if effects:
            title += "; the law misses: " + ", ".join(dict.fromkeys(effects))
    fig.suptitle(title)
    return fig
