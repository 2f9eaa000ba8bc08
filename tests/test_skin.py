"""Real skin indentations from an Aurora Scientific lever (data/skin, MIT licence): the DMC data
file read in SI units against an independent parse of its text, several records fitted as one
(each its own segment), and what the law cannot describe named with its evidence (issue #28)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.adequacy import _segments
from huntcrossley.cli import main
from huntcrossley.fit import fit_record
from huntcrossley.io import Length, concatenate, load

SKIN = Path(__file__).resolve().parents[1] / "data" / "skin"
TRIALS = [SKIN / f"skin_{force}mN.ddf" for force in (100, 250, 400, 600, 800, 900, 1000)]
#: the lever's resting length before the 400 mN pulse, read off the record (mm): the skin's surface
REST_400 = 1.28


def _volts(path):
    """The data rows of a DMC file as numbers, parsed here independently of the reader."""
    lines = path.read_text().splitlines()
    start = lines.index("Sample\tAI0\tAI1") + 1
    return np.array([[float(x) for x in line.split("\t")] for line in lines[start:] if line.strip()])


def test_a_dmc_file_is_read_in_si_units_from_its_own_calibration():
    rows = _volts(TRIALS[2])
    record = load(TRIALS[2])
    np.testing.assert_allclose(record.t, rows[:, 0] / 2000.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(record.d, rows[:, 1] * 1.0 * 1e-3, rtol=1e-15)  # 1 mm/V
    np.testing.assert_allclose(record.force, rows[:, 2] * 500.0 * 1e-3, rtol=1e-15)  # 500 mN/V
    assert record.position_unit == "mm" and record.rate_derived
    assert record.columns == {"time": "time (s)", "position": "AI0 (mm)", "force": "AI1 (mN)"}
    # a bare contact offset is in the length channel's unit
    shifted = load(TRIALS[2], contact_offset=Length(REST_400, None))
    np.testing.assert_allclose(shifted.d, record.d - REST_400 * 1e-3, rtol=0, atol=1e-15)


#: twelve samples of a slow ramp, in volts
ROWS = tuple(f"{i}\t{0.5 + 0.01 * i:.2f}\t{0.2 + 0.02 * i:.2f}" for i in range(12))


def _dmc(tmp_path, calibration, rows=ROWS, frequency="1000", data_line="Test Data in Volts:"):
    text = "\n".join(["DMCv5.3 Data File", f"Sample Frequency (Hz): {frequency}", "Calibration Data:",
                      *calibration, "Test Comments:", "", "Protocol Array:", "", data_line,
                      "", "Sample\tAI0\tAI1", *rows, ""])
    path = tmp_path / "trial.ddf"
    path.write_text(text)
    return path


def test_the_offset_is_subtracted_in_volts_before_the_scale(tmp_path):
    path = _dmc(tmp_path, ["Channel\tAI0\tAI1", "Units\tum\tN", "Scale (units/V)\t2000\t4",
                           "Offset (volts)\t0.1\t-0.05"])
    record = load(path)
    i = np.arange(12)
    np.testing.assert_allclose(record.d, (0.5 + 0.01 * i - 0.1) * 2000 * 1e-6, rtol=1e-12)
    np.testing.assert_allclose(record.force, (0.2 + 0.02 * i + 0.05) * 4, rtol=1e-12)
    np.testing.assert_allclose(record.t, i * 1e-3, rtol=0, atol=1e-15)


CAL = ["Channel\tAI0\tAI1", "Units\tmm\tmN", "Scale (units/V)\t1\t500", "Offset (volts)\t0\t0"]


@pytest.mark.parametrize("calibration, frequency, options, message", [
    (CAL[:2], "1000", {}, "without its Scale (units/V), Offset (volts) row(s)"),
    (["Channel\tAI0\tAI1", "Units\tmm\tmm", *CAL[2:]], "1000", {},
     "no channel in a force unit (N, kN, mN, uN) with a non-zero scale"),
    (["Channel\tAI0\tAI1", CAL[1], "Scale (units/V)\t1\t0", CAL[3]], "1000", {},
     "no channel in a force unit (N, kN, mN, uN) with a non-zero scale"),
    (["Channel\tAI0\tAI0", *CAL[1:]], "1000", {}, "channel 'AI0' is named twice"),
    (["Channel\tAI0\tAI1", CAL[1], "Scale (units/V)\t1\tinf", CAL[3]], "1000", {},
     "the Scale (units/V) row holds inf: must be finite"),
    (["Channel\tAI0\tAI1", CAL[1], "Scale (units/V)\t1\t1e308", "Offset (volts)\t0\t-2"], "1000", {},
     "channel 'AI1' scaled by 1e+308 mN/V overflows"),
    (CAL, "0", {}, "sample frequency 0 Hz: must be positive and at most 1e+09 Hz"),
    (CAL, "1e300", {}, "sample frequency 1e+300 Hz: must be positive and at most 1e+09 Hz"),
    (CAL, "fast", {}, "sample frequency 'fast' is not a number"),
    (CAL, "1000", {"time_col": "Sample"}, "its time is the sample number over the sample frequency"),
    (CAL, "1000", {"position_col": "AI1"}, "channel 'AI1' is in mN, not a position unit"),
])
def test_a_bad_dmc_file_is_refused_in_one_line(tmp_path, calibration, frequency, options, message):
    path = _dmc(tmp_path, calibration, frequency=frequency)
    with pytest.raises(InputError, match=re.escape(message)) as caught:
        load(path, **options)
    assert "\n" not in str(caught.value)


def test_a_dmc_file_without_its_data_line_is_refused(tmp_path):
    with pytest.raises(InputError, match="without its 'Test Data in Volts:' line"):
        load(_dmc(tmp_path, CAL, data_line="Samples follow"))


def test_a_dmc_file_with_trailing_tabs_and_a_leading_blank_line_reads(tmp_path):
    path = _dmc(tmp_path, [c + "\t" for c in CAL])
    path.write_text("\n" + path.read_text())
    record = load(path)
    np.testing.assert_allclose(record.force, (0.2 + 0.02 * np.arange(12)) * 500 * 1e-3, rtol=1e-12)


def test_records_concatenated_keep_their_own_segments_and_rates():
    records = [load(p) for p in TRIALS]
    whole = concatenate(records)
    assert len(whole.t) == sum(len(r.t) for r in records)
    assert np.all(np.diff(whole.t) > 0)
    segments = _segments(whole.t)
    assert [len(s) for s in segments] == [len(r.t) for r in records]
    np.testing.assert_array_equal(whole.dd, np.concatenate([r.dd for r in records]))
    assert whole.source == " + ".join(str(p) for p in TRIALS)
    with pytest.raises(InputError, match="no record"):
        concatenate([])


def test_one_trial_alone_identifies_b():
    result = fit_record(load(TRIALS[2], contact_offset=Length(REST_400, None)))
    assert result.identifiable == {"K": True, "B": True, "n": True}
    lo, hi = result.ci95["B"]
    assert 0 < lo < result.B < hi


def test_the_seven_trials_fitted_as_one_name_what_the_law_misses():
    result = fit_record(concatenate([load(p) for p in TRIALS]))
    effects = {f["effect"]: f for f in result.adequacy}
    assert effects.keys() & {"rate dependence", "hysteresis beyond the law", "creep", "relaxation",
                             "creep and relaxation"}, list(effects)
    for finding in effects.values():
        assert re.search(r"\d", finding["evidence"]) and finding["suggestion"]


def test_fit_cli_takes_several_files(capsys):
    assert main(["fit", *map(str, TRIALS[:2]), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["files"] == [str(p) for p in TRIALS[:2]]
    assert out["file"] == f"{TRIALS[0]} + {TRIALS[1]}"
    assert out["adequacy"]
    assert main(["fit", str(TRIALS[0]), str(SKIN / "no-such.ddf")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_fit_cli_takes_a_contact_offset_per_file(capsys):
    rests = (0.918, 1.201)  # the two trials' resting lengths (mm), as benchmarks/skin_fits.py finds them
    assert main(["fit", *map(str, TRIALS[:2]), "--contact-offset", ",".join(map(str, rests)),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    both = concatenate([load(path, contact_offset=Length(rest, None))
                        for path, rest in zip(TRIALS[:2], rests, strict=True)])
    expected = fit_record(both)
    assert out["samples_used"] == expected.samples_used
    assert out["n"] == pytest.approx(expected.n, rel=1e-12)
    assert main(["fit", *map(str, TRIALS[:3]), "--contact-offset", "1,2"]) == 2
    err = capsys.readouterr().err
    assert "--contact-offset gives 2 lengths for 3 files" in err and err.count("\n") == 1


def _csv(path, unit, step, scale=1.0):
    """A small ramp-and-back indentation in ``unit``, one sample every ``step`` s."""
    t = np.arange(400) * step
    d = 0.002 * np.sin(np.pi * t / t[-1]) / scale
    force = 1000.0 * (d * scale) ** 1.5
    rows = "\n".join(f"{a:.9g},{b:.9g},{c:.9g}" for a, b, c in zip(t, d, force, strict=True))
    path.write_text(f"time (s),position ({unit}),force (N)\n{rows}\n")
    return str(path)


@pytest.mark.parametrize("make, args, message", [
    (lambda tmp: [str(TRIALS[0]), str(TRIALS[0])], [], "a file is given twice"),
    (lambda tmp: [_csv(tmp / "a.csv", "mm", 1e-3, 1e-3), _csv(tmp / "b.csv", "m", 1e-3)],
     ["--max-depth", "1"], "the files' positions are in m and mm: give --max-depth with its unit"),
    (lambda tmp: [_csv(tmp / "a.csv", "m", 1e-3), _csv(tmp / "b.csv", "m", 2e-2)], [],
     "the records are sampled at different rates"),
    (lambda tmp: [str(TRIALS[0]), _csv(tmp / "c.csv", "m", 1e-3)], ["--force-col", "AI1"],
     "c.csv: no column 'AI1'"),
])
def test_fit_cli_refuses_files_that_cannot_be_one_record(tmp_path, capsys, make, args, message):
    assert main(["fit", *make(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
