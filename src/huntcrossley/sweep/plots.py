"""A sweep's figures: box plots of estimates over seeds, heatmaps of a metric over two parameters.

Which variables each experiment shows is its registry entry's (``box_vars``, ``heatmap_var``,
``truth``); every file is written atomically (temporary name, then rename), as PNG and SVG.
"""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from huntcrossley.sweep import experiments  # noqa: E402
from huntcrossley.sweep.store import atomic_write  # noqa: E402

__all__ = ["QUANTITIES", "describe", "write_figures"]

#: files of one kind at most (one per combination of the grid values not shown in a figure)
MAX_FILES = 24
#: below this many runs a spread is drawn as its runs (dots) and their median, not as a box
FEW_RUNS = 10
SEED = "seed"

_K, _B, _DIMLESS = "N/m^n", "N s/m^(n+1)", "dimensionless"
#: what each variable a sweep's figures show is, and its unit: the experiments' settings (their
#: grid parameters) and results. A name not here is labelled "(unit not recorded)".
QUANTITIES = {
    # materials and devices
    "K": ("stiffness K", _K), "B": ("damping B", _B), "n": ("exponent n", _DIMLESS),
    "x_e": ("surface position x_e", "m"), "mass": ("device mass", "kg"),
    "damping": ("device damping", "N s/m"), "stiffness": ("device stiffness", "N/m"),
    "kp": ("controller gain kp", "1/s^2"), "kv": ("controller gain kv", "1/s"),
    "peak_force": ("operator's peak contact force", "N"),
    "force_limit": ("rendered force limit", "N"), "force_rate_limit": ("rendered force rate limit", "N/s"),
    # section III's record
    "dt": ("sample period dt", "s"), "duration": ("duration", "s"),
    "offset": ("trajectory offset", "m"), "amplitude": ("trajectory amplitude", "m"),
    "omega": ("trajectory frequency omega", "rad/s"),
    "noise_force": ("force noise sigma_F", "N"), "noise_position": ("position noise sigma_x", "m"),
    "noise_velocity": ("velocity noise sigma_v", "m/s"),
    "terms": ("Chebyshev terms", "count"), "L_delta": ("penetration limit L_d", "m"),
    "n_delta": ("N_d = 2 / L_d", "1/m"), "seed": ("seed", "no unit"),
    # the teleoperator
    "rtt": ("round-trip delay", "s"), "c1": ("backstepping gain c1", "1/s"),
    "c2": ("backstepping gain c2", "1/s"), "forgetting": ("forgetting rate sigma", "1/s"),
    "reference_omega": ("reference-model frequency", "rad/s"), "user_bias": ("user force bias", "N"),
    "user_amplitude": ("user force amplitude", "N"), "user_omega": ("user force frequency", "rad/s"),
    "prior_scale": ("a-priori scale of theta", _DIMLESS),
    "handover_tol": ("hand-over tolerance", "N"), "handover_window": ("hand-over window", "s"),
    "gamma": ("sigmoid slope gamma", "1/s"), "beta_offset": ("sigmoid delay", "s"),
    "jitter": ("delay jitter (standard deviation)", "s"), "pareto_shape": ("Pareto shape", _DIMLESS),
    "loss": ("packet loss, fraction", _DIMLESS), "burst": ("mean loss burst", "packets"),
    "reorder": ("reordering probability", _DIMLESS), "reorder_delay": ("reordering delay", "s"),
    "packet_rate": ("packet rate", "1/s"), "material_ramp": ("material change duration", "s"),
    "taper_depth": ("taper depth", "m"),
    # results: section III (compare)
    "K_mean": ("K, mean from t_c", _K), "B_mean": ("B, mean from t_c", _B),
    "n_mean": ("n, mean from t_c", _DIMLESS), "K_var": ("K, variance from t_c", "(N/m^n)^2"),
    "B_var": ("B, variance from t_c", "(N s/m^(n+1))^2"), "n_var": ("n, variance from t_c", _DIMLESS),
    "force_mse": ("force MSE", "N^2"), "approximation_floor": ("approximation floor", "N^2"),
    "convergence_time": ("convergence time t_c", "s"),
    "converged": ("converged, fraction of runs", _DIMLESS),
    # results: the teleoperator
    "force_mse_last_2s": ("force MSE, last 2 s", "N^2"),
    "transparency_rmse": ("RMS rendered - environment force", "N"),
    "switch_time": ("hand-over time", "s"), "handover_start": ("hand-over start", "s"),
    "min_rendered_force": ("minimum rendered force", "N"), "tracking_rmse": ("tracking RMSE", "m"),
    # results: the material battery
    "passed": ("passed, fraction of runs", _DIMLESS),
    "K_error": ("K, relative error", _DIMLESS), "B_error": ("B, relative error", _DIMLESS),
    "n_error": ("n, relative error", _DIMLESS),
    "force_rel": ("force error / RMS force", _DIMLESS),
    "B_force_rel": ("force of B's error / RMS force", _DIMLESS), "force_rms": ("force error, RMS", "N"),
    "optimum_rms": ("least-squares optimum's force error, RMS", "N"),
    "K_estimate": ("K, estimate", _K), "B_estimate": ("B, estimate", _B),
    "n_estimate": ("n, estimate", _DIMLESS), "K_true": ("K, truth", _K), "B_true": ("B, truth", _B),
    "n_true": ("n, truth", _DIMLESS), "spike_move": ("largest move at the spike, relative", _DIMLESS),
    "rejected_after_hold": ("samples rejected after the hold", "count"),
    # names, not quantities
    "method": ("method", ""), "material": ("material", ""), "estimator": ("estimator", ""),
    # results: the coverage study
    **{f"{q}_z": (f"{q}, standardised error", _DIMLESS) for q in ("K", "B", "n", "F")},
    **{f"{q}_covered": (f"{q} in its 95 % interval, fraction of the runs that gave one", _DIMLESS)
       for q in ("K", "B", "n", "F")},
    "F_true": ("mean force at the judged point, truth", "N"),
}

