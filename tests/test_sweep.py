"""Sweeps on dask: specs, the store, resuming after SIGKILL, the dataset, figures, Monte Carlo."""

import dataclasses
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.estimators import ESTIMATORS
from huntcrossley.experiments.comparison import compare
from huntcrossley.experiments.scenarios import COMPARISON, TELEOP
from huntcrossley.sweep import experiments, load, monte_carlo_table, parse_spec, run_sweep
from huntcrossley.sweep.store import atomic_write
from huntcrossley.sweep.workers import FORKSERVER
from huntcrossley.teleop import simulate_teleop

#: 12 points of two slow-ish methods (about 0.1 s each), so that a run can be killed mid-way
METHODS_ALL = list(ESTIMATORS)
METHODS = ["gradient_descent", "lm"]
SPEC = """
experiment = "compare"
[grid]
seed = { start = 0, stop = 12 }
[fixed]
duration = 2.0
methods = ["gradient_descent", "lm"]
"""


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def reference(tmp_path_factory, client):
    """The 12-point sweep, uninterrupted, on a LocalCluster of two worker processes."""
    tmp = tmp_path_factory.mktemp("reference")
    spec = tmp / "spec.toml"
    spec.write_text(SPEC)
    summary = run_sweep(spec, tmp / "store", client=client)
    return spec, tmp / "store", summary, load(tmp / "store")


def cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "huntcrossley.cli", *map(str, args)],
                          capture_output=True, text=True, **kwargs)


def batch_files(store):
    return sorted((Path(store) / "batches").glob("batch-*.parquet"))


def test_small_sweep_on_a_local_cluster(reference):
    _, store, summary, ds = reference
    assert {k: summary[k] for k in ("points", "computed", "reused", "failed")} == {
        "points": 12, "computed": 12, "reused": 0, "failed": 0}
    assert summary["store"] == str(store) and summary["wall_s"] > 0
    assert dict(ds.sizes) == {"seed": 12, "method": 2}
    assert list(ds.seed.values) == list(range(12)) and list(ds.method.values) == METHODS
    assert (ds.status == "ok").all()
    # a point's numbers are those of compare() called directly with the same setup
    for seed in (0, 7):
        _, direct = compare(COMPARISON.with_(duration=2.0, seed=seed), METHODS, keep_history=False)
        for m in METHODS:
            point = ds.sel({"seed": seed, "method": m})
            for p in ("K", "B", "n"):
                assert float(point[f"{p}_mean"]) == pytest.approx(direct[m].stats[p]["mean"], rel=1e-12)
                assert float(point[f"{p}_var"]) == pytest.approx(direct[m].stats[p]["var"], rel=1e-12)
            assert float(point.force_mse) == pytest.approx(direct[m].force_mse, rel=1e-12)
            assert float(point.converged) == float(direct[m].converged)
    # one file per batch, each point once per method
    points = sorted(p for f in batch_files(store) for p in pq.read_table(f).column("point").to_pylist())
    assert points == sorted(list(range(12)) * 2)


