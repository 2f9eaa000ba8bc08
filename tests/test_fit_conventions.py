"""fit and instruments' conventions: an inverted force, an inverted position, a forgotten contact
offset (each fitted right with a warning naming the cause, or refused naming it); the contact point
found from the data; the force at a reference depth and the equivalent modulus; bound messages."""

import json
import math
import re

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.fit import fit_record
from huntcrossley.io import Record, read_csv

K, B, N = 5e4, 2e5, 1.4  # N/m^1.4, N s/m^2.4


def indentation(seed=0, noise=0.02):
    """An indentation test at 100 Hz: the probe starts 3 mm above the surface, goes 10 mm deep at
    1 mm/s and back; the true depth (m), its rate and the force (N, noise sigma ``noise``)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 26.0, 0.01)
    depth = np.where(t < 13, -0.003 + 0.001 * t, -0.003 + 0.001 * (26 - t))
    rate = np.where(t < 13, 0.001, -0.001)
    force = np.where(depth > 0, np.maximum(depth, 0.0) ** N * (K + B * rate), 0.0)
    return t, depth, rate, force + rng.normal(0, noise, t.size)


def write(path, t, position_mm, force):
    with open(path, "w") as fh:
        fh.write("time (s),position (mm),force (N)\n")
        for row in zip(t, position_mm, force, strict=True):
            fh.write(",".join(f"{v:.10g}" for v in row) + "\n")
    return str(path)


def fit_cli(capsys, *args):
    code = main(["fit", *args, "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code == 0 else None), captured.err


def fitted_right(out):
    assert out["K"] == pytest.approx(K, rel=0.1) and abs(out["n"] - N) < 0.05, (out["K"], out["n"])


def test_an_inverted_force_is_refused_naming_the_flag_and_read_with_it(tmp_path, capsys):
    t, depth, _, force = indentation()
    path = write(tmp_path / "negative.csv", t, 1e3 * depth, -force)  # compression read as negative
    code, _, err = fit_cli(capsys, path, "--contact-offset", "0")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("huntcrossley: error:")
    assert "reads compression as negative" in lines[0] and "--invert-force" in lines[0]
    code, out, err = fit_cli(capsys, path, "--contact-offset", "0", "--invert-force")
    assert code == 0 and out["inverted"] == {"force": True, "position": False}
    fitted_right(out)
    with pytest.raises(InputError, match="invert_force=True"):
        fit_record(read_csv(path))


def test_a_force_offset_is_named_with_the_option_that_zeroes_it(tmp_path, capsys):
    # a load cell reading compression as negative and 0.2 N low of it at rest: read inverted, the
    # force out of contact reads +0.2 N, flat over the 3 mm of approach
    t, depth, _, force = indentation()
    path = write(tmp_path / "untared.csv", t, 1e3 * depth, -(force + 0.2))
    code, out, err = fit_cli(capsys, path, "--contact-offset", "0", "--invert-force")
    assert code == 0 and out["adequacy"][0]["effect"] == "force offset", out["adequacy"]
    given = re.search(r"--force-offset ([-\d.e+]+)N", err).group(1)
    assert float(given) == pytest.approx(0.2, abs=0.01)
    code, out, err = fit_cli(capsys, path, "--contact-offset", "0", "--invert-force", "--force-offset",
                             f"{1e3 * float(given):.6g}mN")
    assert code == 0 and out["force_offset"] == pytest.approx(float(given))
    assert "force offset" not in [a["effect"] for a in out["adequacy"]]
    fitted_right(out)
    for bad in ("5lbf", "nan", "1e400N", "abc"):
        assert main(["fit", path, "--force-offset", bad]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "force" in lines[0], lines
    with pytest.raises(InputError, match="force offset must be a number"):
        fit_record(read_csv(path), force_offset="0.2")


def test_an_inverted_position_is_read_inverted_with_a_warning(tmp_path, capsys):
    t, depth, _, force = indentation()
    path = write(tmp_path / "height.csv", t, 1e3 * (0.012 - depth), force)  # falls into the sample
    code, out, err = fit_cli(capsys, path)
    assert code == 0 and out["inverted"]["position"] is True
    fitted_right(out)
    assert "--invert-position" in err and "position decreases into the sample" in err
    contact = out["contact_point"]
    assert contact["applied"] and -contact["ci95"][1] < 0.012 < -contact["ci95"][0]
    # told, with the surface's position: no warning about either
    code, out, err = fit_cli(capsys, path, "--invert-position", "--contact-offset", "12")
    assert code == 0 and out["inverted"]["position"] is True and out["contact_point"] is None
    fitted_right(out)
    assert "warning" not in err


def test_an_inverted_position_at_or_below_zero_throughout(tmp_path, capsys):
    """Positions that are all at or below 0 (an extension read negative in compression, from the
    start 3 mm above the surface) hold no positive depth until inverted."""
    t, depth, _, force = indentation()
    path = write(tmp_path / "extension.csv", t, -1e3 * (depth + 0.003), force)
    code, out, err = fit_cli(capsys, path, "--invert-position")
    assert code == 0 and out["inverted"]["position"] is True
    fitted_right(out)
    named = float(re.search(r"--contact-offset ([-\d.]+)mm", err).group(1))
    assert named == pytest.approx(-3.0, abs=0.01)
    code, out, err = fit_cli(capsys, path, "--invert-position", "--contact-offset", "-3")
    assert code == 0 and out["contact_point"] is None and "warning" not in err
    fitted_right(out)


def test_a_forgotten_offset_is_found_and_named(tmp_path, capsys):
    t, depth, _, force = indentation()
    path = write(tmp_path / "offset.csv", t, 1e3 * (depth + 0.003), force)  # surface at 3 mm
    code, out, err = fit_cli(capsys, path)
    assert code == 0
    fitted_right(out)
    contact = out["contact_point"]
    assert contact["applied"] and contact["ci95"][0] < 0.003 < contact["ci95"][1]
    lines = [line for line in err.splitlines() if "--contact-offset" in line]
    assert len(lines) == 1 and "the depths look offset" in lines[0]
    named = float(re.search(r"--contact-offset ([-\d.]+)mm", lines[0]).group(1))
    assert named == pytest.approx(3.0, abs=0.01)
    # with the offset given wrongly (0), the fit is not right and says why
    code, out, err = fit_cli(capsys, path, "--contact-offset", "0")
    assert code == 0 and abs(out["n"] - N) > 0.05
    named = float(re.search(r"--contact-offset ([-\d.]+)mm", err).group(1))
    assert named == pytest.approx(3.0, abs=0.01) and "the depths look offset" in err
    # the library: found when asked
    res = fit_record(read_csv(path), find_contact=True)
    assert res.K == pytest.approx(K, rel=0.1) and abs(res.n - N) < 0.05


def test_an_offset_given_wrongly_is_corrected_from_it_either_way(tmp_path, capsys):
    """The surface at 3 mm: given 2 mm (too shallow: force starts at 1 mm of depth) or 4 mm (too
    deep: force at depths <= 0), the hint names the surface's position, 3 mm, not the depth
    the contact was found at in the shifted depths."""
    t, depth, _, force = indentation()
    path = write(tmp_path / "offset.csv", t, 1e3 * (depth + 0.003), force)
    for given in ("2mm", "4mm"):
        code, out, err = fit_cli(capsys, path, "--contact-offset", given)
        assert code == 0
        named = float(re.search(r"--contact-offset ([-\d.]+)mm", err).group(1))
        assert named == pytest.approx(3.0, abs=0.01), (given, err)
    # inverted (a height falling into the sample, the surface at 7 mm): given 6 mm, still 7 mm
    path = write(tmp_path / "height.csv", t, 1e3 * (0.007 - depth), force)
    code, out, err = fit_cli(capsys, path, "--contact-offset", "6mm", "--invert-position")
    named = float(re.search(r"--contact-offset ([-\d.]+)mm", err).group(1))
    assert code == 0 and named == pytest.approx(7.0, abs=0.01), err


def test_intervals_carry_the_doubt_of_a_contact_point_found_from_the_data():
    """The surface 12 mm below the record's 0 (a 2 mm approach at zero force), the force noise
    0.5 % of its peak, the position's 1 um: over 40 seeds the 95 % intervals of K and n hold the
    truth about as often as they say (they held it in 45 and 36 of 100 with the contact point
    taken as known, against 96 with the true offset given)."""
    k, b, n = 2000.0, 150.0, 1.4
    t = np.arange(0, 4.0, 1e-3)
    w1, w2 = 2 * np.pi * 0.75, 2 * np.pi * 3
    depth = -0.002 + 0.0045 * (1 - np.cos(w1 * t)) + 0.0005 * np.sin(w2 * t)
    rate = 0.0045 * w1 * np.sin(w1 * t) + 0.0005 * w2 * np.cos(w2 * t)
    inside = np.maximum(depth, 0.0)
    force = np.maximum(inside**n * (k + b * rate), 0.0)
    held = {"K": 0, "n": 0}
    for seed in range(40):
        rng = np.random.default_rng(seed)
        noisy = force + rng.normal(0, 0.005 * force.max(), t.size)
        d = depth + rng.normal(0, 1e-6, t.size) - 0.012
        res = fit_record(Record(t=t, d=d, dd=rate, force=noisy), find_contact=True)
        assert res.contact_point["applied"]
        held["K"] += res.ci95["K"][0] <= k <= res.ci95["K"][1]
        held["n"] += res.ci95["n"][0] <= n <= res.ci95["n"][1]
    assert held["K"] >= 34 and held["n"] >= 34, held  # 95 % of 40 is 38; 34 is 2.9 sd below


def test_a_depth_range_too_narrow_for_n_reports_the_force_not_k_b_n(capsys, tmp_path):
    """+-0.15 um about 5 mm: the force there is determined, n (and with it K and B, whose units
    carry n) is not, and says so without a number; the reference force is at the data's depth."""
    t = np.arange(0, 3.0, 1e-3)
    depth = 0.005 + 1.5e-7 * np.sin(2 * np.pi * 2 * t)
    rate = 1.5e-7 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * t)
    force = depth**1.6 * (800.0 + 200.0 * rate)
    noisy = force + np.random.default_rng(16).normal(0, 1e-3 * force.max(), t.size)
    res = fit_record(Record(t=t, d=depth, dd=rate, force=noisy))
    assert res.K is None and res.B is None and res.n is None
    assert not any(res.identifiable.values())
    assert res.reasons["n"].startswith("n is not determined: its 95 % interval")
    assert "K's unit carries n" in res.reasons["K"]
    ref = res.reference_force
    assert ref["depth"] == pytest.approx(0.005)
    # the force at 5 mm: 800 * 0.005^1.6 N, within its interval
    assert ref["ci95"][0] <= 800.0 * 0.005**1.6 <= ref["ci95"][1]
    assert not any("solver's range" in w for w in res.warnings)
    path = tmp_path / "narrow.csv"
    np.savetxt(path, np.c_[t, depth, rate, noisy], delimiter=",", header="time,depth,rate,force",
               comments="")
    assert main(["fit", str(path), "--rate-col", "rate", "--contact-offset", "0"]) == 0
    text = capsys.readouterr().out
    assert "K = not identifiable" in text and "n = not identifiable" in text
    assert "force at 0.005 m = " in text
    # at two rates, the force rate-dependent beyond the law: the checks judge the law fitted (its
    # n), with n itself not reported, and say what it misses rather than fail
    t2 = np.concatenate([t, t[-1] + 1e-3 + t])
    depth2 = np.concatenate([depth, 0.005 + 1.5e-7 * np.sin(2 * np.pi * 8 * t)])
    rate2 = np.gradient(depth2, t2)
    force2 = depth2**1.6 * (800.0 + 1e7 * np.abs(rate2) + 200.0 * rate2)
    res = fit_record(Record(t=t2, d=depth2, dd=rate2, force=force2))
    assert res.n is None and res.units()["K"] == "N/m^n"


