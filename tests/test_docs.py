"""The README's and the docs' Python examples run, and print what they say they print.

Every ```python block of README.md and docs/*.md is a doctest (``>>>`` lines and their output);
a block that is not is a failure here, so that no example can go stale unseen.
"""

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def blocks():
    for page in PAGES:
        text = page.read_text()
        for match in FENCE.finditer(text):
            line = text[: match.start()].count("\n") + 2
            yield pytest.param(page, line, match.group(1), id=f"{page.name}:{line}")


def test_the_pages_have_examples():
    assert sum(1 for _ in blocks()) >= 3


@pytest.mark.parametrize("page,line,code", list(blocks()))
def test_example(page, line, code):
    assert ">>>" in code, f"{page.name}:{line}: a python block that is not a doctest"
    parser = doctest.DocTestParser()
    test = parser.get_doctest(code, {}, f"{page.name}:{line}", str(page), line - 1)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report = []
    runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
