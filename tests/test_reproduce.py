"""`huntcrossley reproduce`: the report, its numbers, failure isolation, and a real browser."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from html.parser import HTMLParser

import pytest

from huntcrossley import paper
from huntcrossley.cli import main
from huntcrossley.estimators import ESTIMATORS
from huntcrossley.report import reproduce


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    proc = subprocess.run([sys.executable, "-m", "huntcrossley.cli", "reproduce", "--quick", "--out",
                           str(out)], capture_output=True, text=True)
    return out, proc


def test_quick_run_writes_report_numbers_and_figures(quick_run):
    out, proc = quick_run
    assert proc.returncode == 0, proc.stderr
    # progress on the terminal, one line per experiment (on an empty kernel cache the first
    # compile's notice interrupts one, which is restated after it)
    from huntcrossley._compile import NOTICE

    lines = proc.stderr.splitlines()
    summary = [line for line in lines if line.startswith("huntcrossley: warning: the report lists")]
    assert len(summary) <= 1 and (not summary or lines[-1] == summary[0])  # last, once
    lines = [line for line in lines if line not in summary]
    assert lines.count(NOTICE) <= 1
    finished = [line for line in lines if line != NOTICE and not line.endswith("...")]
    assert [line.split("]")[0] for line in finished] == [f"[{i}/7" for i in range(1, 8)]
    assert all(line.startswith("[") for line in lines if line != NOTICE)
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {"paper", "provenance", "run", "chebyshev", "comparison", "battery",
                            "coverage", "guape", "teleop", "monte_carlo"}
    run = results.pop("run")
    results.pop("provenance")  # checked in test_provenance.py
    assert results.pop("paper") == {"title": paper.TITLE, "authors": None, "venue": None}
    assert f"<cite>{paper.TITLE}</cite>" in (out / "report.html").read_text()
    assert run["complete"] and run["quick"] and run["not_run"] == []
    assert all(r["ok"] for r in results.values())
    assert results["chebyshev"]["numbers"]["theta"] == pytest.approx(
        [4.0263, 4.8316, 0.6902, 1.6374, 1.9649, 0.2807], abs=5e-5)
    assert len(results["comparison"]["numbers"]) == len(ESTIMATORS)  # every registered estimator
    assert results["teleop"]["numbers"]["rtt"] == 2.0
    monte_carlo = results["monte_carlo"]["numbers"]
    assert monte_carlo["seeds"] == [0, 1, 2, 3] and len(monte_carlo["methods"]) == len(ESTIMATORS)
    assert monte_carlo["methods"]["lm"]["K"]["runs"] == 4
    teleop = results["teleop"]["numbers"]
    assert teleop["min_rendered_force"] >= 0.0 and teleop["raw_rendering"]["min_rendered_force"] < 0
    assert teleop["jitter_loss"]["force_mse"] <= 3e-5
    for name in ("guape", "chebyshev_kf", "lm"):  # the quick run's estimators in the loop
        assert teleop[f"estimator_{name}"]["force_mse"] <= 1e-4
    page = (out / "report.html").read_text()
    # Figs. 1, 2, 3, the battery, the calibration, GuAPE, 5 and 6, the testbed's channel,
    # estimators and material, the box plots
    assert page.count("data:image/png;base64,") == 12
    assert "http://" not in page and "https://" not in page  # nothing to fetch
    assert "<h3>Estimators in the loop" in page
    assert page.count("<figcaption>") >= 5  # the teleoperation section's figures say what they show
    for name in ("figure1_chebyshev", "figure2_nonlinear", "figure3_linearised", "battery", "guape",
                 "figure5_teleoperation", "figure6_parameters", "teleop_channel", "teleop_estimators",
                 "teleop_material", "monte_carlo_box"):
        assert (out / "figures" / f"{name}.png").exists()
    # one run id in the report, results.json and the figures' directory
    assert f"Run {run['id']}:" in page
    assert (out / "figures" / "run.txt").read_text().strip() == run["id"]
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no scratch left


def test_a_quick_report_lists_what_it_shortened_as_its_studies_ran_it(quick_run):
    """The quick run's table of what it shortened agrees with what its studies ran (their own
    numbers in results.json), and a full run's column with the paper's 20 s record and the
    battery's and the follower's full lists."""
    from huntcrossley.experiments.battery import CASES

    out, proc = quick_run
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    rows = {r["what"]: (r["this_run"], r["full_run"]) for r in results["run"]["shortened"]}
    numbers = {k: results[k]["numbers"] for k in ("battery", "coverage", "monte_carlo")}
    assert rows["section III's record (Table I, Figs. 2-3)"] == ("5 s", "20 s")
    assert rows["the material battery"][0].startswith(f"{len(numbers['battery']['cases'])} of its cases")
    assert rows["the material battery"][1] == f"all {len(CASES)} cases"
    assert rows["the calibration of the intervals"][0] == f"{numbers['coverage']['seeds']} noise seeds"
    assert rows["Table I over seeds"][0] == f"{len(numbers['monte_carlo']['seeds'])} seeds of 5 s"
    assert rows["the estimators on the teleoperator's follower"][1] == f"all {len(ESTIMATORS)}"
    page = (out / "report.html").read_text()
    assert "What the quick run shortened" in page and "a full run" in page


class _Tables(HTMLParser):
    """Each <table> of a page as rows of (text, colspan) cells, the header row's included."""

    def __init__(self):
        super().__init__()
        self.tables, self.cell = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th") and self.tables:
            self.cell = ["", int(dict(attrs).get("colspan", 1))]
            self.tables[-1][-1].append(self.cell)

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell[0] += data


