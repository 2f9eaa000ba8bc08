"""Fitting recorded data: instrument CSV, plain CSV, ROS bags; identifiability; bad input."""

import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.fit import fit_record
from huntcrossley.io import derive_rate, load, read_csv

sys.path.insert(0, str(Path(__file__).parent))
from bagmaker import write_bag  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data" / "phantoms"
K, B, N = 300.0, 122.0, 1.5


def probe(n=3000, seed=0, noise=0.005, rate_varies=True):
    """A contact with known K, B, n: depth in metres, two tones so the rate varies."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    if rate_varies:
        d = 0.03 + 0.015 * np.sin(2.0 * t) + 0.006 * np.sin(9.0 * t)
        dd = 0.03 * np.cos(2.0 * t) + 0.054 * np.cos(9.0 * t)
    else:
        d = 0.002 + 0.01 * t
        dd = np.full(n, 0.01)
    f = d**N * (K + B * dd) + rng.normal(0, noise, n)
    return t, d, dd, f


def write_csv(path, header_lines, columns, rows):
    with open(path, "w") as fh:
        for line in header_lines:
            fh.write(line + "\n")
        fh.write(",".join(columns) + "\n")
        for row in rows:
            fh.write(",".join(f"{v:.10g}" for v in row) + "\n")
    return path


def digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_known_law_recovered_with_honest_intervals(tmp_path):
    t, d, dd, f = probe()
    p = write_csv(tmp_path / "probe.csv", [], ["time", "depth", "depth rate", "force"],
                  zip(t, d, dd, f, strict=True))
    res = fit_record(read_csv(p, rate_col="depth rate"))
    assert res.identifiable == {"K": True, "B": True, "n": True}
    for name, true in (("K", K), ("B", B), ("n", N)):
        lo, hi = res.ci95[name]
        assert lo < true < hi, (name, res.ci95[name])
        assert hi - lo < 0.1 * true
    assert res.force_rmse == pytest.approx(0.005, rel=0.1)
    assert res.r2 > 0.999 and res.samples_used == 3000


def test_interval_coverage_over_seeds(tmp_path):
    # a 95 % interval should hold the truth in most of 20 independent records
    hits = 0
    for seed in range(20):
        t, d, dd, f = probe(1000, seed=seed, noise=0.02)
        from huntcrossley.io import Record
        res = fit_record(Record(t, d, dd, f))
        hits += res.ci95["K"][0] < K < res.ci95["K"][1]
    assert hits >= 16


def test_constant_speed_makes_b_not_identifiable():
    from huntcrossley.io import Record
    t, d, dd, f = probe(rate_varies=False, noise=0.001)
    res = fit_record(Record(t, d, dd, f))
    assert res.B is None and res.identifiable["B"] is False and res.ci95["B"] is None
    assert "collinear" in res.reasons["B"]
    # K absorbs B times the (constant) rate
    assert res.K == pytest.approx(K + B * 0.01, rel=0.01)
    assert res.n == pytest.approx(N, rel=0.01)


def test_rate_derived_by_smoothing_not_raw_difference():
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 1e-3
    d = 0.02 + 0.01 * np.sin(3 * t)
    noisy = d + rng.normal(0, 1e-5, t.size)
    smooth = derive_rate(t, noisy)
    raw = np.gradient(noisy, t)
    truth = 0.03 * np.cos(3 * t)
    inner = slice(50, -50)
    err_s = np.sqrt(np.mean((smooth - truth)[inner] ** 2))
    err_r = np.sqrt(np.mean((raw - truth)[inner] ** 2))
    assert err_s < 0.1 * err_r and err_s < 1e-3


@pytest.mark.parametrize("name", ["EF10_0T_A1", "EF30_0T_A1", "EF50_0T_A1"])
def test_real_phantom_exports(name):
    path = DATA / f"{name}.csv"
    before = digest(path)
    rec = load(path)
    assert rec.columns == {"time": "Time (s)", "position": "Compression (mm)", "force": "Load (N)"}
    assert rec.d.max() == pytest.approx(0.020, abs=1e-4)  # 20 mm, read in mm and converted
    res = fit_record(rec, max_depth=0.005)
    assert res.B is None and "rate barely varies" in res.reasons["B"]
    assert 1.0 < res.n < 1.3 and res.r2 > 0.99
    assert digest(path) == before


def test_phantoms_stiffen_with_grade():
    Ks = [fit_record(load(DATA / f"EF{g}_0T_A1.csv"), max_depth=0.005).K for g in (10, 30, 50)]
    assert Ks[0] < Ks[1] < Ks[2]


@pytest.mark.parametrize("ros1,ptype", [(True, "PointStamped"), (False, "PoseStamped")])
def test_bags(tmp_path, ros1, ptype):
    t, d, dd, f = probe(2000, noise=0.002)
    bag = tmp_path / ("probe.bag" if ros1 else "probe2")
    write_bag(bag, t, d + 0.1, f, ros1=ros1, position_type=ptype)
    rec = load(bag, force_topic="/probe/wrench", position_topic="/probe/position", contact_offset=0.1)
    assert rec.rate_derived and len(rec.t) == 2000
    np.testing.assert_allclose(rec.d, d, atol=1e-12)
    res = fit_record(rec)
    assert res.K == pytest.approx(K, rel=0.03) and res.n == pytest.approx(N, rel=0.01)
    assert res.B == pytest.approx(B, rel=0.1)


def test_fit_cli_json_and_figure(tmp_path, capsys):
    assert main(["fit", str(DATA / "EF30_0T_A1.csv"), "--max-depth", "0.005", "--json",
                 "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"K", "B", "n", "ci95", "identifiable", "force_rmse", "samples_used"}
    assert out["B"] is None and out["identifiable"]["B"] is False
    assert (tmp_path / "fit_EF30_0T_A1.png").exists()


def test_fit_cli_with_online_method(capsys):
    assert main(["fit", str(DATA / "EF30_0T_A1.csv"), "--max-depth", "0.005", "--method", "lm",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "lm" and 1.0 < out["n"] < 1.3


def cli(*args):
    return subprocess.run([sys.executable, "-m", "huntcrossley.cli", "fit", *args],
                          capture_output=True, text=True)


def bad_files(tmp):
    good = [[0.0, 0.0, 0.0], [0.1, 0.001, 0.5], [0.2, 0.002, 1.0]] + [
        [0.1 * i, 0.001 * i, 0.5 * i] for i in range(3, 40)]
    cols = ["time", "position (m)", "force"]
    files = {}
    files["empty"] = tmp / "empty.csv"
    files["empty"].write_text("")
    files["words"] = write_csv(tmp / "words.csv", [], cols, [])
    (tmp / "words.csv").write_text("time,position,force\n0,abc,1\n1,2,3\n")
    files["nan"] = write_csv(tmp / "nan.csv", [], cols, good[:5] + [[0.5, math.nan, 1.0]] + good[6:])
    files["back"] = write_csv(tmp / "back.csv", [], cols, good[:5] + [[0.3, 0.01, 1.0]] + good[6:])
    files["repeat"] = write_csv(tmp / "repeat.csv", [], cols, good[:5] + [[0.4, 0.01, 1.0]] + good[6:])
    outside = [[0.1 * i, -0.01, 0.0] for i in range(40)]
    files["nocontact"] = write_csv(tmp / "nocontact.csv", [], cols, outside)
    files["few"] = write_csv(tmp / "few.csv", [], cols, good[:6])
    files["good"] = write_csv(tmp / "good.csv", ["free text line", "another: 3"], cols, good)
    return files


@pytest.mark.parametrize("case,extra,needle", [
    ("missing", [], "no such file"),
    ("empty", [], "empty"),
    ("words", [], "not a number: 'abc'"),
    ("nan", [], "nan"),
    ("back", [], "time goes backwards"),
    ("repeat", [], "time stamp repeats"),
    ("nocontact", [], "no sample is in contact"),
    ("few", [], "at least 10"),
    ("good", ["--force-col", "Load"], "no column 'Load'; the columns are: time, position (m), force"),
    ("good", ["--position-unit", "mm"], "is in m but the position unit given is mm"),
    ("good", ["--method", "chebyshev_kf"], "Chebyshev coefficients"),
    ("good", ["--method", "nope"], "unknown method"),
    ("good", ["--max-depth", "-1"], "--max-depth"),
])
def test_bad_input_one_line_exit_2_file_untouched(tmp_path, case, extra, needle):
    files = bad_files(tmp_path)
    path = files.get(case, tmp_path / "missing.csv")
    before = digest(path) if path.exists() else None
    r = cli(str(path), *extra)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("huntcrossley: error:") and needle in lines[0], r.stderr
    if before is not None:
        assert digest(path) == before


def test_bag_needs_topics(tmp_path):
    r = cli(str(tmp_path / "x.bag"))
    assert r.returncode == 2 and "--force-topic" in r.stderr


def test_bag_wrong_topic(tmp_path):
    t, d, dd, f = probe(100)
    write_bag(tmp_path / "p.bag", t, d, f, ros1=True)
    with pytest.raises(InputError, match="no topic '/nope'; the topics are: /probe/position, /probe/wrench"):
        load(tmp_path / "p.bag", force_topic="/nope", position_topic="/probe/position")
