"""Redundant arms (n joints > m task axes): the null space of the task and a posture in it.

This goes beyond the chapter, whose J^-1 (7.26, 7.27, 7.38-7.40) exists only
for n = m. For n > m the task leaves n - m joint motions free (the
self-motion); without a law for them they drift. Two classic completions,
written in the chapter's symbols:

* Inverse-Jacobian control (7.27): the damped right pseudo-inverse
  ``J^+ = J^T (J J^T + lambda^2 I)^-1`` plus the posture error projected into
  the null space of J, ``q~ = J^+ x~ + (I - J^+ J) (q_0 - q)`` (the joint
  displacement that reaches x_r to first order and moves the rest of the arm
  toward the posture q_0); ``u = Kp q~ - Kd q'`` as in 7.27.
* Inverse dynamics (7.40, and the force laws 7.46-7.51): the dynamically
  consistent generalized inverse ``J# = B^-1 J^T (J B^-1 J^T)^-1`` in place
  of J^-1, and a posture torque ``N^T tau_0`` with ``N = I - J# J`` and
  ``tau_0 = B^ y_0``, ``y_0 = K_p0 (q_0 - q) - K_d0 q'``. Since
  ``N^T B = B N``, the law is ``u = B^ (y + N y_0) + n^`` with
  ``y = J# (x''_r + Kd x~' + Kp x~ - Jdot q')``, computed as
  ``y_0 + J# (x''_cmd - Jdot q' - J y_0)``. With a perfect model
  ``J B^-1 N^T = 0``: the posture produces no task acceleration, and the
  task-space error dynamics stay the chapter's
  ``x~'' + Kd x~' + Kp x~ = 0``.

Where n = m, J# = J^+ = J^-1 and N = 0: the laws use the chapter's J^-1
unchanged.
"""

from __future__ import annotations

import numpy as np

from drake_control._systems import as_gain
from drake_control.errors import InputError
from drake_control.kinematics.damped import damped_solve, damped_weighted_solve


def dynamically_consistent_inverse(J: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Returns J# = B^-1 J^T (J B^-1 J^T)^-1 (n x m), undamped."""
    B_inv_Jt = np.linalg.solve(B, J.T)
    return B_inv_Jt @ np.linalg.inv(J @ B_inv_Jt)


def null_space_projector(J: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Returns N = I - J# J (n x n), the dynamically consistent null-space projector."""
    return np.eye(J.shape[1]) - dynamically_consistent_inverse(J, B) @ J


class Posture:
    """A joint posture q_0 held in the null space of the task, with its gains.

    Args:
        target: q_0, one position per joint [rad or m].
        kp: K_p0 per joint (scalar or n numbers, >= 0), in the law's units:
            [1/s^2] for inverse dynamics (it multiplies B^).
        kd: K_d0 per joint, likewise [1/s].
    """

    def __init__(self, target, kp, kd):
        target = np.asarray(target, dtype=float).reshape(-1)
        if not np.all(np.isfinite(target)):
            raise InputError(f"the posture target must be finite, got {target.tolist()}")
        self.target = target
        n = target.size
        self.kp = as_gain("posture kp", kp, n)
        self.kd = as_gain("posture kd", kd, n)

    @classmethod
    def for_model(cls, n: int, target, kp, kd, default_target) -> Posture:
        """The posture of a model of `n` joints: `target`, or `default_target`
        where it is None; raises InputError, one line, for a wrong length."""
        target = default_target if target is None else target
        size = np.asarray(target, dtype=float).size
        if size != n:
            raise InputError(f"the posture target must have {n} joint positions, got {size}")
        return cls(target, kp, kd)

    def acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Returns y_0 = K_p0 (q_0 - q) - K_d0 q'."""
        return self.kp * (self.target - q) - self.kd * v

    def task_acceleration_with_posture(
        self,
        J: np.ndarray,
        B: np.ndarray,
        b: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        threshold: float,
        max_damping: float,
    ) -> np.ndarray:
        """Returns y + N y_0 = y_0 + J# (b - J y_0) for the task acceleration
        b = x''_cmd - Jdot q' (7.40 with J# and the posture)."""
        y0 = self.acceleration(q, v)
        return y0 + damped_weighted_solve(J, B, b - J @ y0, threshold, max_damping)


def posture_displacement(
    J: np.ndarray, x_error: np.ndarray, q_error: np.ndarray, threshold: float, max_damping: float
) -> np.ndarray:
    """Returns q~ = J^+ x~ + (I - J^+ J) q~_0 = q~_0 + J^+ (x~ - J q~_0), the
    damped right pseudo-inverse of the task error plus the posture error
    q~_0 = q_0 - q projected into the null space of J (7.27 for n > m)."""
    return q_error + damped_solve(J, x_error - J @ q_error, threshold, max_damping)