def test_every_table_row_fills_its_columns_and_a_regressions_theta_spans_k_b_n(quick_run):
    """Every row of every table spans as many columns as its header; in Table I the Chebyshev
    estimators' theta is one cell across the K, B and n columns (it is none of them)."""
    out, proc = quick_run
    assert proc.returncode == 0, proc.stderr
    parser = _Tables()
    parser.feed((out / "report.html").read_text())
    for table in parser.tables:
        width = sum(span for _, span in table[0])
        assert all(sum(span for _, span in row) == width for row in table[1:]), table[0]
    table_one = next(t for t in parser.tables if any(text.startswith("K (") for text, _ in t[0]))
    header = [text for text, _ in table_one[0]]
    k_column = next(i for i, text in enumerate(header) if text.startswith("K ("))
    assert header[k_column + 1].startswith("B (") and header[k_column + 2].startswith("n,")
    for name in ("chebyshev_rls", "chebyshev_kf"):
        row = next(r for r in table_one[1:] if r[0][0] == name)
        text, span = row[k_column]
        assert span == 3 and text.startswith("theta = [") and "no K, B, n" in text


def test_the_battery_section_describes_the_cases_it_ran(quick_run):
    """The battery's intro spans what its cases span: the quick subset's own shallowest depth
    (0.5 mm), not the whole battery's (0.1 mm), and K, n and the frequencies of its cases."""
    from huntcrossley.experiments.battery import CASES, select_cases
    from huntcrossley.experiments.reproduction import QUICK_BATTERY

    out, proc = quick_run
    assert proc.returncode == 0, proc.stderr
    quick = select_cases(QUICK_BATTERY)
    shallowest, deepest = min(c.depth[0] for c in quick), max(c.depth[1] for c in quick)
    assert shallowest > min(c.depth[0] for c in CASES)  # the subset's scope is its own
    page = (out / "report.html").read_text()
    assert f"depths from {shallowest * 1e3:g} mm to {deepest * 1e2:g} cm" in page
    scope = json.loads((out / "results.json").read_text())["battery"]["numbers"]["scope"]
    assert scope["K"] == [min(c.K for c in quick), max(c.K for c in quick)]
    tones = [f for c in quick for f, _ in c.tones]
    assert scope["hz"] == [min(tones), max(tones)]


