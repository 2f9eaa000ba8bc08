"""`huntcrossley convert`: restitution to damping and back, Hertz constants, the equivalent modulus,
the relations' table; one-line errors with exit status 2."""

import json
import math
import subprocess
import sys

import pytest
from scipy.special import lambertw

from huntcrossley.cli import main


def closed_form(a):
    return float((1.0 + lambertw(-(1.0 + a) * math.exp(-(1.0 + a)), 0).real) / a)


def convert(capsys, *args):
    code = main(["convert", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_restitution_gives_b_and_what_each_relation_delivers(capsys):
    code, out, _ = convert(capsys, "restitution", "--K", "2e4", "--n", "1.5", "--restitution", "0.8",
                           "--impact-speed", "0.5", "--json")
    assert code == 0
    result = json.loads(out)
    assert closed_form(result["B"] * 0.5 / 2e4) == pytest.approx(0.8, abs=1e-9)
    rows = result["relations"]
    assert rows["hunt-crossley"]["B"] == pytest.approx(1.5 * 0.2 * 2e4 / 0.5, rel=1e-12)
    assert rows["gonthier"]["a"] == pytest.approx((1 - 0.64) / 0.8, rel=1e-12)
    for name, row in rows.items():
        assert row["delivers"] == pytest.approx(closed_form(row["a"]), abs=1e-9), name
    code, text, _ = convert(capsys, "restitution", "--K", "2e4", "--n", "1.5", "--restitution", "0.8",
                            "--impact-speed", "0.5", "--relation", "flores")
    assert code == 0 and f"B = {1.6 * 0.2 / 0.8 * 2e4 / 0.5:.6g} N s/m^2.5" in text
    assert "lankarani-nikravesh" in text and "delivers e" in text


def test_restitution_of_a_given_b(capsys):
    code, out, _ = convert(capsys, "restitution", "--K", "2e4", "--n", "1.5", "--B", "4e4",
                           "--impact-speed", "0.5", "--json")
    assert code == 0 and round(json.loads(out)["restitution"], 6) == 0.593624


def test_hertz_sphere_and_punch(capsys):
    E, nu, R = 5e6, 0.48, 0.01
    code, out, _ = convert(capsys, "hertz", "--youngs-modulus", str(E), "--poisson-ratio", str(nu),
                           "--radius", str(R), "--json")
    result = json.loads(out)
    assert code == 0 and result["n"] == 1.5 and result["B"] == 0.0
    assert result["K"] == pytest.approx(4 / 3 * E / (1 - nu**2) * math.sqrt(R), rel=1e-12)
    code, out, _ = convert(capsys, "hertz", "--youngs-modulus", str(E), "--poisson-ratio", str(nu),
                           "--radius", str(R), "--other-radius", "0.03", "--restitution", "0.8",
                           "--impact-speed", "1.2", "--json")
    result = json.loads(out)
    R_star = 1 / (1 / R + 1 / 0.03)
    assert result["K"] == pytest.approx(4 / 3 * E / (1 - nu**2) * math.sqrt(R_star), rel=1e-12)
    assert closed_form(result["B"] * 1.2 / result["K"]) == pytest.approx(0.8, abs=1e-9)
    code, out, _ = convert(capsys, "hertz", "--youngs-modulus", str(E), "--poisson-ratio", str(nu),
                           "--radius", "0.002", "--geometry", "flat-punch", "--json")
    result = json.loads(out)
    assert result["n"] == 1.0 and result["K"] == pytest.approx(2 * E / (1 - nu**2) * 0.002, rel=1e-12)


def test_modulus_inverts_a_fitted_k(capsys):
    K, n, R, d, nu = 1.4e4, 1.1, 0.01, 0.003, 0.49
    code, out, _ = convert(capsys, "modulus", "--K", str(K), "--n", str(n), "--radius", str(R),
                           "--depth", str(d), "--poisson-ratio", str(nu), "--json")
    result = json.loads(out)
    assert code == 0
    assert 4 / 3 * result["contact_modulus"] * math.sqrt(R) * d**1.5 == pytest.approx(K * d**n, rel=1e-12)
    assert result["youngs_modulus"] == pytest.approx(result["contact_modulus"] * (1 - nu**2), rel=1e-12)


def test_the_table_holds_the_issues_numbers(capsys):
    code, out, _ = convert(capsys, "restitution-table", "--targets", "0.5,0.8", "--json")
    rows = json.loads(out)["rows"]
    assert code == 0 and [r["target"] for r in rows] == [0.5, 0.8]
    half = rows[0]
    assert [round(half[r]["delivers"], 3) for r in ("hunt-crossley", "lankarani-nikravesh", "gonthier",
                                                     "flores")] == [0.663, 0.725, 0.488, 0.470]
    code, text, _ = convert(capsys, "restitution-table")
    row = "0.5 | 1.4328 | 0.7500, 0.663 | 0.5625, 0.725 | 1.6000, 0.470 | 1.5000, 0.488"
    assert code == 0 and row in text


def test_extreme_restitutions_print_significant_figures(capsys):
    # a tiny target: the exact a and Gonthier's are 1/e, Flores' 8 / (5 e), each delivering e ~ 1 / a
    code, text, _ = convert(capsys, "restitution-table", "--targets", "1e-300,1")
    rows = text.splitlines()[2:]
    assert code == 0 and max(len(line) for line in rows) < 120, text
    assert rows[0] == (f"1e-300 | 1e+300 | 1.5000, {closed_form(1.5):.3f} | 0.7500, {closed_form(0.75):.3f}"
                       " | 1.6e+300, 6.25e-301 | 1e+300, 1e-300")
    assert rows[1] == "1 | 0.0000 | 0.0000, 1.000 | 0.0000, 1.000 | 0.0000, 1.000 | 0.0000, 1.000"
    code, text, _ = convert(capsys, "restitution", "--K", "1", "--n", "1.5", "--B", "1e300",
                            "--impact-speed", "1")
    assert code == 0 and "restitution 1e-300 (exact" in text  # e ~ 1 / a, not 0.000000


def test_a_relation_whose_b_is_beyond_the_float_range_is_said(capsys):
    # e = 1e-300: the exact a is 1e300, B = a K / v0 = 1e-100; Hunt and Crossley's a = 1.5 gives 1.5e-400
    args = ["restitution", "--K", "1e-300", "--n", "1.5", "--restitution", "1e-300", "--impact-speed",
            "1e100"]
    code, out, _ = convert(capsys, *args, "--json")
    result = json.loads(out)
    assert code == 0 and result["B"] == pytest.approx(1e-100, rel=1e-12)
    row = result["relations"]["hunt-crossley"]
    assert row["B"] is None and "B is beyond the float range (about 1.5e-400" in row["B_error"]
    assert result["relations"]["flores"]["B"] == pytest.approx(1.6e-100, rel=1e-12)
    code, text, _ = convert(capsys, *args)
    assert code == 0 and "out of range" in text.splitlines()[3]  # the hunt-crossley row


@pytest.mark.parametrize("args,needle", [
    (["restitution", "--K", "2e4", "--n", "1.5", "--restitution", "1.2", "--impact-speed", "0.5"],
     "a restitution must be in (0, 1], got 1.2"),
    (["restitution", "--K", "2e4", "--n", "1.5", "--restitution", "0", "--impact-speed", "0.5"],
     "a restitution must be in (0, 1], got 0"),
    (["restitution", "--K", "2e4", "--n", "1.5", "--restitution", "0.8"], "needs --impact-speed"),
    (["restitution", "--K", "2e4", "--n", "1.5", "--impact-speed", "0.5"], "--restitution (gives B) or --B"),
    (["restitution", "--K", "-1", "--n", "1.5", "--restitution", "0.8", "--impact-speed", "0.5"],
     "must be positive"),
    (["modulus", "--K", "1", "--n", "1.5", "--radius", "1", "--relation", "flores"],
     "--relation does not apply to convert modulus"),
    (["modulus", "--K", "1e4", "--n", "1.2", "--radius", "0.01"], "give a reference depth"),
    (["hertz", "--youngs-modulus", "5e6", "--poisson-ratio", "0.7", "--radius", "0.01"],
     "must be in (-1, 0.5]"),
    (["hertz", "--youngs-modulus", "5e6", "--poisson-ratio", "0.3", "--radius", "0.01", "--restitution",
      "0.5"], "together"),
    (["nothing"], "invalid choice"),
    (["modulus", "--K", "13811.5", "--n", "10", "--radius", "1e-3", "--depth", "1e300"],
     "the equivalent modulus E* is beyond the float range (about 3.28e+2555 Pa"),
    (["modulus", "--K", "1e-300", "--n", "1.5", "--radius", "1e300", "--poisson-ratio", "0.5"],
     "the equivalent modulus E* is beyond the float range (about 7.5e-451 Pa"),  # 0.75 K / sqrt(R)
    (["restitution", "--K", "1e300", "--n", "1.5", "--restitution", "0.8", "--impact-speed", "1e-300"],
     "B is beyond the float range (about 3.73e+599"),  # a = 0.373146 at 0.8
    (["restitution", "--K", "1e300", "--n", "1.5", "--restitution", "0.8", "--impact-speed", "1e-300",
      "--json"], "B is beyond the float range (about 3.73e+599"),
    (["restitution", "--K", "1e-300", "--n", "1.5", "--restitution", "0.8", "--impact-speed", "1e300"],
     "B is beyond the float range (about 3.73e-601"),
    (["restitution", "--K", "1e300", "--n", "1.5", "--B", "1e-300", "--impact-speed", "1e-300"],
     "a = B v0 / K is beyond the float range (about 1e-900"),
    (["hertz", "--youngs-modulus", "1e-300", "--poisson-ratio", "0", "--radius", "1e-300"],
     "K is beyond the float range (about 1.33e-450 N/m^1.5"),
])
def test_bad_values_one_line_exit_2(capsys, args, needle):
    code, out, err = convert(capsys, *args)
    lines = err.strip().splitlines()
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith("huntcrossley: error:") and needle in lines[0], err


def test_the_parser_stays_numpy_free():
    code = ("import sys\nfrom huntcrossley.cli import build_parser\n"
            "build_parser('convert').parse_args(['convert', 'restitution-table'])\n"
            "print('numpy' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