def test_a_position_column_naming_no_unit_read_as_metres_is_warned_of_when_implausibly_deep(
        tmp_path, capsys):
    t, depth, _, force = indentation()
    path = tmp_path / "plain.csv"
    np.savetxt(path, np.c_[t, 1e3 * depth, force], delimiter=",", header="time,position,force",
               comments="")
    code, out, err = fit_cli(capsys, str(path), "--contact-offset", "0")
    assert code == 0 and "the deepest depth is 0.01 m" not in err
    assert "names no unit, so it is read in metres" in err and "--position-unit" in err
    code, out, err = fit_cli(capsys, str(path), "--contact-offset", "0", "--position-unit", "mm")
    assert code == 0 and "names no unit" not in err
    fitted_right(out)


def test_the_contact_point_is_reported_with_its_interval(tmp_path, capsys):
    t, depth, _, force = indentation(seed=3)
    path = write(tmp_path / "toe.csv", t, 1e3 * (depth + 0.0002), force)  # 0.2 mm: a toe, not a fault
    code, out, err = fit_cli(capsys, path)
    contact = out["contact_point"]
    assert code == 0 and contact["applied"] and contact["ci95"][0] < 0.0002 < contact["ci95"][1]
    assert "--contact-offset" not in err  # 2 % of the depth: reported, not warned about
    main(["fit", path])
    text = capsys.readouterr().out
    found = re.search(r"contact point \(found from the data\) at ([\d.]+) mm   95% CI \[([\d.]+), ([\d.]+)\]",
                      text)
    assert float(found.group(2)) < 0.2 < float(found.group(3))
    assert float(found.group(1)) == pytest.approx(1e3 * contact["depth"], rel=1e-5)