def test_report_states_noise_variances_captions_and_timings(quick_run):
    out, _ = quick_run
    page = (out / "report.html").read_text()
    numbers = json.loads((out / "results.json").read_text())["comparison"]["numbers"]
    # the noise levels of section III, as set
    from huntcrossley.experiments.scenarios import COMPARISON

    assert (f"sigma_F = {COMPARISON.noise_force:g} N, sigma_x = {COMPARISON.noise_position:g} m and "
            f"sigma_v = {COMPARISON.noise_velocity:g} m/s") in page
    # Table I with the variances, ours beside the paper's (the paper's printed Haddadi K: 1.633)
    k = numbers["haddadi"]["K"]
    assert f"{k['mean']:.3f} ({k['var']:.3g}) / 299.231 (1.63)" in page
    assert "K (N/m^1.5), mean (var): ours / paper" in page
    # a caption under every figure of sections II-IV saying what it shows
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", page)
    for start in ("Fig. 1.", "Fig. 2.", "Fig. 3.", "GuAPE alone"):
        assert any(c.startswith(start) and "Notice" in c for c in captions), start
    # labelled timings
    assert page.count("<p class='timing'>Run time ") == 7


class _Figures(HTMLParser):
    """Every <img> and <svg> of a page, with the <figure> it is in and that figure's caption."""

    def __init__(self):
        super().__init__()
        self.open, self.images, self.figures = [], [], []

    def handle_starttag(self, tag, attrs):
        if tag in ("img", "svg"):
            inside = [f for f in self.open if isinstance(f, dict)]
            self.images.append((dict(attrs).get("alt"), inside[-1] if inside else None))
        if tag == "figure":
            self.open.append({"caption": None, "in_caption": False})
            self.figures.append(self.open[-1])
        elif tag == "figcaption" and self.open and isinstance(self.open[-1], dict):
            self.open[-1].update(caption="", in_caption=True)
        elif tag not in ("img", "br", "meta", "hr", "input", "link"):
            self.open.append(tag)

    def handle_endtag(self, tag):
        if tag == "figcaption" and self.open and isinstance(self.open[-1], dict):
            self.open[-1]["in_caption"] = False
        elif self.open and tag in ("figure", self.open[-1]):
            self.open.pop()

    def handle_data(self, data):
        for f in self.open:
            if isinstance(f, dict) and f["in_caption"]:
                f["caption"] += data


def _sentence(text):
    """At least one sentence: a capital, several words, a full stop."""
    return bool(re.search(r"[A-Z][^.]*\s\S+\s\S+[^.]*\.", text or "")) and len(text.split()) >= 8


def test_the_figure_check_refuses_a_bare_image():
    page = ("<figure><img alt='a'><figcaption>Fig. 1. The force against the depth, in N.</figcaption>"
            "</figure><figure><img alt='b'></figure><p><img alt='c'></p>"
            "<figure><svg></svg><figcaption>K_mean</figcaption></figure>")
    parser = _Figures()
    parser.feed(page)
    ok = {alt: fig is not None and _sentence(fig["caption"]) for alt, fig in parser.images}
    assert ok == {"a": True, "b": False, "c": False, None: False}


def test_every_figure_is_in_a_figure_with_a_caption(quick_run):
    out, _ = quick_run
    parser = _Figures()
    parser.feed((out / "report.html").read_text())
    assert len(parser.images) == 12
    for alt, fig in parser.images:
        assert fig is not None, f"{alt}: not inside a <figure>"
        assert _sentence(fig["caption"]), f"{alt}: caption {fig['caption']!r}"
    # the Monte Carlo figure says what its panels are, and Fig. 6 and GuAPE's the unit of M
    captions = {alt: fig["caption"] for alt, fig in parser.images}
    assert captions["monte_carlo_box"].startswith("Table I over 4 seeds")
    for name in ("guape", "figure6_parameters"):
        assert "no single unit" in captions[name]


