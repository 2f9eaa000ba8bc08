"""tools/refresh_docs.py: the docs' generated blocks match their commands, and a stale one is named."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "refresh_docs.py"
CHEBYSHEV = "huntcrossley chebyshev --K 300 --B 122 --n 1.5 --terms 3 --n-delta 20"


def refresh(*args):
    return subprocess.run([sys.executable, str(TOOL), *map(str, args)], capture_output=True,
                          text=True, timeout=1800)


def copy_pages(tmp_path):
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    return tmp_path


def test_every_cheap_block_is_current():
    r = refresh("--check")
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"\b0 block\(s\) stale \(\d+ slow not checked", r.stdout), r.stdout


def test_the_blocks_are_marked():
    r = refresh("--list")
    assert r.returncode == 0, r.stderr
    listed = r.stdout.splitlines()
    expected = (("README.md", "cheap", CHEBYSHEV), ("README.md", "slow", "huntcrossley bench"),
                ("docs/estimators.md", "cheap", "huntcrossley compare"),
                ("docs/estimators.md", "cheap", "huntcrossley compare --noise-force 0 "
                 "--noise-position 0 --noise-velocity 0"),
                ("docs/teleoperation.md", "cheap", "huntcrossley teleop"),
                ("docs/teleoperation.md", "cheap", "python benchmarks/teleop_findings.py"),
                ("docs/teleoperation.md", "slow", "python benchmarks/teleop_findings.py --estimators"),
                ("docs/sweeps.md", "slow", "python benchmarks/sweep_scaling.py --spec "
                 "examples/table1_monte_carlo.toml"))
    for where, kind, command in expected:
        assert any(line.startswith(where + ":") and line.endswith(f": {kind}: {command}")
                   for line in listed), (where, command)


#: a number in scientific notation with at least two significant digits: a measured one (round
#: ones, 1e-5 or 1e6, are settings and targets)
MEASURED = re.compile(r"(?<![\w.])(\d\.\d+)e([-+]?\d+)\b")
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[-+]?\d+)?\b")


def _prose_and_blocks(text):
    """The page's prose (outside fences) and the numbers of its generated blocks."""
    blocks = re.findall(r"^<!-- generated[^\n]*-->\n(.*?)^<!-- end generated -->$", text, re.M | re.S)
    prose = re.sub(r"^<!-- generated[^\n]*-->\n.*?^<!-- end generated -->$", "", text, flags=re.M | re.S)
    prose = re.sub(r"^```.*?^```$", "", prose, flags=re.M | re.S)
    return prose, [float(x) for b in blocks for x in NUMBER.findall(b)]


#: numbers in prose that are settings, levels or the paper's, not measurements (page -> values
#: as written)
SETTINGS = {"docs/battery.md": {"3.8e5"},  # the opensim-like material's K
            # the RLS forgetting; an interval's level; "converged"'s relative width
            "docs/estimators.md": {"0.999", "99.9", "10"},
            "docs/paper-notes.md": {"0.999"},  # Quad Poly's forgetting
            "docs/sweeps.md": {"97.5"},  # a percentile
            # the paper's basis range over its peak depth (teleop/scale.py: L_paper / d_paper)
            "docs/teleoperation.md": {"2.15"}}
#: a decimal number with two or more significant digits, not part of a longer token (a version,
#: an address, a file name, scientific notation, a hyphenated name): negative ones and the upper
#: ends of ranges (``1.30-1.31``) too
DECIMAL = re.compile(r"(?<![\w./])(?<![A-Za-z_]-)(-?\d+\.\d+)(?![\w.]*[/\\])(?![\d.]|e[-+]?\d)", re.I)


