"""`huntcrossley reproduce`: the report, its numbers, failure isolation, and a real browser."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from huntcrossley import reproduce
from huntcrossley.cli import main


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    proc = subprocess.run([sys.executable, "-m", "huntcrossley.cli", "reproduce", "--quick", "--out",
                           str(out)], capture_output=True, text=True)
    return out, proc


def test_quick_run_writes_report_numbers_and_figures(quick_run):
    out, proc = quick_run
    assert proc.returncode == 0, proc.stderr
    # progress on the terminal, one line per experiment
    assert [line.split("]")[0] for line in proc.stderr.splitlines()] == ["[1/4", "[2/4", "[3/4", "[4/4"]
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {"chebyshev", "comparison", "guape", "teleop"}
    assert all(r["ok"] for r in results.values())
    assert results["chebyshev"]["numbers"]["theta"] == pytest.approx(
        [4.0263, 4.8316, 0.6902, 1.6374, 1.9649, 0.2807], abs=5e-5)
    assert len(results["comparison"]["numbers"]) == 10
    assert results["teleop"]["numbers"]["rtt"] == 2.0
    teleop = results["teleop"]["numbers"]
    assert teleop["min_rendered_force"] >= 0.0 and teleop["raw_rendering"]["min_rendered_force"] < 0
    assert teleop["jitter_loss"]["force_mse"] <= 3e-5
    for name in ("guape", "chebyshev_kf", "lm"):  # the quick run's estimators in the loop
        assert teleop[f"estimator_{name}"]["force_mse"] <= 1e-4
    page = (out / "report.html").read_text()
    # Figs. 1, 2, 3, GuAPE, 5 and 6, and the testbed's channel, estimators and material, embedded
    assert page.count("data:image/png;base64,") == 9
    assert "http://" not in page and "https://" not in page  # nothing to fetch
    assert "<h3>Estimators in the loop" in page
    assert page.count("<figcaption>") >= 5  # the teleoperation section's figures say what they show
    for name in ("figure1_chebyshev", "figure2_nonlinear", "figure3_linearised", "guape",
                 "figure5_teleoperation", "figure6_parameters", "teleop_channel", "teleop_estimators",
                 "teleop_material"):
        assert (out / "figures" / f"{name}.png").exists()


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
    # the page's own script counted the figures that decoded
    assert 'data-images-ok="9/9"' in dom
    for section in ("Section II", "Section III", "Section IV", "Section VI"):
        assert section in dom
