"""The teleoperator with its defaults on materials from a soft gel to a near-rigid one: bounded
forces, a hand-over, and the force MSE of docs/teleoperation.md ("Any material")."""

import numpy as np
import pytest

from huntcrossley.experiments.teleop_report import teleop_result
from huntcrossley.teleop import simulate_teleop
from huntcrossley.teleop.scale import PEAK_FORCE, for_material, peak_depth
from huntcrossley.teleop.setup import TELEOP


def _run(K, B, n, estimator):
    run = simulate_teleop(TELEOP.with_(K=K, B=B, n=n, duration=15.0, estimator=estimator),
                          monitor=False)
    return run, teleop_result(run)


@pytest.mark.parametrize("estimator", ["chebyshev_kf", "guape"])
def test_a_stiff_rubber_is_pressed_with_a_hands_force(estimator):
    # chebyshev_kf's rate coefficients, unidentified while the push is quasi-static, were fed back
    # as the follower's force compensation: it oscillated without bound (1.5e17 N at 47 km in);
    # GuAPE's a-priori excess pushed it 0.77 mm in (73 N) against a static depth of 54 um
    run, r = _run(4e5, 8e3, 1.2, estimator)
    assert r["status"] == "ok" and r["handover_start"] is not None
    # the static equilibrium: the master's spring and the contact share the operator's peak push,
    # so the contact force peaks at PEAK_FORCE (3 N) at the depth (F / K)^(1/n)
    assert r["peak_force"] == PEAK_FORCE
    assert r["peak_contact_force"] <= 1.2 * PEAK_FORCE
    depth = run.x_f - run.setup.x_e
    assert depth.max() <= 1.2 ** (1 / 1.2) * peak_depth(4e5, 1.2, PEAK_FORCE)
    # what the operator feels stays within the master's limits, far inside them here
    limits = r["render_limit"]
    assert np.abs(run.F_render).max() <= 1.2 * PEAK_FORCE <= TELEOP.force_limit
    assert limits["max_abs_rate"] <= TELEOP.force_rate_limit
    assert limits["force_limited"] == limits["rate_limited"] == limits["not_a_number"] == 0


def test_the_follower_holds_what_the_a_priori_excess_pushes_it_in_with():
    # GuAPE's compensation starts prior_scale times the contact force: (prior_scale - 1) k of
    # stiffness pushing the follower in, held while 1 + c1 c2 > b (prior_scale - 1) k; the
    # paper's gains hold its material's 6.2 times over, and the gains keep that margin
    K, n = 300.0, 1.5
    k_paper = n * 3.0 / (3.0 / K) ** (1 / n)  # the law's slope n F / d at 3 N
    margin = (1 + 20.0 * 20.0) / (0.5 * k_paper / 0.75)
    assert margin == pytest.approx(6.204, abs=1e-3)
    for K, B, n in [(2e4, 800.0, 1.3), (4e5, 8e3, 1.2), (1e6, 1e4, 1.5), (1e6, 1e4, 1.0)]:
        s = for_material(TELEOP.with_(K=K, B=B, n=n))
        k = n * 3.0 / (3.0 / K) ** (1 / n)
        push = (s.prior_scale - 1) * k / s.mass
        assert s.c1 == s.c2 and 1 + s.c1 * s.c2 == pytest.approx(margin * push, rel=1e-9)
        assert s.c1 * s.dt < 1  # the explicitly stepped loop stays well inside its stable range
        assert s.forgetting == pytest.approx(0.8 * (20.0 / s.c1) ** 0.5, rel=1e-12)
    soft = for_material(TELEOP.with_(K=10.0, B=2.0, n=1.5))
    assert (soft.c1, soft.c2) == (TELEOP.c1, TELEOP.c2)  # already held: the paper's gains
    mine = for_material(TELEOP.with_(K=4e5, B=8e3, n=1.2, c1=30.0))
    assert (mine.c1, mine.c2, mine.forgetting) == (30.0, TELEOP.c2, TELEOP.forgetting)  # kept


def test_the_handover_tolerance_follows_the_operators_force():
    assert for_material(TELEOP.with_(K=2e3, B=300.0, n=1.5)).handover_tol == TELEOP.handover_tol
    light = for_material(TELEOP.with_(K=2e3, B=300.0, n=1.5, peak_force=0.3))
    assert light.handover_tol == pytest.approx(0.001, rel=1e-12)  # 0.01 N at 3 N
    mine = for_material(TELEOP.with_(K=2e3, B=300.0, n=1.5, peak_force=0.3, handover_tol=0.02))
    assert mine.handover_tol == 0.02


@pytest.mark.parametrize("K, B, n, estimator", [
    (10.0, 2.0, 1.5, "guape"),  # soft gel
    (2e4, 800.0, 1.3, "lm"),  # rubber
    (1e6, 1e4, 1.5, "guape"),  # near-rigid, where GuAPE ran away
    (1e6, 1e4, 1.0, "ukf"),  # near-rigid
    (5e3, 200.0, 2.5, "chebyshev_kf"),
])
def test_a_material_is_rendered_within_five_percent(K, B, n, estimator):
    _, r = _run(K, B, n, estimator)
    assert r["status"] == "ok" and r["handover_start"] is not None
    assert r["force_mse_last_2s"] <= (0.05 * r["environment_force_rms"]) ** 2
    assert r["peak_contact_force"] <= 2.5 * PEAK_FORCE  # the master's first contact: 2.1x at n = 2.5