def test_force_at_the_reference_depth_and_the_equivalent_modulus(tmp_path, capsys):
    t, depth, rate, force = indentation(seed=1)
    res = fit_record(Record(t, depth, rate, force, position_unit="mm"), geometry="sphere", radius=0.005)
    ref = res.reference_force
    assert ref["depth"] == pytest.approx(0.005)  # half of 10 mm, rounded down to 1 significant figure
    inside = depth > 0
    truth = 0.005**N * (K + B * np.mean(rate[inside]))
    assert ref["ci95"][0] < truth < ref["ci95"][1]
    assert ref["ci95"][1] - ref["ci95"][0] < 0.01 * truth
    modulus, c = res.equivalent_modulus, 4 / 3 * math.sqrt(0.005) * 0.005**1.5  # Hertz: F = c E*
    assert modulus["value"] == pytest.approx(ref["force"] / c, rel=1e-12)
    assert modulus["ci95"][0] < truth / c < modulus["ci95"][1]
    path = write(tmp_path / "plain.csv", t, 1e3 * depth, force)
    code, out, _ = fit_cli(capsys, path, "--contact-offset", "0", "--reference-depth", "2",
                           "--geometry", "flat-punch", "--radius", "1mm")
    assert code == 0 and out["reference_force"]["depth"] == pytest.approx(0.002)
    assert out["equivalent_modulus"]["value"] == pytest.approx(
        out["reference_force"]["force"] / (2 * 0.001 * 0.002), rel=1e-12)
    assert set(out) >= {"K", "B", "n", "ci95", "identifiable", "reasons", "force_rmse", "r2", "samples_used",
                        "depth_range", "method", "vif", "warnings", "health", "health_reason"}
    code, _, err = fit_cli(capsys, path, "--geometry", "sphere")
    assert code == 2 and "needs its radius (--radius)" in err


