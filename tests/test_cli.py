"""The command line: output, JSON, and one-line errors with exit status 2."""

import json
import subprocess
import sys

import pytest

from huntcrossley.cli import main


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "huntcrossley.cli", *args], capture_output=True, text=True
    )


def test_chebyshev_json(capsys):
    assert main(["chebyshev", "--K", "300", "--B", "122", "--n", "1.5", "--terms", "3",
                 "--n-delta", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["terms"] == 3 and out["n_delta"] == 20 and out["L_delta"] == pytest.approx(0.1)
    assert out["theta"] == pytest.approx([4.0263, 4.8316, 0.6902, 1.6374, 1.9649, 0.2807], abs=5e-5)
    assert out["alpha"] == out["theta"][:3] and out["beta"] == out["theta"][3:]


def test_chebyshev_l_delta_equivalent(capsys):
    main(["chebyshev", "--L-delta", "0.1", "--json"])
    assert json.loads(capsys.readouterr().out)["n_delta"] == pytest.approx(20)


def test_figure_1_files(tmp_path, capsys):
    assert main(["figure", "1", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    assert {p.rsplit(".", 1)[1] for p in printed} == {"png", "svg"}
    for p in printed:
        with open(p, "rb") as fh:
            head = fh.read(8)
        assert head.startswith(b"\x89PNG") or b"<?xml" in head or head.startswith(b"<svg")


@pytest.mark.parametrize(
    "args,needle",
    [
        (["chebyshev", "--terms", "0"], "--terms"),
        (["chebyshev", "--n", "0"], "--n"),
        (["chebyshev", "--n", "-1.5"], "--n"),
        (["chebyshev", "--K", "-3"], "--K"),
        (["chebyshev", "--B", "-3"], "--B"),
        (["chebyshev", "--L-delta", "0"], "--L-delta"),
        (["chebyshev", "--K", "nan"], "--K"),
        (["chebyshev", "--B", "inf"], "--B"),
        (["chebyshev", "--L-delta", "0.1", "--n-delta", "20"], "not both"),
        (["nosuchcommand"], "invalid choice"),
        (["figure", "9"], "figure 9"),
    ],
)
def test_bad_input_one_line_exit_2(args, needle):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("huntcrossley: error:") and needle in lines[0]
    assert "Traceback" not in r.stderr


def test_help_on_every_subcommand():
    for sub in ["chebyshev", "figure"]:
        r = run(sub, "--help")
        assert r.returncode == 0 and "usage:" in r.stdout
