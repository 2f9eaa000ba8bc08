"""Model adequacy: on Hunt-Crossley records with noise the checks stay quiet (in at most 5 % of
them), on viscoelastic records at two rates they name rate dependence or relaxation (in at least
95 %); fit's JSON field and warnings; the fit figure's panels and axes; the real phantoms."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from huntcrossley.cli import main
from huntcrossley.fit import fit_record
from huntcrossley.io import load

sys.path.insert(0, str(Path(__file__).parent))
from adequacy_records import HC_MOTIONS, VE_MOTIONS, creep_record, hc_record, ve_record, write_csv  # noqa: E402

PHANTOMS = Path(__file__).resolve().parents[1] / "data" / "phantoms"
HC_RECORDS, VE_RECORDS = 40, 20


def test_hunt_crossley_records_fire_no_check_in_more_than_5_percent():
    flagged = {}
    motions = set()
    for seed in range(HC_RECORDS):
        record, (_, _, _, motion) = hc_record(seed)
        motions.add(motion)
        found = fit_record(record).adequacy
        if found:
            flagged[seed] = [f["effect"] for f in found]
    assert motions == set(HC_MOTIONS)
    assert len(flagged) <= 0.05 * HC_RECORDS, flagged


def test_viscoelastic_records_at_two_rates_name_rate_dependence_or_relaxation():
    missed = {}
    for seed in range(VE_RECORDS):
        record, (_, _, _, motion) = ve_record(seed)
        assert motion in VE_MOTIONS
        effects = [f["effect"] for f in fit_record(record).adequacy]
        if not any(e == "rate dependence" or "relaxation" in e or "creep" in e for e in effects):
            missed[seed] = effects
    assert len(missed) <= 0.05 * VE_RECORDS, missed


def test_findings_carry_their_evidence_in_numbers():
    res = fit_record(ve_record(1)[0])  # a standard linear solid with holds
    effects = {f["effect"]: f for f in res.adequacy}
    assert "rate dependence" in effects and "relaxation" in effects
    rate = effects["rate dependence"]["evidence"]
    assert "K and B refitted per rate band" in rate and "+/-" in rate and "p " in rate
    hold = effects["relaxation"]["evidence"]
    assert "during the hold at" in hold and " N while the law's goes " in hold
    assert "viscoelastic" in effects["relaxation"]["suggestion"]
    assert "separately" in effects["rate dependence"]["suggestion"]


def test_a_depth_band_finding_names_a_trend_only_where_the_bands_follow_one():
    """A standard linear solid whose spring has one n: its depth bands' n go up and down (2.1, 2.4,
    1.5), which is no strain softening, and beside its rate dependence and relaxation the finding
    says it may follow from them."""
    import re

    res = fit_record(ve_record(1)[0])
    effects = {f["effect"]: f for f in res.adequacy}
    band = [e for e in effects if e in ("strain stiffening", "strain softening", "depth dependence")]
    assert len(band) == 1
    ns = [float(v) for v in re.findall(r"n = ([0-9.]+) \+/-", effects[band[0]]["evidence"])]
    steps = np.sign(np.diff(ns))
    expected = ("strain stiffening" if (steps > 0).all() else "strain softening" if (steps < 0).all()
                else "depth dependence")
    assert band[0] == expected == "depth dependence", (band, ns)
    assert "may follow from the rate dependence and relaxation found" in effects[band[0]]["evidence"]
    assert "viscoelasticity first" in effects[band[0]]["suggestion"]


def test_json_adequacy_is_empty_when_the_law_fits_and_names_the_effects_when_not(tmp_path, capsys):
    good = write_csv(hc_record(3)[0], tmp_path / "hc.csv")
    assert main(["fit", good, "--contact-offset", "0", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["adequacy"] == [] and "warning" not in captured.err
    bad = write_csv(ve_record(0)[0], tmp_path / "ve.csv")
    assert main(["fit", bad, "--contact-offset", "0", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["adequacy"], out["warnings"]
    for finding in out["adequacy"]:
        assert set(finding) == {"effect", "evidence", "suggestion"}
        assert all(isinstance(v, str) and v for v in finding.values())
        head = f"the law does not fit: {finding['effect']}:"
        line = next(w for w in captured.err.splitlines() if head in w)
        assert line.startswith("huntcrossley: warning:") and "; try: " in line
    # the poor-fit warning names what the law misses instead of a generic hint
    poor = next(w for w in out["warnings"] if w.startswith("poor fit"))
    assert "narrower depth range" not in poor and "rate dependence" in poor


def test_the_fits_own_offset_finding_is_restated_not_repeated(tmp_path, capsys):
    from test_fit_conventions import indentation, write

    t, depth, _, force = indentation()
    path = write(tmp_path / "offset.csv", t, 1e3 * (depth + 0.003), force)  # surface at 3 mm
    assert main(["fit", path, "--contact-offset", "0", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    offset = [f for f in out["adequacy"] if f["effect"] == "contact offset"]
    assert len(offset) == 1 and "--contact-offset" in offset[0]["evidence"]
    assert sum("--contact-offset" in line for line in captured.err.splitlines()) == 1


def test_the_phantoms_fit_within_5_mm_and_stiffen_beyond():
    for grade in (10, 30, 50):
        record = load(PHANTOMS / f"EF{grade}_0T_A1.csv")
        assert fit_record(record, max_depth=0.005).adequacy == []
        found = {f["effect"]: f for f in fit_record(record, max_depth=0.020).adequacy}
        assert "strain stiffening" in found, found
        assert "n and K refitted per depth band" in found["strain stiffening"]["evidence"]


def test_fit_figure_against_time_with_branches_apart():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from huntcrossley.report.figures import figure_fit

    res = fit_record(ve_record(0)[0])
    fig = figure_fit(res)
    try:
        ft, rt, fd, rd = fig.axes
        labels_time = (ft.get_ylabel(), rt.get_ylabel(), rt.get_xlabel())
        labels_depth = (fd.get_ylabel(), rd.get_ylabel(), rd.get_xlabel())
        assert labels_time == ("force (N)", "residual (N)", "time (s)")
        assert labels_depth == ("force (N)", "residual (N)", "depth (mm)")
        assert "against time" in ft.get_title() and "loading and unloading" in fd.get_title()
        labels = [line.get_label() for line in fd.get_lines()]
        assert {"loading: law", "unloading: law"} <= set(labels)
        assert any(label.startswith("loading: measured") for label in labels)
        assert any(label.startswith("unloading: measured") for label in labels)
        # each branch's law is drawn stroke by stroke: monotone in depth between breaks (no zigzag)
        for line in fd.get_lines():
            if not line.get_label().endswith(": law"):
                continue
            x = np.asarray(line.get_xdata(), dtype=float)
            for stroke in np.split(x, np.flatnonzero(np.isnan(x))):
                steps = np.diff(stroke[np.isfinite(stroke)])
                assert np.all(steps >= 0) or np.all(steps <= 0)
        # the time view holds the whole record in time order, the measured force and the law
        t_data = np.asarray(ft.get_lines()[0].get_xdata(), dtype=float)
        assert len(t_data) == res.samples_used and np.all(np.diff(t_data) > 0)
        assert "the law misses" in fig.get_suptitle()
    finally:
        plt.close(fig)
    from test_figure_labels import problems

    assert problems(figure_fit(res)) == []  # every axis with numbers names its unit



def test_an_online_estimate_is_judged_by_the_laws_own_fit():
    for seed in range(5):
        assert fit_record(hc_record(seed)[0], method="lm").adequacy == []
    effects = [f["effect"] for f in fit_record(ve_record(0)[0], method="lm").adequacy]
    assert "rate dependence" in effects


def test_depths_all_in_contact_are_not_called_contactless():
    """A record whose depths are all in contact (from a tenth of the deepest) was told its depths
    hold no contact and given a --contact-offset, in 8 of 40 of these records."""
    for seed in (9, 14, 22, 28):
        res = fit_record(hc_record(seed)[0])
        assert not any("--contact-offset" in w for w in res.warnings), res.warnings


def test_creep_at_a_held_force_is_named_only_where_the_law_does_not_creep_so():
    for seed in range(3):
        assert fit_record(creep_record(False, seed)).adequacy == []
        found = {f["effect"]: f for f in fit_record(creep_record(True, seed)).adequacy}
        assert "creep" in found, list(found)
        assert "at a steady force of about" in found["creep"]["evidence"]
        assert "the depth creeps" in found["creep"]["evidence"]


def test_a_kelvin_voigt_record_names_its_damper_and_a_hunt_crossley_one_does_not():
    """F = 300 d + 5 dd (a spring and a damper, whose force jumps with the rate), pressed 1-10 mm
    at 1 Hz with a 5 Hz ripple: the fit names the damper not scaled by depth, with c at the
    5 N s/m it was made with; the same press on the law, F = d^1.5 (300 + 30 dd), does not."""
    import re

    from huntcrossley.io import Record

    t = np.arange(0, 6.0, 1e-3)
    depth = 0.0045 * (1 - np.cos(2 * np.pi * t)) + 0.0005 * np.sin(2 * np.pi * 5 * t) + 0.001
    rate = np.gradient(depth, t)
    rng = np.random.default_rng(7)
    kelvin_voigt = np.maximum(300.0 * depth + 5.0 * rate, 0.0)
    res = fit_record(Record(t, depth, rate, kelvin_voigt + rng.normal(0, 0.002, t.size)))
    found = {a["effect"]: a for a in res.adequacy}
    assert "damping not scaled by depth" in found, list(found)
    c = float(re.search(r"takes c = ([\d.e+-]+) N s/m", found["damping not scaled by depth"]["evidence"])
              .group(1))
    assert c == pytest.approx(5.0, rel=0.05)
    # named first, the law's other misses (the band fits, the residuals' order) qualified by it
    assert res.adequacy[0]["effect"] == "damping not scaled by depth"
    assert all(a["evidence"].endswith("this may follow from the damper not scaled by depth found")
               for a in res.adequacy[1:])
    law = depth**1.5 * (300.0 + 30.0 * rate)
    res = fit_record(Record(t, depth, rate, law + rng.normal(0, 0.002 * law.max(), t.size)))
    assert "damping not scaled by depth" not in {a["effect"] for a in res.adequacy}


def test_an_adhesive_record_names_adhesion_and_a_force_offset_is_told_from_it():
    """0.5 s in free air, then the law pressed 0.2-9.2 mm at 1 Hz and pulled by 0.15 N e^(-d / 1 mm)
    as the depth falls (an adhesive surface): adhesion is named, with the generator's least force
    (to the noise's extremes), and the force in free air reading zero. Without the free air the
    finding names adhesion or an offset; the same law without the pull names nothing, nor with
    low-passed noise of 5 % of its RMS force (a filtered load cell: its excursions go both ways);
    with an offset of -0.1 N the force offset is named, at the offset's value; a Kelvin-Voigt
    record, whose damper pulls as the depth falls, names its damper, not adhesion."""
    import re

    from scipy.signal import butter, filtfilt

    from huntcrossley.io import Record

    t = np.arange(0, 6.5, 1e-3)
    pressed = t >= 0.5
    depth = np.where(pressed, 0.0045 * (1 - np.cos(2 * np.pi * (t - 0.5))) + 0.0002, -0.001 + 0.002 * t)
    rate = np.gradient(depth, t)
    rng = np.random.default_rng(3)
    law = np.where(pressed, np.abs(depth) ** 1.5 * (3000.0 + 300.0 * rate), 0.0).clip(0.0)
    pull = np.where(pressed & (rate < 0), 0.15 * np.exp(-np.abs(depth) / 0.001), 0.0)
    sigma = 0.003

    def effects(force, keep=slice(None)):
        record = Record(t[keep] - t[keep][0], depth[keep], rate[keep], force[keep])
        return {a["effect"]: a for a in fit_record(record).adequacy}

    adhesive = law - pull + rng.normal(0, sigma, t.size)
    found = effects(adhesive)
    assert "adhesion" in found, list(found)
    evidence = found["adhesion"]["evidence"]
    least = float(re.search(r"the force reaches ([-\d.e+]+) N", evidence).group(1))
    assert (law - pull)[pressed].min() - 6 * sigma <= least <= (law - pull)[pressed].min() + sigma
    assert "no offset" in evidence and "adhesive contact model" in found["adhesion"]["suggestion"]
    assert "adhesion or a force offset" in effects(adhesive, pressed)  # nothing out of contact
    assert not [e for e in effects(law + rng.normal(0, sigma, t.size)) if "adhesion" in e or "offset" in e]
    b, a = butter(2, 20.0 / 500.0)
    coloured = filtfilt(b, a, rng.normal(0, 1, t.size))
    coloured *= 0.05 * np.sqrt(np.mean(law[pressed] ** 2)) / coloured.std()
    assert not [e for e in effects(law + coloured, pressed) if "adhesion" in e or "offset" in e]
    offset_force = law - 0.1 + rng.normal(0, sigma, t.size)
    offset = effects(offset_force)
    from huntcrossley.adequacy import diagnose

    res = fit_record(Record(t, depth, rate, offset_force))  # the force alone judged, as for an untrusted rate
    alone = diagnose(res, res.t, rate_trusted=False, free_force=offset_force[~pressed])
    assert "force offset" in [a["effect"] for a in alone]
    assert list(offset)[0] == "force offset" and "adhesion" not in offset, list(offset)
    assert all("may follow from the force offset" in a["evidence"] for a in list(offset.values())[1:])
    read = float(re.search(r"the force reads ([-\d.e+]+) N", offset["force offset"]["evidence"]).group(1))
    assert read == pytest.approx(-0.1, abs=3 * sigma / np.sqrt(500) + 5e-4)
    kelvin_voigt = np.where(pressed, 300.0 * depth + 5.0 * rate, 0.0)  # its damper pulls on unloading
    damped = effects(kelvin_voigt + rng.normal(0, 0.002, t.size), pressed)
    assert "damping not scaled by depth" in damped, list(damped)
    assert not [e for e in damped if "adhesion" in e], list(damped)


def test_a_positive_force_offset_is_told_from_force_before_the_surface():
    """The same free air and pressing as above, the force reading 0.1 N high throughout (a load cell
    not zeroed): the offset is named first, at its value, with the --force-offset that zeroes it,
    and the depths are not blamed; fitted again with it, K and n are the generator's within their
    intervals. Force before the surface (the surface 0.5 mm shallower than the depths' 0, the
    force rising toward it from nothing, 0 farther out) is not an offset: the contact point is."""
    import re

    from huntcrossley.io import Record

    t = np.arange(0, 6.5, 1e-3)
    pressed = t >= 0.5
    depth = np.where(pressed, 0.0045 * (1 - np.cos(2 * np.pi * (t - 0.5))) + 0.0002, -0.001 + 0.002 * t)
    rate = np.gradient(depth, t)
    rng = np.random.default_rng(5)
    sigma = 0.003
    law = np.where(pressed, np.abs(depth) ** 1.5 * (3000.0 + 300.0 * rate), 0.0).clip(0.0)
    record = Record(t, depth, rate, law + 0.1 + rng.normal(0, sigma, t.size))
    res = fit_record(record)
    first = res.adequacy[0]
    assert first["effect"] == "force offset", [a["effect"] for a in res.adequacy]
    read = float(re.search(r"the force reads ([-\d.e+]+) N", first["evidence"]).group(1))
    assert read == pytest.approx(0.1, abs=3 * sigma / np.sqrt(500) + 5e-4)
    assert f"--force-offset {read:.4g}N" in first["suggestion"]
    assert not [w for w in res.warnings if "--contact-offset" in w], res.warnings
    zeroed = fit_record(record, force_offset=read)
    assert zeroed.force_offset == read and zeroed.as_dict()["force_offset"] == read
    assert "force offset" not in [a["effect"] for a in zeroed.adequacy]
    for name, true in (("K", 3000.0), ("n", 1.5)):
        low, high = zeroed.ci95[name]
        assert low <= true <= high, (name, zeroed.ci95[name])
    shallower = depth + 0.0005  # the force sets in 0.5 mm before the depths' 0
    early = np.where(shallower > 0, np.abs(shallower) ** 1.5 * (3000.0 + 300.0 * rate), 0.0).clip(0.0)
    res = fit_record(Record(t, depth, rate, early + rng.normal(0, sigma, t.size)))
    assert "force offset" not in [a["effect"] for a in res.adequacy]
    assert [w for w in res.warnings if "--contact-offset" in w], res.warnings


def test_a_small_force_offset_is_named_and_force_before_the_surface_is_not_one():
    """The paper's material pressed 0-40 mm at 1 Hz from 2 mm of free air, 0.01 N of noise: an
    offset of 0.02 N, under 2 % of the RMS force, still biases K beyond its interval (K about 273
    or 333 where the law's is 300) and is named, at its value; depths counted from 3 mm below the
    surface, the force rising toward it out of contact, are not taken for an offset."""
    import re

    from huntcrossley.io import Record

    t = np.arange(0, 3.0, 1e-3)
    depth = 0.02 * (1 - np.cos(2 * np.pi * t)) - 0.002
    rate = 0.02 * 2 * np.pi * np.sin(2 * np.pi * t)
    law = np.where(depth > 0, np.abs(depth) ** 1.5 * (300.0 + 122.0 * rate), 0.0).clip(0.0)
    noise = np.random.default_rng(0).normal(0, 0.01, t.size)
    for offset in (0.02, -0.02):
        res = fit_record(Record(t, depth, rate, law + noise + offset))
        found = {a["effect"]: a for a in res.adequacy}
        assert "force offset" in found, list(found)
        read = float(re.search(r"the force reads ([-\d.e+]+) N", found["force offset"]["evidence"]).group(1))
        assert read == pytest.approx(offset, abs=0.003)
        assert "zeroed, the law's" in found["force offset"]["evidence"]
    shallow = depth + 0.003  # the surface 3 mm before the depths' 0
    early = np.where(shallow > 0, np.abs(shallow) ** 1.5 * (300.0 + 122.0 * rate), 0.0).clip(0.0)
    res = fit_record(Record(t, depth, rate, early + noise))
    assert "force offset" not in [a["effect"] for a in res.adequacy]