def test_bound_messages_say_outside_and_at(monkeypatch):
    """An estimate outside n's range is called outside it; one at the bound, at it."""
    t, depth, rate, force = indentation(seed=2)
    rec = Record(t, depth, rate, force, position_unit="mm")

    class Stub:
        has_estimate = True
        identified = {"K": True, "B": True, "n": True}

        def __init__(self, n):
            self.K, self.B, self.n = K, B, n

        def run(self, *args):
            return None

    import huntcrossley.experiments.comparison as comparison
    import huntcrossley.fit as fit

    monkeypatch.setattr(comparison, "estimator_health", lambda est: ("converged", ""))
    for n, needle in ((-1.69, "n = -1.69 is outside the solver's range (0.01 to 10)"),
                      (10.0, "n = 10 is at the solver's limit (10; its range is 0.01 to 10)")):
        monkeypatch.setattr(fit, "make", lambda method, n=n: Stub(n))
        res = fit_record(rec, method="lm")
        assert any(needle in w for w in res.warnings), res.warnings
        assert not any("outside" in w for w in res.warnings) or n < 0


def test_a_relaxing_hold_is_not_read_as_an_inverted_position():
    """A ramp to 5 mm and a long hold there while the force relaxes and the depth creeps 2 um: most
    loaded samples see the force fall as the depth grows, yet the position is not inverted."""
    ramp, hold = np.linspace(0.0, 0.005, 200), 0.005 + np.linspace(0.0, 2e-6, 10000)
    d = np.concatenate([ramp, hold])
    f = np.concatenate([1e3 * ramp**1.2, 1e3 * 0.005**1.2 * (0.6 + 0.4 * np.exp(-np.linspace(0, 5, 10000)))])
    t = np.arange(d.size) * 1e-2
    res = fit_record(Record(t, d, np.gradient(d, t), f, position_unit="mm"))
    assert res.inverted == {"force": False, "position": False}
    assert not any("invert" in w for w in res.warnings)


