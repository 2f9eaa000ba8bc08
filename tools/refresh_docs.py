"""Regenerate the blocks of README.md and docs/*.md that show a command's output.

A generated block is marked in the Markdown source::

    <!-- generated: huntcrossley chebyshev --K 300 --B 122 --n 1.5 -->
    ```text
    (the command's standard output, exactly)
    ```
    <!-- end generated -->

``<!-- generated slow: COMMAND -->`` marks a block whose command takes minutes or measures the
machine (benchmarks): it is refreshed with ``--slow``, before a release, and not checked in CI.

Usage::

    python tools/refresh_docs.py            # rerun the cheap blocks' commands, rewrite the blocks
    python tools/refresh_docs.py --slow     # every block, the slow ones too
    python tools/refresh_docs.py --check    # exit 1 naming each stale cheap block; write nothing
    python tools/refresh_docs.py --list     # the blocks, one a line
    python tools/refresh_docs.py --only compare   # only the blocks whose command says so

A command is ``huntcrossley ARGS`` (run as ``python -m huntcrossley.cli ARGS`` with this
checkout's ``src`` first on the path) or ``python ARGS`` (this interpreter); it runs in the
repository's top directory, and only its standard output goes into the block (and its standard
error too, as a terminal shows the two, for a command that ends in ``2>&1``). ``--root DIR``
reads and writes the pages of another copy of the tree (the commands still run here). Exit
status: 0 done or up to date, 1 stale blocks (``--check``), 2 a bad marker or a failed command.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the pages that may hold generated blocks, relative to the root
PAGES = ("README.md", "docs/*.md")
BLOCK = re.compile(r"^<!-- generated(?P<slow> slow)?: (?P<command>.+?) -->\n(?P<body>.*?)"
                   r"^<!-- end generated -->$", re.M | re.S)
OPENERS = re.compile(r"^<!-- (generated|end generated)\b.*$", re.M)
#: seconds one command may take (a slow benchmark takes a few minutes)
TIMEOUT = 1800
#: how the package's one-time notice that it is compiling its kernels begins (``_compile.NOTICE``)
COMPILING = "huntcrossley: compiling the kernels on first use"


class Failure(Exception):
    """A bad marker or a command that failed: exit status 2."""


@dataclass
class Block:
    page: Path
    line: int
    command: str
    slow: bool
    body: str
    span: tuple

    def where(self, root):
        return f"{self.page.relative_to(root)}:{self.line}"


def pages(root):
    out = []
    for pattern in PAGES:
        out += sorted(root.glob(pattern))
    return out


def blocks(page):
    """The generated blocks of ``page``; a marker without its end (or the reverse) is a Failure."""
    text = page.read_text(encoding="utf-8")
    found = []
    for m in BLOCK.finditer(text):
        found.append(Block(page, text[:m.start()].count("\n") + 1, m.group("command").strip(),
                           bool(m.group("slow")), m.group("body"), m.span("body")))
    markers = len(OPENERS.findall(text))
    if markers != 2 * len(found):
        raise Failure(f"{page.name}: {markers} generated-block markers, {len(found)} complete "
                      "blocks: a marker lacks its pair")
    return found


def argv(command):
    """The argument vector that runs ``command`` here."""
    words = shlex.split(command)
    if words and words[0] == "huntcrossley":
        return [sys.executable, "-m", "huntcrossley.cli", *words[1:]]
    if words and words[0] == "python":
        return [sys.executable, *words[1:]]
    raise Failure(f"generated block command {command!r}: must start with 'huntcrossley' or 'python'")


#: a command ending so shows its standard error too, merged as a terminal shows it
MERGED = " 2>&1"


def run(command):
    """The command's standard output (and its standard error, for a command ending in
    :data:`MERGED`, but for the one-time notice that kernels are compiling), as a block shows it
    (trailing spaces and blank lines off)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), *filter(None, [env.get("PYTHONPATH")])])
    merged = command.endswith(MERGED)
    if merged:  # unbuffered, so that the two streams interleave as they would on a terminal
        env["PYTHONUNBUFFERED"] = "1"
    try:
        proc = subprocess.run(argv(command.removesuffix(MERGED)), cwd=ROOT, env=env, text=True,
                              stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT if merged else subprocess.PIPE,
                              timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise Failure(f"{command!r} took more than {TIMEOUT} s") from None
    if proc.returncode != 0:
        last = ((proc.stdout if merged else proc.stderr).strip().splitlines() or ["(no message)"])[-1]
        raise Failure(f"{command!r} exited {proc.returncode}: {last}")
    lines = [line.rstrip() for line in proc.stdout.splitlines()
             if not (merged and line.startswith(COMPILING))]
    while lines and not lines[-1]:
        lines.pop()
    return "\n".join(lines) + "\n"


def render(block, output):
    """The block's new body: the output in a fence, of the language the block had (text)."""
    first = block.body.split("\n", 1)[0]
    fence = first if first.startswith("```") else "```text"
    return f"{fence}\n{output}```\n"


def _write(path, text):
    """Write under a temporary name in the same directory, then rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, path.stat().st_mode & 0o777)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def refresh(root, *, check=False, slow=False, only=None, out=sys.stdout):
    """Regenerate (or, with ``check``, compare) the blocks under ``root`` (those whose command
    contains ``only``, if given); returns the stale blocks (``check``) or the rewritten ones."""
    outputs = {}
    changed = []
    skipped = 0
    for page in pages(root):
        found = blocks(page)
        text = page.read_text(encoding="utf-8")
        new_text, shift = text, 0
        for block in found:
            if only is not None and only not in block.command:
                continue
            if block.slow and not slow:
                skipped += 1
                continue
            if block.command not in outputs:
                outputs[block.command] = run(block.command)
            body = render(block, outputs[block.command])
            if body == block.body:
                continue
            changed.append(block)
            start, end = block.span[0] + shift, block.span[1] + shift
            new_text = new_text[:start] + body + new_text[end:]
            shift += len(body) - (block.span[1] - block.span[0])
        if new_text != text and not check:
            _write(page, new_text)
    verb = "stale" if check else "rewritten"
    for block in changed:
        print(f"{block.where(root)}: {verb}: {block.command}", file=out)
    note = f" ({skipped} slow not {'checked' if check else 'run'}: --slow)" if skipped else ""
    print(f"{len(outputs)} command(s) run, {len(changed)} block(s) {verb}{note}", file=out)
    return changed


def main(args=None):
    p = argparse.ArgumentParser(prog="refresh_docs.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if a block is stale")
    p.add_argument("--slow", action="store_true", help="include the slow blocks (benchmarks)")
    p.add_argument("--list", action="store_true", help="list the blocks and exit")
    p.add_argument("--only", metavar="TEXT", help="only the blocks whose command contains TEXT")
    p.add_argument("--root", type=Path, default=ROOT, help="the tree whose pages to read (default: "
                   "this checkout)")
    a = p.parse_args(args)
    root = a.root.resolve()
    try:
        if a.list:
            for page in pages(root):
                for b in blocks(page):
                    print(f"{b.where(root)}: {'slow' if b.slow else 'cheap'}: {b.command}")
            return 0
        changed = refresh(root, check=a.check, slow=a.slow, only=a.only)
    except Failure as exc:
        print(f"refresh_docs.py: error: {exc}", file=sys.stderr)
        return 2
    return 1 if a.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
