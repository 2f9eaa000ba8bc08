"""Outputs are never lost: atomic writes, a killed writer, a full disk, --out that is a file."""

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from huntcrossley import InputError
from huntcrossley._files import atomic_path, output_dir, replace_dir, write_text
from huntcrossley.cli import main

PHANTOM = str(Path(__file__).resolve().parents[1] / "data" / "phantoms" / "EF30_0T_A1.csv")


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_atomic_write_replaces_whole_and_keeps_the_mode(tmp_path):
    target = tmp_path / "a.txt"
    write_text(target, "old")
    write_text(target, "new content")
    assert target.read_text() == "new content"
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask
    assert leftovers(tmp_path) == []


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.txt"
    write_text(target, "old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert target.read_text() == "old" and leftovers(tmp_path) == []


def test_a_full_disk_is_an_input_error_naming_the_file(tmp_path):
    target = tmp_path / "a.txt"
    write_text(target, "old")
    with pytest.raises(InputError, match=r"cannot write .*a\.txt: No space left on device"):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert target.read_text() == "old" and leftovers(tmp_path) == []


WRITER = textwrap.dedent("""
    import sys, time
    from huntcrossley._files import atomic_path
    with atomic_path(sys.argv[1]) as tmp:
        with open(tmp, "w") as fh:
            for i in range(1000):
                fh.write("new line %d\\n" % i)
                fh.flush()
                time.sleep(0.01)
""")


def test_a_writer_killed_midway_leaves_the_old_file_whole(tmp_path):
    target = tmp_path / "report.html"
    target.write_text("the previous report\n")
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(target)])
    try:
        deadline = time.monotonic() + 30
        while not leftovers(tmp_path) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert leftovers(tmp_path), "the writer never started"
        time.sleep(0.2)  # well inside the write
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert target.read_text() == "the previous report\n"


def test_output_dir_refuses_files_and_creates_directories(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file, not a directory"):
        output_dir(tmp_path / "file")
    with pytest.raises(InputError, match="a part of the path is a file"):
        output_dir(tmp_path / "file" / "sub")
    made = output_dir(tmp_path / "new" / "deeper")
    assert made.is_dir()
    for empty in ("", "  "):  # Path("") is the working directory: figures written there by a slip
        with pytest.raises(InputError, match="--out is empty; give a directory"):
            output_dir(empty)


def test_replace_dir_swaps_whole(tmp_path):
    old, new = tmp_path / "figures", tmp_path / "fresh"
    old.mkdir()
    (old / "stale.png").write_text("old run")
    new.mkdir()
    (new / "fig.png").write_text("new run")
    replace_dir(new, old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures"]
    assert sorted(p.name for p in old.iterdir()) == ["fig.png"]


@pytest.mark.parametrize("command", [
    ["figure", "1"], ["compare", "--duration", "0.05", "--methods", "lm"], ["guape"], ["teleop"],
    ["fit", PHANTOM], ["reproduce", "--quick"],
])
def test_out_naming_a_file_is_refused_before_any_work(tmp_path, capsys, command):
    existing = tmp_path / "results"
    existing.write_text("keep me")
    start = time.monotonic()
    assert main([*command, "--out", str(existing)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"huntcrossley: error: --out {existing} is a file, not a directory"]
    assert existing.read_text() == "keep me"
    assert time.monotonic() - start < 5  # refused before running anything


def test_a_full_disk_while_saving_a_figure_keeps_the_old_figure(tmp_path, capsys, monkeypatch):
    assert main(["figure", "1", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    from matplotlib.figure import Figure

    def full(self, fname, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG truncated")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Figure, "savefig", full)
    assert main(["figure", "1", "--out", str(tmp_path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], lines
    assert lines[0].startswith("huntcrossley: error: cannot write ")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_full_disk_on_the_second_format_keeps_both_old_figures(tmp_path, capsys, monkeypatch):
    """The PNG is written, the SVG fails: neither is replaced (a run's figures replace the
    previous run's as a whole), and no temporary is left."""
    assert main(["figure", "1", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    from matplotlib.figure import Figure

    savefig = Figure.savefig

    def full_on_svg(self, fname, **kwargs):
        if kwargs.get("format") == "svg":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        kwargs["dpi"] = 30  # unlike the old PNG's bytes
        return savefig(self, fname, **kwargs)

    monkeypatch.setattr(Figure, "savefig", full_on_svg)
    assert main(["figure", "1", "--out", str(tmp_path)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert leftovers(tmp_path) == []


def test_sigterm_stops_the_command_as_ctrl_c_does_and_leaves_no_temporary(tmp_path):
    """``huntcrossley figure 1`` sent SIGTERM while it writes its figure: it ends with status 143,
    saying so, the temporary removed and the old file kept."""
    target = tmp_path / "figure1_chebyshev.png"
    target.write_bytes(b"old")
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        import huntcrossley.cli as cli
        from huntcrossley._files import atomic_path
        from huntcrossley.report import figures

        def save(fig, out_dir, stem, formats=("png", "svg")):
            with atomic_path({str(target)!r}) as tmp:
                tmp.write_bytes(b"new, half written")
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(30)

        figures.save = save
        sys.argv = ["huntcrossley", "figure", "1", "--out", {str(tmp_path)!r}]
        cli.entry_point()
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 143, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "huntcrossley: terminated"
    assert target.read_bytes() == b"old" and leftovers(tmp_path) == []


def test_a_command_that_stops_on_sigterm_itself_exits_143_not_130(monkeypatch):
    """sweep, reproduce and the live commands catch the interrupt to write what they have and
    return 130; after SIGTERM the command's status is 143."""
    import huntcrossley.cli as cli
    import huntcrossley.cli.sweep as sweep_cli

    monkeypatch.setattr(sweep_cli, "cmd_sweep", lambda args: 130)
    assert main(["sweep", "spec.toml", "--store", "s"]) == 130  # Ctrl-C
    monkeypatch.setattr(cli, "_TERMINATED", [signal.SIGTERM])
    assert main(["sweep", "spec.toml", "--store", "s"]) == 143
