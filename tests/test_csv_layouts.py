"""Recordings as other tools write them: a units row under the header (Instron, ZwickRoell,
LabVIEW), a separator ending each data row (MATLAB's fprintf), space-separated columns and a ``#``
header (numpy's savetxt), quoted names after ``, ``, force and position logged per axis (F/T
sensors, Gazebo, flattened ROS messages), rostopic's nanosecond ``%time``, and a record that never
leaves contact. Each is read to the numbers written, or refused in one line naming the option."""

import json

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.fit import fit_record
from huntcrossley.io import read_csv

K, B, N = 2000.0, 15000.0, 1.5


def record(seconds=2.0):
    """1 kHz, depth 0.1-3.1 mm (from 0.5 mm above the surface: it leaves contact), the law's force
    with 1.5 mN of noise."""
    rng = np.random.default_rng(0)
    t = np.arange(0, seconds, 1e-3)
    depth = 0.0013 + 0.0018 * np.sin(2 * np.pi * 3 * t)
    rate = 0.0018 * 2 * np.pi * 3 * np.cos(2 * np.pi * 3 * t)
    force = np.where(depth > 0, np.abs(depth) ** N * (K + B * rate), 0.0).clip(0.0)
    return t, depth, force + rng.normal(0, 0.0015, t.size)


