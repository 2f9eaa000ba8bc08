"""Table I over many seeds: each method's estimates as a mean and a 95 % interval."""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass

import numpy as np

from huntcrossley._validate import InputError

__all__ = ["QUANTITIES", "MonteCarloTable", "monte_carlo_table", "summarise_seeds"]

#: dataset variable -> the table's name for it
QUANTITIES = {"K_mean": "K", "B_mean": "B", "n_mean": "n", "force_mse": "force_mse",
              "convergence_time": "t_c", "converged": "converged"}


@dataclass
class MonteCarloTable:
    """Table I over seeds (built by :func:`monte_carlo_table` or :func:`summarise_seeds`).

    Attributes
    ----------
    rows : dict
        ``{method: {quantity: {"mean", "std", "ci95", "range95", "runs"}}}`` for the quantities
        K, B, n, force_mse, t_c, converged (the fraction of runs that converged); ``ci95`` is the
        95 % confidence interval of the mean (Student t; Wilson's for the converged fraction),
        ``range95`` the central 95 % of the single runs (2.5 and 97.5 percentiles, interpolated;
        with fewer than :data:`RANGE_RUNS` runs, their smallest and largest: ``range`` says
        which); ``runs`` the runs with a value (a
        run that did not converge has no t_c; a Chebyshev method has no K, B, n).
    seeds : list of int
    dataset : xarray.Dataset
        The sweep's dataset (dimensions ``seed``, ``method``).
    failed : int
        Seeds whose run raised (left out of the statistics; their errors are in the dataset).
    """

    rows: dict
    seeds: list
    dataset: object = dataclasses.field(repr=False, default=None)
    failed: int = 0

    def as_dict(self):
        """JSON-ready form."""
        return {"seeds": list(self.seeds), "failed": self.failed, "methods": self.rows}

    def format(self):
        """The table as text: mean and central 95 % of the runs for each method (with fewer than
        :data:`RANGE_RUNS` seeds, the smallest and largest run)."""
        which = "95% of runs" if len(self.seeds) >= RANGE_RUNS else "min, max of runs"
        head = (f"{'method':18s} {'conv.':>6s} {f'K mean [{which}]':>27s} "
                f"{f'B mean [{which}]':>27s} {f'n mean [{which}]':>27s} "
                f"{f'force MSE mean [{which}]':>34s}")
        lines = [f"Table I over {len(self.seeds)} seeds", head]

        def cell(entry, width, fmt):
            if entry is None or entry["runs"] == 0:
                return "-".rjust(width)
            lo, hi = entry["range95"]
            return f"{entry['mean']:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]".rjust(width)

        for method, row in self.rows.items():
            conv = row["converged"]
            lines.append(
                f"{method:18s} {round(conv['mean'] * conv['runs']):>3d}/{conv['runs']:<2d} "
                f"{cell(row.get('K'), 27, '.2f')} {cell(row.get('B'), 27, '.2f')} "
                f"{cell(row.get('n'), 27, '.4f')} {cell(row.get('force_mse'), 34, '.2e')}")
        return "\n".join(lines)


#: the fewest runs whose 2.5 and 97.5 percentiles lie within them (below, ``range95`` is the
#: smallest and largest run: fewer runs cannot show a central 95 %)
RANGE_RUNS = 40


