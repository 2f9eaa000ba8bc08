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

from huntcrossley.sweep.experiments import EXPERIMENTS, Experiment, Option
from huntcrossley.sweep.run import run_sweep
from huntcrossley.sweep.spec import Spec, parse_spec, read_spec
from huntcrossley.sweep.store import load
from huntcrossley.sweep.table import MonteCarloTable, monte_carlo_table, summarise_seeds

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
