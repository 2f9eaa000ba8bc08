"""The per-period record of a teleoperation run: one row per control period, these columns.

=================  ================================================================================
column             meaning
=================  ================================================================================
t                  time (s)
x_m, v_m           master position (m), velocity (m/s), at the start of the period
x_f, v_f           follower position, velocity, at the start of the period
r                  the follower's reference: the position in the newest forward packet it holds
F_u                user force on the master (N)
F_render           force rendered to the user (N)
F_corrected        the corrected Smith output (not rendered, for comparison)
F_e                contact force measured at the follower (N)
F_env_master       the environment's force at the master's position and velocity (N)
alpha              hand-over blend, 0 (a priori) to 1 (received estimate)
F_hat_follower     the follower's estimated force at its own state, before this period's update
lambda_min         smallest eigenvalue of GuAPE's M (NaN unless monitored, or for another estimator)
u_f                the follower's control force (N)
F1, F2             the a-priori and the received model's forces at the master (untapered, N)
surface            the environment's surface position (m)
age_fwd            age of the forward packet the follower holds (s; NaN before the first)
age_bwd            age of the backward packet the master holds (s; NaN before the first)
rtt_measured       round trip measured by the master from the echoed time stamp (s)
=================  ================================================================================
"""

from __future__ import annotations

__all__ = ["COL", "SIGNALS"]

SIGNALS = ("t", "x_m", "v_m", "x_f", "v_f", "r", "F_u", "F_render", "F_corrected", "F_e",
           "F_env_master", "alpha", "F_hat_follower", "lambda_min", "u_f", "F1", "F2", "surface",
           "age_fwd", "age_bwd", "rtt_measured")
COL = {name: i for i, name in enumerate(SIGNALS)}
(T, X_M, V_M, X_F, V_F, R, F_U, F_RENDER, F_CORRECTED, F_E, F_ENV_MASTER, ALPHA, F_HAT_FOLLOWER,
 LAMBDA_MIN, U_F, F1, F2, SURFACE, AGE_FWD, AGE_BWD, RTT_MEASURED) = range(len(SIGNALS))
