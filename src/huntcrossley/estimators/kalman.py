"""The joint state and parameter filters, by their former module name (each filter now has its own
module, its paper-form variant beside it: :mod:`~huntcrossley.estimators.ekf`,
:mod:`~huntcrossley.estimators.ukf`; what they share is :mod:`~huntcrossley.estimators.kalman_common`).
Each name is looked up where it lives now, on first use.
"""

from huntcrossley._lazy import lazy_exports

_COMMON = "huntcrossley.estimators.kalman_common"
_WHERE = {
    "EKF": "huntcrossley.estimators.ekf", "PaperEKF": "huntcrossley.estimators.ekf",
    "UKF": "huntcrossley.estimators.ukf", "PaperUKF": "huntcrossley.estimators.ukf",
    **dict.fromkeys(("BOOTSTRAP", "BOOTSTRAP_MAX", "KALMAN_STATE", "P0", "P0_RELATIVE", "Q",
                     "Q_RELATIVE", "R", "R_RELATIVE", "THETA0", "JointKalman"), _COMMON),
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
