"""The paper's figures, drawn with matplotlib (Agg backend, no screen needed).

Each ``figure_*`` function takes the numbers it plots (computed elsewhere) and returns a
``matplotlib.figure.Figure``; :func:`save` writes it as PNG and SVG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from huntcrossley.chebyshev import ChebyshevBasis  # noqa: E402
from huntcrossley.contact import HuntCrossley  # noqa: E402

__all__ = ["figure_1", "save"]


def save(fig, out_dir, stem, formats=("png", "svg")):
    """Write ``fig`` to ``out_dir/stem.<fmt>`` for each format; return the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{stem}.{fmt}"
        fig.savefig(path, dpi=150, bbox_inches="tight")
        paths.append(path)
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
        ("elastic part K d^n", "force (N)", model.K, False),
        ("damping part B d^n", "force per unit rate (N s/m)", model.B, True),
    ]
    for col, (title, unit, scale, damping) in enumerate(panels):
        exact = scale * d**model.n
        ax[0, col].plot(d * 1e3, exact, "k", lw=2.5, label="Hunt-Crossley")
        for m in terms:
            basis = ChebyshevBasis(terms=m, n_delta=n_delta)
            theta = basis.project(model)
            approx = basis.polynomials(d) @ (theta[m:] if damping else theta[:m])
            ax[0, col].plot(d * 1e3, approx, "--", label=f"{m} terms")
            ax[1, col].plot(d * 1e3, approx - exact, label=f"{m} terms")
        ax[0, col].set_title(title)
        ax[0, col].set_ylabel(unit)
        ax[1, col].set_ylabel("approximation error")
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