def test_the_battery_and_the_estimators_health_in_the_report(quick_run):
    out, _ = quick_run
    results = json.loads((out / "results.json").read_text())
    battery = results["battery"]["numbers"]
    # the quick subset: the paper's material, a stiff fast one, soft tissue under noise, the hold,
    # the spike and the change, every estimator but the paper-form variants, all passing
    assert battery["cases"] == ["paper", "stiff-25", "soft-tissue+noise", "paper+hold", "paper+spike",
                                "paper+change"]
    methods = {name for name, cls in ESTIMATORS.items() if not cls.variant_of}
    assert set(battery["methods"]) == methods
    assert battery["total"] == 6 * len(methods) and battery["passed"] == 6 * len(methods)
    for r in battery["results"]:
        # noise-free: the limits on K, B, n (Quad Poly's come from its polynomials, which
        # are judged by their force)
        if r["estimate"] and r["method"] != "quadpoly" and r["case"] in ("paper", "stiff-25"):
            tol = {"K": 0.05, "B": 0.05, "n": 0.02} if r["method"] == "haddadi" else {
                "K": 0.02, "B": 0.02, "n": 0.01}
            for k, limit in tol.items():
                assert abs(r["estimate"][k] / r["truth"][k] - 1) <= limit, (r["method"], r["case"], k)
    page = (out / "report.html").read_text()
    section = page[page.index("<section id='battery'>"):]
    section = section[:section.index("</section>")]
    total = 6 * len(methods)
    assert f"{total} of {total} passed" in section and section.count("<tr>") == 1 + len(methods)
    # every estimator of Table I that did not end "converged" gets a warning line, and only those
    comparison = results["comparison"]
    unhealthy = [name for name, r in comparison["numbers"].items() if r["health"] != "converged"]
    assert comparison["warnings"] == [f"{name}: {comparison['numbers'][name]['health']} "
                                      f"({comparison['numbers'][name]['health_reason']})"
                                      for name in unhealthy]
    table = page[page.index("<section id='comparison'>"):]
    assert table[:table.index("</section>")].count("<p class='fail'>warning: ") == len(unhealthy)


def test_compile_time_is_reported_apart(tmp_path, monkeypatch):
    from numba import njit

    def compiles(out, quick):
        import numpy as np

        @njit
        def fresh(a):  # a new function: numba compiles it here, whatever the cache holds
            total = 0.0
            for i in range(a.shape[0]):
                total += np.sin(a[i]) * np.exp(-a[i])
            return np.sort(a)[0] + total + np.linalg.norm(a)

        fresh(np.arange(3.0))
        time.sleep(0.1)
        return reproduce.Experiment("compiles", "compiles")

    monkeypatch.setattr(reproduce, "EXPERIMENTS", [("compiles", "compiles", compiles)])
    start = time.perf_counter()
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    wall = time.perf_counter() - start
    result = json.loads((tmp_path / "results.json").read_text())["compiles"]
    assert 0.1 < result["compile_seconds"] < result["seconds"] - 0.09 < wall
    page = (tmp_path / "report.html").read_text()
    assert re.search(r"Run time [\d.]+ s: the experiment [\d.]+ s, compiling the kernels [\d.]+ s "
                     r"\(first use only", page)


def fig_experiment(stem):
    """An experiment that draws one small figure called ``stem``."""

    def run(out, quick):
        import matplotlib.pyplot as plt

        from huntcrossley.report import figures

        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1])
        ex = reproduce.Experiment(stem, stem)
        ex.figures.append(figures.save(fig, out, stem, formats=("png",))[0])
        return ex

    return (stem, stem, run)


def interrupt(out, quick):
    raise KeyboardInterrupt


