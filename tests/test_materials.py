"""The material battery on a CI-sized subset, its command, and the health warnings of fit and compare.

The subset covers every family of the battery: a stiff material at sub-millimetre to 3 mm depth
with n = 2.5 at 25 Hz, soft tissue at 2-8 cm with n = 1, shallow fast motion (12 and 21 Hz), noise
where the damping barely shows and where it dominates, the 200 s hold, the spike and the tenfold
change. Each case runs every estimator (but the paper-form variants) with its defaults, and the
criteria are checked twice: by ``battery.judge``, and here, against the truth stated by the case
and a least-squares optimum computed in this file with numpy (a monomial basis, not the battery's
Chebyshev one), with the issue's tolerances written out.
"""

import json
import math
import re

import numpy as np
import pytest

from huntcrossley import InputError
from huntcrossley.cli import main
from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.experiments import battery

METHODS = [name for name, cls in ESTIMATORS.items() if not cls.variant_of]
SUBSET = ["stiff-25", "soft-tissue", "shallow-fast", "light-damping+noise", "damped+noise",
          "paper+hold", "firm-13+spike", "soft-tissue+change"]
LAST = 2000  # the last 2 s at 1 kHz
CHEBYSHEV_TERMS = 3  # the Chebyshev estimators' default


def case(name):
    return next(c for c in battery.CASES if c.name == name)


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def optimum(method, d, dd, f):
    """RMS error over the last 2 s of the least-squares fit of the method's regressor family to
    the noise-free force: polynomials of degree below 3 in d, and the same times dd, for Chebyshev
    (the span of T_0..T_2 whatever their range); [d, d^2, d dd, d^2 dd] for Quad Poly."""
    s = d / d.max()
    v = dd / rms(dd)
    if method == "quadpoly":
        A = np.stack([s, s * s, s * v, s * s * v], axis=1)
    else:
        powers = np.vander(s, CHEBYSHEV_TERMS, increasing=True)
        A = np.hstack([powers, powers * v[:, None]])
    coef, *_ = np.linalg.lstsq(A, f, rcond=None)
    return rms((A @ coef - f)[-LAST:])


@pytest.fixture(scope="module", params=SUBSET)
def runs(request):
    """Every method on one case: (case, record, {method: (estimator, history)})."""
    c = case(request.param)
    rec = battery.generate(c)
    out = {}
    for m in METHODS:
        est = make(m)
        out[m] = (est, est.run(rec.d, rec.dd_meas, rec.force))
    return c, rec, out


def test_the_record_is_the_law_of_the_case(runs):
    c, rec, _ = runs
    t = np.arange(len(rec.d)) / 1000.0
    after = t >= 10.0
    K = np.where(after, c.K * c.change, c.K)
    B = np.where(after, c.B * c.change, c.B)
    np.testing.assert_allclose(rec.force_true, rec.d**c.n * (K + B * rec.dd), rtol=1e-12)
    assert c.depth[0] - 1e-12 <= rec.d.min() and rec.d.max() <= c.depth[1] + 1e-12
    assert np.all(K + B * rec.dd > 0)  # the law never pulls
    noise = np.delete(rec.force - rec.force_true, rec.spike_index) if c.spike else (
        rec.force - rec.force_true)
    if c.noisy:
        assert np.std(noise) == pytest.approx(0.005 * rms(rec.force_true), rel=0.05)
        assert np.std(rec.dd_meas - rec.dd) == pytest.approx(0.01 * rms(rec.dd), rel=0.05)
    else:
        assert not noise.any() and np.array_equal(rec.dd_meas, rec.dd)
    if c.spike:
        assert rec.force[10_000] == pytest.approx(1000.0 * rms(rec.force_true), rel=1e-12)
    if c.hold:
        assert len(rec.d) == 220_000 and np.ptp(rec.d[10_000:210_000]) == 0.0


