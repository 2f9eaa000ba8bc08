"""Every axis of the report's and the sweep's figures says what it shows and in which unit.

An axis with numbers on it (a colour bar too) must have a label holding a unit in parentheses or
brackets, or saying that the quantity has none ("dimensionless", "no unit", "no single unit");
axes of names (cases, estimators) need none. No title or label is a code name such as
``K_mean``. The figures are drawn from short runs of the report's experiments.
"""

import json
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from huntcrossley.report import figures  # noqa: E402

UNIT = re.compile(r"\([^()]*[^()\s-][^()]*\)|\[[^\]]*\w[^\]]*\]")
#: a number as a tick shows it: 0.5, -3, 1e-05, 10^{-3} (mathtext), 2x10^{4}
NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?(x?10\^-?\d+)?$|^10\^-?\d+$")
CODE_NAME = re.compile(r"\b[A-Za-z]+_(mean|var|mse|error|rel|rms|estimate|true)\b")
#: a setting as code writes it, ``noise_force=0.001``
CODE_SETTING = re.compile(r"\b[a-z]+(?:_[a-z0-9]+)+=")


def _numeric(text):
    clean = re.sub(r"\\mathdefault|\\times|[${}\s]", "", text).replace("\u2212", "-").replace(
        "\u00d7", "x")
    return bool(NUMBER.match(clean))