def test_killed_sweep_resumes_without_counting_twice(reference, tmp_path):
    spec, _, _, expected = reference
    store = tmp_path / "store"
    err = open(tmp_path / "stderr", "w")  # noqa: SIM115
    proc = subprocess.Popen([sys.executable, "-m", "huntcrossley.cli", "sweep", str(spec), "--store",
                             str(store), "--workers", "1"], stdout=subprocess.DEVNULL, stderr=err,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not batch_files(store):
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline, "no batch file appeared"
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its cluster's processes
        proc.wait()
        err.close()
    deadline = time.monotonic() + 30
    while True:  # every process of the group is gone
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < deadline, "processes of the killed sweep survived"
        time.sleep(0.05)
    kept = len(batch_files(store))
    assert 0 < kept < 12

    r = cli("sweep", spec, "--store", store, "--workers", "2", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["points"] == 12 and summary["failed"] == 0
    assert summary["reused"] == kept > 0
    assert summary["reused"] + summary["computed"] == 12
    # progress on stderr: points done, rate, time left
    progress = [line for line in r.stderr.splitlines() if "points/s" in line]
    assert progress and progress[-1].startswith("sweep: 12/12 points") and "ETA" in progress[-1]
    # every point present once; no temporary file left behind
    points = sorted(p for f in batch_files(store) for p in pq.read_table(f).column("point").to_pylist())
    assert points == sorted(list(range(12)) * 2)
    assert not list(store.rglob("*.tmp"))
    assert load(store).equals(expected)


def test_sweep_on_an_existing_scheduler(reference, tmp_path, client):
    spec, _, _, expected = reference
    r = cli("sweep", spec, "--store", tmp_path / "store", "--scheduler", client.scheduler.address,
            "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert (summary["computed"], summary["workers"]) == (12, None)
    # what produced it (tests/test_provenance.py checks the fields)
    import huntcrossley

    assert summary["provenance"]["huntcrossley"] == huntcrossley.__version__
    assert summary["provenance"]["command_line"].endswith(" --json")
    assert 0 < summary["provenance"]["wall_s"] and summary["wall_s"] <= summary["provenance"]["wall_s"]
    assert f"connected to {client.scheduler.address} (2 workers now)" in r.stderr
    assert load(tmp_path / "store").equals(expected)


def test_rerun_of_a_complete_store_computes_nothing(reference):
    spec, store, _, expected = reference
    summary = run_sweep(spec, store)
    assert (summary["computed"], summary["reused"], summary["failed"]) == (0, 12, 0)
    assert summary["workers"] is None  # no cluster was started
    assert load(store).equals(expected)


def test_a_damaged_batch_file_is_computed_again(reference, tmp_path, client):
    import shutil

    spec, store, _, expected = reference
    copy = tmp_path / "store"
    shutil.copytree(store, copy)
    batch_files(copy)[3].write_bytes(b"not parquet")
    summary = run_sweep(spec, copy, client=client)
    assert (summary["computed"], summary["reused"]) == (1, 11)
    assert load(copy).equals(expected)


BAD_SPECS = [
    ('experiment = "materials"\n[grid]\ncase = ["paper", "nosuch"]', "unknown case 'nosuch'"),
    ('experiment = "materials"\n[fixed]\nmethod = "nosuch"', "unknown method 'nosuch'"),
    ('experiment = "materials"\n[grid]\nseed = [-1]', "seed must be a non-negative whole number"),
    ('experiment = "nosuch"', "unknown experiment 'nosuch'"),
    ('[grid]\nseed = [0]', "no experiment given"),
    ('experiment = "compare"\ncolour = 1', "unknown key(s) 'colour'"),
    ('experiment = "compare"\n[grid]\nrtt = [1.0]', "unknown parameter grid.rtt"),
    ('experiment = "teleop"\n[fixed]\nmethods = ["lm"]', "unknown parameter fixed.methods"),
    ('experiment = "teleop"\n[grid]\nrtt = [1.0, "two"]', "grid.rtt[1] must be a number"),
    ('experiment = "teleop"\n[grid]\nrtt = 2.0', "grid.rtt must be an array"),
    ('experiment = "teleop"\n[grid]\nrtt = []', "grid.rtt has no values"),
    ('experiment = "teleop"\n[grid]\nrtt = [0.0005]', "rtt must be a whole number of 0.001 s samples"),
    ('experiment = "teleop"\n[fixed]\nduration = -1.0', "duration must be positive"),
    ('experiment = "compare"\n[grid]\nseed = [0.5]', "grid.seed[0] must be a whole number"),
    ('experiment = "compare"\n[grid]\nseed = [1, 1]', "grid.seed lists 1 twice"),
    ('experiment = "compare"\n[grid]\nseed = [1]\n[fixed]\nseed = 2', "in both [grid] and [fixed]"),
    ('experiment = "compare"\n[grid]\nmethods = ["lm"]', "methods cannot be a grid parameter"),
    ('experiment = "compare"\n[fixed]\nmethods = ["lm", "nosuch"]', "unknown method(s) nosuch"),
    ('experiment = "compare"\n[fixed]\nmethods = "lm,,ekf"', "fixed.methods has an empty entry in 'lm,,ekf'"),
    ('experiment = "compare"\n[fixed]\nmethods = ["lm", ""]', "fixed.methods has an empty entry in ['lm'"),
    ('experiment = "compare"\n[fixed]\nmethods = ""', "fixed.methods names no method"),
    ('experiment = "compare"\n[fixed]\nnoise_force = true', "noise_force must be a number"),
    ('experiment = "compare"\nbatch_size = 0', "batch_size must be a whole number >= 1"),
    ('experiment = "compare"\n[grid]\nseed = { stop = 3, by = 1 }', "a range is"),
    ('experiment = "compare', "not valid TOML"),
    ('experiment = "compare"\n[grid]\nseed = { start = 0, stop = 100000000 }',
     "grid.seed: the range has 100,000,000 values; a sweep has at most 1,000,000 points"),
    ('experiment = "compare"\n[grid]\nseed = { stop = 1001 }\nnoise_force = { stop = 1000 }',
     "the grid has 1,001,000 points (up to grid.noise_force); a sweep has at most 1,000,000"),
    # what the setup refuses, as a Python or CLI caller gets it
    ('experiment = "teleop"\n[fixed]\nburst = 4.0',
     "[fixed]: burst 4 (the mean length of loss bursts) needs loss above 0"),
    ('experiment = "teleop"\n[grid]\nburst = [1.0, 4.0]\nloss = [0.0, 0.1]',
     "grid point (burst=4.0, loss=0.0): burst 4 (the mean length of loss bursts) needs loss above 0"),
    ('experiment = "teleop"\n[grid]\njitter_dist = ["normal", "uniform"]',
     "grid point (jitter_dist='uniform'): jitter_dist 'uniform' (the jitter's distribution) needs "
     "jitter above 0"),
    ('experiment = "teleop"\n[fixed]\nduration = 2.0\nmaterial_step = [900.0, 122.0, 1.5, 2.0]',
     "[fixed]: material_step changes the material at 2 s, not within the run's 2 s duration"),
    # numbers beyond what a run or the store can hold: refused before use, not an OverflowError
    ('experiment = "teleop"\n[grid]\nseed = [1e26]', "grid.seed[0] must be at most 2^63 - 1 in magnitude"),
    ('experiment = "teleop"\n[grid]\nseed = [1e17]', "grid.seed[0]: 1e+17 is no exact whole number"),
    ('experiment = "teleop"\n[fixed]\nseed = 100000000000000000000000000',
     "fixed.seed must be at most 2^63 - 1 in magnitude"),
    ('experiment = "materials"\n[grid]\nseed = [9223372036854775808]', "must be at most 2^63 - 1"),
    ('experiment = "teleop"\n[grid]\nseed = { start = 0, stop = 100000000000000000000000000 }',
     "grid.seed: range start, stop and step must be at most 2^63 - 1 in magnitude"),
    ('experiment = "teleop"\n[grid]\nseed = { start = -9223372036854775807, stop = 9223372036854775807 }',
     "grid.seed: the range has 18,446,744,073,709,551,614 values"),
    ('experiment = "compare"\nbatch_size = 100000000000000000000', "batch_size must be a whole number >= 1"),
    ('experiment = "teleop"\n[fixed]\npacket_rate = 1e-300', "packet_rate must be at least one packet per"),
    ('experiment = "teleop"\n[fixed]\npacket_rate = 1e-320', "packet_rate must be at least one packet per"),
    ('experiment = "teleop"\n[fixed]\nreference_omega = 1e300', "reference_omega must be below 2 / dt"),
    ('experiment = "teleop"\n[fixed]\nn_delta = 1e-300', "gives inf N at the basis depth"),
    ('experiment = "teleop"\n[fixed]\nhandover_window = 1e300', "handover_window must be at most"),
    ('experiment = "compare"\n[grid]\nterms = [3, 1000000000]',
     "terms must be a whole number from 1 to 499"),
]


@pytest.mark.parametrize("text,needle", BAD_SPECS)
def test_bad_specs_get_one_line_and_exit_2(text, needle, tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(text + "\n")
    assert main(["sweep", str(spec), "--store", str(tmp_path / "store")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("huntcrossley: error: ") and err.count("\n") == 1
    assert needle in err
    assert not (tmp_path / "store").exists()


def test_a_store_of_another_spec_is_refused(reference, tmp_path, capsys):
    _, store, _, _ = reference
    before = {p: p.stat().st_mtime_ns for p in store.rglob("*")}
    other = tmp_path / "other.toml"
    other.write_text(SPEC.replace("stop = 12", "stop = 13"))
    assert main(["sweep", str(other), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds a different spec" in err
    assert {p: p.stat().st_mtime_ns for p in store.rglob("*")} == before
    # a directory that is not a store is not written into
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("mine")
    assert main(["sweep", str(other), "--store", str(tmp_path / "notes")]) == 2
    assert "is not a sweep store" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "notes").iterdir()] == ["a.txt"]


def test_canonical_form_and_hash():
    def spec(text):
        import tomllib

        return parse_spec(tomllib.loads(text))

    a = spec('experiment = "teleop"\n[grid]\nrtt = [0, 1]\n[fixed]\nduration = 2\ngamma = 10')
    b = spec('experiment = "teleop"\n[fixed]\ngamma = 10.0\nduration = 2.0\n[grid]\nrtt = [0.0, 1.0]')
    assert a.hash == b.hash and a.canonical()["grid"] == [["rtt", [0.0, 1.0]]]
    c = spec('experiment = "teleop"\n[grid]\nrtt = [1.0, 0.0]\n[fixed]\nduration = 2\ngamma = 10')
    assert c.hash != a.hash  # the grid's order orders the points
    r = spec('experiment = "compare"\n[grid]\nseed = { start = 2, stop = 9, step = 3 }')
    assert r.grid == (("seed", (2, 5, 8)),) and r.fixed["methods"] == METHODS_ALL
    assert r.points == 3 and [r.point(i) for i in range(3)] == [{"seed": 2}, {"seed": 5}, {"seed": 8}]


def test_parameters_are_the_settings_fields(monkeypatch):
    """A field another module adds to the settings is a sweep parameter with no sweep change."""
    from huntcrossley.experiments.scenarios import TeleopSetup

    assert experiments.get("teleop").parameter_names() == [f.name for f in dataclasses.fields(TeleopSetup)]

    @dataclasses.dataclass(frozen=True)
    class Extended(TeleopSetup):
        jitter: float = 0.0
        estimator: str = "guape"

    exp = dataclasses.replace(experiments.get("teleop"), name="extended", settings=Extended())
    monkeypatch.setitem(experiments._BUILT, "extended", exp)
    s = parse_spec({"experiment": "extended", "grid": {"jitter": [0, 0.05], "estimator": ["guape", "lm"]}})
    assert s.grid == (("jitter", (0.0, 0.05)), ("estimator", ("guape", "lm")))
    assert exp.build(s.point(3))[0] == Extended(jitter=0.05, estimator="lm")
    with pytest.raises(ValueError, match="grid.estimator.0. must be a string"):
        parse_spec({"experiment": "extended", "grid": {"estimator": [3]}})


def test_an_estimator_setting_out_of_range_is_refused_with_the_spec_before_any_point_runs():
    spec = {"experiment": "teleop", "grid": {"seed": [0]},
            "fixed": {"estimator": "lm", "estimator_settings": {"window": -1}}}
    with pytest.raises(InputError, match=r"grid point \(seed=0\): window must be from 1 to"):
        parse_spec(spec)


def test_an_unreachable_scheduler_leaves_no_store(tmp_path, monkeypatch):
    """The scheduler is reached before a new store is made: a run that cannot reach it leaves none
    (it left an empty store, its manifest and lock, behind); a complete store needs none."""
    from huntcrossley.sweep import run as sweep_run

    def unreachable(scheduler, report, own):
        raise InputError(f"cannot reach the dask scheduler at {scheduler}: timed out")

    spec = parse_spec({"experiment": "teleop", "grid": {"seed": [0]}, "fixed": {"duration": 1.0}})
    real_connect = sweep_run._connect
    monkeypatch.setattr(sweep_run, "_connect", unreachable)
    with pytest.raises(InputError, match="cannot reach the dask scheduler"):
        run_sweep(spec, tmp_path / "store", scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "store").exists()
    # a store holding every point needs no scheduler: it reports them stored
    monkeypatch.setattr(sweep_run, "_connect", real_connect)
    assert run_sweep(spec, tmp_path / "store", workers=1, processes=False)["computed"] == 1
    monkeypatch.setattr(sweep_run, "_connect", unreachable)
    summary = run_sweep(spec, tmp_path / "store", scheduler="tcp://127.0.0.1:1")
    assert summary["reused"] == 1 and summary["computed"] == 0


def test_teleop_points_figures_and_a_failing_point(tmp_path, monkeypatch):
    """Teleop points equal simulate_teleop's; a point that raises is stored failed, then retried."""
    from dask.distributed import Client, LocalCluster

    from huntcrossley.sweep.plots import write_figures

    spec = {"experiment": "teleop", "grid": {"rtt": [0.0, 0.5], "forgetting": [0.5, 1.0]}}
    exp = experiments.get("teleop")

    def flaky(setup, options):
        if setup.rtt == 0.5 and setup.forgetting == 1.0:
            raise RuntimeError("simulated failure")
        return exp.run(setup, options)

    # worker threads in this process, so that the patched experiment is the one they run
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        with monkeypatch.context() as m:
            m.setitem(experiments._BUILT, "teleop", dataclasses.replace(exp, run=flaky))
            first = run_sweep(parse_spec(spec), tmp_path / "store", client=c)
        assert (first["computed"], first["failed"]) == (4, 1)
        assert first["errors"] == [{"point": 3, "params": {"rtt": 0.5, "forgetting": 1.0},
                                    "error": "RuntimeError: simulated failure"}]
        ds = load(tmp_path / "store")
        assert ds.status.sel(rtt=0.5, forgetting=1.0) == "failed"
        assert "simulated failure" in str(ds.error.sel(rtt=0.5, forgetting=1.0).values)
        assert np.isnan(ds.force_mse.sel(rtt=0.5, forgetting=1.0))
        second = run_sweep(parse_spec(spec), tmp_path / "store", client=c)  # retries the failure
        # no grid at all: one point, a dataset without grid dimensions
        single = run_sweep(parse_spec({"experiment": "teleop", "fixed": {"duration": 2.0}}),
                           tmp_path / "single", client=c)
    assert (second["computed"], second["reused"], second["failed"]) == (1, 3, 0)
    assert single["points"] == single["computed"] == 1
    one = load(tmp_path / "single")
    assert one.status.values == "ok" and one.force_mse.dims == ()
    assert float(one.tracking_rmse) == pytest.approx(
        simulate_teleop(TELEOP.with_(duration=2.0)).summary()["tracking_rmse"], rel=1e-12)
    ds = load(tmp_path / "store")
    assert (ds.status == "ok").all()
    for rtt, sigma in ((0.5, 1.0), (0.0, 0.5)):
        direct = simulate_teleop(TELEOP.with_(rtt=rtt, forgetting=sigma)).summary()
        point = ds.sel(rtt=rtt, forgetting=sigma)
        assert float(point.force_mse) == pytest.approx(direct["force_mse"], rel=1e-12)
        assert float(point.switch_time) == pytest.approx(direct["switch_time"], rel=1e-12)
        assert point.theta_hat.values == pytest.approx(direct["theta_hat"], rel=1e-12)
    paths = write_figures(ds, tmp_path / "figures")
    assert [p.name for p in paths] == ["heatmap_force_mse.png", "heatmap_force_mse.svg"]
    assert paths[0].read_bytes().startswith(b"\x89PNG")
    assert not list((tmp_path / "figures").glob(".*"))


def test_compare_box_plots(reference, tmp_path):
    from huntcrossley.sweep.plots import write_figures

    paths = write_figures(reference[3], tmp_path)
    assert [p.name for p in paths] == ["box.png", "box.svg"]
    assert paths[0].read_bytes().startswith(b"\x89PNG")


def test_monte_carlo_table_matches_direct_runs(client):
    setup = COMPARISON.with_(duration=0.5)
    table = monte_carlo_table(4, setup, ["lm", "chebyshev_kf"], client=client)
    direct = [compare(setup.with_(seed=s), ["lm", "chebyshev_kf"], keep_history=False)[1]
              for s in range(4)]
    K = np.array([r["lm"].stats["K"]["mean"] for r in direct])
    row = table.rows["lm"]["K"]
    assert row["runs"] == 4 and row["mean"] == pytest.approx(K.mean(), rel=1e-12)
    # 4 runs are too few for a central 95 %: the spread is their smallest and largest
    assert row["range95"] == pytest.approx([K.min(), K.max()], rel=1e-12) and row["range"] == "all 4"
    half = stats.t.ppf(0.975, 3) * K.std(ddof=1) / 2
    assert row["ci95"] == pytest.approx([K.mean() - half, K.mean() + half], rel=1e-12)
    mse = np.array([r["chebyshev_kf"].force_mse for r in direct])
    assert table.rows["chebyshev_kf"]["force_mse"]["mean"] == pytest.approx(mse.mean(), rel=1e-12)
    assert "K" not in table.rows["chebyshev_kf"] or table.rows["chebyshev_kf"]["K"]["runs"] == 0
    assert "Table I over 4 seeds" in table.format() and "[min, max of runs]" in table.format()
    converged = sum(bool(r["lm"].converged) for r in direct)
    wilson = stats.binomtest(converged, 4).proportion_ci(0.95, method="wilson")
    assert table.rows["lm"]["converged"]["ci95"] == pytest.approx([wilson.low, wilson.high])


def test_the_spread_of_enough_runs_is_their_central_95_percent_and_a_fraction_stays_in_0_1():
    from huntcrossley.sweep.table import RANGE_RUNS, _stats

    x = np.random.default_rng(3).normal(size=RANGE_RUNS)
    out = _stats(x)
    assert out["range95"] == pytest.approx(np.percentile(x, [2.5, 97.5]), rel=1e-12)
    assert out["range"] == "central 95 %"
    every = _stats(np.ones(4), fraction=True)  # 4 of 4: the t interval was [1, 1]
    assert 0.0 < every["ci95"][0] < 1.0 and every["ci95"][1] == pytest.approx(1.0)


def test_a_materials_sweep_judges_the_battery_cases(tmp_path, client):
    """The battery as a sweep: a case x method x noise-seed grid, the battery's verdict per point,
    a heatmap of the passes."""
    from huntcrossley.experiments.battery import generate, select_cases
    from huntcrossley.sweep.plots import write_figures

    spec = {"experiment": "materials", "grid": {"case": ["paper", "mid+noise"],
                                                "method": ["lm", "chebyshev_kf"], "seed": [0, 1]}}
    summary = run_sweep(parse_spec(spec), tmp_path / "store", client=client)
    assert (summary["points"], summary["computed"], summary["failed"]) == (8, 8, 0)
    ds = load(tmp_path / "store")
    assert dict(ds.sizes) == {"case": 2, "method": 2, "seed": 2} and (ds.status == "ok").all()
    assert (ds.passed == 1.0).all() and (ds.why == "").all()
    assert set(np.unique(ds.health.values)) <= {"converged", "converging"}
    # LM on the paper's material, noise-free, recovers it: the truth is the case's, stated here
    lm = ds.sel({"case": "paper", "method": "lm"})
    assert (lm.K_true == 300.0).all() and (lm.B_true == 122.0).all() and (lm.n_true == 1.5).all()
    assert float(abs(lm.K_estimate.sel(seed=0) / 300.0 - 1)) <= 0.02
    assert float(abs(lm.n_estimate.sel(seed=0) / 1.5 - 1)) <= 0.01
    # a Chebyshev method has no K, B, n; its force error is judged (and is a fraction of the force)
    kf = ds.sel({"method": "chebyshev_kf"})
    assert np.isnan(kf.K_error).all() and (kf.force_rel < 0.01).all() and (kf.optimum_rms > 0).all()
    # the seed draws the noise again in the noisy case, and changes nothing in the noise-free one
    noisy = ds.K_error.sel({"case": "mid+noise", "method": "lm"}).values
    assert noisy[0] != noisy[1] and 0 < noisy.max() <= 0.05
    assert ds.K_error.sel({"case": "paper", "method": "lm"}).values.tolist() == [
        float(lm.K_error.sel(seed=0))] * 2
    # the record a point judges is the case's with its seed: its force noise is 0.5 % of the RMS
    rec = generate(dataclasses.replace(select_cases("mid+noise")[0], seed=1))
    rms = np.sqrt(np.mean(rec.force_true**2))
    assert np.std(rec.force - rec.force_true) == pytest.approx(0.005 * rms, rel=0.05)
    paths = write_figures(ds, tmp_path / "figures", formats=("png",))
    assert "heatmap_passed.png" in [p.name for p in paths]


def test_the_example_specs_are_valid_and_name_the_battery():
    from huntcrossley.experiments.battery import CASES
    from huntcrossley.sweep import read_spec

    examples = Path(__file__).resolve().parents[1] / "examples"
    battery = read_spec(examples / "material_battery.toml")
    grid = dict(battery.grid)
    # the estimators of the paper's section III (Table I's rows), not the paper-form variants
    table_i = [n for n, cls in ESTIMATORS.items() if not cls.variant_of and cls.paper_values()]
    assert len(table_i) == 8
    assert list(grid["case"]) == [c.name for c in CASES] and battery.points == 42 * len(table_i)
    assert list(grid["method"]) == table_i
    teleop = read_spec(examples / "teleop_map.toml")
    assert teleop.dims == ("rtt", "jitter", "loss", "estimator")
    estimators = dict(teleop.grid)["estimator"]
    assert estimators[0] == "guape" and len(estimators) == 3
    assert read_spec(examples / "table1_monte_carlo.toml").points == 50


def test_atomic_write_leaves_the_old_file_or_the_new(tmp_path):
    target = tmp_path / "f.bin"
    atomic_write(target, lambda fh: fh.write(b"old"))

    def broken(fh):
        fh.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        atomic_write(target, broken)
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["f.bin"]


def test_a_sweep_interrupted_before_any_batch_says_nothing_is_stored(tmp_path, capsys, monkeypatch):
    import huntcrossley.sweep.run as run

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    spec = tmp_path / "spec.toml"
    spec.write_text('experiment = "teleop"\n[grid]\nseed = [0, 1]\n[fixed]\nduration = 1.0\n')
    monkeypatch.setattr(run, "read_spec", interrupted)  # before the store is made
    assert main(["sweep", str(spec), "--store", str(tmp_path / "store")]) == 130
    err = capsys.readouterr().err
    assert "no batch was completed, nothing is stored" in err and "completed batches are" not in err
    monkeypatch.undo()
    monkeypatch.setattr(run, "_compute", interrupted)  # the store made, no batch written
    assert main(["sweep", str(spec), "--store", str(tmp_path / "store")]) == 130
    assert "no batch was completed" in capsys.readouterr().err


def _forkserver_worker(work, after=""):
    """A script that starts the sweep's worker server and runs ``work`` (the body of a function,
    indented four spaces) in one worker forked from it, then ``after`` (in the main block, indented
    four spaces); its exit status is 3 plus the worker's."""
    return ("import json, multiprocessing, os, sys\n"
            "from huntcrossley.sweep.workers import start_worker_server\n"
            f"def work():\n{work}"
            "if __name__ == '__main__':\n"
            "    start_worker_server()\n"
            "    worker = multiprocessing.get_context('forkserver').Process(target=work)\n"
            "    worker.start()\n"
            "    worker.join()\n"
            f"{after}"
            "    sys.exit(3 + worker.exitcode)\n")


@pytest.mark.skipif(not FORKSERVER, reason="no forkserver on this platform")
def test_workers_print_to_stderr_and_the_forkserver_module_acts_only_there(tmp_path):
    """A worker that prints cannot garble the command's JSON on stdout; imported anywhere but in
    the forkserver (a doctest run imports every module), the module readying it does nothing."""
    script = tmp_path / "worker_prints.py"
    script.write_text(_forkserver_worker("    print('printed by a worker', flush=True)\n",
                                         after="    import huntcrossley.sweep._preloaded\n"
                                               "    print('printed by the main process')\n"))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 3, r.stderr
    assert r.stdout == "printed by the main process\n"
    assert "printed by a worker" in r.stderr


#: a forkserver worker that runs a BLAS product large enough for OpenBLAS to thread, then prints
#: its environment's thread settings and how many threads the process has
_BLAS_THREADS = _forkserver_worker(
    "    import numpy as np\n"
    "    a = np.ones((600, 600))\n"
    "    a @ a\n"
    "    print(json.dumps({'env': {k: os.environ.get(k) for k in ('OMP_NUM_THREADS', 'MKL_NUM_THREADS',\n"
    "                                                      'OPENBLAS_NUM_THREADS')},\n"
    "                      'threads': len(os.listdir('/proc/self/task'))}), file=sys.stderr)\n")


@pytest.mark.skipif(not FORKSERVER or not os.path.isdir("/proc/self/task"),
                    reason="needs a forkserver and Linux's /proc")
def test_the_workers_run_blas_on_one_thread_as_dask_spawns_them(tmp_path):
    """dask's nanny spawns a worker with ``distributed.nanny.pre-spawn-environ`` (one BLAS thread);
    a worker forked from the forkserver gets that environment from the forkserver, set before
    NumPy loaded there: its BLAS product starts no thread pool, and a user's dask configuration
    of that environment is honoured."""
    script = tmp_path / "blas_threads.py"
    script.write_text(_BLAS_THREADS)
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    env["DASK_CONFIG"] = str(tmp_path / "no-dask-config")  # this test's, not the machine's
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                       env=env)
    assert r.returncode == 3, r.stderr
    seen = json.loads(r.stderr.strip().splitlines()[-1])
    assert seen == {"env": dict.fromkeys(("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"),
                                         "1"), "threads": 1}
    (tmp_path / "dask").mkdir()
    (tmp_path / "dask" / "workers.yaml").write_text(
        "distributed:\n  nanny:\n    pre-spawn-environ:\n      OPENBLAS_NUM_THREADS: 2\n")
    env["DASK_CONFIG"] = str(tmp_path / "dask")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                       env=env)
    assert r.returncode == 3, r.stderr
    seen = json.loads(r.stderr.strip().splitlines()[-1])
    assert seen["env"] == {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "2"}
    if len(os.sched_getaffinity(0)) >= 2:  # OpenBLAS takes at most the cores there are
        assert seen["threads"] == 2


def test_the_workers_environment_follows_dasks_own_rule(monkeypatch):
    """What the forkserver sets is what dask's nanny gives a worker it spawns
    (``distributed.nanny._get_env_variables``): a variable already in the environment keeps its
    value, one configured as None is left unset; a configuration that is no mapping sets nothing
    (the nanny refuses it itself)."""
    import dask.config
    from distributed.nanny import _get_env_variables

    from huntcrossley.sweep._worker_environ import worker_environ

    key = "distributed.nanny.pre-spawn-environ"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    for configured in ({}, {"MKL_NUM_THREADS": None}, {"OMP_NUM_THREADS": 2, "EXTRA_SETTING": "x"}):
        with dask.config.set({key: {**dask.config.get(key), **configured}}):
            assert worker_environ() == _get_env_variables(key), configured
    assert worker_environ()["OPENBLAS_NUM_THREADS"] == "3"
    with dask.config.set({key: "not a mapping"}):
        assert worker_environ() == {}


def test_the_workers_environment_defaults_are_dasks_own():
    """The forkserver reads dask's configuration without importing distributed (which imports
    NumPy): the defaults it mirrors are distributed's own file's."""
    import distributed
    import yaml

    from huntcrossley.sweep._worker_environ import DASK_DEFAULTS

    own = yaml.safe_load((Path(distributed.__file__).parent / "distributed.yaml").read_text())
    assert DASK_DEFAULTS == own["distributed"]["nanny"]["pre-spawn-environ"]


@pytest.mark.skipif(not FORKSERVER, reason="no forkserver on this platform")
def test_the_workers_start_with_the_commands_stdout_closed(tmp_path):
    """With descriptor 1 closed (``>&-``) the forkserver's socket takes it: the forkserver must
    leave it alone rather than put standard error there, and its workers still start."""
    script = tmp_path / "stdout_closed.py"
    script.write_text(_forkserver_worker("    sys.stderr.write('a worker ran\\n')\n"))
    r = subprocess.run([sys.executable, str(script)], stdout=None, stderr=subprocess.PIPE,
                       text=True, timeout=300, preexec_fn=lambda: os.close(1))
    assert r.returncode == 3, r.stderr
    assert "a worker ran" in r.stderr and "Traceback" not in r.stderr
