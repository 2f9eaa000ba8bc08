"""The teleoperator for a material of any scale: an operator who presses as a hand does, and a
basis that covers the depths that follow (:func:`for_material`).

The paper's operator pushes with ``2.5 + 0.5 sin 6t`` N on its one material (section VI): about
3 N of contact, 31-54 mm deep, inside the Chebyshev basis's 100 mm (``L_d = 2 / N_d``). The same
push on a very soft gel goes far past the basis (the follower runs out of its range), and on a
stiff material to micrometres. For a material other than the paper's, :func:`for_material`
chooses what the setup leaves at the paper's values:

- the operator's force, so that the contact force peaks at ``peak_force`` (default
  :data:`PEAK_FORCE`, the paper's operator's 3 N): at the static depth ``d_p = (F_p / K)^(1/n)``
  the user's peak force is ``F_p`` plus the master's spring at ``x_e + d_p``; bias and amplitude
  keep the paper's 5 : 1;
- the basis range, ``L_d = d_p L_paper / d_paper`` (the paper's headroom: its basis is 2.15 times
  its static peak depth), and the taper depth with it (the paper's 5 % of ``L_d``);
- the hand-over tolerance in proportion to ``peak_force`` (the paper's 0.01 N at 3 N);
- for a stiff material, the devices' mass and damping, so that the explicitly stepped devices hold
  the contact instead of bouncing off it (:func:`_devices`);
- for a stiff material, the follower's backstepping gains, so that its tracking loop holds what
  GuAPE's a-priori excess pushes it in with, and with them the accumulation's forgetting
  (:func:`_gains`).

The paper's scenario (its material, ``peak_force`` not given) is returned unchanged, and so is
any setting the setup gives itself (an operator trace, another bias, amplitude, basis, taper,
tolerance, mass, damping, gains or forgetting).
"""

from __future__ import annotations

from huntcrossley import paper
from huntcrossley._validate import InputError

__all__ = ["PEAK_FORCE", "for_material", "peak_depth", "target_peak"]

#: the contact force a hand's default push peaks at (N): the paper's operator's 2.5 + 0.5 N
PEAK_FORCE = paper.USER_FORCE["bias"] + paper.USER_FORCE["amplitude"]


def peak_depth(K, n, force):
    """The static depth (m) at which a material ``K d^n`` pushes back with ``force`` N."""
    return (force / K) ** (1.0 / n)


def _first_material(setup):
    return setup.K, setup.B, setup.n


def is_papers_material(setup):
    """Whether the setup's (first) material is the paper's, in the built-in environment."""
    return (setup.environment is None
            and (setup.K, setup.B, setup.n) == tuple(paper.MATERIAL[k] for k in ("K", "B", "n")))


def for_material(setup):
    """The setup as it runs (module docstring): the operator's force and the basis range chosen
    from the material where the setup leaves them at the paper's values; ``setup`` itself for the
    paper's scenario, a user's environment, or where nothing is left to choose."""
    from huntcrossley.teleop.setup import TELEOP

    if setup.environment is not None or (setup.peak_force is None and is_papers_material(setup)):
        return setup
    force = PEAK_FORCE if setup.peak_force is None else setup.peak_force
    K, _, n = _first_material(setup)
    depth = peak_depth(K, n, force)
    changes = {}
    if (setup.operator_trace is None and setup.user_bias == TELEOP.user_bias
            and setup.user_amplitude == TELEOP.user_amplitude):
        push = force + setup.stiffness * (setup.x_e + depth)
        share = push / PEAK_FORCE
        changes.update(user_bias=TELEOP.user_bias * share, user_amplitude=TELEOP.user_amplitude * share)
    if setup.n_delta == TELEOP.n_delta and setup.taper_depth == TELEOP.taper_depth:
        paper_depth = peak_depth(paper.MATERIAL["K"], paper.MATERIAL["n"], PEAK_FORCE)
        basis = depth * (2.0 / TELEOP.n_delta) / paper_depth
        changes.update(n_delta=2.0 / basis, taper_depth=TELEOP.taper_depth * TELEOP.n_delta / 2.0 * basis)
    if setup.handover_tol == TELEOP.handover_tol and force != PEAK_FORCE:
        changes["handover_tol"] = TELEOP.handover_tol * force / PEAK_FORCE
    try:
        changes.update(_devices(setup, n * force / depth))
        changes.update(_gains(setup.with_(**changes), n * force / depth))
        return setup.with_(**changes) if changes else setup
    except InputError as exc:  # name the material the choice was made for, not only what it gave
        raise InputError(f"the material K={K:g}, n={n:g} pressed with {force:g} N (a depth of {depth:.3g} m) "
                         f"asks for settings beyond their bounds ({exc}); give the devices, the operator "
                         "and the basis in the setup, or another peak_force") from None


