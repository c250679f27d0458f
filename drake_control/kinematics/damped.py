"""The damped least-squares inverse of a Jacobian: exact away from singularities, bounded at them.

Where a law needs J^-1 (7.27, 7.40) it uses `damped_solve`: the exact
solution while the smallest singular value of J is above a threshold, and a
damped one below it, so a singular pose gives finite torques, never NaN.
"""

from __future__ import annotations

import numpy as np


def _damping_squared(s_min: float, threshold: float, max_damping: float) -> float:
    """lambda^2 of the damped least-squares inverse: 0 above `threshold`."""
    if s_min >= threshold:
        return 0.0
    return max_damping**2 * (1.0 - (s_min / threshold) ** 2)


def damped_inverse(J: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """Returns the damped least-squares inverse J^T (J J^T + lambda^2 I)^-1.

    lambda is zero while the smallest singular value s_min of J is above
    `threshold`, so the result is the exact (pseudo-)inverse there; below it
    lambda^2 = max_damping^2 (1 - (s_min / threshold)^2), which bounds the
    gain at a singularity to 1 / (2 max_damping) instead of infinity.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    damping2 = _damping_squared(s[-1], threshold, max_damping)
    inverse_s = s / (s * s + damping2) if damping2 > 0 else 1.0 / s
    return (Vt.T * inverse_s) @ U.T


def damped_solve(J: np.ndarray, b: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """Returns damped_inverse(J, threshold, max_damping) @ b, cheaply.

    Away from singularities a square J takes one inversion: the smallest
    singular value s_min = 1 / |J^-1|_2 >= 1 / |J^-1|_F, so a Frobenius norm
    of J^-1 below 1 / threshold proves s_min > threshold without an SVD.
    Only otherwise (or for a non-square J) is s_min computed and, below the
    threshold, the damped normal equation solved.
    """
    rows, columns = J.shape
    if rows == columns:
        try:
            J_inv = np.linalg.inv(J)
            entries = J_inv.ravel()
            if entries.dot(entries) * threshold**2 < 1.0:
                return J_inv @ b
        except np.linalg.LinAlgError:
            pass
    if rows < columns:
        JJt = J @ J.T
        damping2 = _right_inverse_damping_squared(J, JJt, threshold, max_damping)
        JJt[np.diag_indices_from(JJt)] += damping2
        return J.T @ np.linalg.solve(JJt, b)
    s_min = np.linalg.svd(J, compute_uv=False)[-1]
    damping2 = _damping_squared(s_min, threshold, max_damping)
    if damping2 == 0.0 and rows == columns:
        return np.linalg.solve(J, b)
    JtJ = J.T @ J
    JtJ[np.diag_indices_from(JtJ)] += damping2
    return np.linalg.solve(JtJ, J.T @ b)


def _right_inverse_damping_squared(
    J: np.ndarray, JJt: np.ndarray, threshold: float, max_damping: float
) -> float:
    """lambda^2 for a wide J (m < n) from its smallest singular value, whose
    square is the smallest eigenvalue of J J^T: a Frobenius norm of
    (J J^T)^-1 below 1 / threshold^2 proves s_min > threshold without an SVD."""
    try:
        entries = np.linalg.inv(JJt).ravel()
        if entries.dot(entries) * threshold**4 < 1.0:
            return 0.0
    except np.linalg.LinAlgError:
        pass
    return _damping_squared(np.linalg.svd(J, compute_uv=False)[-1], threshold, max_damping)


def damped_weighted_solve(
    J: np.ndarray, B: np.ndarray, b: np.ndarray, threshold: float, max_damping: float
) -> np.ndarray:
    """Returns J# b for a wide J (m < n), J# = B^-1 J^T (J B^-1 J^T)^-1 the
    dynamically consistent generalized inverse (B the joint-space inertia).

    Below the singular-value `threshold` of J it is damped as `damped_solve`
    damps J^+: lambda^2 is added to J B^-1 J^T scaled by
    tr(J B^-1 J^T) / tr(J J^T), the mean inverse inertia that the task sees,
    so that for B = b I this is exactly the damped least-squares J^+.
    """
    B_inv_Jt = np.linalg.solve(B, J.T)
    mobility = J @ B_inv_Jt  # (J B^-1 J^T) = Lambda^-1
    JJt = J @ J.T
    damping2 = _right_inverse_damping_squared(J, JJt, threshold, max_damping)
    if damping2 > 0.0:
        scale = np.trace(mobility) / np.trace(JJt)
        mobility[np.diag_indices_from(mobility)] += damping2 * scale
    return B_inv_Jt @ np.linalg.solve(mobility, b)
