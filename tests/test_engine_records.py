"""The engine records in data/engines/ (made by tools/make_engine_records.py).

Always: each record's force obeys its engine's contact law with the parameters its sidecar says were
set on the engine (the law and the combination rule written out here in numpy, apart from the
script and the package), its depth follows the sidecar's motion, and `huntcrossley fit` reads it
with its rate column. Where OpenSim or Drake imports: the script regenerates the record and it
matches the committed one.
"""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "engines"
SCRIPT = ROOT / "tools" / "make_engine_records.py"
RECORDS = ["opensim_sphere", "drake_sphere"]
COLUMNS = ["time (s)", "depth (m)", "depth rate (m/s)", "force (N)"]


def read(folder, name):
    """(header, data columns t, d, dd, f, sidecar) of one record, with numpy and json only."""
    lines = (folder / f"{name}.csv").read_text().splitlines()
    body = [ln for ln in lines if not ln.startswith("#")]
    data = np.array([[float(v) for v in ln.split(",")] for ln in body[1:]])
    sidecar = json.loads((folder / f"{name}.json").read_text())
    return body[0].split(","), data.T, sidecar


def hc_simbody(radius, E1, c1, E2, c2):
    """Simbody's HuntCrossleyForce (as OpenSim's HuntCrossleyForce uses it), sphere on a half space:
    F = (4/3) sqrt(R) E x^1.5 (1 + 1.5 c xdot) with E = (E1^(2/3) E2^(2/3) / (E1^(2/3) + E2^(2/3)))^1.5,
    c = (c1 E2^(2/3) + c2 E1^(2/3)) / (E1^(2/3) + E2^(2/3))."""
    a, b = E1 ** (2 / 3), E2 ** (2 / 3)
    E = (a * b / (a + b)) ** 1.5
    c = (c1 * b + c2 * a) / (a + b)
    K = 4 / 3 * math.sqrt(radius) * E
    return K, 1.5 * c * K, 1.5


def hc_drake(k1, d1, k2, d2):
    """Drake's point contact: f = k x (1 + d xdot), k = k1 k2 / (k1 + k2), d = (k2 d1 + k1 d2) / (k1 + k2)."""
    k = k1 * k2 / (k1 + k2)
    d = (k2 * d1 + k1 * d2) / (k1 + k2)
    return k, k * d, 1.0


def implied_hc(sidecar):
    s = sidecar["surfaces"]
    if sidecar["engine"] == "OpenSim":
        return hc_simbody(sidecar["geometry"]["sphere"]["radius"], s["sphere"]["stiffness"],
                          s["sphere"]["dissipation"], s["plane"]["stiffness"], s["plane"]["dissipation"])
    return hc_drake(s["sphere"]["point_stiffness"], s["sphere"]["hunt_crossley_dissipation"],
                    s["plane"]["point_stiffness"], s["plane"]["hunt_crossley_dissipation"])


@pytest.mark.parametrize("name", RECORDS)
def test_record_files(name):
    header, (t, d, dd, f), sidecar = read(DATA, name)
    assert header == COLUMNS
    assert (DATA / f"{name}.csv").stat().st_size < 300_000
    assert len(t) == sidecar["samples"] == 3001
    np.testing.assert_allclose(t, np.arange(3001) / 1000.0, rtol=0, atol=1e-12)
    assert sidecar["sample_rate"] == 1000.0 and sidecar["duration"] == 3.0
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(dd)) and np.all(f > 0)


@pytest.mark.parametrize("name", RECORDS)
def test_force_obeys_the_engine_law(name):
    _, (t, d, dd, f), sidecar = read(DATA, name)
    K, B, n = implied_hc(sidecar)
    # the sidecar's Hunt-Crossley parameters are the law's
    assert sidecar["hc"]["n"] == n
    assert sidecar["hc"]["K"] == pytest.approx(K, rel=1e-13)
    assert sidecar["hc"]["B"] == pytest.approx(B, rel=1e-13)
    # every sample's engine force is the law, to rounding
    law = K * d**n + B * d**n * dd
    rel = np.abs(f - law) / law
    assert rel.max() < 1e-12
    # the damping part is a real share of the force, so B matters
    assert np.max(np.abs(B * d**n * dd) / f) > 0.1


