"""Fitting recorded data: instrument CSV, plain CSV, ROS bags; identifiability; bad input."""

import hashlib
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.fit import fit_record
from huntcrossley.io import Record, derive_rate, load, read_csv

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
    # K absorbs B times the (constant) rate, and says so (in the JSON's reasons too)
    assert res.K == pytest.approx(K + B * 0.01, rel=0.01)
    assert res.n == pytest.approx(N, rel=0.01)
    assert res.identifiable["K"] and res.reasons["K"] == ("K is K + B v: it takes in B times the mean rate "
                                                          "0.01 m/s (B unidentified)")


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
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    t, d, dd, f = probe(2000, noise=0.002)
    bag = tmp_path / ("probe.bag" if ros1 else "probe2")
    write_bag(bag, t, d + 0.1, f, ros1=ros1, position_type=ptype)
    rec = load(bag, force_topic="/probe/wrench", position_topic="/probe/position", contact_offset=0.1)
    assert rec.rate_derived and len(rec.t) == 2000
    np.testing.assert_allclose(rec.d, d, atol=1e-12)
    res = fit_record(rec)
    assert res.K == pytest.approx(K, rel=0.03) and res.n == pytest.approx(N, rel=0.01)
    assert res.B == pytest.approx(B, rel=0.1)


def test_a_bag_whose_position_is_slower_is_read_on_the_positions_stamps(tmp_path):
    """The pose at 100 Hz, the force at 1 kHz: read on the pose's stamps (the force interpolated
    there, where it is sampled finely) the fit's intervals hold K, B and n; the pose interpolated
    onto the force's stamps instead gave a piecewise-linear depth whose staircase rate biased all
    three beyond their intervals."""
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    t, d, dd, f = probe(4000, noise=0.002)
    bag = tmp_path / "slow_pose.bag"
    write_bag(bag, t, d + 0.1, f, ros1=True, position_every=10)
    rec = load(bag, force_topic="/probe/wrench", position_topic="/probe/position", contact_offset=0.1)
    assert len(rec.t) == 400 and np.median(np.diff(rec.t)) == pytest.approx(0.01, rel=1e-6)
    np.testing.assert_allclose(rec.d, d[::10], atol=1e-12)
    np.testing.assert_allclose(rec.force, f[::10], atol=1e-9)  # the force at the pose's own stamps
    res = fit_record(rec)
    for name, truth in (("K", K), ("B", B), ("n", N)):
        low, high = res.ci95[name]
        assert low <= truth <= high, (name, low, truth, high)