@pytest.mark.parametrize("series,needle", [
    ({"t": [], "d": [], "dd": [], "force": []}, "record t must be a 1-D array of samples, got shape (0,)"),
    ({"force": "nan at 5"}, "record force is not finite at sample 5"),
    ({"d": "one short"}, "record t, d, dd, force differ in length (400, 399, 400, 400)"),
    ({"d": "two rows"}, "record d must be a 1-D array of samples, got shape (2, 400)"),
    ({"t": ["a"] * 400}, "record t must be an array of numbers"),
    ({"d": "complex"}, "record d must be real numbers, not complex"),
    ({"t": "backwards"}, "record: time goes backwards at sample 200 (0.199 s then 0.1 s)"),
    ({"t": "repeats"}, "record: time stamp repeats at sample 200 (0.199 s)"),
    ({"t": "span 1e300"}, "record: the time stamps span 1e+300 s, more than"),
])
def test_a_record_built_in_python_is_checked_as_a_files_is(series, needle):
    t = np.arange(400) * 1e-3
    d = 0.002 + 0.01 * t
    good = {"t": t, "d": d, "dd": np.full(400, 0.01), "force": 300.0 * d**1.5}
    changed = {k: {"nan at 5": np.where(np.arange(400) == 5, np.nan, good[k]),
                   "one short": good[k][:-1], "two rows": np.stack([good[k], good[k]]),
                   "complex": good[k] + 1e-3j,
                   "backwards": np.where(np.arange(400) == 200, 0.1, good[k]),
                   "repeats": np.where(np.arange(400) == 200, good[k][199], good[k]),
                   "span 1e300": np.where(np.arange(400) == 399, 1e300, good[k])}[v]
               if isinstance(v, str) else v for k, v in series.items()}
    with pytest.raises(InputError, match=re.escape(needle)):
        Record(**{**good, **changed})


def test_records_to_concatenate_and_forces_beyond_any_contacts_are_refused_before_any_work():
    from huntcrossley.io import concatenate

    with pytest.raises(InputError, match="concatenate takes Records"):
        concatenate([1])
    t = np.arange(2000) * 1e-3
    d = 0.005 * (1 - np.cos(2 * np.pi * t)) / 2 - 0.001  # an approach out of contact, then contact
    force = 1e200 * np.maximum(d, 0) ** 1.5
    with pytest.raises(InputError, match=re.escape("forces reach 2.53e+196 N, beyond the 1e+09 N")):
        fit_record(Record(t, d, np.gradient(d, t), force), find_contact=True)  # the contact search too