#: the colour of a heatmap cell with no value
NO_VALUE = "0.85"


def _is_fraction(name):
    """Whether a variable is a fraction of runs (a pass, a convergence, a coverage: the mean over
    seeds of a yes or no), drawn on a fixed linear scale from 0 to 1."""
    return name in ("passed", "converged") or name.endswith("_covered")


def _is_standardised(name):
    """Whether a variable is a standardised error (signed, about 0: never on a log axis)."""
    return name.endswith("_z")


def describe(name, quantities=QUANTITIES):
    """``"quantity (unit)"`` for a variable or parameter of a sweep (:data:`QUANTITIES`, or an
    experiment's own ``quantities`` over them); a name (``method``) alone.

    >>> describe("force_mse")
    'force MSE (N^2)'
    >>> describe("something_new")
    'something_new (unit not recorded)'
    """
    quantity, unit = quantities.get(name, (name, "unit not recorded"))
    return f"{quantity} ({unit})" if unit else quantity


def _save(fig, out, stem, formats):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{stem}.{fmt}"
        atomic_write(path, lambda fh, fmt=fmt: fig.savefig(fh, format=fmt, dpi=150,
                                                            bbox_inches="tight"))
        paths.append(path)
    plt.close(fig)
    return paths


def _label(value):
    if isinstance(value, float | np.floating):
        return f"{value:g}"
    return str(value)


def _quantities(exp):
    """:data:`QUANTITIES` with the experiment's own (``Experiment.quantities``) over them."""
    return {**QUANTITIES, **exp.quantities}


def _shown(sel, quantities=QUANTITIES):
    """A selection of grid values as a title says it: ``"force noise sigma_F = 0.001 N"``, a
    parameter without a recorded quantity by its name (``"method = lm"``)."""
    parts = []
    for name, value in sel.items():
        quantity, unit = quantities.get(name, (name, ""))
        unit = "" if unit in ("", _DIMLESS, "no unit") else f" {unit}"
        parts.append(f"{quantity} = {_label(value)}{unit}")
    return ", ".join(parts)


def _stem(*parts):
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", "_".join(p for p in parts if p))


def _combos(ds, dims):
    """Every combination of values of ``dims``: (selection dict, its text for file names)."""
    for values in itertools.product(*(ds[d].values for d in dims)):
        sel = dict(zip(dims, values, strict=True))
        yield sel, ", ".join(f"{d}={_label(v)}" for d, v in sel.items())


def write_figures(ds, out, *, prefix="", formats=("png", "svg"), progress=None):
    """Draw a sweep's figures into ``out`` and return the paths written.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`~huntcrossley.sweep.load`.
    out : str or Path
        Directory (created if needed).
    prefix : str
        Put before every file name.
    formats : sequence of str
        File formats, each a file.
    progress : file-like, optional
        Where to say that figures were left out (more than :data:`MAX_FILES` of a kind).

    Box plots (when the grid has a ``seed`` dimension of more than one value): the spread over
    seeds of each of the experiment's ``box_vars`` per row (per method for ``compare``), one file
    per combination of the other grid values. Heatmaps: the experiment's ``heatmap_var`` (mean
    over seeds) over the first two grid parameters other than ``seed`` (put the two to map first
    in ``[grid]``), one panel per row, one file per combination of the other grid values; a line
    plot when only one parameter varies.
    """
    exp = experiments.get(ds.attrs["experiment"])
    spec = json.loads(ds.attrs["spec"])
    grid = [name for name, _ in spec["grid"]]
    rows = list(exp.row_dims)
    paths = []
    if exp.box_vars and SEED in grid and ds.sizes[SEED] > 1:
        paths += _boxes(ds, exp, spec, grid, rows, out, (prefix, formats), progress)
    varying = [d for d in grid if d != SEED and ds.sizes[d] > 1]
    if exp.heatmap_var and exp.heatmap_var in ds and varying:
        paths += _maps(ds, exp, grid, varying, rows, out, (prefix, formats), progress)
    return paths


