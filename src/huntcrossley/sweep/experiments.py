"""What a sweep can run: the experiment registry and the code that runs one batch of points.

An experiment is an :class:`Experiment` entry of :data:`EXPERIMENTS`. Its parameters are the fields
of its settings dataclass (``ComparisonSetup`` for ``compare``, ``TeleopSetup`` for ``teleop``,
:class:`~huntcrossley.experiments.battery.BatteryPoint` for ``materials``,
:class:`~huntcrossley.experiments.calibration.CoveragePoint` for ``coverage``),
read from the dataclass itself, so a field added to the settings is a sweep parameter at once,
plus a short list of :class:`Option` for what is not a field (``methods`` for ``compare``). Each
point is run by the experiment's ``run(settings, options)``, which returns one flat record per row
of the result: one row for ``teleop``, ``materials`` and ``coverage``, one per method for ``compare`` (its
``row_dims``).

Adding an experiment is one function and one entry in :data:`EXPERIMENTS` (docs/sweeps.md).
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from huntcrossley._validate import MAX_INT, InputError, listed

__all__ = ["EXPERIMENTS", "UNAVAILABLE", "Experiment", "Option", "compute_batch", "get", "flatten"]

#: names the store and the dataset use for their own columns; a result by one of these names is
#: renamed ``result_<name>``
RESERVED = ("point", "error", "status", "coefficient")



@dataclass(frozen=True)
class Option:
    """A sweep parameter that is not a field of the experiment's settings dataclass.

    Attributes
    ----------
    default : object
        Value when the spec does not give one (resolved into the spec's canonical form).
    parse : callable
        ``parse(name, value)`` returns the canonical value or raises ``InputError``.
    grid : bool
        Whether the option may be a ``[grid]`` dimension (False: ``[fixed]`` only).
    why_not_grid : str
        The error's explanation when ``grid`` is False and the spec lists it in ``[grid]``.
    """

    default: object
    parse: Callable[[str, object], object]
    grid: bool = True
    why_not_grid: str = ""


@dataclass(frozen=True)
class Experiment:
    """One experiment a sweep can run (see the module docstring).

    Attributes
    ----------
    name : str
        The spec's ``experiment`` value.
    settings : object
        The default settings, a frozen dataclass instance with a ``with_(**changes)`` method that
        validates (raising ``InputError``); its fields are the experiment's parameters.
    run : callable
        ``run(settings, options) -> list of dict``: the rows of one point. Values may be numbers,
        booleans, None, strings, 1-D sequences of numbers (a ``coefficient`` dimension in the
        dataset) or dicts of those (flattened to ``outer_inner``). Row dimension keys
        (``row_dims``) must be in every row.
    options : dict of str -> Option
        Parameters that are not settings fields.
    row_dims : tuple of str
        Dimensions within one point (``("method",)`` for ``compare``).
    row_coords : callable, optional
        ``row_coords(options) -> {dim: [values]}``: the coordinates of ``row_dims``.
    drop : tuple of str
        Result keys left out of the store (timings, which would make reruns differ).
    box_vars : tuple of str
        Variables whose spread over seeds the figures show as box plots.
    heatmap_var : str, optional
        Variable the figures map over the first two grid parameters.
    truth : callable, optional
        ``truth(settings) -> {variable: value}``: reference lines for the box plots.
    quantities : dict of str -> (str, str)
        What a parameter or result is and its unit in this experiment's figures, where that
        differs from :data:`huntcrossley.sweep.plots.QUANTITIES` (the coverage study's force
        noise is a fraction of the peak force, not newtons).
    files : dict of str -> callable
        Parameters that name an input file, each with the function that reads it: the spec
        resolves such a name relative to the spec file, and reads every file once on the
        client, before the sweep runs (:func:`~huntcrossley.sweep.spec.parse_spec`), so that a
        missing or bad file is refused in one line there, not in every point on the workers.
    """

    name: str
    settings: object
    run: Callable[[object, dict], list]
    options: Mapping[str, Option] = field(default_factory=dict)
    row_dims: tuple = ()
    row_coords: Callable[[dict], dict] | None = None
    drop: tuple = ()
    box_vars: tuple = ()
    heatmap_var: str | None = None
    truth: Callable[[object], dict] | None = None
    quantities: Mapping[str, tuple] = field(default_factory=dict)
    files: Mapping[str, Callable[[str], object]] = field(default_factory=dict)

    def parameter_names(self):
        """Every parameter a spec may give: the settings' fields, then the options."""
        return [f.name for f in dataclasses.fields(self.settings)] + list(self.options)

    def coerce(self, name, value, where):
        """The canonical value of parameter ``name`` (``where`` names it in errors)."""
        if name in self.options:
            return self.options[name].parse(where, value)
        return _coerce(where, _field_types(type(self.settings))[name], value)

    def build(self, values):
        """The settings and the options for one point's parameter values (validated)."""
        opts = {k: v for k, v in values.items() if k in self.options}
        for name, option in self.options.items():
            opts.setdefault(name, option.default)
        changes = {k: v for k, v in values.items() if k not in self.options}
        try:
            settings = self.settings.with_(**changes)
        except InputError:
            raise
        except (TypeError, ValueError) as exc:
            raise InputError(str(exc)) from None
        return settings, opts

    def coords(self, options):
        """Coordinates of the row dimensions for these options."""
        return self.row_coords(options) if self.row_coords else {}


# --- parameter types -------------------------------------------------------------------------


def _field_types(cls):
    """Field name -> type, from the annotations (or, if they do not resolve, the defaults)."""
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # an annotation that does not resolve at run time
        hints = {}
    out = {}
    for f in dataclasses.fields(cls):
        if f.name in hints:
            out[f.name] = hints[f.name]
        elif f.default is not dataclasses.MISSING and f.default is not None:
            out[f.name] = type(f.default)
        else:
            out[f.name] = typing.Any
    return out


def _describe(value):
    return f"{value!r} ({type(value).__name__})"


def _coerce(where, hint, value):
    """``value`` (as TOML gives it) as the type ``hint``; InputError if it is not one."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arg in typing.get_args(hint):
            if arg is type(None):
                continue
            try:
                return _coerce(where, arg, value)
            except InputError as exc:
                errors.append(str(exc))
        raise InputError(errors[0] if errors else f"{where}: unsupported value {_describe(value)}")
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise InputError(f"{where} must be one of {', '.join(map(repr, typing.get_args(hint)))}, "
                             f"got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where} must be true or false, got {_describe(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{where} must be a number, got {_describe(value)}")
        if not math.isfinite(value):
            raise InputError(f"{where} must be finite, got {value}")
        return float(value)
    if hint is int:
        if isinstance(value, float) and value.is_integer() and abs(value) <= MAX_INT:
            if abs(value) > 2**53:
                raise InputError(f"{where}: {value:g} is no exact whole number (a float beyond 2^53); "
                                 "write it as an integer")
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{where} must be a whole number, got {_describe(value)}")
        if abs(value) > MAX_INT:
            raise InputError(f"{where} must be at most 2^63 - 1 in magnitude, got {value:.3g}")
        if isinstance(value, float):
            raise InputError(f"{where} must be a whole number, got {_describe(value)}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise InputError(f"{where} must be a string, got {_describe(value)}")
        return value
    if hint is tuple or origin is tuple:
        if not isinstance(value, list | tuple):
            raise InputError(f"{where} must be an array, got {_describe(value)}")
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        if len(args) == 1 or (args and Ellipsis in typing.get_args(hint)):
            return tuple(_coerce(f"{where}[{i}]", args[0], v) for i, v in enumerate(value))
        if args and len(args) == len(value):
            return tuple(_coerce(f"{where}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value,
                                                                                       strict=True)))
        return tuple(_plain(f"{where}[{i}]", v) for i, v in enumerate(value))
    # anything else (a type this module does not know): passed on as TOML gives it, for the
    # settings' own checks; it must still be plain data, for the spec's canonical form
    return _plain(where, value)


def _plain(where, value):
    """``value`` if it is plain data (number, string, boolean, array or table of those)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT:
        raise InputError(f"{where} must be at most 2^63 - 1 in magnitude, got {value:.3g}")
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"{where} must be finite, got {value}")
        return value
    if isinstance(value, list | tuple):
        return [_plain(f"{where}[{i}]", v) for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {str(k): _plain(f"{where}.{k}", v) for k, v in value.items()}
    raise InputError(f"{where}: unsupported value {_describe(value)}")


# --- results ---------------------------------------------------------------------------------


def _key(name):
    return re.sub(r"\W", "_", str(name))


def flatten(record, drop=(), prefix=""):
    """A result record as flat ``{name: value}``, values as the store keeps them.

    Nested dicts become ``outer_inner`` names; numpy scalars become Python numbers; 1-D sequences
    of numbers become lists of floats; anything else that is not a number, boolean, string or
    None is left out.
    """
    out = {}
    for k, v in record.items():
        if not prefix and k in drop:
            continue
        name = prefix + _key(k)
        if isinstance(v, Mapping):
            out.update(flatten(v, prefix=name + "_"))
        elif v is None or isinstance(v, bool | str):
            out[name] = v
        elif isinstance(v, np.bool_):
            out[name] = bool(v)
        elif isinstance(v, int | np.integer):
            out[name] = int(v)
        elif isinstance(v, float | np.floating):
            out[name] = float(v)
        elif isinstance(v, list | tuple | np.ndarray):
            a = np.asarray(v)
            if a.ndim == 1 and (a.size == 0 or np.issubdtype(a.dtype, np.number)
                                or a.dtype == np.bool_):
                out[name] = [float(x) for x in a]
    return out


def compute_batch(experiment, fixed, points):
    """Run the points of one batch (on a worker) and return their rows.

    Parameters
    ----------
    experiment : str
        Registry name.
    fixed : dict
        The spec's fixed values (canonical).
    points : list of (int, dict)
        Point index and its grid values.

    Returns
    -------
    list of dict
        One row per result row of each point, with ``point``, the grid values, the row
        dimensions, the results and ``error`` (None). A point whose run raised gives one row
        with its ``error`` (``"TypeName: message"``) and no results.
    """
    exp = get(experiment)
    params = set(exp.parameter_names())
    rows = []
    for index, values in points:
        base = {"point": int(index), **values}
        try:
            settings, options = exp.build({**fixed, **values})
            records = exp.run(settings, options)
            for record in records:
                flat = flatten(record, drop=exp.drop)
                row = dict(base)
                for k, v in flat.items():
                    if k in exp.row_dims:
                        row[k] = v
                    elif k in params:
                        continue  # an echo of an input
                    else:
                        row[f"result_{k}" if k in RESERVED else k] = v
                row["error"] = None
                rows.append(row)
        except Exception as exc:  # one point's failure is recorded, not fatal to the sweep
            message = " ".join(f"{type(exc).__name__}: {exc}".split())
            rows = [r for r in rows if r["point"] != index]
            rows.append({**base, "error": message})
    return rows


# --- the experiments -------------------------------------------------------------------------


def _parse_methods(where, value):
    from huntcrossley.estimators import ESTIMATORS as METHODS

    if not isinstance(value, str | list | tuple) or not all(isinstance(m, str) for m in value):
        raise InputError(f"{where} must be an array of method names, got {_describe(value)}")
    value = listed(where, value, "method")
    unknown = [m for m in value if m not in METHODS]
    if unknown:
        raise InputError(f"{where}: unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(METHODS)}")
    if len(set(value)) != len(value):
        raise InputError(f"{where} names a method twice")
    return list(value)


def _run_compare(setup, options):
    from huntcrossley.experiments.comparison import compare

    _, results = compare(setup, options["methods"], keep_history=False)
    return [{"method": name, **r.as_dict()} for name, r in results.items()]


def _run_teleop(setup, options):
    from huntcrossley.teleop import simulate_teleop
    from huntcrossley.teleop.outcome import outcome

    run = simulate_teleop(setup)
    out = outcome(run)  # "status" is the store's own column: the run's is its "outcome"
    return [{**run.summary(), "outcome": out["status"], "outcome_reason": out["status_reason"],
             "environment_force_rms": out["environment_force_rms"]}]


def _run_materials(point, options):
    r = point.run()
    row = {"passed": r.passed, "why": r.why, "health": r.health, "health_reason": r.health_reason}
    for k in ("K", "B", "n"):
        row[f"{k}_error"] = r.errors.get(k)
        row[f"{k}_estimate"] = r.estimate.get(k)
        row[f"{k}_true"] = r.truth[k]
    row["force_rms"] = r.errors["force_rms"]
    row["force_rel"] = r.errors["force_rel"]
    row["B_force_rel"] = r.errors.get("B_force_rel")
    row["optimum_rms"] = r.checks.get("optimum_rms")
    row["rejected_after_hold"] = r.checks.get("rejected_after_hold")
    row["spike_move"] = r.checks.get("spike_move")
    row["samples"] = r.counts
    row["seconds"] = r.seconds
    return [row]


def _materials_experiment():
    from huntcrossley.experiments.battery import BatteryPoint

    return Experiment(name="materials", settings=BatteryPoint(), run=_run_materials,
                      drop=("seconds",), box_vars=("K_error", "B_error", "n_error", "force_rel"),
                      heatmap_var="passed")


def _run_coverage(point, options):
    return [point.run()]


#: the coverage study's standardised errors (the 95 % interval's centre, for F the estimate, minus
#: the truth over the standard deviation the interval implies,
#: :func:`~huntcrossley.experiments.calibration.standardised_error`): a standard normal, centred on
#: 0 with spread 1, where the intervals have the right width
COVERAGE_ERRORS = ("K_z", "B_z", "n_z", "F_z")


def _coverage_centre(settings):
    """The box plots' reference: 0, the standardised errors' centre where the intervals are right."""
    return dict.fromkeys(COVERAGE_ERRORS, 0.0)


def _coverage_experiment():
    from huntcrossley.experiments.calibration import CoveragePoint

    # the mean force's interval is the one every method reports (the regressions no K, B, n ones)
    return Experiment(name="coverage", settings=CoveragePoint(), run=_run_coverage,
                      box_vars=COVERAGE_ERRORS, heatmap_var="F_covered", truth=_coverage_centre,
                      quantities={"noise_force": ("force noise, fraction of the peak force",
                                                  "dimensionless")})


def _compare_experiment():
    from huntcrossley.estimators import ESTIMATORS as METHODS
    from huntcrossley.experiments.scenarios import COMPARISON

    return Experiment(
        name="compare",
        settings=COMPARISON,
        run=_run_compare,
        options={"methods": Option(
            default=list(METHODS), parse=_parse_methods, grid=False,
            why_not_grid="list them in [fixed]: every point runs each of them, and the dataset has "
                         "a 'method' dimension")},
        row_dims=("method",),
        row_coords=lambda options: {"method": list(options["methods"])},
        drop=("seconds",),
        box_vars=("K_mean", "B_mean", "n_mean", "force_mse"),
        heatmap_var="force_mse",
        truth=lambda s: {"K_mean": s.K, "B_mean": s.B, "n_mean": s.n},
    )


def _teleop_experiment():
    from huntcrossley.teleop.channel import read_delay_trace
    from huntcrossley.teleop.operator import read_force_trace
    from huntcrossley.teleop.setup import TELEOP

    return Experiment(name="teleop", settings=TELEOP, run=_run_teleop, box_vars=("force_mse",),
                      heatmap_var="force_mse",
                      files={"delay_trace": read_delay_trace, "operator_trace": read_force_trace})


#: name -> a function building the :class:`Experiment` (called when first used, so that importing
#: this module on a worker imports no experiment it does not run)
EXPERIMENTS = {
    "compare": _compare_experiment,
    "teleop": _teleop_experiment,
    "materials": _materials_experiment,
    "coverage": _coverage_experiment,
}

#: experiments the spec format names that this version cannot run, with the reason
UNAVAILABLE: dict = {}

_BUILT = {}


def get(name):
    """The :class:`Experiment` called ``name``; InputError (one line) if there is none."""
    if name in _BUILT:
        return _BUILT[name]
    if name in UNAVAILABLE:
        raise InputError(f"experiment {name!r} is not available: {UNAVAILABLE[name]}; choose from "
                         f"{', '.join(EXPERIMENTS)}")
    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENTS)}")
    _BUILT[name] = EXPERIMENTS[name]()
    return _BUILT[name]
