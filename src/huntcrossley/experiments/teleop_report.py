"""The ``teleop`` experiment's report: whether a run is the paper's section VI scenario (so that
the paper's printed values apply to it), a run's result with those values, and its text report.
The command line prints what these give."""

from __future__ import annotations

import dataclasses

from huntcrossley import paper
from huntcrossley._text import coef, sci

__all__ = ["format_teleop", "paper_comparable", "render_limit_line", "teleop_result"]


def paper_comparable(setup):
    """Whether a run is the paper's section VI scenario, so that its printed values apply."""
    from huntcrossley.teleop.setup import TELEOP

    same = ("rtt", "duration", "dt", "K", "B", "n", "x_e", "user_bias", "user_amplitude",
            "user_omega", "terms", "n_delta")
    return (all(getattr(setup, f) == getattr(TELEOP, f) for f in same) and setup.ideal_channel
            and setup.estimator == "guape" and setup.material_step is None and setup.layer is None
            and setup.surface_motion is None and setup.environment is None
            and setup.operator_trace is None
            and not (setup.noise_force or setup.noise_position or setup.noise_velocity))


def teleop_result(run):
    """The result of a teleoperation run as the ``teleop`` command reports it.

    Parameters
    ----------
    run : TeleopRun
        A run of :func:`huntcrossley.teleop.simulate_teleop`.

    Returns
    -------
    dict
        The run's ``summary()``, with its outcome (``status``, ``status_reason``,
        ``environment_force_rms``: :func:`huntcrossley.teleop.outcome.outcome`), ``paper``
        (the paper's section VI values where the run is its scenario, :func:`paper_comparable`,
        else None), ``environment`` (the environment's description) and ``setup`` (the setup's
        fields but a user's environment object).
    """
    from huntcrossley.teleop.environment import environment_for
    from huntcrossley.teleop.outcome import outcome
    from huntcrossley.teleop.scale import target_peak

    setup = run.setup
    result = run.summary()
    result.update(outcome(run))
    result["peak_force"] = target_peak(setup)
    result["peak_contact_force"] = float(run.F_e.max()) if len(run.t) else None
    comparable = paper_comparable(setup)
    result["paper"] = ({k: paper.TELEOP[k] for k in ("rtt", "theta_hat", "force_mse", "switch_time")}
                       if comparable else None)
    result["environment"] = environment_for(setup).describe()
    result["setup"] = {f.name: getattr(setup, f.name) for f in dataclasses.fields(setup)
                       if f.name != "environment"}
    return result


def format_teleop(run, result, comparable):
    """The ``teleop`` report as lines of text."""
    from huntcrossley.teleop.outcome import delay_words

    setup = run.setup
    fmt = ", ".join
    channel = ("delays from " + str(setup.delay_trace) if setup.delay_trace else
               f"RTT {setup.rtt:g} s") + (
        f", jitter {1e3 * setup.jitter:g} ms ({setup.jitter_dist})" if setup.jitter else "") + (
        f", loss {100 * setup.loss:g} %" + (f" in bursts of {setup.burst:g}" if setup.burst > 1 else "")
        if setup.loss else "") + (f", reordering {100 * setup.reorder:g} %" if setup.reorder else "")
    lines = [f"Teleoperation, {channel}, {setup.duration:g} s at {1 / setup.dt:g} Hz, follower: "
             + ("GuAPE" if setup.estimator == "guape" else f"{setup.estimator} (baseline controller)")
             + ("" if run.completed else "  (DIVERGED: record cut short)"),
             f"  status: {result['status']}: {result['status_reason']}",
             f"  environment: {result['environment']}"]
    if setup.noise_force or setup.noise_position or setup.noise_velocity:
        lines.append(f"  sensor noise (follower): force {setup.noise_force:g} N, position "
                     f"{setup.noise_position:g} m, velocity {setup.noise_velocity:g} m/s (seed {setup.seed})")
    if result["model_kind"] == "chebyshev":
        lines.append("  theta (projection)  = [" + fmt(coef(v) for v in result["theta_true"]) + "]")
        lines.append("  theta_hat (final)   = [" + fmt(coef(v) for v in result["theta_hat"]) + "]")
    else:
        K, B, n = result["theta_hat"][:3]
        lines.append(f"  K, B, n (final)     = {K:.4g}, {B:.4g}, {n:.4g}")
    if comparable:
        lines.append("  paper's theta_hat   = [" + fmt(f"{v:.3f}" for v in paper.TELEOP["theta_hat"]) + "]")
    sw = result["switch_time"]
    if sw is not None:
        lines.append(f"  switch (sigmoid midpoint) at {sw:.2f} s"
                     + (" (paper: about 2.5 s)" if comparable else ""))
    elif result["channel"]["backward"]["delivered"] == 0:
        lines.append(f"  no hand-over: no estimate reached the master in {setup.duration:g} s "
                     f"({delay_words(run, 1)})")
    elif result["status"] in ("no hand-over", "incomplete"):
        lines.append(f"  no hand-over: {result['status_reason']}")
    if result["force_mse"] is not None:
        lines.append(f"  force MSE after the hand-over = {result['force_mse']:.3e} N^2"
                     + (" (paper: 4.425e-7)" if comparable else "")
                     + f"; corrected Smith output: {result['force_mse_corrected']:.3e}")
    lines.append(f"  force MSE over the last 2 s = {sci(result['force_mse_last_2s'])} N^2 (environment "
                 f"force RMS over the last 2 s = {sci(result['environment_force_rms'])} N)")
    lines.append(f"  transparency (RMS rendered - environment) = {sci(result['transparency_rmse'])} N, "
                 f"minimum rendered force = {sci(result['min_rendered_force'])} N")
    if result["tracking_rmse"] is not None:
        lines.append(f"  tracking RMSE (follower - delayed master) = {result['tracking_rmse']:.3e} m")
    else:
        lines.append(f"  tracking RMSE: - (no command reached the follower in {setup.duration:g} s; "
                     f"{delay_words(run, 0)})")
    limits = render_limit_line(result.get("render_limit"))
    if limits:
        lines.append(limits)
    for name, c in result["channel"].items():
        lines.append(f"  {name} channel: {c['sent']} sent, {c['delivered']} delivered, {c['lost']} lost, "
                     f"{c['late_dropped']} dropped as late, {c['in_flight']} in flight at the end")
    return lines


def render_limit_line(limit):
    """The master's render limits and how often each clamped (a run summary's ``render_limit``),
    as one line of a text report; None where the run does not know the counts."""
    if not limit or limit.get("force_limited") is None:
        return None
    counts = (f"{limit['force_limited']} periods clamped at the force limit",
              f"{limit['rate_limited']} by the rate limit", f"{limit['not_a_number']} with a NaN demand")
    return (f"  render limits {limit['force_limit']:g} N, {limit['force_rate_limit']:g} N/s: "
            + ", ".join(counts))