def _limited(combos, kind, progress):
    combos = list(combos)
    if len(combos) > MAX_FILES and progress is not None:
        print(f"sweep: {kind}: drawing the first {MAX_FILES} of {len(combos)} combinations",
              file=progress)
    return combos[:MAX_FILES]


def _hbox(ax, values):
    """One horizontal box plot (matplotlib before and after its ``orientation`` keyword); with
    fewer than :data:`FEW_RUNS` runs, whose quartiles and whiskers would be drawn from a handful of
    points, the runs themselves as dots and their median as a line."""
    if len(values) < FEW_RUNS:
        ax.plot(values, np.ones(len(values)), "o", ms=4, mfc="none", color="C0")
        ax.plot([np.median(values)] * 2, [0.7, 1.3], color="C1", lw=1.5)
        ax.set_ylim(0.5, 1.5)
        return
    try:
        ax.boxplot([values], orientation="horizontal", widths=0.6)
    except TypeError:
        ax.boxplot([values], vert=False, widths=0.6)


def _boxes(ds, exp, spec, grid, rows, out, naming, progress):
    """Small multiples: a row per method (row value), a column per variable, each panel on its
    own scale (methods differ by orders of magnitude), the truth dashed."""
    q = _quantities(exp)
    others = [d for d in grid if d != SEED and ds.sizes[d] > 1]
    names = [v for v in exp.box_vars if v in ds]
    paths = []
    for sel, text in _limited(_combos(ds, others), "box plots", progress):
        sub = ds.sel(sel)
        truth = _truth(ds, exp, spec, grid, sel)
        labels = [str(r) for r in sub[rows[0]].values] if rows else [exp.name]
        fig, axes = plt.subplots(len(labels), len(names), figsize=(3.2 * len(names),
                                                                    0.3 + 0.95 * len(labels)),
                                 squeeze=False)
        for i, label in enumerate(labels):
            for j, name in enumerate(names):
                ax = axes[i, j]
                var = sub[name].isel({rows[0]: i}) if rows else sub[name]
                values = var.values.ravel()
                values = values[np.isfinite(values)]
                ax.set_yticks([])
                if j == 0:
                    ax.set_ylabel(label, rotation=0, ha="right", va="center", fontsize=8)
                if i == 0:
                    ax.set_title(q.get(name, (name,))[0], fontsize=9)
                if i == len(labels) - 1:
                    ax.set_xlabel(describe(name, q), fontsize=8)
                if not values.size:
                    ax.set_xticks([])
                    ax.text(0.5, 0.5, "-", ha="center", va="center", transform=ax.transAxes)
                    continue
                _hbox(ax, values)
                ax.set_yticks([])
                if name in truth:
                    ax.axvline(truth[name], color="k", ls="--", lw=1)
                if not _is_standardised(name) and np.all(values > 0) and values.max() / values.min() > 30:
                    ax.set_xscale("log")
                else:
                    ax.xaxis.set_major_locator(MaxNLocator(4))
                    ax.ticklabel_format(axis="x", useOffset=False)
                ax.tick_params(axis="x", labelsize=7)
                if i < len(labels) - 1:  # the unit of the column is under its last panel
                    ax.set_xlabel(f"({q.get(name, (name, 'unit not recorded'))[1]})",
                                  fontsize=6, labelpad=1)
                ax.grid(alpha=0.3, axis="x")
        fig.suptitle(f"Experiment {exp.name}: spread over {ds.sizes[SEED]} seeds, each panel on its own scale"
                     + (f" ({_shown(sel, q)})" if sel else "") + _reference_text(truth, names),
                     fontsize=10)
        fig.tight_layout()
        paths += _save(fig, out, naming[0] + _stem("box", text), naming[1])
    return paths


def _reference_text(truth, names):
    """What the box plots' dashed lines are: the truth, or 0 for standardised errors."""
    if not truth:
        return ""
    if all(_is_standardised(n) for n in names if n in truth):
        return "; dashed: 0, where right intervals centre their errors"
    return "; dashed: truth"


def _truth(ds, exp, spec, grid, sel):
    """The reference values at this selection (the settings of its first seed)."""
    if exp.truth is None:
        return {}
    values = {d: ds[d].values[0].item() for d in grid}
    values.update({d: v.item() if hasattr(v, "item") else v for d, v in sel.items()})
    try:
        settings, _ = exp.build({**spec["fixed"], **values})
        return exp.truth(settings)
    except Exception:  # no reference line rather than no figure
        return {}


