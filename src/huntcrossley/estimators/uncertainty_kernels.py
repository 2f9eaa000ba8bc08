"""The compiled arithmetic of the identification rule (:mod:`~huntcrossley.estimators.uncertainty`):
the pseudo-inverse of a symmetric matrix in unit-diagonal scaling, on which the one data step and
its sandwich covariance (:func:`data_step`), the information of a covariance
(:func:`information`) and the marginal variances of an information matrix with their variance
inflations (:func:`marginal`) rest. Called from Python when an interval or the health is asked
for, never in the 1 kHz loop; compiled because NumPy spent most of such a call on its own
overhead over 3 x 3 matrices (six eigen-decompositions and some forty small products for every
health read after a new sample).

Each function takes its outputs and the scratch arrays ``work`` (``4 x p x p``) and ``vec``
(``4 x p``) from its caller, and allocates nothing. The eigen-decomposition (:func:`_scaled_eigen`)
leaves the scaled submatrix in ``work[0]``, the eigenvectors in ``work[1]`` (``work[2]`` its
scratch) and the kept indices, scales and eigenvalues in ``vec[0]``, ``vec[1]`` and ``vec[2]``;
``vec[3]`` holds a kernel's own mask and ``work[3]`` :func:`data_step`'s pseudo-inverse.
"""

from __future__ import annotations

import math

from huntcrossley._compile import helper, loop, occasional
from huntcrossley.linalg import symmetric_eigen

__all__ = ["data_step", "information", "marginal"]


@occasional  # one copy of the eigen-decomposition for the three kernels
def _scaled_eigen(A, keep, floor, work, vec):
    """The eigen-decomposition of ``A``'s symmetric part on the indices where ``keep`` is non-zero,
    scaled to a unit diagonal (each diagonal entry floored at ``floor``): returns their number
    ``m``; the indices in ``vec[0, :m]``, the scales in ``vec[1, :m]``, the eigenvalues
    (ascending) in ``vec[2, :m]``, the eigenvectors in the columns of ``work[1, :m, :m]``."""
    p = A.shape[0]
    idx, scale, w = vec[0], vec[1], vec[2]
    m = 0
    for i in range(p):
        if keep[i] != 0.0:
            idx[m] = i
            scale[m] = math.sqrt(max(A[i, i], floor))
            m += 1
    sub = work[0, :m, :m]
    for a in range(m):
        i = int(idx[a])
        for b in range(m):
            j = int(idx[b])
            sub[a, b] = (0.5 * A[i, j] + 0.5 * A[j, i]) / (scale[a] * scale[b])  # no overflow
    symmetric_eigen(sub, w[:m], work[1, :m, :m], work[2, :m, :m])
    return m


@helper
def _pseudo_inverse(A, keep, floor, rel, pinv, work, vec):
    """``pinv``: the pseudo-inverse of ``A``'s symmetric part on the kept indices in unit-diagonal
    scaling (eigenvalues up to ``rel`` times the largest dropped: a direction without variance or
    information gets none), zero elsewhere."""
    p = A.shape[0]
    m = _scaled_eigen(A, keep, floor, work, vec)
    idx, scale, w, V = vec[0], vec[1], vec[2], work[1]
    for i in range(p):
        for j in range(p):
            pinv[i, j] = 0.0
    if m == 0:
        return
    cut = rel * max(w[m - 1], 1e-300)
    for a in range(m):
        for b in range(m):
            v = 0.0
            for k in range(m):
                if w[k] > cut:
                    v += V[a, k] / w[k] * V[b, k]
            pinv[int(idx[a]), int(idx[b])] = v / (scale[a] * scale[b])


@loop(release_gil=False)
def data_step(M, M2, score, sigma2, keep, step, cov, work, vec):
    """One Gauss-Newton step on weighted data and its sandwich covariance
    (:func:`huntcrossley.estimators.uncertainty.data_step`): ``step = M^+ score``, ``cov = sigma2
    M^+ M2 M^+`` with ``M^+`` the pseudo-inverse on the kept indices (``keep`` non-zero), in
    unit-diagonal scaling. False (outputs unset) if ``M`` or ``sigma2`` is not finite or a kept
    diagonal entry of ``M`` is not positive."""
    p = M.shape[0]
    if not math.isfinite(sigma2):
        return False
    for i in range(p):
        for j in range(p):
            if not math.isfinite(M[i, j]):
                return False
        if keep[i] != 0.0 and not M[i, i] > 0.0:
            return False
    pinv = work[3]
    _pseudo_inverse(M, keep, 0.0, 1e-12, pinv, work, vec)
    for i in range(p):
        v = 0.0
        for k in range(p):
            v += pinv[i, k] * score[k]
        step[i] = v
    half = work[0]
    for i in range(p):  # (sigma2 M^+) M2, then times M^+
        for j in range(p):
            v = 0.0
            for k in range(p):
                v += sigma2 * pinv[i, k] * M2[k, j]
            half[i, j] = v
    for i in range(p):
        for j in range(p):
            v = 0.0
            for k in range(p):
                v += half[i, k] * pinv[k, j]
            cov[i, j] = v
    return True


@loop(release_gil=False)
def information(cov, info, work, vec):
    """The information matrix of a covariance through its eigenvalues in unit-diagonal scaling
    (:func:`huntcrossley.estimators.uncertainty.information_of`): a direction of variance up to
    ``1e-14`` times the largest gets none. False (``info`` unset) if ``cov`` is not finite."""
    p = cov.shape[0]
    keep = vec[3]
    for i in range(p):
        keep[i] = 1.0
        for j in range(p):
            if not math.isfinite(cov[i, j]):
                return False
    _pseudo_inverse(cov, keep, 1e-300, 1e-14, info, work, vec)
    return True


@loop(release_gil=False)
def marginal(info, keep, var, vif, work, vec):
    """The marginal variances of the parameters an information matrix ``info`` holds on the kept
    indices (``keep`` non-zero), and each one's variance inflation (marginal over conditional, in
    unit-diagonal scaling), into ``var`` and ``vif`` (their kept entries, in index order)
    (:func:`huntcrossley.estimators.uncertainty.marginal`): inf for a parameter without
    information of its own or along a direction the information does not reach (eigenvalues up
    to ``1e-12``, loading it by more than ``1e-6``), and for all where the kept information is not
    finite."""
    p = info.shape[0]
    sub_keep = vec[3]
    n_kept = 0
    finite = True
    for i in range(p):
        sub_keep[i] = 1.0 if keep[i] != 0.0 and info[i, i] > 0.0 else 0.0
        if keep[i] != 0.0:
            var[n_kept] = math.inf
            vif[n_kept] = math.inf
            n_kept += 1
            for j in range(p):
                if keep[j] != 0.0 and not math.isfinite(info[i, j]):
                    finite = False
    if not finite:  # information that is not finite determines nothing
        return
    m = _scaled_eigen(info, sub_keep, 0.0, work, vec)
    idx, w, V = vec[0], vec[2], work[1]
    for a in range(m):
        loads = 0.0
        inflation = 0.0
        for k in range(m):
            if w[k] > 1e-12:
                inflation += V[a, k] / w[k] * V[a, k]
            else:
                loads += V[a, k] * V[a, k]
        if loads > 1e-6:
            continue
        out = 0  # the position of index idx[a] among the kept ones
        for i in range(int(idx[a])):
            if keep[i] != 0.0:
                out += 1
        var[out] = inflation / info[int(idx[a]), int(idx[a])]
        vif[out] = inflation
