"""Fit K, B, n to a recorded contact, and say what the data can identify.

The default fit is nonlinear least squares of ``F = K d^n + B d^n dd`` over every in-contact sample
(``0 < d <= max_depth``), solved by the same Levenberg-Marquardt kernel the online ``lm`` estimator
uses (:func:`huntcrossley.estimators.nonlinear.fit_least_squares`), started from the log-linear fit
``ln F = ln K + n ln d``. ``method`` may instead name any online estimator, run over the record; its
final K, B, n are reported with the same statistics.

Confidence intervals are the usual linearised ones: ``cov = s^2 (J^T J)^-1`` with
``s^2 = SSR / (N - p)``, half-width ``t_{0.975, N-p} sqrt(cov_ii)``.

Identifiability. A parameter's variance inflation factor ``VIF_i = 1 / (1 - R_i^2)``, ``R_i^2`` the
fit of its Jacobian column on the others', measures how collinear it is. When ``VIF_B > 1000`` (the
approach speed barely varies, so ``B d^n dd`` is ``K d^n`` times a constant), B is reported as not
identifiable and the model refitted without it: K then stands for ``K + B mean(dd)``. When
``VIF_n > 1e4`` (the depth barely varies), n is flagged likewise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import stdtrit

from huntcrossley._validate import InputError
from huntcrossley.contact import hunt_crossley_force, hunt_crossley_jacobian
from huntcrossley.estimators import ESTIMATORS, make
from huntcrossley.estimators.nonlinear import fit_least_squares
from huntcrossley.io import Record

__all__ = ["FitResult", "MIN_SAMPLES", "VIF_LIMIT", "fit_record"]

MIN_SAMPLES = 10
VIF_LIMIT = {"B": 1e3, "n": 1e4}


@dataclass
class FitResult:
    """What :func:`fit_record` reports."""

    K: float
    B: float | None
    n: float
    ci95: dict
    identifiable: dict
    reasons: dict
    force_rmse: float
    r2: float
    samples_used: int
    depth_range: tuple
    method: str
    vif: dict
    d: np.ndarray = field(repr=False)
    dd: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)

    def predict(self, d, dd):
        """Force of the fitted law at (d, dd) (the raw law, unclipped, as fitted)."""
        return hunt_crossley_force(d, dd, self.K, self.B or 0.0, self.n, clip_tensile=False)

    def as_dict(self):
        return {"K": self.K, "B": self.B, "n": self.n, "ci95": self.ci95,
                "identifiable": self.identifiable, "reasons": self.reasons,
                "force_rmse": self.force_rmse, "r2": self.r2, "samples_used": self.samples_used,
                "depth_range": list(self.depth_range), "method": self.method, "vif": self.vif}


def _jacobian(theta, d, dd, with_b):
    K, B, n = theta
    J = hunt_crossley_jacobian(d, dd, K, B, n)
    F = hunt_crossley_force(d, dd, K, B, n, clip_tensile=False)
    return (J if with_b else J[:, [0, 2]]), F


def _vif(J):
    """Variance inflation factor of each column of J (after centring-free scaling)."""
    Js = J / np.linalg.norm(J, axis=0)
    out = []
    for i in range(J.shape[1]):
        others = np.delete(Js, i, axis=1)
        coef, *_ = np.linalg.lstsq(others, Js[:, i], rcond=None)
        resid = Js[:, i] - others @ coef
        r2 = 1.0 - resid @ resid  # columns have unit norm
        out.append(math.inf if r2 >= 1.0 else 1.0 / (1.0 - r2))
    return out


def _initial(d, force):
    pos = force > 0
    if pos.sum() < 3:
        return np.array([1.0, 0.0, 1.0])
    n, lnk = np.polyfit(np.log(d[pos]), np.log(force[pos]), 1)
    return np.array([math.exp(lnk), 0.0, n])


def _solve(d, dd, force, with_b, theta0):
    theta = theta0.copy()
    rate = dd if with_b else np.zeros_like(dd)
    if not with_b:
        theta[1] = 0.0
    return fit_least_squares(theta, d, rate, force, max_iter=500, xtol=1e-13, gtol=0.0)


def fit_record(record: Record, *, method="batch", max_depth=None):
    """Fit K, B, n to ``record`` (module docstring).

    Parameters
    ----------
    record : Record
    method : str
        ``"batch"`` (default) or the name of an online estimator estimating K, B, n.
    max_depth : float, optional
        Use only samples with depth at most this (m).

    Returns
    -------
    FitResult
    """
    if method != "batch":
        if method not in ESTIMATORS:
            raise InputError(f"unknown method {method!r}; choose batch or one of {', '.join(ESTIMATORS)}")
        if not ESTIMATORS[method].estimates_hc:
            raise InputError(f"{method} estimates Chebyshev coefficients, not K, B, n")
    keep = record.d > 0
    if max_depth is not None:
        if not (max_depth > 0 and math.isfinite(max_depth)):
            raise InputError(f"max depth must be a positive number, got {max_depth}")
        keep &= record.d <= max_depth
    if not keep.any():
        raise InputError("no sample is in contact (depth > 0): check the contact offset and units")
    d, dd, force = record.d[keep], record.dd[keep], record.force[keep]
    if len(d) < MIN_SAMPLES:
        raise InputError(f"only {len(d)} samples in contact; the fit needs at least {MIN_SAMPLES}")

    theta0 = _initial(d, force)
    with_b = True
    reasons = {}
    if method == "batch":
        theta = _solve(d, dd, force, True, theta0)
    else:
        est = make(method)
        est.run(d, dd, force)
        theta = np.array([est.K, est.B, est.n])
    J, _ = _jacobian(theta, d, dd, True)
    vif = dict(zip(("K", "B", "n"), _vif(J), strict=True))
    if vif["B"] > VIF_LIMIT["B"]:
        with_b = False
        spread = np.std(dd) / max(abs(np.mean(dd)), 1e-12)
        reasons["B"] = (f"B d^n dd is collinear with K d^n (VIF {vif['B']:.3g}): the rate barely varies "
                        f"(std/mean {spread:.3g}); K includes B times the mean rate "
                        f"{np.mean(dd):.3g} m/s")
        if method == "batch":
            theta = _solve(d, dd, force, False, theta0)
        else:
            theta = np.array([theta[0] + theta[1] * np.mean(dd), 0.0, theta[2]])
    J, F = _jacobian(theta, d, dd, with_b)
    names = ["K"] + (["B"] if with_b else []) + ["n"]
    resid = force - F
    dof = max(len(d) - len(names), 1)
    s2 = resid @ resid / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        half = stdtrit(dof, 0.975) * np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        half = np.full(len(names), math.inf)
    values = {"K": theta[0], "B": theta[1], "n": theta[2]}
    ci95 = {name: [values[name] - h, values[name] + h] for name, h in zip(names, half, strict=True)}
    ci95.setdefault("B", None)
    identifiable = {"K": True, "B": with_b, "n": True}
    vif_final = dict(zip(names, _vif(J), strict=True))
    if not with_b:
        vif_final["B"] = vif["B"]
    if vif_final["n"] > VIF_LIMIT["n"]:
        identifiable["n"] = False
        reasons["n"] = f"n is collinear with K (VIF {vif_final['n']:.3g}): the depth range is too narrow"
    ss_tot = np.sum((force - force.mean()) ** 2)
    return FitResult(
        K=float(theta[0]), B=float(theta[1]) if with_b else None, n=float(theta[2]), ci95=ci95,
        identifiable=identifiable, reasons=reasons,
        force_rmse=float(math.sqrt(np.mean(resid**2))),
        r2=float(1.0 - resid @ resid / ss_tot) if ss_tot > 0 else math.nan,
        samples_used=int(len(d)), depth_range=(float(d.min()), float(d.max())), method=method,
        vif={k: float(v) for k, v in vif_final.items()}, d=d, dd=dd, force=force,
    )