@pytest.mark.parametrize("ros1", [True, False])
def test_a_bag_with_a_nan_force_names_the_file_its_topic_and_the_time(tmp_path, capsys, ros1):
    """A NaN force message: one line naming the bag, the force topic and the message's time (the
    record's 0.1 s, its 200th sample at 2 kHz), exit status 2."""
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    t, d, dd, f = probe(2000, noise=0.002)
    f = f.copy()
    f[200] = np.nan
    bag = tmp_path / ("probe.bag" if ros1 else "probe2")
    write_bag(bag, t, d + 0.1, f, ros1=ros1)
    assert main(["fit", str(bag), "--force-topic", "/probe/wrench", "--position-topic",
                 "/probe/position", "--contact-offset", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"huntcrossley: error: {bag}: force ('/probe/wrench') is not finite at sample 200, "
                   f"t = {t[200] - t[0]:.6g} s")


def test_fit_cli_json_and_figure(tmp_path, capsys):
    # the phantoms record compression in mm: a bare --max-depth is in mm too
    assert main(["fit", str(DATA / "EF30_0T_A1.csv"), "--max-depth", "5", "--json",
                 "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"K", "B", "n", "ci95", "identifiable", "force_rmse", "samples_used"}
    assert out["B"] is None and out["identifiable"]["B"] is False
    assert (tmp_path / "fit_EF30_0T_A1.png").exists()


def test_fit_cli_with_online_method(capsys):
    assert main(["fit", str(DATA / "EF30_0T_A1.csv"), "--max-depth", "0.005m", "--method", "lm",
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
    (tmp / "pipes.csv").write_text("time|position|force\n0.0|0.01|1.5\n0.1|0.011|1.6\n")
    files["pipes"] = tmp / "pipes.csv"
    (tmp / "commas.csv").write_text("time;position;force\n0,0;0,01;1,5\n0,1;0,011;1.234,6\n")
    files["commas"] = tmp / "commas.csv"
    return files


@pytest.mark.parametrize("case,extra,needle", [
    ("missing", [], "no such file"),
    ("empty", [], "empty"),
    ("words", [], "not a number: 'abc'"),
    ("nan", [], "nan"),
    ("back", [], "back.csv: time goes backwards"),
    ("repeat", [], "repeat.csv: time stamp repeats"),
    ("nocontact", [], "no sample is in contact"),
    ("few", [], "need at least 9 samples"),
    ("good", ["--force-col", "Load"], "no column 'Load'; the columns are: time, position (m), force"),
    ("good", ["--position-unit", "mm"], "is in m but the position unit given is mm"),
    ("good", ["--method", "chebyshev_kf"], "Chebyshev coefficients"),
    ("good", ["--method", "nope"], "unknown method"),
    ("good", ["--max-depth", "-1"], "--max-depth"),
    ("pipes", [], "no column header followed by numeric rows found"),
    ("commas", [], "line 3, column 'force': not a number: '1.234,6'"),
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


def test_exports_with_semicolons_tabs_and_decimal_commas_read_as_the_plain_csv(tmp_path):
    """An export made under a European locale (';' or tabs between the fields, ',' for the decimal
    point) gives the numbers it holds, as the same record written with ',' and '.' does."""
    header = ["Time (s)", "Position (mm)", "Force (N)"]
    rows = [[0.001 * i, 0.25 * i, 0.05 * i**1.5] for i in range(40)]
    plain = read_csv(write_csv(tmp_path / "plain.csv", ["Instrument: X, serial 12"], header, rows))
    assert plain.t[7] == 0.007 and plain.d[8] == pytest.approx(2e-3, rel=1e-12)
    for name, sep, point in (("semicolons.csv", ";", ","), ("tabs.csv", "\t", ","),
                             ("tabs-points.csv", "\t", ".")):
        lines = ["Instrument: X, serial 12", sep.join(header)]
        lines += [sep.join(f"{v:.10g}".replace(".", point) for v in row) for row in rows]
        (tmp_path / name).write_text("\n".join(lines) + "\n")
        got = read_csv(tmp_path / name)
        for field in ("t", "d", "force"):
            np.testing.assert_array_equal(getattr(got, field), getattr(plain, field), err_msg=name)
        assert got.columns == plain.columns


def test_bag_needs_topics(tmp_path):
    (tmp_path / "x.bag").write_bytes(b"#ROSBAG V2.0\n")
    r = cli(str(tmp_path / "x.bag"))
    assert r.returncode == 2 and "--force-topic" in r.stderr


def test_bag_wrong_topic(tmp_path):
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    t, d, dd, f = probe(100)
    write_bag(tmp_path / "p.bag", t, d, f, ros1=True)
    with pytest.raises(InputError, match="no topic '/nope'; the topics are: /probe/position, /probe/wrench"):
        load(tmp_path / "p.bag", force_topic="/nope", position_topic="/probe/position")


# --- columns, topics and files the readers refuse, saying what they found ------------------------

def small_csv(path, header, rows=40, extra=lambda i: []):
    """A CSV of ``rows`` rows under ``header``: time, depth, force, then ``extra(i)``'s fields."""
    body = "".join(",".join(str(v) for v in [0.1 * i, 0.001 * i, 0.5 * i, *extra(i)]) + "\n"
                   for i in range(rows))
    path.write_text(header + "\n" + body)
    return path


@pytest.mark.parametrize("extra,needle", [
    (["--force-col", "depth", "--position-col", "depth"],
     "column 'depth' is named as both the position and the force column"),
    (["--force-col", "depth"], "no position column found other than 'depth', which is the force column"),
    (["--force-col", "time"], "no time column found other than 'time', which is the force column"),
    (["--time-col", "depth"], "no position column found other than 'depth', which is the time column"),
    (["--rate-col", "force"], "no force column found other than 'force', which is the rate column"),
])
def test_one_column_is_never_two_roles(tmp_path, capsys, extra, needle):
    path = small_csv(tmp_path / "good.csv", "time,depth,force")
    assert main(["fit", str(path), *extra]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


def test_a_column_named_for_one_role_is_not_found_for_another(tmp_path):
    path = small_csv(tmp_path / "two.csv", "time,depth,position,force", extra=lambda i: [2.0 * i])
    rec = read_csv(path, force_col="depth")  # the position is then the other position-like column
    assert rec.columns == {"time": "time", "position": "position", "force": "depth"}
    np.testing.assert_allclose(rec.force, 0.001 * np.arange(40))


def test_a_used_column_whose_name_is_repeated_is_refused_naming_its_columns(tmp_path):
    path = small_csv(tmp_path / "dup.csv", "time,depth,force,force", extra=lambda i: [2.0 * i + 1])
    for named in ({}, {"force_col": "force"}):
        with pytest.raises(InputError) as info:
            read_csv(path, **named)
        assert str(info.value) == ("the column name 'force' (the force column) is in the header 2 times, "
                                   "columns 3 and 4; rename them so that each is named once")
    units = small_csv(tmp_path / "units.csv", "time,depth,force (N),force (kN)", extra=lambda i: [i])
    with pytest.raises(InputError, match=re.escape("'force' fits columns 3 and 4 ('force (N)', "
                                                   "'force (kN)'); name one in full")):
        read_csv(units, force_col="force")
    assert read_csv(units, force_col="force (kN)").force[2] == 2000.0
    # a repeated name no role uses is no ambiguity
    notes = small_csv(tmp_path / "notes.csv", "time,depth,force,note,note", extra=lambda i: [1, 2])
    assert read_csv(notes).columns["force"] == "force"


def test_one_topic_is_never_both_force_and_position(tmp_path):
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    t, d, dd, f = probe(100)
    write_bag(tmp_path / "p.bag", t, d, f, ros1=True, marker=True)
    with pytest.raises(InputError, match="'/probe/wrench' is given as both the force and the position topic"):
        load(tmp_path / "p.bag", force_topic="/probe/wrench", position_topic="/probe/wrench")
    with pytest.raises(InputError, match="force topic '/probe/marker' .* has no wrench"):
        load(tmp_path / "p.bag", force_topic="/probe/marker", position_topic="/probe/position")


def refused_by(call, needle):
    with pytest.raises(InputError) as info:
        call()
    message = str(info.value)
    assert "\n" not in message and needle in message, message
    return message


@pytest.mark.parametrize("name", ["run.bag", "run.mcap", "run.db3"])
def test_a_missing_bag_is_no_such_file(tmp_path, capsys, name):
    assert main(["fit", str(tmp_path / name)]) == 2
    assert capsys.readouterr().err == f"huntcrossley: error: no such file: {tmp_path / name}\n"


def test_a_storage_file_without_its_folder_and_bad_metadata_say_what_is_expected(tmp_path):
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    storage = tmp_path / "run.db3"
    storage.write_bytes(b"SQLite format 3\x00" + bytes(100))
    topics = {"force_topic": "/f", "position_topic": "/p"}
    message = refused_by(lambda: load(storage, **topics), "a ROS 2 storage file is read with the metadata")
    assert "give the bag folder" in message and "needs a metadata.yaml" not in message
    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [8\n  storage: x\n")
    message = refused_by(lambda: load(tmp_path, **topics), "metadata.yaml")
    assert "line 2, column 12" in message


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be", "utf-32"])
def test_a_utf16_or_utf32_csv_is_named_so(tmp_path, encoding):
    path = tmp_path / "wide.csv"
    path.write_bytes(small_csv(tmp_path / "plain.csv", "time,depth,force").read_text().encode(encoding))
    refused_by(lambda: read_csv(path), f"wide.csv is {encoding[:6].upper()} text; save it as UTF-8")


def test_text_that_is_not_utf8_is_refused_in_the_header_and_rows_not_in_free_text(tmp_path):
    rows = "".join(f"{0.1 * i},{0.001 * i},{0.5 * i}\n" for i in range(40))
    latin = tmp_path / "latin.csv"
    latin.write_bytes("time,depth (µm),force\n".encode("latin-1") + rows.encode())
    refused_by(lambda: read_csv(latin), "latin.csv: its column header is not UTF-8 text")
    cell = tmp_path / "cell.csv"
    cell.write_bytes(b"time,depth,force\n" + rows.encode() + b"4,0.04,2\xb5\n")
    refused_by(lambda: read_csv(cell), "cell.csv: line 42 is not UTF-8 text")
    preamble = tmp_path / "preamble.csv"
    preamble.write_bytes("Operator: Müller\n".encode("latin-1") + b"time,depth (mm),force\n" + rows.encode())
    assert read_csv(preamble).position_unit == "mm"


def test_a_row_with_more_fields_than_the_header_is_refused_naming_its_line(tmp_path, capsys):
    path = small_csv(tmp_path / "wide.csv", "time,depth,force",
                     extra=lambda i: [9] if i == 5 else [])
    assert main(["fit", str(path)]) == 2
    assert "wide.csv: line 7 has 4 fields, the header has 3" in capsys.readouterr().err


def test_options_of_the_other_kind_of_file_are_refused_not_ignored(tmp_path, capsys):
    path = small_csv(tmp_path / "good.csv", "time,depth,force")
    assert main(["fit", str(path), "--force-topic", "/ft"]) == 2
    assert capsys.readouterr().err.endswith("good.csv: --force-topic applies to bags only\n")
    refused_by(lambda: load(path, force_topic="/ft", position_topic="/p"),
               "--force-topic and --position-topic apply to bags only")
    assert main(["fit", str(tmp_path / "run.bag"), "--force-topic", "/f", "--position-topic", "/p",
                 "--time-col", "t"]) == 2
    assert capsys.readouterr().err.endswith("run.bag: --time-col applies to CSV files only\n")


def test_a_bag_and_a_csv_file_fitted_together_each_take_their_own_options(tmp_path, capsys):
    pytest.importorskip("rosbags", reason="bags need the optional rosbags package")
    t, d, dd, f = probe(2000, noise=0.002)
    write_bag(tmp_path / "p.bag", t, d + 0.1, f, ros1=True)
    write_csv(tmp_path / "p.csv", [], ["t", "z", "fz"], zip(t, d, f, strict=True))
    topics = ["--force-topic", "/probe/wrench", "--position-topic", "/probe/position"]
    assert main(["fit", str(tmp_path / "p.csv"), *topics]) == 2  # alone, the CSV file refuses them
    assert "apply to bags only" in capsys.readouterr().err
    assert main(["fit", str(tmp_path / "p.bag"), str(tmp_path / "p.csv"), "--force-topic", "/probe/wrench",
                 "--position-topic", "/probe/position", "--position-col", "z",
                 "--contact-offset", "0.1,0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == pytest.approx(N, rel=0.02)


# --- inputs no fit can read: refused at once, in bounded time and memory -----------------------

def _limited():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # 3 GB: a runaway read fails


def cli_bounded(*args):
    """`huntcrossley fit` in a child limited to 3 GB, killed after 30 s."""
    return subprocess.run([sys.executable, "-m", "huntcrossley.cli", "fit", *args], capture_output=True,
                          text=True, timeout=30, preexec_fn=_limited)


def one_error_line(r, needle):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("huntcrossley: error:") and needle in lines[0], lines[0]


def test_a_fifo_is_refused_without_opening_it(tmp_path):
    import os

    fifo = tmp_path / "probe.csv"
    os.mkfifo(fifo)
    one_error_line(cli_bounded(str(fifo)), "is not a regular file")


def test_a_device_is_refused():
    one_error_line(cli_bounded("/dev/zero"), "/dev/zero is not a regular file")


def test_a_huge_sparse_file_is_refused_early(tmp_path):
    sparse = tmp_path / "sparse.csv"
    with open(sparse, "wb") as fh:
        fh.truncate(1 << 30)  # 1 GiB of NUL bytes, no disk used
    one_error_line(cli_bounded(str(sparse)), "line 1 is longer than 65,536 characters")
    with open(sparse, "wb") as fh:
        fh.truncate((1 << 30) + 1)
    one_error_line(cli_bounded(str(sparse)), "files of at most 1,024 MiB are read")


def test_nul_bytes_and_very_long_cells_are_refused(tmp_path):
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"time,depth,force\n0,\x00\x00,1\n")
    one_error_line(cli_bounded(str(binary)), "line 2 holds NUL bytes")
    long_cell = tmp_path / "long.csv"
    long_cell.write_text("time,depth,force\n0," + "1" * 200_000 + ",1\n")
    one_error_line(cli_bounded(str(long_cell)), "line 2 is longer than 65,536 characters")


def test_too_many_rows_are_refused(tmp_path, monkeypatch):
    from huntcrossley import io

    monkeypatch.setattr(io, "MAX_ROWS", 50)
    path = write_csv(tmp_path / "rows.csv", [], ["time", "depth", "force"],
                     [(0.001 * i, 0.01, 1.0) for i in range(60)])
    with pytest.raises(InputError, match="more than 50 data rows"):
        read_csv(path)


# --- degenerate data: say what they lack --------------------------------------------------------

T200 = np.arange(200) * 1e-3
MOVING = 0.01 + 0.005 * np.sin(10 * T200)


@pytest.mark.parametrize("time,depth,force,needle", [
    (T200, np.full(200, 0.002), np.full(200, 1.5),
     "the depth does not vary (every sample in contact at 0.002 m)"),
    (T200, np.full(200, 0.002), 1 + 0.1 * np.sin(5 * T200), "K and n cannot be told apart"),
    (T200, MOVING, np.full(200, 1.5), "the force does not vary (1.5 N at every depth in contact)"),
    (T200, np.where(T200 < 0.1, 0.004, MOVING), np.where(T200 < 0.1, 1.5, -0.1),
     "the depth does not vary where the force is positive (every such sample at 0.004 m)"),
    (T200, MOVING, np.zeros(200), "every force in contact is 0 N"),
    (T200, MOVING, -300 * MOVING**1.5, "only 0 of the 200 samples in contact have a positive"),
    (T200, MOVING * 1e298, 300 * MOVING**1.5 * 1e300, "depths reach 1.5e+296 m, beyond the 100 m"),
    (T200, MOVING, 300 * MOVING**1.5 * 1e300, "forces reach"),
    (T200, MOVING * 1e-198, 300 * MOVING**1.5, "the deepest contact is 1.5e-200 m, below 1e-12 m"),
    (1e300 + T200, MOVING, 300 * MOVING**1.5, "time stamps this large cannot resolve"),
    ((1 + T200) * 1e300, MOVING, 300 * MOVING**1.5, "the time stamps span 1.99e+299 s"),
])
def test_degenerate_data_say_what_they_lack(tmp_path, capsys, time, depth, force, needle):
    path = tmp_path / "data.csv"
    with open(path, "w") as fh:  # full precision: the time stamps near 1e300 must survive
        fh.write("time,depth,force\n")
        for row in zip(time, depth, force, strict=True):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    assert main(["fit", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


def test_an_offset_beyond_every_position_says_no_contact(tmp_path, capsys):
    files = bad_files(tmp_path)
    assert main(["fit", str(files["good"]), "--contact-offset", "1e300"]) == 2
    err = capsys.readouterr().err
    assert "no sample is in contact (depth > 0): the depth runs from -1e+300 to -1e+300 m" in err


# --- fit as a user meets it ---------------------------------------------------------------------

def mm_record(tmp_path):
    """The probe in mm, position = depth + 3 mm."""
    t, d, dd, f = probe(2000, noise=0.002)
    return write_csv(tmp_path / "mm.csv", [], ["time", "position (mm)", "force"],
                     zip(t, 1e3 * (d + 0.003), f, strict=True))


def test_lengths_follow_the_data_unit_or_their_own_suffix(tmp_path, capsys):
    path = mm_record(tmp_path)
    reference = fit_record(read_csv(path, contact_offset=0.003), max_depth=0.04)
    outputs = []
    for offset, depth in (("3", "40"), ("3mm", "0.04m"), ("0.003m", "40mm"), ("0.3cm", "4cm")):
        assert main(["fit", str(path), "--contact-offset", offset, "--max-depth", depth, "--json"]) == 0
        outputs.append(json.loads(capsys.readouterr().out))
    for out in outputs:
        assert out["K"] == reference.K and out["n"] == reference.n
        assert out["samples_used"] == reference.samples_used < 2000
        assert out["position_unit"] == "mm"
    # the API takes the same text: a bare number in the data's unit, or one with its own
    for text in ("3", "3mm", "0.3 cm"):
        assert fit_record(read_csv(path, contact_offset=text), max_depth=0.04).K == reference.K


def test_a_negative_offset_with_an_exponent_is_a_value(tmp_path, capsys):
    path = mm_record(tmp_path)
    assert main(["fit", str(path), "--contact-offset", "-1e-3", "--json"]) == 0  # -0.001 mm
    out = json.loads(capsys.readouterr().out)
    assert out["depth_range"][0] > 0.003


def test_text_output_states_units_and_how_the_rate_was_made(tmp_path, capsys):
    path = mm_record(tmp_path)
    assert main(["fit", str(path), "--contact-offset", "3"]) == 0
    out = capsys.readouterr().out
    d = probe(2000)[1]
    assert f"depth {1e3 * d.min():.3g}-{1e3 * d.max():.3g} mm" in out
    K_text = re.search(r"K = ([\d.]+) N/m\^1\.5\d*   95% CI \[", out)
    B_text = re.search(r"B = ([\d.]+) N s/m\^2\.5\d*   95% CI \[", out)
    assert float(K_text.group(1)) == pytest.approx(K, rel=0.01), out
    assert float(B_text.group(1)) == pytest.approx(B, rel=0.01), out
    assert "rate: derived by a local degree-5 fit over" in out and "chosen by cross-validation" in out
    assert "nan" not in out.lower() and "inf" not in out.lower()


def test_a_poor_fit_is_warned_about(capsys):
    assert main(["fit", str(DATA / "EF30_0T_A1.csv"), "--json"]) == 0  # all 20 mm: it stiffens
    out = json.loads(capsys.readouterr().out)
    warning = out["warnings"][0]
    assert warning.startswith("poor fit: the force RMSE") and f"{out['force_rmse']:.3g} N" in warning
    # the force RMSE relative to the RMS force, computed here from the data
    rec = load(DATA / "EF30_0T_A1.csv")
    rms = math.sqrt(np.mean(rec.force[rec.d > 0] ** 2))
    assert f"{100 * out['force_rmse'] / rms:.2g} % of the RMS force" in warning
    assert main(["fit", str(DATA / "EF30_0T_A1.csv"), "--max-depth", "5"]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.out + captured.err


def test_method_help_lists_only_what_fit_accepts(capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    listed = text.split("an online estimator of K, B, n: ")[1].split(" (")[0].split(" --")[0]
    names = [n.strip(" ,") for n in listed.split(",")]
    assert "lm" in names and "ekf" in names
    assert "chebyshev_kf" not in text and "chebyshev_rls" not in text
    for rate_name in ("depth rate", "depth_rate", "velocity"):
        assert rate_name in text


@pytest.mark.parametrize("column", ["depth_rate", "Depth-Rate (m/s)", "depth rate", "velocity"])
def test_rate_columns_found_by_name(tmp_path, column):
    t, d, dd, f = probe(500)
    path = write_csv(tmp_path / "r.csv", [], ["time", "depth", column, "force"],
                     zip(t, d, dd, f, strict=True))
    rec = read_csv(path)
    assert not rec.rate_derived and rec.columns["rate"] == column
    np.testing.assert_allclose(rec.dd, dd, rtol=1e-9)


@pytest.mark.parametrize("columns,scales", [
    (["time_ms", "depth_mm", "force_N"], (1e3, 1e3, 1.0)),
    (["Time (ms)", "Compression [mm]", "Load (kN)"], (1e3, 1e3, 1e-3)),
    (["t", "position cm", "fz mN"], (1.0, 1e2, 1e3)),
])
def test_units_in_column_names_are_read(tmp_path, columns, scales):
    # the same contact written in other units: the fit must come back in SI
    t, d, dd, f = probe(noise=0.0)
    p = write_csv(tmp_path / "units.csv", [], columns,
                  zip(t * scales[0], d * scales[1], f * scales[2], strict=True))
    rec = read_csv(p)
    np.testing.assert_allclose(rec.t, t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rec.d, d, rtol=1e-9)
    np.testing.assert_allclose(rec.force, f, rtol=1e-9)
    res = fit_record(rec)
    assert res.K == pytest.approx(K, rel=1e-3) and res.n == pytest.approx(N, rel=1e-3)
    assert res.B == pytest.approx(B, rel=1e-2)


def test_a_micrometre_written_with_mu_reads_as_um(tmp_path):
    t, d, dd, f = probe(n=200, noise=0.0)
    for mu in ("µ", "μ"):  # the micro sign and the Greek letter
        p = write_csv(tmp_path / "mu.csv", [], ["time", f"depth ({mu}m)", "force"],
                      zip(t, d * 1e6, f, strict=True))
        rec = read_csv(p)
        assert rec.position_unit == "um"
        np.testing.assert_allclose(rec.d, d, rtol=1e-9)  # as written, to 10 digits


@pytest.mark.parametrize("position,rate,factor", [("depth (m)", "rate (mm/s)", 1e-3),
                                                  ("depth (mm)", "rate (m/s)", 1.0),
                                                  ("depth (mm)", "rate (um/ms)", 1e-3),
                                                  ("depth (mm)", "rate", 1e-3)])
def test_a_rate_column_is_read_in_its_own_unit(tmp_path, position, rate, factor):
    """A rate column's header unit (a length over a time) is its own, not the position's; without
    one, the rate is in the position's unit per second."""
    t, d, dd, f = probe(n=200, noise=0.0)
    scale = 1e3 if "(mm)" in position else 1.0
    p = write_csv(tmp_path / "rate.csv", [], ["time", position, rate, "force"],
                  zip(t, d * scale, dd / factor, f, strict=True))
    np.testing.assert_allclose(read_csv(p).dd, dd, rtol=1e-9, atol=1e-15)  # written to 10 digits


@pytest.mark.parametrize("columns,scales", [
    (["t", "depth_µm", "velocity_mm_s", "force"], (1.0, 1e6, 1e3, 1.0)),
    (["t", "Depth µm", "velocity mm/s", "Force (N)"], (1.0, 1e6, 1e3, 1.0)),
    (["Time (s)", "Position (mm) abs", "rate", "Fz [1]"], (1.0, 1e3, 1e3, 1.0)),
    (["time", "depth", "rate", "Force (ch 1)"], (1.0, 1.0, 1.0, 1.0)),
])
def test_units_as_last_words_and_bracketed_words_read_right(tmp_path, columns, scales):
    """A unit as the name's last words (``depth_µm``, ``velocity_mm_s``), the first of a
    bracket's comma-separated words; a bracket of several words or none a letter is no unit."""
    t, d, dd, f = probe(n=200, noise=0.0)
    p = write_csv(tmp_path / "u.csv", [], columns,
                  zip(t * scales[0], d * scales[1], dd * scales[2], f * scales[3], strict=True))
    rec = read_csv(p)
    np.testing.assert_allclose(rec.d, d, rtol=1e-9)
    np.testing.assert_allclose(rec.dd, dd, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(rec.force, f, rtol=1e-9)


def test_the_first_of_a_brackets_comma_separated_words_is_its_unit():
    from huntcrossley.columns import FORCE_UNITS, unit_of

    assert unit_of("Force (N, filtered)", FORCE_UNITS) == "n"
    assert unit_of("Load [kN, raw]", FORCE_UNITS) == "kn"


def test_a_rate_unit_it_cannot_read_is_refused(tmp_path):
    t, d, dd, f = probe(n=200, noise=0.0)
    p = write_csv(tmp_path / "rate.csv", [], ["time", "depth", "rate (in/s)", "force"],
                  zip(t, d, dd, f, strict=True))
    with pytest.raises(InputError, match=re.escape("unknown rate unit 'in/s'")):
        read_csv(p)


@pytest.mark.parametrize("column,needle", [("Load (lbf)", "unknown force unit 'lbf'"),
                                           ("Time (fortnights)", "unknown time unit 'fortnights'"),
                                           ("Depth (in)", "unknown length unit 'in'"),
                                           ("Force (MN)", "MN reads as meganewtons"),
                                           ("force_MN", "MN reads as meganewtons"),
                                           ("Force (pN)", "unknown force unit 'pn'"),
                                           ("Depth (%)", "unknown length unit '%'"),
                                           ("Load (N/m)", "unknown force unit 'n/m'"),
                                           ("depth_in", "unknown length unit 'in'"),
                                           ("load_lbf", "unknown force unit 'lbf'"),
                                           ("Time (days)", "unknown time unit 'days'")])
def test_a_unit_it_cannot_read_is_refused(tmp_path, column, needle):
    t, d, dd, f = probe(n=200, noise=0.0)
    first = re.split(r"[\s_]", column)[0].lower()
    names = {"time": [column, "depth", "force"], "depth": ["time", column, "force"]}.get(
        first, ["time", "depth", column])
    p = write_csv(tmp_path / "bad_unit.csv", [], names, zip(t, d, f, strict=True))
    with pytest.raises(InputError, match=re.escape(needle)):
        read_csv(p)


@pytest.mark.parametrize("column,given,needle", [
    # a unit it knows and does not read: an option cannot stand in for converting the column
    ("Depth (in)", {"position_unit": "mm"}, "unknown length unit 'in'; this reads m, cm, mm, um, nm: "
                                            "convert the column"),
    ("Load (lbf)", {"force_unit": "N"}, "unknown force unit 'lbf'"),
    # a unit it reads contradicts the one given: one of the two is wrong
    ("Depth (nm)", {"position_unit": "um"}, "column 'Depth (nm)' is in nm but the position unit given is um"),
    ("Time (ms)", {"time_unit": "s"}, "column 'Time (ms)' is in ms but the time unit given is s"),
    ("Force (kN)", {"force_unit": "mN"}, "column 'Force (kN)' is in kN but the force unit given is mN"),
    ("Force", {"force_unit": "MN"}, "force unit must be one of N, kN, mN, uN, got 'MN'"),
    ("Time (fortnights)", {}, "unknown time unit 'fortnights'; this reads s, sec, ms, us, ns, min, h: "
                              "give --time-unit"),
])
def test_a_unit_option_never_overrides_a_unit_the_header_names(tmp_path, column, given, needle):
    t, d, dd, f = probe(n=200, noise=0.0)
    first = column.split()[0].lower()
    names = {"time": [column, "depth", "force"], "depth": ["time", column, "force"]}.get(
        first, ["time", "depth", column])
    p = write_csv(tmp_path / "unit.csv", [], names, zip(t, d, f, strict=True))
    with pytest.raises(InputError, match=re.escape(needle)):
        read_csv(p, **given)


def test_nanoindenter_units_and_unit_options_are_read(tmp_path):
    """Depth in nm and load in uN (as nanoindenters export), time in ns (as rostopic writes it),
    and a file whose header names no unit read with the options: the same record in SI."""
    t, d, dd, f = probe(n=300, noise=0.0)
    nano = write_csv(tmp_path / "nano.csv", [], ["Time (s)", "Depth (nm)", "Load (µN)"],
                     zip(t, d * 1e9, f * 1e6, strict=True))
    bare = write_csv(tmp_path / "bare.csv", [], ["time", "depth", "force"],
                     zip(t * 1e9, d * 1e3, f * 1e3, strict=True))
    a = read_csv(nano)
    b = read_csv(bare, time_unit="ns", position_unit="mm", force_unit="mN")
    for r in (a, b):  # to the file's ten digits
        np.testing.assert_allclose(r.t, t, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(r.d, d, rtol=1e-9)
        np.testing.assert_allclose(r.force, f, rtol=1e-9)
    assert (a.position_unit, b.position_unit) == ("nm", "mm") and a.unnamed == b.unnamed == ()
    assert read_csv(write_csv(tmp_path / "plain.csv", [], ["time", "depth", "force"],
                              zip(t, d, f, strict=True))).unnamed == ("time", "position", "force")


def test_a_time_column_in_ms_read_as_seconds_is_warned_of(tmp_path):
    t, d, dd, f = probe(n=2000, noise=0.0)
    p = write_csv(tmp_path / "ms.csv", [], ["time", "depth", "force"], zip(t * 1e3, d, f, strict=True))
    step = float(np.median(np.diff(t))) * 1e3  # the record's step, read as seconds
    warned = [w for w in fit_record(read_csv(p)).warnings if "--time-unit" in w]
    assert warned == [f"the samples are {step:.3g} s apart ({1 / step:.3g} Hz): the time column 'time' "
                      "names no unit, so it is read in seconds; if it is in ms (or another unit), give "
                      "--time-unit ms"]
    assert not [w for w in fit_record(read_csv(p, time_unit="ms")).warnings if "--time-unit" in w]


def test_the_unit_options_on_the_command_line(tmp_path, capsys):
    t, d, dd, f = probe(n=2000, noise=0.0)
    p = write_csv(tmp_path / "bare.csv", [], ["time", "depth", "force"],
                  zip(t * 1e3, d * 1e3, f * 1e3, strict=True))
    assert main(["fit", str(p), "--time-unit", "ms", "--position-unit", "mm", "--force-unit", "mN",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["K"] == pytest.approx(K, rel=1e-5) and out["n"] == pytest.approx(N, rel=1e-5)
    assert main(["fit", str(p), "--force-unit", "lbf"]) == 2
    assert "invalid choice: 'lbf'" in capsys.readouterr().err


def test_an_online_filter_runs_at_the_records_sample_step():
    """A 10 Hz record whose depth moves several mm between samples: the EKF's motion model must
    predict one record step ahead, not the 1 kHz loop's 1 ms. With the record's step its K
    interval is about +-0.15 % and covers the truth; with 1 ms it would be about +-2 %."""
    rng = np.random.default_rng(0)
    t = np.arange(3000) * 0.1
    d = 0.03 + 0.015 * np.sin(t) + 0.006 * np.sin(4.0 * t)
    dd = 0.015 * np.cos(t) + 0.024 * np.cos(4.0 * t)
    f = d**N * (K + B * dd) + rng.normal(0, 0.005, len(t))
    res = fit_record(Record(t, d, dd, f), method="ekf")
    lo, hi = res.ci95["K"]
    assert lo < K < hi and (hi - lo) / 2 < 0.005 * K
    assert res.ci95["n"][0] < N < res.ci95["n"][1]


def test_an_online_method_that_determines_nothing_reports_no_law(tmp_path, capsys):
    """80 samples of a 1 kHz sinusoid: the EKF holds them all back for its start (they do not
    determine K, B and n), so it has no estimate. No number stands for K, B, n, the force RMSE or
    the reference force, and no warning judges the placeholder the filter holds (its n, its
    fit); the figure shows the data alone."""
    t = np.arange(80) * 1e-3
    d = 0.01 + 0.002 * np.sin(2 * np.pi * 1.5 * t)
    dd = 0.002 * 2 * np.pi * 1.5 * np.cos(2 * np.pi * 1.5 * t)
    f = d**N * (K + B * dd) + np.random.default_rng(0).normal(0, 1e-3, len(t))
    path = tmp_path / "short.csv"
    write_csv(path, [], ["time (s)", "depth (m)", "depth rate (m/s)", "force (N)"],
              zip(t, d, dd, f, strict=True))
    assert main(["fit", str(path), "--method", "ekf", "--json", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["health"] == "unexcited"
    assert out["K"] is None and out["B"] is None and out["n"] is None
    assert out["force_rmse"] is None and out["r2"] is None
    assert out["reference_force"]["force"] is None and out["adequacy"] == []
    assert "determined none of K, B, n" in captured.err
    assert "poor fit" not in captured.err and "n = " not in captured.err
    assert (tmp_path / "fit_short.png").stat().st_size > 0
    assert main(["fit", str(path), "--method", "ekf"]) == 0
    text = capsys.readouterr().out
    assert "= not determined (no law)" in text and "force RMSE: no law determined" in text


@pytest.mark.parametrize("method", ["haddadi", "lm", "ekf", "ukf", "bayes"])
@pytest.mark.parametrize("name", ["EF10_0T_A1", "EF30_0T_A1", "EF50_0T_A1"])
def test_online_methods_fit_the_phantoms_as_the_batch_fit_does(name, method):
    """A constant-speed compression: K and n, not B, and the force at 3 mm and n within 5 % of
    the batch fit's (issue #24)."""
    rec = load(DATA / f"{name}.csv")
    batch = fit_record(rec, max_depth=0.005, reference_depth=0.003)
    res = fit_record(rec, method=method, max_depth=0.005, reference_depth=0.003)
    assert res.identifiable["K"] and res.identifiable["n"] and res.B is None
    assert res.n == pytest.approx(batch.n, rel=0.05)
    assert res.reference_force["force"] == pytest.approx(batch.reference_force["force"], rel=0.05)


def test_a_glitch_sample_is_named_as_what_the_fit_is_pulled_toward():
    t, d, dd, f = probe(n=3000, noise=0.005)
    f = f.copy()
    f[1234] = 1e6  # one sample of a logger's glitch
    result = fit_record(Record(t, d, dd, f))
    K, B, n = result.law  # the law fitted, n identified or not
    resid = f - d**n * (K + B * dd)
    spread = 1.4826 * np.median(np.abs(resid - np.median(resid)))  # the residuals' robust spread
    far = [w for w in result.warnings if "far off the rest:" in w]
    assert len(far) == 1 and far[0].startswith("1 sample far off the rest: at t = 1.234 s, reads 1e+06 N")
    assert f"{abs(resid[1234]) / spread:.3g} times the residuals' robust spread" in far[0]
    assert any("the samples far off the rest may be why" in w for w in result.warnings)
    clean = fit_record(Record(t, d, dd, probe(n=3000, noise=0.005)[3]))
    assert not [w for w in clean.warnings if "far off" in w]


@pytest.mark.parametrize("invert", [False, True])
def test_noise_around_zero_is_refused_as_no_contact_force(invert):
    rng = np.random.default_rng(3)
    t, d, dd, _ = probe(n=3000)
    with pytest.raises(InputError, match=r"no contact force: of the samples beyond a tenth of the force's "
                                         r"99th percentile \(.* N\), \d+ are positive and \d+ negative, "
                                         r"and the force does not follow the depth"):
        fit_record(Record(t, d, dd, rng.normal(0.0, 0.05, t.size)), invert_force=invert)


def _two_tone(position_noise, seed=100):
    """A 5 mm two-tone indentation at 1 kHz, partly out of contact, K = 2e5, B = 4e5, n = 1.5,
    0.05 N of force noise; the rate derived from the noisy depth, as a reader derives it."""
    from huntcrossley.rate import estimate_rate

    rng = np.random.default_rng(seed)
    t = np.arange(4000) * 1e-3
    w1, w2 = 2 * np.pi * 2.0, 2 * np.pi * 7.0
    d = 0.005 * (0.6 * (1 - np.cos(w1 * t)) - 0.2 + 0.15 * np.sin(w2 * t))
    dd = 0.005 * (0.6 * w1 * np.sin(w1 * t) + 0.15 * w2 * np.cos(w2 * t))
    f = np.where(d > 0, np.clip(np.maximum(d, 0) ** 1.5 * (2e5 + 4e5 * dd), 0, None), 0.0)
    measured = d + rng.normal(0, position_noise, t.size)
    rate = estimate_rate(t, measured)
    return Record(t, measured, rate.rate, f + rng.normal(0, 0.05, t.size), rate_derived=True,
                  rate_estimate=rate)


def test_noisy_depths_that_bias_the_fit_beyond_its_intervals_are_warned_of():
    """50 um of depth noise on a 5 mm stroke: the fit takes the depths as exact and its n interval
    misses 1.5 (errors in the regressor bias least squares); refitted with the noise added once
    more, n moves by more than its half-width. At 1 um it stays well inside."""
    noisy = fit_record(_two_tone(5e-5))
    assert not noisy.ci95["n"][0] <= 1.5 <= noisy.ci95["n"][1]
    warned = [w for w in noisy.warnings if w.startswith("the depths' noise (about ")]
    assert len(warned) == 1 and "m, from the derived rate's residuals) biases the fit" in warned[0]
    sigma = float(re.search(r"about ([\d.e+-]+) m", warned[0]).group(1))
    assert sigma == pytest.approx(5e-5, rel=0.05)  # the noise added, estimated from the depths
    moved = float(re.search(r"n moves ([+-][\d.]+) times its 95 % half-width", warned[0]).group(1))
    assert moved < -0.5  # toward a smaller n, where the truth lies beyond the interval's upper end
    assert noisy.ci95["n"][1] < 1.5
    quiet = fit_record(_two_tone(1e-6))
    assert quiet.ci95["n"][0] <= 1.5 <= quiet.ci95["n"][1]
    assert not [w for w in quiet.warnings if "depths' noise" in w]


@pytest.mark.parametrize("names", [("elapsed time", "indentation", "contact force"),
                                   ("sim_time", "z", "normal force"),
                                   ("%time", "Indentation (mm)", "Normal Load (N)")])
def test_other_tools_column_names_are_found(tmp_path, names):
    t, d, dd, f = probe(n=300, noise=0.0)
    scale = 1e3 if "(mm)" in names[1] else 1.0
    p = write_csv(tmp_path / "other.csv", [], list(names), zip(t, d * scale, f, strict=True))
    rec = read_csv(p)
    assert rec.columns == {"time": names[0], "position": names[1], "force": names[2]}
    np.testing.assert_allclose(rec.d, d, rtol=1e-9)


def test_adhesion_an_offset_and_glitches_of_either_sign_are_not_taken_for_noise():
    """Records whose samples pull below zero a third as often as they push, or carry one huge
    glitch of each sign, still have a force that grows with the depth: fitted, not refused."""
    t, d, dd, f = probe(n=3000, noise=0.005)
    peak = float(np.max(f))
    pulled = np.where(dd < 0, f - 0.35 * peak, f)  # adhesion on every unloading stroke
    offset = f - 0.12 * peak  # a load cell not zeroed
    spikes = f.copy()
    spikes[1000], spikes[2000] = 50 * peak, -50 * peak
    negative_glitch = f.copy()
    negative_glitch[1500] = -50 * peak
    for force in (pulled, offset, spikes, negative_glitch):
        assert np.count_nonzero(force < 0) > 0
        fit_record(Record(t, d, dd, force))  # no InputError
    far = [w for w in fit_record(Record(t, d, dd, negative_glitch)).warnings if "far off the rest" in w]
    assert far and "at t = 1.5 s" in far[0]


def test_the_depth_noise_shift_is_about_the_bias_over_seeds():
    """Over eight seeds at 50 um, the shift the warning reports for n is within half of the bias
    the fits really have, (n - 1.5) over n's half-width, on average."""
    reported, actual = [], []
    for seed in range(200, 208):
        result = fit_record(_two_tone(5e-5, seed=seed))
        half = 0.5 * (result.ci95["n"][1] - result.ci95["n"][0])
        actual.append((result.n - 1.5) / half)
        warned = next(w for w in result.warnings if w.startswith("the depths' noise"))
        reported.append(float(re.search(r"n moves ([+-][\d.]+) times", warned).group(1)))
    assert np.mean(actual) < -0.5  # the bias the warning is for
    assert abs(np.mean(reported) - np.mean(actual)) < 0.5 * abs(np.mean(actual))


def test_several_axes_as_the_position_are_refused_unless_one_is_named(tmp_path):
    """x, y, z beside fz: which axis the force is along is not known, so the position is asked for
    (x was taken silently, beside a force along z)."""
    t, d, dd, f = probe(n=300, noise=0.0)
    p = write_csv(tmp_path / "axes.csv", [], ["time", "x", "y", "z", "fz"],
                  zip(t, 0 * d, 0 * d, d, f, strict=True))
    with pytest.raises(InputError, match=re.escape("columns 'x', 'y', 'z' could each be the position")):
        read_csv(p)
    np.testing.assert_allclose(read_csv(p, position_col="z").d, d, rtol=1e-9)


def test_a_concatenation_names_only_the_columns_its_files_share():
    from huntcrossley.io import concatenate

    t, d, dd, f = probe(n=300, noise=0.0)
    a = Record(t, d, dd, f, source="a.csv", columns={"time": "t", "position": "depth (mm)", "force": "F"})
    b = Record(t, d, dd, f, source="b.csv", columns={"time": "t", "position": "depth", "force": "F"},
               unnamed=("position",))
    both = concatenate([a, b])
    assert both.columns == {"time": "t", "force": "F"} and both.unnamed == ("position",)
