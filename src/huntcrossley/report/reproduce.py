"""One command reproduces the paper: every experiment, one self-contained HTML report.

``run_all`` runs the experiments of sections II, III, IV and VI on the built-in defaults, and the
material battery beyond them (:mod:`huntcrossley.experiments.battery`), each isolated (a failure is recorded
in the report and the exit status, and the others still run), and writes ``report.html``
(figures embedded, with captions, no network needed), ``results.json`` (every number) and the
figure files. Every row of the report sets ours beside the paper's value and says in one line
where and why they differ; an estimator that does not end healthy gets a warning line.

Nothing is written in place. The figures, the report and results.json are written into a fresh
hidden directory inside ``out``; when the run ends, that directory's figures replace
``out/figures`` whole and the report and results.json are renamed into place, moments apart
(:mod:`huntcrossley._files`), so ``out`` never holds a truncated file, nor figures of two runs
mixed. Each run has an id, stated in the report, results.json and ``figures/run.txt``. On Ctrl-C
the experiments that finished are written, the report marked incomplete, and
:class:`Interrupted` raised.
"""

from __future__ import annotations

import base64
import contextlib
import errno
import html
import json
import os
import shutil
import subprocess
import sys
import time
import traceback
import uuid
from pathlib import Path

from huntcrossley import _progress, paper
from huntcrossley._files import describe_os_error, output_dir, replace_dir, write_text
from huntcrossley._json import jsonable
from huntcrossley._validate import InputError
from huntcrossley.report.sections import (  # noqa: F401  (re-exported: the sections)
    EXPERIMENTS,
    QUICK_BATTERY,
    Experiment,
    Spanning,
    _fmt,
    exp_battery,
    exp_chebyshev,
    exp_comparison,
    exp_guape,
    exp_monte_carlo,
    exp_teleop,
)

__all__ = ["EXPERIMENTS", "Experiment", "Interrupted", "run_all", "write_report"]