def test_the_docs_quote_measured_numbers_from_generated_blocks():
    """Every measured number the README's and the docs' prose quotes (scientific notation, two or
    more significant digits) is one of a generated block's, on any page, as rounded."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    shown = []
    for page in pages:
        shown += _prose_and_blocks(page.read_text(encoding="utf-8"))[1]
    quoted = []
    for page in pages:
        prose = _prose_and_blocks(page.read_text(encoding="utf-8"))[0]
        name = page.relative_to(ROOT).as_posix()
        quoted += [(name, m, e) for m, e in MEASURED.findall(prose)
                   if f"{m}e{e}" not in SETTINGS.get(name, ())]
    assert any(name == "README.md" for name, _, _ in quoted), (
        "the README quotes no measured number: the pattern no longer matches")
    unmatched = []
    for name, mantissa, exponent in quoted:
        digits = len(mantissa) - 2
        value = f"{mantissa}e{exponent}"
        if not any(f"{y:.{digits}e}" == f"{float(value):.{digits}e}" for y in shown):
            unmatched.append(f"{name}: {value}")
    assert not unmatched, f"quoted in prose, shown by no generated block: {unmatched}"


def _quoted_beside_blocks(pattern, skip, shown_as):
    """Over the README's and the docs' prose outside inline code: how many numbers ``pattern``
    finds that ``skip(page, text)`` does not pass over, and ``"page: text"`` of those that
    ``shown_as(text, shown)`` finds in no generated block (``shown``: every block's numbers)."""
    pages = [(p.relative_to(ROOT).as_posix(), _prose_and_blocks(p.read_text(encoding="utf-8")))
             for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]]
    shown = [y for _, (_, numbers) in pages for y in numbers]
    unmatched, checked = [], 0
    for name, (prose, _) in pages:
        for text in pattern.findall(re.sub(r"`[^`]*`", "", prose)):
            if skip(name, text):
                continue
            checked += 1
            if not shown_as(text, shown):
                unmatched.append(f"{name}: {text}")
    return checked, unmatched


def test_the_docs_quote_measured_decimals_from_generated_blocks():
    """Every decimal number (two or more significant digits) in the README's and the docs' prose,
    outside inline code (commands, settings), is one of a generated block's, on any page, as
    rounded, or a setting listed in :data:`SETTINGS`."""
    def shown_as(text, shown):
        places, value = len(text.split(".")[1]), float(text)
        # a negative one may be quoted as a fall ("K -6.2 %" of a block's "6.2 lower")
        return any(round(y, places) in (value, abs(value)) for y in shown)

    checked, unmatched = _quoted_beside_blocks(
        DECIMAL, lambda name, text: (len(text.lstrip("-").replace(".", "").lstrip("0")) < 2
                                     or text in SETTINGS.get(name, ())), shown_as)
    assert checked > 20, "the pattern no longer matches the docs' decimals"
    assert not unmatched, f"quoted in prose, shown by no generated block: {unmatched}"


#: a percentage (``27 %``, ``-6.2 %``, ``+-10 %``), not part of a longer token
PERCENT = re.compile(r"(?<![\w.\-/+])(?:\+-)?([-+]?\d+(?:\.\d+)?)\s?%")


def test_the_docs_quote_measured_percentages_from_generated_blocks():
    """Every percentage with two or more significant digits in the README's and the docs' prose,
    outside inline code, is one of a generated block's numbers (as a percentage or a fraction),
    on any page, as rounded, or a setting listed in :data:`SETTINGS`."""
    def shown_as(text, shown):
        places, value = (len(text.split(".")[1]) if "." in text else 0), float(text)
        return any(round(y, places) == value or round(100.0 * y, places) == value for y in shown)

    checked, unmatched = _quoted_beside_blocks(
        PERCENT, lambda name, text: (len(text.lstrip("+-").replace(".", "").lstrip("0")) < 2
                                     or text.lstrip("+") in SETTINGS.get(name, ())), shown_as)
    assert checked > 20, "the pattern no longer matches the docs' percentages"
    assert not unmatched, f"quoted in prose, shown by no generated block: {[u + ' %' for u in unmatched]}"


#: whole numbers of two or more digits the prose may state without a block: exit codes, limits,
#: a benchmark's seed counts, the wire format's byte offsets and sizes, ports, a record's own
#: speeds, and the references' years, volumes and pages
WHOLE_SETTINGS = {
    "README.md": {"130", "143", "16"},
    "docs/conversions.md": {"1975", "1990", "112", "369", "2011", "357", "2004", "209", "1882", "156",
                            "1965", "11"},
    # the stride's cap; the depths of the n refit; the spike screen's window; the diverged rule's
    # factor (an error 10 times the force: a prediction off by a factor of 11)
    "docs/estimators.md": {"16", "64", "11"},
    # limits (the row limit in minutes at 1 kHz too) and a recording's own speeds
    "docs/fitting.md": {"65,536", "2,000,000", "33", "15", "79"},
    # the battery's shallow-fast case moves at 12 and 21 Hz
    "docs/battery.md": {"21"},
    "docs/live.md": {"130", "268", "264", "4096", "248", "9001", "16", "64", "28", "48", "23", "240", "499"},
    "docs/paper-notes.md": {"16"},
    # examples/teleop_map.toml's point count (5 x 4 x 4 x 3)
    "docs/sweeps.md": {"130", "143", "128", "16", "53", "240"},
    "docs/teleoperation.md": {"3600", "7200", "65,536", "16", "64", "499"},
}
#: a whole number of two or more digits (``1,000,000`` too), not part of a decimal, a longer
#: token, a percentage or scientific notation
WHOLE = re.compile(r"(?<![\w.\-/,+])(\d{1,3}(?:,\d{3})+|\d{2,})(?![\w.]*[/\\])(?![\d.,]\d|e[-+]?\d|%)",
                   re.I)


