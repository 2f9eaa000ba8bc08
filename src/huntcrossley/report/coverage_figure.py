"""The calibration study's figure: per estimator and quantity (K, B, n and the mean force F), the
fraction of identified runs whose 95 % interval covered the truth, with its binomial interval
(:mod:`huntcrossley.experiments.calibration`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from huntcrossley.experiments.calibration import judged  # noqa: E402

__all__ = ["figure_coverage"]


def figure_coverage(table, *, band=(0.85, 0.995), title=""):
    """Bars of the fraction covered per method (groups) and quantity (colours: K, B, n, the mean
    force F), whiskers its Wilson 95 % interval, the nominal 95 % dashed and ``band`` shaded; a
    parameter a method never identified is marked "not identified" instead of a bar, and a method
    with no K, B, n intervals (``identifies`` false) "no K, B, n intervals"."""
    methods = list(table)
    params = ("K", "B", "n", "F")
    fig, ax = plt.subplots(figsize=(12.0, 4.2), layout="constrained")
    ax.axhspan(*band, color="0.9", zorder=0, label=f"{100 * band[0]:g}-{100 * band[1]:g} %")
    ax.axhline(0.95, color="k", ls="--", lw=0.8, label="nominal 95 %")
    width = 0.8 / len(params)
    for j, k in enumerate(params):
        x = np.arange(len(methods)) + (j - 1.5) * width
        for i, m in enumerate(methods):
            cell = table[m].get(k)
            if not judged(table[m], k):
                if k == "B":
                    ax.text(x[i], 0.02, "no K, B, n intervals", rotation=90, ha="center", va="bottom",
                            fontsize=7, color="0.4")
                continue
            if cell is None or cell["fraction"] is None:
                ax.text(x[i], 0.02, "not identified", rotation=90, ha="center", va="bottom",
                        fontsize=7, color=f"C{j}")
                continue
            lo, hi = cell["fraction_interval"]
            ax.bar(x[i], cell["fraction"], width, color=f"C{j}", label=k if i == 0 else None)
            ax.errorbar(x[i], cell["fraction"], yerr=[[cell["fraction"] - lo], [hi - cell["fraction"]]],
                        color="k", lw=0.8, capsize=2)
            ax.text(x[i], 0.02, f"{cell['covered']}/{cell['identified']}", rotation=90, ha="center",
                    va="bottom", fontsize=7, color="w")
    ax.set_xticks(np.arange(len(methods)), methods)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("95 % interval covers the truth\n(fraction of identified runs)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8)
    ax.set_title(title or "Calibration: how often each 95 % interval covers the truth")
    return fig