def _paper_margin():
    """How many times the paper's tracking loop holds the stiffness its a-priori excess pushes
    the follower in with (:func:`_gains`): ``(1 + c1 c2) / (b (prior_scale - 1) k)`` with the
    paper's devices and gains, ``k`` its material's slope at the paper's operator's peak force."""
    from huntcrossley.teleop.setup import TELEOP

    K, n = paper.MATERIAL["K"], paper.MATERIAL["n"]
    k = n * PEAK_FORCE / peak_depth(K, n, PEAK_FORCE)
    return (1.0 + TELEOP.c1 * TELEOP.c2) / ((TELEOP.prior_scale - 1.0) * k / TELEOP.mass)


def _gains(setup, stiffness):
    """The follower's backstepping gains for a contact of ``stiffness`` N/m, where the setup
    leaves them at the paper's. GuAPE compensates ``theta_hat^T phi``, which starts at
    ``prior_scale`` times the projection: until the estimate converges the compensation exceeds
    the contact force by ``(prior_scale - 1)`` of it, a force that pushes the follower into the
    material with stiffness ``e k``, ``e = prior_scale - 1``. The tracking errors then obey
    ``s^2 + (c1 + c2) s + 1 + c1 c2 - b e k`` (``b = 1 / mass``), which holds the follower only
    while ``1 + c1 c2 > b e k``; the paper's gains do so 6.2 times over on its material and not
    at all on a stiff one (with the paper's gains GuAPE runs far deeper into a stiff rubber than
    its static depth at 3 N, ``benchmarks/teleop_cases.py --group materials``). So
    ``c1 = c2 = c`` with ``1 + c^2`` the paper's margin times ``b e k``, never below the
    paper's. ``c dt`` is largest on the stiffest contacts (that script's margin table); a contact
    so stiff that ``c dt`` nears 2 is more than the explicitly stepped loop can hold, whatever
    the gains.

    With the gains raised, the accumulation's forgetting (where the setup leaves it at the
    default, 0.8 /s; the paper has none) becomes ``0.8 sqrt(c1_paper / c)``: a stiffer loop holds
    the follower on its smooth reference, so the data excite the estimate less per second and the
    accumulation must remember longer; with 0.8 /s the estimate wanders along the basis's poorly
    excited directions where the gains are raised most (``benchmarks/teleop_cases.py --group
    materials`` compares the two per material: where the gains are raised least, 0.8 /s does as
    well)."""
    import math

    from huntcrossley.teleop.setup import TELEOP

    if setup.c1 != TELEOP.c1 or setup.c2 != TELEOP.c2:
        return {}
    need = _paper_margin() * (setup.prior_scale - 1.0) * stiffness / setup.mass
    if need <= 1.0 + setup.c1 * setup.c2:
        return {}
    c = math.sqrt(need - 1.0)
    out = {"c1": c, "c2": c}
    if setup.forgetting == TELEOP.forgetting:
        out["forgetting"] = TELEOP.forgetting * math.sqrt(TELEOP.c1 / c)
    return out


def _devices(setup, stiffness):
    """The devices' mass and damping for a contact of ``stiffness`` N/m (the law's slope at the
    peak depth), where the paper's would not hold it: both devices are stepped by explicit Euler,
    which in contact is stable only while the damping exceeds ``stiffness dt``. Then, with
    ``b = k dt^2 / m`` (the mass raised so that ``b <= 1.2``) and ``a = c dt / m``, the damping is
    the smaller of critical (``a = 2 sqrt(b)``) and the middle of the stable band ``(b, 2)``, which
    also keeps free motion (``a < 2``) stable; and the a-priori set's excess over the projection
    (``prior_scale - 1``, the paper's 0.5) at most ``0.12 / b``. Nothing changes for a soft
    material, nor where the setup gives its own mass or damping."""
    import math

    from huntcrossley.teleop.setup import TELEOP

    dt = setup.dt
    if (stiffness * dt <= setup.damping or setup.mass != TELEOP.mass
            or setup.damping != TELEOP.damping):
        return {}
    mass = max(setup.mass, stiffness * dt**2 / 1.2)
    b = stiffness * dt**2 / mass
    a = min(2.0 * math.sqrt(b), (b + 2.0) / 2.0)
    out = {"mass": mass, "damping": max(setup.damping, a * mass / dt)}
    if setup.prior_scale == TELEOP.prior_scale:
        # GuAPE's control cancels the device's damping and compensates the a-priori force, so until
        # its estimate converges the devices carry (prior_scale - 1) of the contact's stiffness
        # undamped: kept to 0.12 in b (found by runs: 1.5 diverged at K = 1e6, 1.1 held)
        excess = min(TELEOP.prior_scale - 1.0, 0.12 / b)
        out["prior_scale"] = 1.0 + excess
    return out


def target_peak(setup):
    """The contact force (N) the operator was chosen for (None: the paper's operator, a user's
    environment)."""
    if setup.environment is not None or (setup.peak_force is None and is_papers_material(setup)):
        return None
    return PEAK_FORCE if setup.peak_force is None else float(setup.peak_force)