def _stats(values, fraction=False):
    """Mean, std, 95 % interval of the mean (Student t; for a ``fraction`` of 0/1 values,
    Wilson's score interval, within [0, 1]) and the central 95 % of ``values`` (NaN left out;
    with fewer than :data:`RANGE_RUNS` runs their smallest and largest, ``"range"`` saying which)."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return {"mean": None, "std": None, "ci95": [None, None], "range95": [None, None], "runs": 0,
                "range": None}
    mean = float(np.mean(x))
    std = float(np.std(x, ddof=1)) if n > 1 else 0.0
    if fraction:
        ci = stats.binomtest(int(round(x.sum())), n).proportion_ci(0.95, method="wilson")
        interval = [float(ci.low), float(ci.high)]
    else:
        half = float(stats.t.ppf(0.975, n - 1) * std / math.sqrt(n)) if n > 1 else math.nan
        interval = [mean - half, mean + half]
    central = n >= RANGE_RUNS
    lo, hi = np.quantile(x, [0.025, 0.975]) if central else (np.min(x), np.max(x))
    return {"mean": mean, "std": std, "ci95": interval, "range95": [float(lo), float(hi)], "runs": n,
            "range": "central 95 %" if central else f"all {n}"}


def summarise_seeds(ds, dim="seed"):
    """Summarise a ``compare`` sweep's dataset over ``dim`` (see :class:`MonteCarloTable`).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`~huntcrossley.sweep.load`: dimensions ``dim`` and ``method``, any other grid
        dimension of size 1.
    dim : str
        The dimension to summarise over.

    Returns
    -------
    MonteCarloTable
    """
    if dim not in ds.dims or "method" not in ds.dims:
        raise InputError(f"the dataset needs '{dim}' and 'method' dimensions, has "
                         f"{', '.join(map(str, ds.dims))}")
    others = [d for d in ds.dims if d not in (dim, "method", "coefficient") and ds.sizes[d] > 1]
    if others:
        raise InputError(f"summarise one setting at a time: select a value of {', '.join(others)}")
    full = ds
    ds = ds.squeeze([d for d in ds.dims if d not in (dim, "method", "coefficient")], drop=True)
    rows = {}
    for method in ds["method"].values:
        sub = ds.sel({"method": method})
        rows[str(method)] = {name: _stats(sub[var].transpose(dim).values, fraction=name == "converged")
                             for var, name in QUANTITIES.items() if var in sub}
    failed = int((ds["status"] != "ok").sum()) if "status" in ds else 0
    return MonteCarloTable(rows=rows, seeds=[int(s) for s in ds[dim].values], dataset=full,
                           failed=failed)


def monte_carlo_table(seeds, setup=None, methods=None, *, workers=None, scheduler=None,
                      client=None, processes=True, store=None, progress=None):
    """Run Table I's study once per seed, as a sweep, and summarise it.

    Parameters
    ----------
    seeds : int or sequence of int
        Number of seeds (0, 1, ...) or the seeds themselves.
    setup : ComparisonSetup, optional
        Scenario (default :data:`~huntcrossley.experiments.scenarios.COMPARISON`); its seed is replaced.
    methods : sequence of str, optional
        Methods (default: all).
    workers, scheduler, client, processes, progress
        As for :func:`~huntcrossley.sweep.run_sweep`.
    store : str or Path, optional
        A store to keep (and resume); default a temporary directory, removed afterwards.

    Returns
    -------
    MonteCarloTable
    """
    from huntcrossley.estimators import ESTIMATORS as METHODS
    from huntcrossley.experiments.scenarios import COMPARISON
    from huntcrossley.sweep.run import run_sweep
    from huntcrossley.sweep.spec import parse_spec
    from huntcrossley.sweep.store import load

    setup = setup or COMPARISON
    seeds = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seeds:
        raise InputError("monte_carlo_table needs at least one seed")
    fixed = {f.name: getattr(setup, f.name) for f in dataclasses.fields(setup)
             if f.name != "seed" and getattr(setup, f.name) != getattr(COMPARISON, f.name)}
    fixed["methods"] = list(methods or METHODS)
    spec = parse_spec({"experiment": "compare", "grid": {"seed": seeds}, "fixed": fixed})
    if store is not None:
        run_sweep(spec, store, workers=workers, scheduler=scheduler, client=client,
                  processes=processes, progress=progress)
        return summarise_seeds(load(store))
    with tempfile.TemporaryDirectory(prefix="huntcrossley-montecarlo-") as tmp:
        run_sweep(spec, tmp, workers=workers, scheduler=scheduler, client=client,
                  processes=processes, progress=progress)
        return summarise_seeds(load(tmp))