def test_lengths_given_as_text_or_out_of_range_are_read_or_refused():
    t = np.arange(400) * 1e-3
    d = 0.002 + 0.01 * t + 0.001 * np.sin(30 * t)
    dd = 0.01 + 0.03 * np.cos(30 * t)
    rec = Record(t, d, dd, d**1.5 * (300.0 + 122.0 * dd))
    assert fit_record(rec, max_depth="5mm").K == pytest.approx(fit_record(rec, max_depth=0.005).K,
                                                               rel=1e-12)
    with pytest.raises(InputError, match=re.escape("unknown length unit 'in' in '5in'")):
        fit_record(rec, max_depth="5in")
    with pytest.raises(InputError, match="the reference depth must be a length from 1e-12 to 100 m"):
        fit_record(rec, reference_depth=1e300)


def test_load_refuses_an_option_it_does_not_take_and_a_path_that_is_not_one(tmp_path):
    from huntcrossley.io import Length, load

    path = tmp_path / "r.csv"
    path.write_text("time,depth,force\n" + "".join(f"{i * 1e-3},{1e-3 + i * 1e-5},{i * 0.01}\n"
                                                    for i in range(50)))
    assert len(load(path, position_unit="m").t) == 50
    with pytest.raises(InputError, match="load has no option 'positon_unit'"):
        load(path, positon_unit="mm")  # a typo would have read the depths in metres
    with pytest.raises(InputError, match="a path must be a file name, got None"):
        load(None)
    with pytest.raises(InputError, match="unknown length unit 'in'"):
        Length(5.0, "in")


def test_a_given_offset_a_little_wrong_is_named_where_it_biases_the_fit():
    """The surface 0.3 mm before the given zero on a 10 mm indentation: 3 % of the depth, no force
    before contact above 1 % of the peak, no odd n; yet the fit from the given zero puts n at 1.32
    (true 1.5) with an interval of +-0.001. The contact point found cuts the squared error far
    below 2.5 %, and the warning names the surface's position."""
    t, depth, rate, force = indentation(noise=0.002)
    result = fit_record(Record(t, depth - 0.0003, rate, force), contact_offset=0.0)
    assert not result.ci95["n"][0] <= N <= result.ci95["n"][1]  # the bias the warning is for
    named = [w for w in result.warnings if "give --contact-offset -0.0003" in w]
    assert len(named) == 1 and named[0].startswith("the depths look offset: the force sets in at the "
                                                   "position -0.0003")
    right = fit_record(Record(t, depth, rate, force), contact_offset=0.0)
    assert not [w for w in right.warnings if "--contact-offset" in w]


def test_files_whose_contact_points_differ_are_told_apart(tmp_path, capsys):
    """Two trials of one material whose surfaces lie at 3 mm and at 1 mm of their positions, fitted
    as one record without --contact-offset: one contact point cannot fit both, and the warning
    names each file's and the --contact-offset that sets them."""
    t, depth, _, force = indentation(noise=0.002)
    a = write(tmp_path / "a.csv", t, 1e3 * (depth + 0.003), force)
    b = write(tmp_path / "b.csv", t, 1e3 * (depth + 0.001), force)
    code, out, err = fit_cli(capsys, a, b)
    assert code == 0
    differ = [w for w in out["warnings"] if w.startswith("the files' contact points differ")]
    assert len(differ) == 1
    at = [float(x) for x in re.findall(r"\.csv at ([-\d.]+) mm", differ[0])]
    assert at == [pytest.approx(3.0, abs=0.01), pytest.approx(1.0, abs=0.01)]
    assert differ[0].endswith(f"--contact-offset {at[0]:.6g}mm,{at[1]:.6g}mm")
    code, out, _ = fit_cli(capsys, a, b, "--contact-offset", f"{at[0]:.6g},{at[1]:.6g}")
    assert code == 0 and not [w for w in out["warnings"] if "differ" in w]
    assert out["n"] == pytest.approx(N, abs=0.02)
    again = write(tmp_path / "c.csv", t, 1e3 * (depth + 0.003), force + 0.001)  # a's surface
    code, out, _ = fit_cli(capsys, a, again)
    assert code == 0 and not [w for w in out["warnings"] if "differ" in w]