def test_opensim_numbers():
    _, (t, d, dd, f), s = read(DATA, "opensim_sphere")
    assert s["engine"] == "OpenSim" and s["surfaces"]["sphere"]["stiffness"] == 2.0e6
    # E_eff = (E1^(2/3) E2^(2/3) / (E1^(2/3) + E2^(2/3)))^1.5 for 2 MPa against 10 MPa, R = 5 cm
    assert s["hc"]["K"] == pytest.approx(383554.6885606952, rel=1e-12)
    assert s["hc"]["B"] == pytest.approx(1432759.8945996114, rel=1e-12)
    assert 1.0e-3 <= d.min() < 1.01e-3 and 2.99e-3 < d.max() <= 3.0e-3
    assert dd.min() == pytest.approx(-0.0575, abs=1e-3) and dd.max() == pytest.approx(0.0578, abs=1e-3)
    # both surfaces at the sphere's 2 MPa: K = (4/3) sqrt(R) E / 2^1.5, E / K = 9.49 for R = 5 cm
    same = next(c for c in s["spot_checks"] if "surfaces" in c)
    K_same, B_same, _ = hc_simbody(0.05, 2.0e6, 3.0, 2.0e6, 3.0)
    assert same["hc"]["K"] == pytest.approx(K_same, rel=1e-13)
    assert 2.0e6 / K_same == pytest.approx(3 * 2**1.5 / (4 * math.sqrt(0.05)), rel=1e-13)
    assert 2.0e6 / K_same == pytest.approx(9.4868, rel=1e-4)
    x, v = same["depth"], same["depth_rate"]
    assert same["engine_force"] == pytest.approx(K_same * x**1.5 + B_same * x**1.5 * v, rel=1e-12)


def test_drake_numbers():
    _, (t, d, dd, f), s = read(DATA, "drake_sphere")
    assert s["engine"] == "Drake" and s["surfaces"]["sphere"]["point_stiffness"] == 2.0e4
    assert s["hc"]["K"] == pytest.approx(1e9 / 7e4, rel=1e-14)  # 2e4 * 5e4 / 7e4
    assert s["hc"]["B"] == pytest.approx(1e9 / 7e4 * 3.4e5 / 7e4, rel=1e-14)  # d = (5e4*6 + 2e4*2) / 7e4
    assert 1.0e-4 <= d.min() < 1.02e-4 and 0.99e-3 < d.max() <= 1.0e-3
    assert dd.min() == pytest.approx(-0.0259, abs=1e-3) and dd.max() == pytest.approx(0.0260, abs=1e-3)
    same = next(c for c in s["spot_checks"] if "surfaces" in c)
    assert same["hc"]["K"] == pytest.approx(1.0e4, rel=1e-14)  # k / 2
    assert same["hc"]["B"] == pytest.approx(1.0e4 * 6.0, rel=1e-14)  # d unchanged
    # the reported separation speed is the penetration rate (positive while approaching)
    assert s["separation_speed_reported"]["max_abs_difference_from_depth_rate"] == 0.0


@pytest.mark.parametrize("name", RECORDS)
def test_no_pull_and_nothing_out_of_contact(name):
    _, _, s = read(DATA, name)
    checks = [c for c in s["spot_checks"] if "law_unclipped" in c]
    pull = [c for c in checks if c["law_unclipped"] < 0]
    apart = [c for c in checks if c.get("set_depth", c.get("depth")) < 0]
    assert pull and apart
    for c in pull + apart:
        assert c["engine_force"] == 0.0
    pushing = [c for c in checks if c["law_unclipped"] > 0]
    for c in pushing:
        assert c["engine_force"] == pytest.approx(c["law_unclipped"], rel=1e-12)