class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_all`, after the report of what finished was written."""

    def __init__(self, experiments):
        super().__init__("interrupted")
        self.experiments = experiments




_SCRATCH = ".reproduce-"  # prefix of a run's scratch directory inside ``out``


@contextlib.contextmanager
def _compile_timer(record):
    """Adds the seconds numba spends compiling kernels inside the block to ``record[0]`` (numba's
    event API; loading a cached kernel is not compiling and is not counted)."""
    try:
        from numba.core import event
    except ImportError:  # pragma: no cover - numba is a dependency
        yield
        return
    with event.install_recorder("numba:compile") as rec:
        yield
    depth, start = 0, 0.0
    for stamp, ev in rec.buffer:
        if ev.is_start:
            depth += 1
            start = stamp if depth == 1 else start
        else:
            depth -= 1
            record[0] += stamp - start if depth == 0 else 0.0


#: the compile-ahead process's program: it ends itself when its parent is gone (killed, say)
_AHEAD = """
import os, threading, time
parent = os.getppid()
def watch():
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(0)
threading.Thread(target=watch, daemon=True).start()
from huntcrossley import _compile
_compile.take_turns({turns!r})
from huntcrossley.experiments.reproduction import compile_ahead
compile_ahead(quick={quick})
"""


def _compile_ahead(quick, turns):
    """On a first run (no kernel in the disk cache) with two or more cores, a second process that
    compiles ahead of this one what a reproduction (``quick`` or not) uses
    (:func:`~huntcrossley.experiments.reproduction.compile_ahead`), the two taking turns per
    kernel in the directory ``turns`` (:func:`huntcrossley._compile.take_turns`): silent, in a
    session of its own (the terminal's Ctrl-C is this process's to handle), ended with the run or
    with this process; else None."""
    from huntcrossley import _compile

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if cores < 2 or not _compile.cache_is_empty():
        return None
    try:
        Path(turns).mkdir(parents=True, exist_ok=True)
        proc = subprocess.Popen([sys.executable, "-c", _AHEAD.format(quick=bool(quick), turns=str(turns))],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:  # a help, never a cause of failure
        return None
    _compile.take_turns(turns)
    return proc


def _stop(proc):
    """End the compile-ahead process, if any (it is only ever ahead: what it has not compiled,
    this process compiles itself), and the turns taken with it."""
    if proc is None:
        return
    from huntcrossley import _compile

    _compile.take_turns(None)
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _drop_stale_scratch(out):
    """Remove scratch directories left by runs that were killed (their process is gone)."""
    for scratch in out.glob(_SCRATCH + "*"):
        try:
            pid = int((scratch / "pid").read_text())
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(scratch, ignore_errors=True)
        except (OSError, ValueError):
            continue


def run_all(out, *, quick=False, progress=None, experiments=None, compile_ahead=False):
    """Run every experiment into ``out``; returns the list of :class:`Experiment`. With
    ``compile_ahead``, every experiment and an empty kernel cache, a second process compiles ahead
    of this one (``huntcrossley reproduce`` asks for it).

    Raises
    ------
    Interrupted
        On Ctrl-C, after writing the report of the experiments that finished (marked
        incomplete); its ``experiments`` holds them.
    """
    from huntcrossley.report.provenance import provenance

    started = time.time()
    out = output_dir(out)
    _drop_stale_scratch(out)
    run_id = time.strftime("%Y%m%d-%H%M%S") + "-" + uuid.uuid4().hex[:6]
    scratch = out / f"{_SCRATCH}{run_id}"
    fig_dir = scratch / "figures"
    fig_dir.mkdir(parents=True)
    (scratch / "pid").write_text(str(os.getpid()))
    todo = experiments or EXPERIMENTS
    done, interrupted, fault, ahead = [], None, None, None
    try:
        # a run of them all compiles ahead (a test's subset does not), the two taking turns in
        # the scratch directory (gone with it)
        ahead = _compile_ahead(quick, scratch / "turns") if compile_ahead and todo is EXPERIMENTS else None
        for i, (key, label, fn) in enumerate(todo, 1):
            if progress is not None:
                _progress.start(progress, f"[{i}/{len(todo)}] {label} ...")
            start, compiling = time.perf_counter(), [0.0]
            try:
                with _compile_timer(compiling):
                    ex = fn(fig_dir, quick)
            except KeyboardInterrupt:
                interrupted = label
                if progress is not None:
                    _progress.finish(progress, " interrupted")
                break
            except Exception as exc:  # one experiment's failure must not lose the others
                ex = Experiment(key, label, error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")
                if _output_fault(exc):  # a full disk fails every experiment after it: stop
                    fault = exc
            ex.seconds = time.perf_counter() - start
            ex.compile_seconds = compiling[0]
            done.append(ex)
            if progress is not None:
                _progress.finish(progress, " FAILED" if ex.error else f" {ex.seconds:.1f} s")
            if fault is not None:
                break
        not_run = [label for _, label, _ in todo[len(done):]]
        # everything is written in the scratch directory first; then three renames, moments
        # apart, put the figures, results.json and the report in place
        final = out / "figures"
        for ex in done:
            ex.figures = [final / Path(p).name for p in ex.figures]
        try:
            (fig_dir / "run.txt").write_text(f"{run_id}\n")
            write_report(done, scratch, quick=quick, run_id=run_id, not_run=not_run,
                         interrupted=interrupted, image_dir=fig_dir,
                         provenance=provenance(started, time.time()))
            replace_dir(fig_dir, final)
            for name in ("results.json", "report.html"):
                os.replace(scratch / name, out / name)
        except (OSError, InputError) as exc:  # a failed write (InputError from _files)
            raise InputError(_in_place(exc, scratch, out)) from None
    finally:
        _stop(ahead)
        shutil.rmtree(scratch, ignore_errors=True)
    if interrupted is not None:
        raise Interrupted(done)
    if fault is not None:
        reason = _in_place(fault, scratch, out)
        raise InputError(f"{reason} (the report holds the experiments before it and is marked "
                         "incomplete)")
    return done


def _in_place(exc, scratch, out):
    """The message of a failed write, naming the file where the run was putting it, in ``out``:
    the scratch directory it was written in is gone by the time the message is read."""
    reason = describe_os_error(exc) if isinstance(exc, OSError) else str(exc)
    return reason.replace(str(scratch), str(out))


#: errors of the output, not of an experiment: the disk is full, over quota, read-only or failing
_FAULTS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO}


def _output_fault(exc):
    """Whether ``exc`` is a fault writing the outputs (:data:`_FAULTS`), which every later
    experiment would meet too."""
    return getattr(exc, "errno", None) in _FAULTS and isinstance(exc, OSError | InputError)


def _img(path, caption, image_dir=None):
    source = Path(path) if image_dir is None else Path(image_dir) / Path(path).name
    data = base64.b64encode(source.read_bytes()).decode("ascii")
    img = f'<img alt="{html.escape(Path(path).stem)}" src="data:image/png;base64,{data}">'
    if not caption:
        return f"<figure>{img}</figure>"
    return f"<figure>{img}<figcaption>{html.escape(caption)}</figcaption></figure>"


def _timing(ex):
    text = f"Run time {ex.seconds:.1f} s"
    if ex.compile_seconds >= 0.05:
        text += (f": the experiment {ex.seconds - ex.compile_seconds:.1f} s, compiling the kernels "
                 f"{ex.compile_seconds:.1f} s (first use only: they are cached on disk)")
    return text + "."


def _provenance_table(prov):
    """The report's table of what produced it (:mod:`huntcrossley.report.provenance`)."""
    commit = prov["commit"]
    if commit is None:
        commit = "- (not run from a git checkout)"
    elif prov["dirty"]:
        commit += " (with uncommitted changes to tracked files)"
    elif prov["dirty"] is False:
        commit += " (clean)"
    usable = prov.get("cpus_usable")
    rows = [("huntcrossley", prov["huntcrossley"]), ("commit", commit),
            ("Python", prov["python"]),
            *((name, version or "not installed") for name, version in prov["packages"].items()),
            ("CPUs", f"{prov['cpu_count']}" + (f" ({usable} usable by this run)"
                                               if usable not in (None, prov["cpu_count"]) else "")),
            ("platform", prov["platform"]), ("command line", prov["command_line"]),
            ("wall time", f"{prov['wall_s']:.1f} s, {prov['started']} to {prov['ended']} (UTC)")]
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>"
                    for k, v in rows)
    cite = (f"To cite it: the software as CITATION.cff in its repository gives it (huntcrossley "
            f"{prov['huntcrossley']}, with the commit above), and the paper by its title (its copy "
            "names no authors or venue); quote this report by its run id and the command line "
            "above, which reproduce it.")
    return ("<details open><summary>What produced this report</summary>"
            f"<table class='provenance'>{cells}</table><p>{html.escape(cite)}</p></details>")


def _cell(value):
    """One table cell: a value formatted, or a :class:`~huntcrossley.report.sections.Spanning`
    text across its columns."""
    if isinstance(value, Spanning):
        return f"<td colspan='{value.columns}'>{html.escape(value.text)}</td>"
    return f"<td>{html.escape(_fmt(value))}</td>"


def _shortened_rows():
    """What ``--quick`` shortened, against a full run, as results.json gives it."""
    from huntcrossley.experiments.reproduction import shortened

    return [{"what": what, "this_run": q, "full_run": full} for what, q, full in shortened()]


def _shortened_table(shortened):
    """:func:`_shortened_rows` as the report's table."""
    rows = "".join(f"<tr><th>{html.escape(r['what'])}</th><td>{html.escape(r['this_run'])}</td>"
                   f"<td>{html.escape(r['full_run'])}</td></tr>" for r in shortened)
    return ("<details open><summary>What the quick run shortened</summary><table class='provenance'>"
            "<tr><th></th><th>this run</th><th>a full run</th></tr>" + rows + "</table>"
            "<p>Its numbers are of these shorter runs: quote a full run's (without --quick) for the "
            "paper's.</p></details>")


def write_report(experiments, out, *, quick=False, run_id=None, not_run=(), interrupted=None,
                 image_dir=None, provenance=None):
    """Write ``report.html`` and ``results.json`` for ``experiments`` into ``out``, each under a
    temporary name renamed into place.

    ``not_run`` lists the experiments a Ctrl-C (during ``interrupted``) kept from running; with
    any, the report is marked incomplete. ``image_dir``, if given, is where the figures' files
    are read from now (their paths name where they will be). ``provenance``, if given (a dict
    of :func:`huntcrossley.report.provenance.provenance`), is shown as a table and written to
    results.json as ``"provenance"``.
    """
    out = Path(out)
    failed = [e for e in experiments if e.error]
    complete = interrupted is None and not not_run and not failed
    status = ""
    if not complete:
        why = []
        if interrupted is not None:
            why.append(f"interrupted during {html.escape(interrupted)}" if interrupted
                       else "interrupted")
        if failed:
            why.append("failed: " + html.escape(", ".join(e.title for e in failed)))
        if not_run or interrupted is not None:
            why.append("not run: " + html.escape(", ".join(not_run) or "none"))
        status = "<p class='fail'><b>Incomplete run</b>: " + "; ".join(why) + ".</p>"
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>huntcrossley: reproduction of the paper</title><style>",
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}",
        "table{border-collapse:collapse;margin:1em 0;width:100%}td,th{border:1px solid #ccc;"
        "padding:4px 8px;text-align:left;vertical-align:top;font-size:14px}th{background:#eee}",
        "img{max-width:100%;border:1px solid #ddd}figure{margin:1em 0}figcaption{font-size:14px;"
        "color:#444;margin:0.3em 0 1em}.fail{color:#b00}pre{white-space:pre-wrap;background:#f8f8f8;"
        "padding:1em}.timing{color:#555;font-size:14px}",
        "</style></head><body>",
        "<h1>Guaranteed parameter estimation of the Hunt-Crossley model: reproduction</h1>",
        f"<p>A reproduction of the paper <cite>{html.escape(paper.TITLE)}</cite> by the huntcrossley "
        "software. The copy of the paper this software was built from names no authors and no "
        "venue, so none is given here; sections, equations and figures are the paper's own "
        "numbering.</p>",
        status,
        f"<p>{'Quick run (shortened experiments). ' if quick else ''}"
        f"{len(experiments) - len(failed)} of {len(experiments) + len(not_run)} experiments "
        "succeeded. Each row sets our number beside the paper's and says where and why they "
        "differ."
        + (f" Run {html.escape(run_id)}: results.json and the figures in figures/ are from this "
           "same run (figures/run.txt holds its id)." if run_id else "") + "</p>",
    ]
    shortened = _shortened_rows() if quick else None
    if shortened:
        parts.append(_shortened_table(shortened))
    if provenance is not None:
        parts.append(_provenance_table(provenance))
    for ex in experiments:
        parts.append(f"<section id='{ex.key}'><h2>{html.escape(ex.title)}</h2>")
        if ex.error:
            parts.append(f"<p class='fail'>This experiment failed.</p><pre>{html.escape(ex.error)}</pre>")
        else:
            parts.append(f"<p class='timing'>{html.escape(_timing(ex))}</p>")
            if ex.intro:
                parts.append(f"<p>{html.escape(ex.intro)}</p>")
            parts += [f"<p class='fail'>warning: {html.escape(w)}</p>" for w in ex.warnings]
            head = "".join(f"<th>{html.escape(c)}</th>" for c in ex.columns)
            parts.append(f"<table><tr>{head}</tr>")
            for row in ex.rows:
                parts.append(f"<tr>{''.join(_cell(c) for c in row)}</tr>")
            parts.append("</table>")
            for title, columns, rows in ex.tables:
                head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
                parts.append(f"<h3>{html.escape(title)}</h3><table><tr>{head}</tr>")
                parts += ["<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in row) + "</tr>"
                          for row in rows]
                parts.append("</table>")
            parts += [_img(p, ex.captions.get(Path(p).stem), image_dir) for p in ex.figures]
        parts.append("</section>")
    # a check a browser runs: every embedded figure decoded
    parts.append(
        "<script>window.addEventListener('load',function(){var i=document.images,n=0;"
        "for(var k=0;k<i.length;k++){if(i[k].complete&&i[k].naturalWidth>0)n++;}"
        "document.body.setAttribute('data-images-ok',n+'/'+i.length);});</script>"
    )
    parts.append("</body></html>")
    results = {"paper": {"title": paper.TITLE, "authors": None, "venue": None},
               **({"provenance": provenance} if provenance is not None else {}),
               "run": {"id": run_id, "quick": quick, "complete": complete, "interrupted": interrupted,
                       "not_run": list(not_run), "shortened": shortened}}
    results.update({ex.key: {"title": ex.title, "ok": ex.error is None, "error": ex.error,
                             "seconds": ex.seconds, "compile_seconds": ex.compile_seconds,
                             "warnings": ex.warnings, "numbers": ex.numbers,
                             "figures": [str(p) for p in ex.figures]}
                    for ex in experiments})
    write_text(out / "results.json", json.dumps(jsonable(results), indent=2))
    return write_text(out / "report.html", "\n".join(parts))