@pytest.mark.parametrize("method", METHODS)
def test_every_estimator_meets_the_criteria(runs, method):
    c, rec, results = runs
    est, hist = results[method]
    passed, why, estimate, errors, checks = battery.judge(est, c, rec, hist)
    assert passed, f"{method} on {c.name}: {why}"
    # the same criteria, checked here against the case's own truth
    truth = {"K": c.K * c.change, "B": c.B * c.change, "n": c.n}
    d_end, dd_end = rec.d[-LAST:], rec.dd[-LAST:]
    f_end = rec.force_true[-LAST:]
    predicted = np.array([est.predict(a, b) for a, b in zip(d_end, dd_end, strict=True)])
    force_error = rms(predicted - f_end)
    noise = 0.005 * rms(rec.force_true) if c.noisy else 0.0
    if method in ("chebyshev_rls", "chebyshev_kf", "quadpoly"):
        keep = np.ones(len(rec.d), dtype=bool)
        if c.hold:
            keep[10_000:210_000] = False
        if c.change != 1.0:
            keep[:10_000] = False
        best = optimum(method, rec.d[keep], rec.dd[keep], rec.force_true[keep])
        assert force_error <= 3.0 * best + 1e-4 * rms(rec.force_true) + 0.3 * noise, (
            f"{method} on {c.name}: force error {force_error:.3g} N, optimum {best:.3g} N")
        assert checks["optimum_rms"] == pytest.approx(best, rel=1e-3, abs=1e-9 * rms(f_end))
    else:
        error = {k: abs(getattr(est, k) / truth[k] - 1.0) for k in truth}
        gate_holds = np.quantile(np.abs(rec.B * rec.dd / rec.K), 0.95) <= 0.2  # Haddadi's gate
        if method == "haddadi" and not gate_holds:
            assert est.health != "converged"  # where its linearisation fails it must say so
        else:
            if c.noisy:
                tol = {"K": 0.05, "B": 0.10, "n": 0.02}
                tail = slice(-5 * LAST, None)
                share = rms(rec.d[tail] ** c.n * truth["B"] * rec.dd[tail]) / rms(rec.force_true[tail])
                if share < 0.05:  # B barely shows: its force must be within the noise
                    del tol["B"]
                    assert abs(est.B - truth["B"]) * rms(rec.d[tail] ** c.n * rec.dd[tail]) <= noise
            elif method == "haddadi":
                tol = {"K": 0.05, "B": 0.05, "n": 0.02}
            else:
                tol = {"K": 0.02, "B": 0.02, "n": 0.01}
            for k, limit in tol.items():
                assert error[k] <= limit, f"{method} on {c.name}: {k} off by {100 * error[k]:.3g} %"
    assert math.isfinite(force_error) and errors["force_rms"] == pytest.approx(force_error)
    if c.hold:
        assert np.count_nonzero(hist.status[210_000:] == 4) <= 200
    if c.spike:
        before, after = hist.theta[9_999], hist.theta[10_000]
        np.testing.assert_allclose(after, before, rtol=1e-6, atol=0.0)


def test_the_judge_fails_an_estimate_of_another_material():
    """An estimator that has not seen the tenfold change is judged against the new material."""
    changed = case("paper+change")
    rec = battery.generate(changed)
    stale = battery.generate(case("paper"))
    for method in ("lm", "chebyshev_kf"):
        est = make(method)
        hist = est.run(stale.d, stale.dd_meas, stale.force)
        passed, why, *_ = battery.judge(est, changed, rec, hist)
        assert not passed
        assert ("K off by 90 %" in why) if method == "lm" else ("force error" in why)


def test_cases_are_chosen_by_name_or_pattern():
    assert [c.name for c in battery.select_cases("*+hold")] == [
        "paper+hold", "opensim-like+hold", "drake-like+hold", "stiff-25+hold", "deep-slow+hold",
        "mid+hold"]
    assert [c.name for c in battery.select_cases("mid,paper,mid")] == ["paper", "mid"]  # once each
    assert len(battery.CASES) == 42 and len({c.name for c in battery.CASES}) == 42
    with pytest.raises(battery.InputError, match="no case matches 'nope'"):
        battery.select_cases("paper,nope")


# --- the command -------------------------------------------------------------------------------


