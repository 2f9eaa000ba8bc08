"""When a joint Kalman filter cannot follow: its measurement updates refused in a row.

The innovation test (``policy.gate``) finds a changed material by the prediction errors it
rejects in a row. A filter can also accept a sample and then refuse its own step, where the
step would leave the plausibility box: a material many times stiffer than the state can reach
in one step. Those refusals are counted here; ``STREAK`` of them in a row are a changed material
too, and the filter starts again as the innovation test's change makes it (docs/estimators.md,
"Bad samples").
"""

from __future__ import annotations

from huntcrossley._compile import helper
from huntcrossley.estimators.kalman_data import fit_reset
from huntcrossley.estimators.policy import REJECTED, STREAK

__all__ = ["after_update"]


@helper
def after_update(s, g, status):
    """``status`` of a measurement update, counting the refused ones in a row (``s.refused``);
    at ``STREAK`` the filter starts again from the coming samples (scale-free) or reopens its
    parameters' variances (plain)."""
    if status != REJECTED:
        s.refused[0] = 0.0
        return status
    s.refused[0] += 1.0
    if s.refused[0] >= STREAK:
        s.refused[0] = 0.0
        s.changes[0] += 1.0
        if g.scale_free != 0.0:
            s.started[0] = 0.0
            s.boot_n[0] = 0.0
        else:
            for i in range(3):
                s.P[2 + i, 2 + i] += s.reopen[i]
            fit_reset(s)
    return status