def write(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def rows(*columns, sep=",", end=""):
    return [sep.join(repr(float(v)) for v in row) + end for row in zip(*columns, strict=True)]


def covers(result):
    for name, true in (("K", K), ("n", N)):
        low, high = result.ci95[name]
        assert low <= true <= high, (name, result.ci95[name])


@pytest.mark.parametrize("units", ["s,mm,N", "(s),(mm),(N)", "[s];[mm];[N]"])
def test_a_units_row_under_the_header_gives_the_columns_units(tmp_path, units):
    t, depth, force = record()
    sep = ";" if ";" in units else ","
    path = write(tmp_path / "units.csv", ["Results Table 1", "", sep.join(("Time", "Position", "Force")),
                                          units, *rows(t, depth * 1e3, force, sep=sep)])
    r = read_csv(path)
    assert r.position_unit == "mm" and r.columns["position"] == "Position (mm)"
    np.testing.assert_allclose(r.d, depth, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.force, force, rtol=1e-12, atol=1e-15)
    covers(fit_record(r))


def test_a_units_row_in_ms_and_mN_and_one_that_contradicts_its_header(tmp_path):
    t, depth, force = record()
    path = write(tmp_path / "ms.csv", ['"Time","Compressive extension","Compressive load"', '"ms","mm","mN"',
                                       *rows(t * 1e3, depth * 1e3, force * 1e3)])
    r = read_csv(path)  # Bluehill's compression names found too
    np.testing.assert_allclose(r.t, t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.force, force, rtol=1e-12, atol=1e-15)
    path = write(tmp_path / "both.csv", ["Time (s),Depth (mm),Force (N)", "s,m,N",
                                         *rows(t, depth * 1e3, force)])
    with pytest.raises(InputError, match="'Depth \\(mm\\)' names its unit, and the units row under the "
                                         "header says 'm'"):
        read_csv(path)


def test_a_separator_ending_each_data_row_a_space_separated_file_and_savetxt_headers(tmp_path):
    t, depth, force = record()
    layouts = {
        "trailing.csv": ["time,depth,force", *rows(t, depth, force, end=",")],
        "spaces.txt": ["# t depth force", *rows(t, depth, force, sep=" ")],
        "aligned.txt": ["  t      depth     force", *["  ".join(f"{v:>24.17g}" for v in row)
                                                    for row in zip(t, depth, force, strict=True)]],
        "savetxt.csv": ["# t,depth,force", *rows(t, depth, force)],
        "quoted.csv": ['"Time (s)", "Depth (m)", "Force (N)"', *rows(t, depth, force, sep=", ")],
    }
    for name, lines in layouts.items():
        r = read_csv(write(tmp_path / name, lines))
        np.testing.assert_allclose(r.t, t, rtol=1e-12, atol=1e-15, err_msg=name)
        np.testing.assert_allclose(r.d, depth, rtol=1e-12, atol=1e-15, err_msg=name)
        np.testing.assert_allclose(r.force, force, rtol=1e-12, atol=1e-15, err_msg=name)
    # a space-separated free-text preamble is no header: the header below it is found
    r = read_csv(write(tmp_path / "preamble.txt", ["operator John Smith", "test run five", "t depth force",
                                                   *rows(t, depth, force, sep=" ")]))
    assert r.columns == {"time": "t", "position": "depth", "force": "force"}


@pytest.mark.parametrize("names", [("force_x", "force_y", "force_z"),
                                   ("Force X (N)", "Force Y (N)", "Force Z (N)"),
                                   ("field.wrench.force.x", "field.wrench.force.y", "field.wrench.force.z")])
def test_a_force_logged_per_axis_is_not_guessed(tmp_path, capsys, names):
    t, depth, force = record()
    crosstalk = 0.05 * force + 0.002
    path = write(tmp_path / "axes.csv", [",".join(("time", *names, "depth")),
                                         *rows(t, crosstalk, -crosstalk, force, depth)])
    assert main(["fit", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "could each be the force" in err[0] and "--force-col" in err[0], err
    code = main(["fit", path, "--force-col", names[2], "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["columns"]["force"] == names[2]
    assert abs(out["n"] - N) < 0.01 and out["K"] == pytest.approx(K, rel=0.02)


def test_a_position_logged_per_axis_is_not_guessed_and_the_columns_are_printed(tmp_path, capsys):
    t, depth, force = record()
    path = write(tmp_path / "pose.csv", ["time,position_x,position_y,position_z,fz",
                                         *rows(t, 0.4 + 0 * t, 0.1 + 0 * t, depth, force)])
    assert main(["fit", path]) == 2
    assert "could each be the position" in capsys.readouterr().err
    assert main(["fit", path, "--position-col", "position_z"]) == 0
    assert "  columns: time 'time', position 'position_z', force 'fz'" in capsys.readouterr().out


def test_rostopics_time_is_nanoseconds_since_the_epoch(tmp_path):
    t, depth, force = record(0.8)  # a tap shorter than a second, read as seconds, gave B x 1e9
    stamp = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    lines = ["%time,field.header.seq,field.header.stamp,field.wrench.force.z,field.pose.position.z",
             *[f"{s + 137},{i},{s},{float(f)!r},{float(d)!r}"
               for i, (s, f, d) in enumerate(zip(stamp, force, depth, strict=True))]]
    path = write(tmp_path / "echo.csv", lines)
    assert read_csv(path).columns == {"time": "field.header.stamp", "position": "field.pose.position.z",
                                      "force": "field.wrench.force.z"}  # found by their fields' names
    for time_col in ("%time", "field.header.stamp"):
        r = read_csv(path, time_col=time_col)
        np.testing.assert_allclose(r.t - r.t[0], t, atol=5e-7)
        res = fit_record(r)
        assert not [w for w in res.warnings if "--time-unit" in w], res.warnings
        low, high = res.ci95["B"]
        assert low <= B <= high


def test_a_record_that_never_leaves_contact_has_no_contact_point(tmp_path, capsys):
    t = np.arange(0, 2.0, 1e-3)
    depth = 0.002 + 0.001 * np.sin(2 * np.pi * 5 * t)  # 1-3 mm: always pressed
    rate = 0.001 * 2 * np.pi * 5 * np.cos(2 * np.pi * 5 * t)
    force = depth**N * (K + B * rate) + np.random.default_rng(1).normal(0, 0.0015, t.size)
    height = write(tmp_path / "height.csv", ["time,site_z,touch", *rows(t, 0.05 - depth, force)])
    # logged as a height falling into the sample, the surface at 0.05 m: inverted, its depths hold no
    # contact, and the record cannot say where the surface is (it gave the shallowest sample's)
    assert main(["fit", height, "--position-col", "site_z", "--force-col", "touch"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "never leaves contact" in err[0] and "--contact-offset" in err[0], err
    assert main(["fit", height, "--position-col", "site_z", "--force-col", "touch", "--invert-position",
                 "--contact-offset", "0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["n"] - N) < 0.01
    depth_csv = write(tmp_path / "depth.csv", ["time,depth,force", *rows(t, depth, force)])
    assert main(["fit", depth_csv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["contact_point"] is None


@pytest.mark.parametrize("seconds,nanoseconds", [("header.stamp.sec", "header.stamp.nanosec"),
                                                 ("field.header.stamp.secs", "field.header.stamp.nsecs")])
def test_a_ros_stamp_in_whole_seconds_and_nanoseconds_is_one_time(tmp_path, seconds, nanoseconds):
    t, depth, force = record()
    stamp = 1_700_000_000 + t
    whole = np.floor(stamp).astype(np.int64)
    nano = np.round((stamp - whole) * 1e9).astype(np.int64)
    lines = [f"{seconds},{nanoseconds},wrench.force.z,pose.position.z",
             *[f"{s},{ns},{float(f)!r},{float(d)!r}" for s, ns, f, d in zip(whole, nano, force, depth,
                                                                             strict=True)]]
    r = read_csv(write(tmp_path / "ros2.csv", lines))
    assert r.columns["time"] == seconds
    np.testing.assert_allclose(r.t - r.t[0], t - t[0], atol=1e-6)
    covers(fit_record(r))


def test_a_merged_log_with_empty_cells_is_refused_saying_why(tmp_path):
    t, depth, force = record()
    lines = ["__time,/ft/wrench/force/z,/tool/pose/position/z"]
    for i, (a, f, d) in enumerate(zip(t, force, depth, strict=True)):  # the pose at half the rate
        lines.append(f"{float(a)!r},{float(f)!r}," + (repr(float(d)) if i % 2 == 0 else ""))
    with pytest.raises(InputError, match=r"line 3, column '/tool/pose/position/z': empty \(a log merged "
                                         r"from streams sampled apart"):
        read_csv(write(tmp_path / "merged.csv", lines), position_col="/tool/pose/position/z",
                 force_col="/ft/wrench/force/z")


def test_a_ramp_and_hold_from_the_surface_is_not_taken_for_a_preload():
    """A 0.5 s ramp from the surface to 4 mm, then a 29.5 s hold: most samples hold, yet the
    shallowest by depth carry nothing; a sine about a 2 mm preload carries a fifth of its peak there."""
    from huntcrossley.fit_contact import PRELOADED, preload

    t = np.arange(0, 30.0, 1e-3)
    held = np.where(t < 0.5, 0.004 * t / 0.5, 0.004)
    assert preload(held, 300.0 * held**1.5) < 0.01
    sine = 0.002 + 0.001 * np.sin(2 * np.pi * 5 * t[:2000])
    share = preload(sine, 2000.0 * sine**1.5)
    assert share == pytest.approx((1 / 3) ** 1.5, rel=0.1) and share > PRELOADED


def test_the_reviewed_corners_of_the_layouts(tmp_path):
    t, depth, force = record()
    data = rows(t, depth * 1e3, force)
    # a units row of fewer cells, and one spelling a unit its header names otherwise (sec for s)
    r = read_csv(write(tmp_path / "fewer.csv", ["Time,Position,Force", "s,mm", *data]))
    assert r.columns["position"] == "Position (mm)" and r.columns["force"] == "Force"
    r = read_csv(write(tmp_path / "sec.csv", ["Time (s),Position,Force (N)", "sec,mm,N", *data]))
    np.testing.assert_allclose(r.t, t, rtol=1e-12, atol=1e-15)
    # spaces with a decimal comma; savetxt's header lines holding commas above space-separated data
    spaced = [" ".join(f"{v:.12g}".replace(".", ",") for v in row)
              for row in zip(t, depth, force, strict=True)]
    r = read_csv(write(tmp_path / "comma.txt", ["t depth force", *spaced]))
    np.testing.assert_allclose(r.d, depth, rtol=1e-10, atol=1e-15)
    r = read_csv(write(tmp_path / "notes.txt", ["# gel, 1 Hz", "# rig A, probe 5 mm", "# t depth force",
                                                *rows(t, depth, force, sep=" ")]))
    assert r.columns == {"time": "t", "position": "depth", "force": "force"}
    # a set-point beside a measurement, found by the same name: the user says which
    path = write(tmp_path / "cmd.csv", ["time,field.desired.force.z,field.actual.force.z,depth",
                                        *rows(t, force * 0 + 1.0, force, depth)])
    with pytest.raises(InputError, match="could each be the force: give --force-col"):
        read_csv(path)
    assert read_csv(path, force_col="field.actual.force.z").columns["force"] == "field.actual.force.z"
