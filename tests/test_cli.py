"""The command line: output, JSON, and one-line errors with exit status 2."""

import argparse
import json
import resource
import subprocess
import sys
import time

import pytest

from huntcrossley.cli import build_parser, main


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
        ([], "the following arguments are required: COMMAND"),
        (["--nosuch", "chebyshev", "--json"], "unrecognized arguments: --nosuch (see"),
    ],
)
def test_bad_input_one_line_exit_2(args, needle):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("huntcrossley: error:") and needle in lines[0]
    assert "Traceback" not in r.stderr


def subcommands():
    """Every subcommand the parser has (argparse keeps them in its sub-parsers action)."""
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return list(action.choices)


def test_help_on_every_subcommand(capsys):
    names = subcommands()
    assert {"reproduce", "chebyshev", "figure", "compare", "guape", "teleop", "fit", "bench"} <= set(names)
    for sub in names:
        with pytest.raises(SystemExit) as done:
            main([sub, "--help"])
        assert done.value.code == 0
        assert capsys.readouterr().out.startswith(f"usage: huntcrossley {sub} ")


def test_a_command_builds_only_its_own_arguments():
    """The command line starts without NumPy (a sweep's workers start before anything heavy is
    imported), and a command that needs no estimator does not import them: the parser builds the
    arguments of the command being run only (others' help texts import the estimator registry)."""
    code = ("import sys\n"
            "import huntcrossley.cli\n"
            "print('numpy' in sys.modules)\n"
            "huntcrossley.cli.main(['chebyshev', '--json'])\n"
            "print('huntcrossley.estimators' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "False"
    assert json.loads("\n".join(lines[1:-1]))["theta"][0] == pytest.approx(4.0263, abs=5e-5)
    assert lines[-1] == "False"


def test_unknown_flags_point_to_the_subcommand_help(capsys):
    for sub in subcommands():
        assert main([sub, "--no-such-flag"]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("huntcrossley: error:"), lines
        assert f"(see 'huntcrossley {sub} --help')" in lines[0], lines


@pytest.mark.parametrize("args,needle", [
    (["compare", "--seed", "-1"], "argument --seed: must be at least 0, got -1"),
    (["compare", "--seed", "1.5"], "argument --seed: not a whole number"),
    (["compare", "--duration", "1e12"], "duration must be at most 1,000,000 samples (1000 s at 1000 Hz)"),
    (["guape", "--duration", "1e12"], "duration must be at most 1,000,000 samples"),
    (["teleop", "--duration", "1e12"], "duration must be at most 1,000,000 samples"),
    (["compare", "--noise-force", "1e300"], "argument --noise-force: must be at most 1e+06"),
    (["compare", "--noise-position", "1e300"], "argument --noise-position: must be at most 0.1"),
    (["compare", "--noise-velocity", "1e300"], "argument --noise-velocity: must be at most 10"),
    (["chebyshev", "--n-delta", "1e-300"], "overflow a float"),
    (["chebyshev", "--terms", "10000000"], "argument --terms: must be at most 499"),
    (["compare", "--methods", ","], "--methods names no method"),
    (["compare", "--methods", "lm,lm"], "lm given twice"),
    (["compare", "--methods", ",lm"], "--methods has an empty entry in ',lm'"),
    (["compare", "--methods", "lm,,ekf"], "--methods has an empty entry"),
    (["compare", "--methods", "lm,nope"], "unknown method(s) nope"),
])
def test_bad_values_refused_at_once_in_one_line(capsys, args, needle):
    start = time.monotonic()
    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("huntcrossley: error:") and needle in lines[0], lines
    assert time.monotonic() - start < 30
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss < 3 << 20  # KB: under 3 GB


def test_chebyshev_underflow_is_zeros_with_a_note(capsys):
    assert main(["chebyshev", "--n", "1e6"]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out and "theta = [0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000]" in out
    assert "below the float range" in out


def test_chebyshev_of_a_huge_stiffness_prints_short_numbers(capsys):
    assert main(["chebyshev", "--K", "1e308"]) == 0
    out = capsys.readouterr().out
    assert "theta = [1.3421e+306, 1.6105e+306, 2.3008e+305, 1.6374, 1.9649, 0.2807]" in out
    assert max(len(line) for line in out.splitlines()) < 200


@pytest.mark.parametrize("argv,taken", [
    (["compare", "--duration", "0.5", "--methods", "lm"], "figure3_linearised.png"),
    (["figure", "1"], "figure1_chebyshev.svg"),
    (["battery", "--cases", "paper", "--methods", "lm"], "battery.json"),
])
def test_an_output_name_taken_by_a_directory_is_refused_before_any_work(tmp_path, capsys, argv, taken):
    """The run, and every other file, came first and the refusal after (a completed compare
    lost its table; a figure's PNG was written without its SVG)."""
    (tmp_path / taken).mkdir()
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"huntcrossley: error: cannot write {tmp_path / taken}: a directory has that name"
    assert sorted(p.name for p in tmp_path.iterdir()) == [taken]


def test_a_refused_run_leaves_no_out_folder_behind(tmp_path, capsys):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    out = tmp_path / "figures" / "fit"
    assert main(["fit", str(empty), "--out", str(out)]) == 2
    assert "is empty" in capsys.readouterr().err
    assert not (tmp_path / "figures").exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    assert main(["fit", str(empty), "--out", str(kept)]) == 2
    assert kept.is_dir()  # the user's own folder stays
    assert main(["figure", "1", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["figure1_chebyshev.png", "figure1_chebyshev.svg"]