def test_battery_command_json_and_outputs(tmp_path, capsys):
    assert main(["battery", "--methods", "lm,chebyshev_kf", "--cases", "paper,firm-13+spike",
                 "--json", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert (out["passed"], out["total"]) == (4, 4)
    assert out["methods"] == {"lm": {"passed": 2, "total": 2}, "chebyshev_kf": {"passed": 2, "total": 2}}
    assert out["cases"] == ["paper", "firm-13+spike"]
    assert [(r["method"], r["case"]) for r in out["results"]] == [
        ("lm", "paper"), ("lm", "firm-13+spike"), ("chebyshev_kf", "paper"),
        ("chebyshev_kf", "firm-13+spike")]
    lm = out["results"][0]
    assert lm["truth"] == {"K": 300.0, "B": 122.0, "n": 1.5}
    assert abs(lm["estimate"]["K"] / 300.0 - 1) <= 0.02 and abs(lm["estimate"]["n"] / 1.5 - 1) <= 0.01
    assert {"health", "health_reason", "errors", "counts", "checks", "why"} <= set(lm)
    assert out["results"][2]["estimate"] == {}  # a Chebyshev method estimates no K, B, n
    assert sorted(p.rsplit("/", 1)[1] for p in out["files"]) == [
        "battery.json", "battery.png", "battery.svg", "battery.txt"]
    assert (tmp_path / "battery.png").read_bytes().startswith(b"\x89PNG")
    assert json.loads((tmp_path / "battery.json").read_text())["passed"] == 4
    table = (tmp_path / "battery.txt").read_text().splitlines()
    assert table[-1].split() == ["passed", "2/2", "2/2"]
    assert not list(tmp_path.glob(".*"))  # nothing half-written
    # progress on stderr
    assert captured.err.splitlines()[0] == "battery: 2 cases x 2 methods, 1 process"


def test_battery_command_exits_1_when_a_case_fails(capsys):
    # the paper's own EKF form does not recover the paper's material in 20 s
    assert main(["battery", "--methods", "ekf_paper,lm", "--cases", "paper"]) == 1
    out = capsys.readouterr().out
    assert out.splitlines()[1].split() == ["paper", "FAIL", "pass"]
    assert "FAIL ekf_paper on paper: K off by" in out


@pytest.mark.parametrize("args,needle", [
    (["--methods", "nosuch"], "unknown method(s) nosuch"),
    (["--methods", ","], "--methods names no method"),
    (["--methods", "lm,lm"], "lm given twice"),
    (["--cases", "nosuch*"], "no case matches 'nosuch*'"),
    (["--cases", ","], "the case list names no case"),
    (["--cases", "paper,,firm-13"], "the case list has an empty entry in 'paper,,firm-13'"),
    (["--jobs", "0"], "argument --jobs: must be at least 1"),
])
def test_battery_command_bad_input_exits_2(capsys, args, needle):
    assert main(["battery", *args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("huntcrossley: error:") and needle in lines[0]


@pytest.mark.parametrize("methods,needle", [
    (["nosuch"], "unknown method(s) nosuch"), (["lm", "lm"], "lm given twice"),
])
def test_the_battery_refuses_bad_methods_for_every_caller(methods, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        battery.run_battery(methods, ["paper"])


def test_the_batterys_default_methods_are_the_registered_ones_but_the_paper_forms():
    assert battery.battery_methods() == [n for n, c in ESTIMATORS.items() if not c.variant_of]
    assert "ekf_paper" not in battery.battery_methods() and "lm" in battery.battery_methods()


# --- health warnings ---------------------------------------------------------------------------


def test_compare_warns_for_each_estimator_not_converged(capsys):
    assert main(["compare", "--duration", "5", "--methods", "lm,ekf_paper", "--json"]) == 0
    captured = capsys.readouterr()
    methods = json.loads(captured.out)["methods"]
    warnings = [line for line in captured.err.splitlines() if "warning" in line]
    expected = [f"huntcrossley: warning: {name}: {r['health']} ({r['health_reason']})"
                for name, r in methods.items() if r["health"] != "converged"]
    assert warnings == expected
    # the paper's EKF form is still moving after 5 s (its K ends far from 300); LM has converged
    assert methods["lm"]["health"] == "converged" and abs(methods["lm"]["K"]["mean"] / 300 - 1) < 0.01
    assert methods["ekf_paper"]["health"] != "converged" and len(warnings) == 1


def constant_rate_csv(path):
    """A press at constant speed: the rate never varies, so K and B cannot be told apart."""
    t = np.arange(3000) * 1e-3
    d = 0.002 + 0.01 * t
    dd = np.full_like(t, 0.01)
    f = d**1.5 * (300.0 + 122.0 * dd)
    with open(path, "w") as fh:
        fh.write("time,depth,depth rate,force\n")
        for row in zip(t, d, dd, f, strict=True):
            fh.write(",".join(f"{v:.12g}" for v in row) + "\n")
    return path


def test_fit_warns_when_the_estimator_is_not_healthy(tmp_path, capsys):
    path = constant_rate_csv(tmp_path / "press.csv")
    assert main(["fit", str(path), "--method", "lm", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    # a constant-speed press determines K (absorbing B times the rate) and n, not B (issue #22)
    assert out["health"] == "partial" and "B not identified" in out["health_reason"]
    assert "K absorbs B times the rate" in out["health_reason"]
    assert out["B"] is None and out["ci95"]["B"] is None and "K absorbs" in out["reasons"]["B"]
    assert out["K"] == pytest.approx(300.0 + 122.0 * 0.01, rel=1e-3) and out["n"] == pytest.approx(1.5)
    line = f"huntcrossley: warning: lm: partial ({out['health_reason']})"
    assert line in captured.err.splitlines()
    # the batch fit has no estimator, so no health
    assert main(["fit", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["health"] is None and out["health_reason"] is None