def _lines(sub, exp, d, row_combos, log):
    """The metric against one parameter, a line per row."""
    q = _quantities(exp)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x = np.arange(sub.sizes[d])
    for rsel, _ in row_combos:
        panel = sub.sel(rsel) if rsel else sub
        ax.plot(x, panel.transpose(d).values, "o-", label=_shown(rsel, q) or None)
    ax.set_xticks(x, [_label(v) for v in sub[d].values])
    ax.set_xlabel(describe(d, q))
    ax.set_ylabel(describe(exp.heatmap_var, q))
    if log:
        ax.set_yscale("log")
    if _is_fraction(exp.heatmap_var):
        ax.set_ylim(-0.02, 1.02)
    if any(text for _, text in row_combos):
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _heatmaps(sub, exp, axes_dims, row_combos, finite, log):
    """The metric over two parameters, a panel per row (grey: no value)."""
    q = _quantities(exp)
    n = len(row_combos)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 4.2 * nrows), squeeze=False)
    norm = (Normalize(0.0, 1.0) if _is_fraction(exp.heatmap_var) else
            LogNorm(finite.min(), finite.max()) if log else
            Normalize(finite.min(), finite.max()) if finite.size else None)
    y, x = axes_dims
    cmap = plt.get_cmap("viridis").with_extremes(bad=NO_VALUE)
    for ax, (rsel, _) in zip(axes.flat, row_combos, strict=False):
        panel = sub.sel(rsel) if rsel else sub
        image = panel.transpose(y, x).values
        mesh = ax.imshow(np.ma.masked_invalid(image), origin="lower", aspect="auto", cmap=cmap,
                         norm=norm)
        ax.set_xticks(np.arange(panel.sizes[x]), [_label(v) for v in panel[x].values],
                      rotation=45, fontsize=8)
        ax.set_yticks(np.arange(panel.sizes[y]), [_label(v) for v in panel[y].values], fontsize=8)
        ax.set_xlabel(describe(x, q))
        ax.set_ylabel(describe(y, q))
        if image.size <= 120:
            for (i, j), value in np.ndenumerate(image):
                light = np.isfinite(value) and norm is not None and norm(value) > 0.6
                ax.text(j, i, "-" if not np.isfinite(value) else f"{value:.2g}", ha="center",
                        va="center", fontsize=6, color="k" if light else "w")
        fig.colorbar(mesh, ax=ax, label=describe(exp.heatmap_var, q))
        if rsel:
            ax.set_title(_shown(rsel, q), fontsize=9)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    if not np.all(np.isfinite(sub.values)):
        # below the panels (the saved file's tight bounding box takes it in)
        fig.legend(handles=[Patch(facecolor=NO_VALUE, edgecolor="0.5",
                                  label="no value: every run of the point failed, or none has "
                                        "this metric (the store holds each failure's error)")],
                   loc="upper center", bbox_to_anchor=(0.5, 0.0), fontsize=8, frameon=False)
    return fig


def _maps(ds, exp, grid, varying, rows, out, naming, progress):
    q = _quantities(exp)
    var = ds[exp.heatmap_var]
    if SEED in var.dims:
        var = var.mean(SEED, skipna=True)
    axes_dims = varying[:2]
    rest = list(varying[2:])
    row_combos = list(_combos(var, rows)) if rows else [({}, "")]
    paths = []
    for sel, text in _limited(_combos(var, rest), "heatmaps", progress):
        sub = var.sel(sel)
        others = [d for d in sub.dims if d not in axes_dims and d not in rows]
        if others:  # grid dimensions of one value
            sub = sub.isel({d: 0 for d in others})
        finite = sub.values[np.isfinite(sub.values)]
        log = (not _is_fraction(exp.heatmap_var) and finite.size > 0 and np.all(finite > 0)
               and finite.max() / finite.min() > 10)
        if len(axes_dims) == 1:
            fig = _lines(sub, exp, axes_dims[0], row_combos, log)
        else:
            fig = _heatmaps(sub, exp, axes_dims, row_combos, finite, log)
        over = f", mean over {ds.sizes[SEED]} seeds" if SEED in grid else ""
        fig.suptitle(f"Experiment {exp.name}: {describe(exp.heatmap_var, q)}{over}"
                     + (f" ({_shown(sel, q)})" if sel else "")
                     + ("; grey: no value" if len(axes_dims) == 2 else ""))
        fig.tight_layout()
        paths += _save(fig, out, naming[0] + _stem("heatmap" if len(axes_dims) == 2 else "line",
                                                   exp.heatmap_var, text), naming[1])
    return paths