def test_ctrl_c_writes_what_finished_marked_incomplete(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "EXPERIMENTS", [fig_experiment("first"), fig_experiment("second")])
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    monkeypatch.setattr(reproduce, "EXPERIMENTS", [fig_experiment("first"),
                                                   ("stopped", "the interrupted one", interrupt),
                                                   fig_experiment("never")])
    capsys.readouterr()
    assert main(["reproduce", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["run"]["complete"] is False
    assert results["run"]["interrupted"] == "the interrupted one"
    assert results["run"]["not_run"] == ["the interrupted one", "never"]
    assert results["first"]["ok"] and set(results) == {"paper", "provenance", "run", "first"}
    page = (tmp_path / "report.html").read_text()
    assert "Incomplete run" in page and page.count("data:image/png;base64,") == 1
    # the figures are this run's alone: the first run's "second" is not left beside them
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["first.png", "run.txt"]


SLOW = textwrap.dedent("""
    import sys, time
    from huntcrossley import paper
    from huntcrossley.report import reproduce
    from huntcrossley.cli import main

    def quick(out, quick):
        return reproduce.Experiment("quick", "quick")

    def slow(out, quick):
        time.sleep(60)

    reproduce.EXPERIMENTS = [("quick", "quick", quick), ("slow", "slow", slow)]
    sys.exit(main(["reproduce", "--out", sys.argv[1]]))
""")


def test_sigint_in_a_real_run_exits_130_with_the_report(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", SLOW, str(tmp_path)], stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        seen = ""
        deadline = time.monotonic() + 60
        while "[2/2]" not in seen and time.monotonic() < deadline:
            seen += proc.stderr.read(1)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 130, seen + err
    assert "Traceback" not in seen + err
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["run"]["not_run"] == ["slow"] and results["quick"]["ok"]


KILLED = textwrap.dedent("""
    import pathlib, sys, time
    from huntcrossley import paper
    from huntcrossley.report import reproduce
    from huntcrossley.cli import main

    def quick(out, quick):
        return reproduce.Experiment("quick", "quick")

    write_text = pathlib.Path.write_text

    def slow_write(self, text, *args, **kwargs):  # the report written slowly, to be killed
        if self.name.startswith(".report.html"):
            with open(self, "w") as fh:
                for i in range(0, len(text), 100):
                    fh.write(text[i:i + 100])
                    fh.flush()
                    time.sleep(0.05)
            return len(text)
        return write_text(self, text, *args, **kwargs)

    pathlib.Path.write_text = slow_write
    reproduce.EXPERIMENTS = [("quick", "quick", quick)]
    sys.exit(main(["reproduce", "--out", sys.argv[1]]))
""")


def test_a_run_killed_while_writing_keeps_the_previous_outputs_whole(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce, "EXPERIMENTS", [fig_experiment("first")])
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(tmp_path)])
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".reproduce-*/.report.html.*")) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert list(tmp_path.glob(".reproduce-*/.report.html.*")), "the report was never written"
        time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file() and ".reproduce-" not in str(p)}
    assert after == before  # report, results.json and figures all from the earlier run
    json.loads((tmp_path / "results.json").read_text())
    # the next run clears the killed run's scratch
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    assert not list(tmp_path.glob(".reproduce-*"))


def test_a_failing_experiment_is_reported_and_the_rest_kept(tmp_path, monkeypatch):
    def broken(out, quick):
        raise RuntimeError("simulated failure")

    experiments = [("chebyshev", "Chebyshev", reproduce.exp_chebyshev), ("broken", "broken", broken)]
    monkeypatch.setattr(reproduce, "EXPERIMENTS", experiments)
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 1
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["chebyshev"]["ok"] and not results["broken"]["ok"]
    assert "simulated failure" in results["broken"]["error"]
    page = (tmp_path / "report.html").read_text()
    assert "This experiment failed" in page and "simulated failure" in page
    assert "data:image/png;base64," in page  # Fig. 1 survived


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"),
                    reason="needs chromium (.ci/run installs Debian's package; CI requires it)")