@pytest.mark.parametrize("name", RECORDS)
def test_depth_follows_the_motion(name):
    _, (t, d, dd, f), s = read(DATA, name)
    m = s["motion"]
    want = np.full_like(t, m["mean"])
    want_rate = np.zeros_like(t)
    for tone in m["tones"]:
        w = 2 * math.pi * tone["frequency"]
        want += tone["amplitude"] * np.sin(w * t + tone["phase"])
        want_rate += tone["amplitude"] * w * np.cos(w * t + tone["phase"])
    np.testing.assert_allclose(d, want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(dd, want_rate, rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", RECORDS)
def test_fit_reads_the_rate_column(name):
    from huntcrossley.io import read_csv

    _, (t, d, dd, f), _ = read(DATA, name)
    rec = read_csv(DATA / f"{name}.csv")
    assert not rec.rate_derived
    assert rec.columns["rate"] == "depth rate (m/s)"
    for got, want in ((rec.t, t), (rec.d, d), (rec.dd, dd), (rec.force, f)):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(("engine", "name", "module"), [
    ("opensim", "opensim_sphere", "opensim"),
    ("drake", "drake_sphere", "pydrake"),
])
def test_regenerated_record_matches(engine, name, module, tmp_path):
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (pip install {engine})")
    run = subprocess.run([sys.executable, str(SCRIPT), "--engine", engine, "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    header, new, new_side = read(tmp_path, name)
    _, old, old_side = read(DATA, name)
    assert header == COLUMNS
    np.testing.assert_array_equal(new[0], old[0])  # time
    np.testing.assert_allclose(new[1:3], old[1:3], rtol=1e-12, atol=1e-16)  # depth, rate
    np.testing.assert_allclose(new[3], old[3], rtol=1e-9, atol=0)  # force
    for key in ("engine", "surfaces", "motion", "geometry", "sample_rate", "samples"):
        assert new_side[key] == old_side[key]
    for key in ("K", "B", "n"):
        assert new_side["hc"][key] == pytest.approx(old_side["hc"][key], rel=1e-12)
    assert new_side["agreement"]["max_rel_error"] <= 1e-9


# --- the estimators, with their defaults, on the engines' records ------------------------------
# The records are noise-free, so the Hunt-Crossley methods must recover the engine's implied
# K, B, n (closed forms above); the regressions must reach their own regressor's least-squares
# optimum (numpy lstsq); the paper's filters, which fail here, must say so in their health.

HC_METHODS = {"gradient_descent": 1e-6, "lm": 1e-6, "ekf": 1e-3, "ukf": 1e-3, "haddadi": 2e-2}


def run_on_record(method, name):
    from huntcrossley.estimators import make

    _, (_, d, dd, f), sidecar = read(DATA, name)
    est = make(method)
    est.run(d, dd, f)
    return est, (d, dd, f), implied_hc(sidecar)


@pytest.mark.parametrize("name", RECORDS)
@pytest.mark.parametrize("method", list(HC_METHODS))
def test_hunt_crossley_estimators_recover_the_engines_material(method, name):
    est, _, (K, B, n) = run_on_record(method, name)
    tol = HC_METHODS[method]
    assert est.K == pytest.approx(K, rel=tol)
    assert est.B == pytest.approx(B, rel=tol)
    assert est.n == pytest.approx(n, rel=tol / 2)
    assert est.health == "converged", est.health_reason
    assert est.counts["rejected"] == 0


@pytest.mark.parametrize("name", RECORDS)
@pytest.mark.parametrize("method,columns", [
    ("chebyshev_rls", lambda d, dd: [d**0, d, d**2, dd, d * dd, d**2 * dd]),  # T_0..T_2 span 1, d, d^2
    ("chebyshev_kf", lambda d, dd: [d**0, d, d**2, dd, d * dd, d**2 * dd]),
    ("quadpoly", lambda d, dd: [d, d**2, d * dd, d**2 * dd]),
])
def test_regressions_reach_their_optimum_on_the_engines_records(method, columns, name):
    est, (d, dd, f), _ = run_on_record(method, name)
    A = np.column_stack(columns(d, dd))
    best = A @ np.linalg.lstsq(A, f, rcond=None)[0]
    last = slice(-500, None)
    optimum = np.sqrt(np.mean((best[last] - f[last]) ** 2))
    predicted = np.array([est.predict(a, b) for a, b in zip(d[last], dd[last], strict=True)])
    error = np.sqrt(np.mean((predicted - f[last]) ** 2))
    assert error <= 3 * optimum + 1e-4 * np.sqrt(np.mean(f**2))
    assert est.health == "converged", est.health_reason


@pytest.mark.parametrize("name", RECORDS)
@pytest.mark.parametrize("method", ["ekf_paper", "ukf_paper"])
def test_the_papers_filters_say_they_fail_on_the_engines_records(method, name):
    est, _, (K, B, n) = run_on_record(method, name)
    assert abs(est.K / K - 1) > 0.5  # the paper's start and absolute tuning do not reach it ...
    assert est.health != "converged"  # ... and the health does not claim otherwise