def problems(fig):
    """Every axis with numbers and no unit, and every code name, in ``fig``."""
    fig.canvas.draw()  # tick labels exist once drawn
    out = []
    texts = [fig.get_suptitle()]
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        texts += [ax.get_title(loc) for loc in ("left", "center", "right")]
        for axis in (ax.xaxis, ax.yaxis):
            label = axis.get_label_text()
            texts.append(label)
            if not axis.get_visible():
                continue
            ticks = [t.get_text() for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
            if any(_numeric(t) for t in ticks) and not UNIT.search(label):
                out.append(f"{axis.axis_name} axis {label!r} (ticks {ticks[:3]}) has no unit")
            if "unit not recorded" in label:
                out.append(f"{label!r}: a quantity the table of units lacks")
    texts += [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    out += [f"code name in {t!r}" for t in texts if CODE_NAME.search(t) or CODE_SETTING.search(t)]
    plt.close(fig)
    return out


def test_the_check_finds_what_it_refuses():
    fig, ax = plt.subplots()
    ax.plot([0, 1], [2, 3])
    ax.set_xlabel("time")
    ax.set_ylabel("force (N)")
    ax.set_title("K_mean")
    found = problems(fig)
    assert len(found) == 2 and "x axis 'time'" in found[0] and "K_mean" in found[1]
    fig, ax = plt.subplots()
    ax.semilogy([0, 1], [1e-3, 1e2])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("estimate / truth (-)")  # a dash is not a unit
    assert len(problems(fig)) == 1
    fig, ax = plt.subplots()  # names on an axis need no unit
    ax.bar(["lm", "ekf"], [1.0, 2.0])
    ax.set_ylabel("ratio (dimensionless)")
    assert problems(fig) == []


@pytest.fixture(scope="module")
def comparison():
    from huntcrossley.experiments.comparison import compare
    from huntcrossley.experiments.scenarios import COMPARISON

    setup = COMPARISON.with_(duration=1.0)
    traj, results = compare(setup)
    return setup, traj, results


@pytest.fixture(scope="module")
def teleop():
    from huntcrossley.experiments.scenarios import TELEOP
    from huntcrossley.teleop import simulate_teleop

    setup = TELEOP.with_(duration=5.0)  # past the hand-over (about 2.5 s)
    return {"guape": simulate_teleop(setup), "lm": simulate_teleop(setup.with_(estimator="lm"),
                                                                    monitor=False),
            "degraded": simulate_teleop(setup.with_(jitter=0.05, loss=0.05), monitor=False),
            "step": simulate_teleop(setup.with_(material_step=(900.0, setup.B, setup.n, 1.5)),
                                    monitor=False)}


def test_section_ii_and_iii_figures(comparison):
    setup, traj, results = comparison
    for fig in (figures.figure_1(), figures.figure_2(traj, results, setup),
                figures.figure_3(traj, results, setup)):
        assert problems(fig) == []


def test_fig_3s_theta_panel_is_scaled_to_the_settled_half(comparison):
    """The Chebyshev coefficients' panel spans their second half and the reference (with a tenth
    of padding), not the start's swings, which are many times wider."""
    setup, traj, results = comparison
    from huntcrossley.experiments.reproduction import chebyshev_reference

    fig = figures.figure_3(traj, results, setup)
    lo, hi = fig.axes[3].get_ylim()
    theta = [results[n].history.theta for n in ("chebyshev_rls", "chebyshev_kf")]
    reference = chebyshev_reference(traj, setup)[None, :]
    half = np.concatenate([th[len(traj.t) // 2:] for th in theta] + [reference])
    start = np.concatenate([th[: len(traj.t) // 2] for th in theta])
    span = half.max() - half.min()
    assert lo <= half.min() and hi >= half.max() and hi - lo <= 1.2 * span + 1e-9
    assert np.ptp(start) > 2 * (hi - lo)  # the start swings beyond the panel, as its caption says


def test_guape_figure():
    from huntcrossley.experiments.scenarios import GUAPE
    from huntcrossley.experiments.simulate import simulate_guape

    setup = GUAPE.with_(duration=0.5)
    assert problems(figures.figure_guape(simulate_guape(setup), setup)) == []


def test_teleoperation_figures(teleop):
    runs = teleop
    for fig in (figures.figure_5(runs["guape"]), figures.figure_6(runs["guape"]),
                figures.figure_6(runs["lm"]),
                figures.figure_teleop_channel(runs["guape"], runs["degraded"]),
                figures.figure_teleop_estimators({"guape": runs["guape"], "lm": runs["lm"]}),
                figures.figure_teleop_material({"GuAPE": runs["step"]})):
        assert problems(fig) == []


def test_fig_6_and_the_guape_figure_agree_on_the_unit_of_m(teleop):
    from huntcrossley.experiments.scenarios import GUAPE
    from huntcrossley.experiments.simulate import simulate_guape

    def m_label(fig):
        labels = [ax.get_ylabel() for ax in fig.axes if "eigenvalue of M" in ax.get_ylabel()]
        plt.close(fig)
        return labels

    setup = GUAPE.with_(duration=0.5)
    six, alone = m_label(figures.figure_6(teleop["guape"])), m_label(
        figures.figure_guape(simulate_guape(setup), setup))
    # M = W^T Gamma_x W + Q^T Gamma_psi Q mixes alpha (N) with beta (N s/m): no single unit
    assert len(six) == len(alone) == 1 and six == alone and "no single unit" in six[0]


def _saved_figures(monkeypatch):
    """Make the sweep's figure writer hand its figures here instead of writing files."""
    from huntcrossley.sweep import plots

    drawn = []

    def keep(fig, out, stem, formats):
        drawn.append((stem, problems(fig)))
        return []

    monkeypatch.setattr(plots, "_save", keep)
    return plots, drawn


def _compare_dataset(grid, seeds=3):
    """A compare sweep's dataset as :func:`huntcrossley.sweep.load` gives it: K, B, n means and
    the force MSE over the grid and the seeds, a method without K (a regression) and one point
    that failed (NaN)."""
    import xarray as xr

    rng = np.random.default_rng(0)
    coords = {name: values for name, values in grid}
    coords["seed"] = list(range(seeds))
    coords["method"] = ["lm", "chebyshev_rls"]
    dims = [*(name for name, _ in grid), "seed", "method"]
    shape = [len(coords[d]) for d in dims]
    data = {}
    for name, scale in (("K_mean", 300.0), ("B_mean", 122.0), ("n_mean", 1.5), ("force_mse", 1e-4)):
        values = scale * (1 + 0.01 * rng.standard_normal(shape))
        if name != "force_mse":
            values[..., 1] = np.nan  # the regression has no K, B, n
        data[name] = (dims, values)
    data["force_mse"][1][(0,) * len(grid)] = np.nan  # a failed point: every seed, every method
    spec = {"experiment": "compare", "grid": [[n, list(v)] for n, v in grid] + [["seed", coords["seed"]]],
            "fixed": {"duration": 1.0}}
    return xr.Dataset(data, coords=coords, attrs={"experiment": "compare", "spec": json.dumps(spec)})


def test_sweep_box_plots_and_heatmaps(monkeypatch, tmp_path):
    plots, drawn = _saved_figures(monkeypatch)
    plots.write_figures(_compare_dataset([("K", [100.0, 300.0]), ("n", [1.2, 1.5, 2.0])]), tmp_path)
    stems = [stem for stem, _ in drawn]
    assert any(s.startswith("box") for s in stems) and any(s.startswith("heatmap") for s in stems)
    assert [(stem, found) for stem, found in drawn if found] == []


def test_a_spread_of_few_runs_is_drawn_as_its_runs_and_of_many_as_a_box(monkeypatch, tmp_path):
    """Four seeds: each panel holds the four runs as circles and their median as a line (no
    quartiles from four points); twelve seeds: a box plot (its whiskers among the panel's lines)."""
    from huntcrossley.sweep import plots

    panels = {}

    def keep(fig, out, stem, formats):
        panels[stem] = fig.axes[0]  # lm's K panel
        return []

    monkeypatch.setattr(plots, "_save", keep)
    for seeds in (4, 12):
        panels.clear()
        ds = _compare_dataset([("K", [300.0])], seeds=seeds)
        plots.write_figures(ds, tmp_path)
        [ax] = [a for stem, a in panels.items() if stem.startswith("box")]
        runs = ds["K_mean"].values[0, :, 0]
        circles = [line for line in ax.lines if line.get_marker() == "o" and line.get_linestyle() == "None"]
        drawn = [line for line in ax.lines if line.get_linestyle() != "--"]  # not the dashed truth
        if seeds < plots.FEW_RUNS:
            assert len(circles) == 1 and sorted(circles[0].get_xdata()) == sorted(runs)
            median = [list(line.get_xdata()) for line in drawn if line not in circles]
            assert median == [[np.median(runs)] * 2]
        else:
            assert not any(len(c.get_xdata()) == seeds for c in circles)  # at most the outliers
            assert len([line for line in drawn if line not in circles]) >= 5  # whiskers, caps, median


def test_sweep_figures_over_three_parameters_name_the_third_as_a_quantity(monkeypatch, tmp_path):
    """A heatmap per value of a third parameter: its title says "force noise sigma_F = 0.001 N",
    not the setting's code form "noise_force=0.001"."""
    plots, drawn = _saved_figures(monkeypatch)
    plots.write_figures(_compare_dataset([("K", [100.0, 300.0]), ("n", [1.2, 1.5]),
                                          ("noise_force", [0.001, 0.01])]), tmp_path)
    assert sum(stem.startswith("heatmap") for stem, _ in drawn) == 2
    assert [(stem, found) for stem, found in drawn if found] == []
    titles = []
    monkeypatch.setattr(plots, "_save",
                        lambda fig, out, stem, formats: titles.append(fig.get_suptitle()) or [])
    plots.write_figures(_compare_dataset([("K", [100.0, 300.0]), ("n", [1.2, 1.5]),
                                          ("noise_force", [0.001, 0.01])]), tmp_path)
    assert any("force noise sigma_F = 0.001 N" in t for t in titles), titles


def test_sweep_line_plot(monkeypatch, tmp_path):
    plots, drawn = _saved_figures(monkeypatch)
    plots.write_figures(_compare_dataset([("noise_force", [0.001, 0.01, 0.1])]), tmp_path)
    assert any(stem.startswith("line") for stem, _ in drawn)
    assert [(stem, found) for stem, found in drawn if found] == []


def test_the_heatmaps_explain_their_grey_cells(monkeypatch, tmp_path):
    from huntcrossley.sweep import plots

    legends = []

    def keep(fig, out, stem, formats):
        legends.append([t.get_text() for legend in fig.legends for t in legend.get_texts()])
        plt.close(fig)
        return []

    monkeypatch.setattr(plots, "_save", keep)
    plots.write_figures(_compare_dataset([("K", [100.0, 300.0]), ("n", [1.2, 1.5])]), tmp_path)
    assert legends[-1] and legends[-1][0].startswith("no value: every run of the point failed")


def test_every_parameter_of_the_sweepable_settings_has_a_unit():
    import dataclasses

    from huntcrossley.experiments.battery import BatteryPoint
    from huntcrossley.experiments.scenarios import COMPARISON, TELEOP
    from huntcrossley.sweep.plots import QUANTITIES

    numeric = {f.name for s in (COMPARISON, TELEOP, BatteryPoint()) for f in dataclasses.fields(s)
               if str(f.type).replace(" ", "") in ("float", "int", "float|None", "int|None")}
    assert numeric - set(QUANTITIES) == set()


def test_the_coverage_figure():
    from huntcrossley.experiments.calibration import CoveragePoint, coverage_table
    from huntcrossley.report.coverage_figure import figure_coverage

    rows = [CoveragePoint(method=m, material=mat, seed=0, duration=1.0).run()
            for m in ("lm", "ekf") for mat in ("silicone", "damped-gel")]
    assert problems(figure_coverage(coverage_table(rows))) == []


def test_the_battery_figure():
    """A grid of names (cases by estimators): no numeric axis, so no unit is owed; no code name."""
    from huntcrossley.experiments.battery import run_battery, select_cases

    results = run_battery(["lm", "chebyshev_rls"], select_cases("paper,firm-13"))
    assert problems(figures.figure_battery(results)) == []


def test_a_relative_error_at_round_off_is_said_so_not_printed():
    """Percentages of two significant figures; an error below one part in a billion (a noise-free
    record fitted exactly) is round-off, in the battery's cells too, where it read "B 2.9e-13%"."""
    import dataclasses

    from huntcrossley.experiments.battery import run_battery, select_cases

    assert figures.percent(0.00099) == "0.099 %" and figures.percent(0.05, space="") == "5%"
    assert figures.percent(2.9e-15) == "0 % to round-off" and figures.percent(0.0) == "0 % to round-off"
    assert figures.percent(2e-9) == "2e-07 %" and figures.percent(float("inf")) == "not finite"
    [result] = run_battery(["lm"], select_cases("paper"))
    exact = dataclasses.replace(result, errors={**result.errors, **{k: 2.9e-15 for k in "KBn"},
                                                "force_rel": 2.9e-15, "B_force_rel": 2.9e-15})
    texts = [t.get_text() for t in figures.figure_battery([exact]).axes[0].texts]
    assert texts == [f"{exact.worst()[0]} 0% to round-off"], texts


def test_coverage_figures_draw_fractions_from_0_to_1_and_errors_about_0(monkeypatch, tmp_path):
    """A coverage sweep's heatmap of F_covered on a fixed linear scale from 0 to 1 (not a log
    scale over 0.05 to 1), its box plots of standardised errors on linear axes (all positive,
    spanning decades, would go log) with a dashed line at 0."""
    import xarray as xr
    from matplotlib.colors import LogNorm

    from huntcrossley.sweep import plots

    rng = np.random.default_rng(1)
    coords = {"method": ["lm", "quadpoly"], "material": ["gel", "rubber"], "seed": [0, 1, 2]}
    shape = (2, 2, 3)
    covered = np.ones(shape)
    covered[0, 0] = [0.0, 0.0, 1.0]
    covered[1, 1] = [0.0, 1.0, 1.0]  # fractions from 1/3 to 1: a scale from the data starts at 1/3
    data = {"F_covered": (list(coords), covered),
            "F_z": (list(coords), 10.0 ** rng.uniform(-2, 1, shape)),
            "K_z": (list(coords), rng.standard_normal(shape))}
    spec = {"experiment": "coverage", "grid": [[k, v] for k, v in coords.items()], "fixed": {}}
    ds = xr.Dataset(data, coords=coords, attrs={"experiment": "coverage", "spec": json.dumps(spec)})
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, out, stem, formats: figures.append((stem, fig)) or [])
    plots.write_figures(ds, tmp_path)
    maps = [fig for stem, fig in figures if stem.startswith("heatmap")]
    assert len(maps) == 1
    norm = maps[0].axes[0].images[0].norm
    assert not isinstance(norm, LogNorm) and (norm.vmin, norm.vmax) == (0.0, 1.0)
    boxes = [fig for stem, fig in figures if stem.startswith("box")]
    assert boxes
    for fig in boxes:
        assert "dashed: 0" in fig.get_suptitle()
        panels = [ax for ax in fig.axes if ax.get_title().startswith("F, standardised")]
        assert panels and all(ax.get_xscale() == "linear" for ax in panels)
        assert all(any(list(line.get_xdata()) == [0.0, 0.0] for line in ax.lines) for ax in panels)
    assert (maps[0].axes[0].get_xlabel(), maps[0].axes[0].get_ylabel()) == ("material", "method")
    # the coverage study's force noise is a fraction of the peak force, the comparison's newtons
    from huntcrossley.sweep import experiments

    coverage = plots._quantities(experiments.get("coverage"))
    want = "force noise, fraction of the peak force (dimensionless)"
    assert plots.describe("noise_force", coverage) == want
    assert plots.describe("noise_force") == "force noise sigma_F (N)"
    for _, fig in figures:
        plt.close(fig)