def test_report_opens_in_headless_chromium(quick_run, tmp_path):
    assert CHROMIUM is not None, "chromium not installed (.ci/run installs Debian's chromium)"
    out, _ = quick_run
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000"]
    dom = subprocess.run([CHROMIUM, *flags, "--dump-dom", (out / "report.html").as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    # the page's own script counted the figures that decoded: every one the report holds
    figures = (out / "report.html").read_text(encoding="utf-8").count("<img ")
    assert figures >= 11
    assert f'data-images-ok="{figures}/{figures}"' in dom
    for section in ("Section II", "Section III", "Section IV", "Section VI"):
        assert section in dom


def test_a_full_disk_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    import errno

    from huntcrossley import _files

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(reproduce, "EXPERIMENTS", [fig_experiment("first"), fig_experiment("second")])
    monkeypatch.setattr(_files.os, "fsync", full)  # every output write meets a full disk
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()  # after the progress lines, one error
    errors = [line for line in err if "error" in line.lower() or "Traceback" in line]
    assert errors == [err[-1]] and err[-1].startswith("huntcrossley: error: cannot write ")
    assert err[-1].endswith("No space left on device")
    assert f"cannot write {tmp_path}{os.sep}" in err[-1] and ".reproduce-" not in err[-1]
    assert not (tmp_path / "results.json").exists() and not list(tmp_path.glob(".reproduce-*"))


def test_a_full_disk_for_the_figures_alone_stops_the_run_marked_incomplete(tmp_path, monkeypatch,
                                                                          capsys):
    import errno

    from huntcrossley import _files

    replace = os.replace

    def full_for_figures(src, dst, *args, **kwargs):
        if str(dst).endswith(".png"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return replace(src, dst, *args, **kwargs)

    monkeypatch.setattr(reproduce, "EXPERIMENTS", [fig_experiment("first"), fig_experiment("second")])
    monkeypatch.setattr(_files.os, "replace", full_for_figures)
    assert main(["reproduce", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if "error" in line.lower() or "Traceback" in line]
    assert errors == [err[-1]] and err[-1].startswith("huntcrossley: error: cannot write ")
    assert "No space left on device" in err[-1] and "marked incomplete" in err[-1]
    assert f"cannot write {tmp_path / 'figures'}{os.sep}" in err[-1], err[-1]  # not the scratch dir
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["run"]["complete"] is False and results["run"]["not_run"] == ["second"]
    assert not results["first"]["ok"] and "No space left on device" in results["first"]["error"]
    assert "Incomplete run</b>: failed: first; not run: second" in (tmp_path / "report.html").read_text()


def test_a_failed_experiment_makes_the_run_incomplete(tmp_path, monkeypatch):
    def broken(out, quick):
        raise RuntimeError("simulated failure")

    monkeypatch.setattr(reproduce, "EXPERIMENTS", [fig_experiment("first"), ("broken", "broken", broken)])
    assert main(["reproduce", "--out", str(tmp_path)]) == 1
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["run"]["complete"] is False and results["run"]["not_run"] == []
    assert "Incomplete run</b>: failed: broken." in (tmp_path / "report.html").read_text()


def test_the_calibration_section_counts_every_run(quick_run):
    """The quick report's calibration: every K, B, n estimator and force regression on the four
    materials over three seeds, each count a whole number of runs, each fraction the count's and
    inside its Wilson interval; the caption quotes the table's own totals."""
    from huntcrossley.experiments.calibration import MATERIALS, METHODS

    out, _ = quick_run
    numbers = json.loads((out / "results.json").read_text())["coverage"]["numbers"]
    assert numbers["seeds"] == 3 and list(numbers["table"]) == list(METHODS)
    for entry in numbers["table"].values():
        assert entry["runs"] == 3 * len(MATERIALS) and entry["failed"] == 0
        assert 0 <= entry["converged_wrong"] <= entry["converged"] <= entry["runs"]
        if not entry["identifies"]:  # a force regression: judged on F in every run
            assert entry["F"]["identified"] == entry["runs"] and entry["K"]["identified"] == 0
        for k in ("K", "B", "n", "F"):
            c = entry[k]
            assert 0 <= c["covered"] <= c["identified"] <= entry["runs"]
            if c["identified"]:
                lo, hi = c["fraction_interval"]
                assert c["fraction"] == pytest.approx(c["covered"] / c["identified"])
                assert lo <= c["fraction"] <= hi
    page = (out / "report.html").read_text()
    wrong = sum(e["converged_wrong"] for e in numbers["table"].values() if e["identifies"])
    converged = sum(e["converged"] for e in numbers["table"].values() if e["identifies"])
    assert f"in {wrong} of {converged} converged runs" in page


def test_round_off_is_shown_as_such_not_as_a_result():
    from huntcrossley.report.sections import ROUND_OFF_MSE, _mse

    assert _mse(1.3e-31) == "0 to round-off (1.3e-31: the model is exact on a noise-free record)"
    assert _mse(0.0).startswith("0 to round-off")
    assert _mse(7.7e-5) == 7.7e-5 and _mse(ROUND_OFF_MSE) == ROUND_OFF_MSE and _mse(None) is None


def test_the_reports_warnings_are_counted_on_the_console(monkeypatch, tmp_path, capsys):
    from huntcrossley.cli import main
    from huntcrossley.report import reproduce

    def warns(out, quick):
        return reproduce.Experiment("warns", "warns", warnings=["ekf: unexcited (why)", "lm: partial"])

    monkeypatch.setattr(reproduce, "EXPERIMENTS", [("warns", "warns", warns)])
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"huntcrossley: warning: the report lists 2 warning(s), in warns (2): see "
                       f"{tmp_path / 'report.html'}")