def test_the_docs_quote_measured_whole_numbers_from_generated_blocks():
    """Every whole number of two or more digits in the prose, outside inline code, is one a
    generated block shows, or one of :data:`WHOLE_SETTINGS` (a measurement typed into prose, a
    count of runs or a time, goes stale). A two-digit setting that some block happens to show
    passes unlisted: the check catches a count that no block shows, not every setting."""
    checked, unmatched = _quoted_beside_blocks(
        WHOLE, lambda name, text: text in WHOLE_SETTINGS.get(name, ()),
        lambda text, shown: float(text.replace(",", "")) in shown)
    assert checked > 200, "the pattern no longer matches the docs' whole numbers"
    assert not unmatched, f"quoted in prose, shown by no generated block: {unmatched}"


def test_a_number_changed_by_hand_is_stale_and_refreshed_back(tmp_path):
    root = copy_pages(tmp_path)
    readme = root / "README.md"
    text = readme.read_text()
    # the projection's alpha_0 of the paper's material, as section II's closed form gives it
    assert "alpha_0 = 4.02634 N" in text
    readme.write_text(text.replace("alpha_0 = 4.02634 N", "alpha_0 = 4.02635 N"))
    line = text[:text.index(f"<!-- generated: {CHEBYSHEV} -->")].count("\n") + 1
    r = refresh("--check", "--root", root, "--only", "chebyshev")
    assert r.returncode == 1, r.stdout + r.stderr
    assert f"README.md:{line}: stale: {CHEBYSHEV}" in r.stdout
    assert "4.02635" in readme.read_text()  # --check writes nothing
    r = refresh("--root", root, "--only", "chebyshev")
    assert r.returncode == 0 and f"README.md:{line}: rewritten" in r.stdout, r.stdout + r.stderr
    assert readme.read_text() == text
    assert refresh("--check", "--root", root, "--only", "chebyshev").returncode == 0


def test_a_marker_without_its_end_is_refused(tmp_path):
    root = copy_pages(tmp_path)
    page = root / "docs" / "estimators.md"
    page.write_text(page.read_text().replace("<!-- end generated -->", "", 1))
    r = refresh("--check", "--root", root, "--only", "chebyshev")
    assert r.returncode == 2
    assert r.stderr.startswith("refresh_docs.py: error: estimators.md:") and "lacks its pair" in r.stderr


def test_a_failing_command_is_an_error(tmp_path):
    root = copy_pages(tmp_path)
    readme = root / "README.md"
    readme.write_text(readme.read_text().replace(f"<!-- generated: {CHEBYSHEV} -->",
                                                 "<!-- generated: huntcrossley chebyshev --K -1 -->"))
    r = refresh("--check", "--root", root, "--only=--K -1")
    assert r.returncode == 2 and "exited 2" in r.stderr, r.stderr


def test_a_command_ending_in_2_to_1_shows_its_standard_error_too(tmp_path):
    """``2>&1`` merges the command's standard error into its block, as a terminal shows the two,
    all but the package's one-time compiling notice; without it only standard output is shown."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import refresh_docs
    finally:
        sys.path.pop(0)
    from huntcrossley._compile import NOTICE

    assert NOTICE.startswith(refresh_docs.COMPILING)
    script = tmp_path / "talk.py"
    script.write_text("import sys\nprint('out')\nprint(sys.argv[1], file=sys.stderr)\nprint('after')\n")
    root = tmp_path / "root"
    (root / "docs").mkdir(parents=True)
    merged, plain = f"python {script} warned 2>&1", f"python {script} warned"
    notice = f"python {script} '{NOTICE}' 2>&1"
    block = "<!-- generated: {} -->\n```text\n```\n<!-- end generated -->\n\n"
    (root / "README.md").write_text("".join(block.format(c) for c in (merged, plain, notice)))
    r = refresh("--root", root)
    assert r.returncode == 0, r.stdout + r.stderr
    blocks = re.findall(r"```text\n(.*?)```", (root / "README.md").read_text(), re.S)
    assert blocks == ["out\nwarned\nafter\n", "out\nafter\n", "out\nafter\n"]
