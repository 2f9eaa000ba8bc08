"""Parameter sweeps on dask.distributed, resumable, loaded back as xarray Datasets.

A spec (TOML) names an experiment (``compare``, ``teleop``), a grid of parameter values and fixed
values (:mod:`huntcrossley.sweep.spec`); :func:`run_sweep` runs its points in batches on a dask
cluster and writes each completed batch to a store directory as one Parquet file
(:mod:`huntcrossley.sweep.store`); :func:`load` returns the store as an ``xarray.Dataset`` with
one dimension per grid parameter. :func:`monte_carlo_table` is Table I over many seeds.
docs/sweeps.md has the spec format, the store layout and how to run on a cluster.

>>> from huntcrossley.sweep import load
>>> ds = load("store")                                  # doctest: +SKIP
>>> ds.K_mean.sel({"method": "lm"}).mean("seed")       # doctest: +SKIP
"""

from huntcrossley._lazy import lazy_exports

#: where each public name lives, imported on first use (PEP 562): the command starts its workers
#: before it imports dask, pyarrow and the estimators
_EXPORTS = {
    "EXPERIMENTS": "huntcrossley.sweep.experiments",
    "Experiment": "huntcrossley.sweep.experiments",
    "Option": "huntcrossley.sweep.experiments",
    "run_sweep": "huntcrossley.sweep.run",
    "Spec": "huntcrossley.sweep.spec",
    "parse_spec": "huntcrossley.sweep.spec",
    "read_spec": "huntcrossley.sweep.spec",
    "load": "huntcrossley.sweep.store",
    "MonteCarloTable": "huntcrossley.sweep.table",
    "monte_carlo_table": "huntcrossley.sweep.table",
    "summarise_seeds": "huntcrossley.sweep.table",
}

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "MonteCarloTable",
    "Option",
    "Spec",
    "load",
    "monte_carlo_table",
    "parse_spec",
    "read_spec",
    "run_sweep",
    "summarise_seeds",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
