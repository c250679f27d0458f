"""Task space of the chapter: the pose x = [x y z phi theta psi] and its Jacobian.

The orientation angles follow the chapter (section 7, Fig. 7.2): ``phi`` about
z, ``theta`` about y, ``psi`` about x, with ``R = Rz(phi) Ry(theta) Rx(psi)``.
In Drake's spelling that is ``RollPitchYaw(roll=psi, pitch=theta, yaw=phi)``.
The representation is singular where ``cos(theta) = 0``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FrameIndex, JacobianWrtVariable
from pydrake.systems.framework import Context

AXES = ("x", "y", "z", "phi", "theta", "psi")
"""The names of the six pose components, in the chapter's order (contract)."""

ANGLE_AXES = AXES[3:]


class AngleSingularityError(ValueError):
    """The pose angles are undefined: cos(theta) ~ 0 (theta = +-pi/2)."""


def check_axes(axes: Sequence[str]) -> tuple[str, ...]:
    """Returns `axes` as a tuple if they are distinct names from `AXES`."""
    if isinstance(axes, str):
        raise ValueError(f"axes must be a sequence of names such as ('x', 'z'), not {axes!r}")
    axes = tuple(axes)
    unknown = [a for a in axes if a not in AXES]
    if unknown or not axes:
        raise ValueError(
            f"unknown task axes {unknown or list(axes)}; valid axes: {', '.join(AXES)}"
        )
    if len(set(axes)) != len(axes):
        raise ValueError(f"task axes {axes} repeat a name; each of {AXES} at most once")
    return axes


def angles_from_rotation(R: RotationMatrix | np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """Returns [phi, theta, psi] such that R = Rz(phi) Ry(theta) Rx(psi).

    theta is in [-pi/2, pi/2]; phi and psi in (-pi, pi]. Raises
    AngleSingularityError where |cos(theta)| < `tolerance`.
    """
    M = R.matrix() if isinstance(R, RotationMatrix) else np.asarray(R)
    cos_theta = math.hypot(M[0, 0], M[1, 0])
    theta = math.atan2(-M[2, 0], cos_theta)
    if cos_theta < tolerance:
        raise AngleSingularityError(
            f"the pose angles are singular at theta = {theta:+.6f} rad "
            f"(cos(theta) = {cos_theta:.2e} ~ 0): phi and psi are not defined there; "
            f"choose an orientation away from theta = +-pi/2"
        )
    phi, psi = math.atan2(M[1, 0], M[0, 0]), math.atan2(M[2, 1], M[2, 2])
    return np.array(
        [math.pi if phi == -math.pi else phi, theta, math.pi if psi == -math.pi else psi]
    )


def rotation_from_angles(angles: Sequence[float]) -> RotationMatrix:
    """Returns Rz(phi) Ry(theta) Rx(psi) for `angles` = [phi, theta, psi]."""
    phi, theta, psi = angles
    return RotationMatrix(RollPitchYaw(roll=psi, pitch=theta, yaw=phi))


def angle_rate_matrix(angles: Sequence[float]) -> np.ndarray:
    """Returns E with w_W = E [phi', theta', psi'] (angular velocity in world)."""
    phi, theta, _ = angles
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[0.0, -sf, cf * ct], [0.0, cf, sf * ct], [1.0, 0.0, -st]])


def _angle_rate_matrix_inverse(angles: Sequence[float]) -> np.ndarray:
    """Returns E^-1, the map from w_W to [phi', theta', psi']."""
    phi, theta, _ = angles
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array([[tt * cf, tt * sf, 1.0], [-sf, cf, 0.0], [cf / ct, sf / ct, 0.0]])


def _angle_rate_matrix_dot(angles: Sequence[float], rates: Sequence[float]) -> np.ndarray:
    """Returns dE/dt for angle rates `rates` = [phi', theta', psi']."""
    phi, theta, _ = angles
    dphi, dtheta, _ = rates
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    # dE/dphi phi' + dE/dtheta theta'
    return np.array(
        [
            [0.0, -cf * dphi, -sf * ct * dphi - cf * st * dtheta],
            [0.0, -sf * dphi, cf * ct * dphi - sf * st * dtheta],
            [0.0, 0.0, -ct * dtheta],
        ]
    )


def wrap_angle(angle):
    """Wraps angles [rad] to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)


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

    Away from singularities a square J takes one LU solve (a Cholesky
    factorization of J J^T - threshold^2 I proves s_min > threshold without
    an SVD); only below the threshold (or for a non-square J) is the damped
    normal equation solved.
    """
    rows, columns = J.shape
    if rows == columns:
        try:
            np.linalg.cholesky(J @ J.T - threshold**2 * np.eye(rows))
            return np.linalg.solve(J, b)
        except np.linalg.LinAlgError:
            pass
    s_min = np.linalg.svd(J, compute_uv=False)[-1]
    damping2 = _damping_squared(s_min, threshold, max_damping)
    if damping2 == 0.0 and rows == columns:
        return np.linalg.solve(J, b)
    if rows <= columns:
        JJt = J @ J.T
        JJt[np.diag_indices_from(JJt)] += damping2
        return J.T @ np.linalg.solve(JJt, b)
    JtJ = J.T @ J
    JtJ[np.diag_indices_from(JtJ)] += damping2
    return np.linalg.solve(JtJ, J.T @ b)


_ORIGIN = np.zeros(3)


class TaskKinematics(NamedTuple):
    """The task-space kinematics at one configuration."""

    x: np.ndarray
    """The pose k(q) (m,)."""
    J: np.ndarray
    """The analytic Jacobian (m x n)."""
    Jdot_v: np.ndarray | None
    """Jdot(q, q') q' (m,), or None if not asked for."""


class TaskSpace:
    """The chapter's task coordinates of one frame of a robot model.

    ``x = k(q)`` selects `axes` from ``[x y z phi theta psi]`` of `frame` in
    world; the analytic Jacobian ``J = dx/dq`` (eq. 7.24) maps joint
    velocities to their rates, and ``J^T f`` maps the dual task force to joint
    torques (eq. 7.20). Position components are world coordinates [m]; angle
    components follow ``R = Rz(phi) Ry(theta) Rx(psi)`` [rad].

    Args:
        model: a finalized MultibodyPlant (the controller's model).
        frame: name of the controlled frame.
        axes: the selected pose components, a subset of `AXES`, in any order.
        singularity_tolerance: |cos(theta)| below which angle axes raise
            AngleSingularityError.
    """

    def __init__(
        self,
        model: MultibodyPlant,
        frame: str = "tool_tip",
        axes: Sequence[str] = AXES,
        singularity_tolerance: float = 1e-3,
    ):
        if not model.is_finalized():
            raise ValueError("TaskSpace needs a finalized MultibodyPlant")
        if not model.HasFrameNamed(frame):
            names = sorted(
                {model.get_frame(FrameIndex(i)).name() for i in range(model.num_frames())}
            )
            raise ValueError(f"the model has no frame {frame!r}; its frames: {', '.join(names)}")
        self.model = model
        self.frame_name = frame
        self.axes = check_axes(axes)
        self.num_axes = len(self.axes)
        self.singularity_tolerance = float(singularity_tolerance)
        self._frame = model.GetFrameByName(frame)
        self._rows = np.array([AXES.index(a) for a in self.axes])
        self._is_angle = self._rows >= 3
        self._uses_angles = bool(self._is_angle.any())
        self._context = model.CreateDefaultContext()

    # -- Kinematics at a context of `model` ---------------------------------

    def _angles(self, context: Context) -> np.ndarray:
        R = self._frame.CalcRotationMatrixInWorld(context)
        return angles_from_rotation(R, self.singularity_tolerance)

    def full_pose(self, context: Context) -> np.ndarray:
        """Returns all six components [x y z phi theta psi] (angles checked)."""
        X_WE = self._frame.CalcPoseInWorld(context)
        return np.concatenate(
            [X_WE.translation(), angles_from_rotation(X_WE.rotation(), self.singularity_tolerance)]
        )

    def kinematics(self, context: Context, with_bias: bool = True) -> TaskKinematics:
        """Returns x, J and (if `with_bias`) Jdot q', computed together at `context`.

        The frame's pose, its spatial Jacobian and the angle-rate map are
        computed once and shared; the controllers call this once per step.
        """
        model, world = self.model, self.model.world_frame()
        X_WE = self._frame.CalcPoseInWorld(context)
        J_WE = model.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, self._frame, _ORIGIN, world, world
        )
        x6 = np.empty(6)
        x6[:3] = X_WE.translation()
        J6 = np.empty((6, J_WE.shape[1]))
        J6[:3] = J_WE[3:]
        if self._uses_angles:
            angles = angles_from_rotation(X_WE.rotation(), self.singularity_tolerance)
            E_inv = _angle_rate_matrix_inverse(angles)
            x6[3:] = angles
            J6[3:] = E_inv @ J_WE[:3]
        bias = None
        if with_bias:
            A_bias = model.CalcBiasSpatialAcceleration(
                context, JacobianWrtVariable.kV, self._frame, _ORIGIN, world, world
            )
            b6 = np.empty(6)
            b6[:3] = A_bias.translational()
            if self._uses_angles:
                rates = J6[3:] @ model.GetVelocities(context)
                Edot = _angle_rate_matrix_dot(angles, rates)
                b6[3:] = E_inv @ (A_bias.rotational() - Edot @ rates)
            bias = b6[self._rows]
        return TaskKinematics(x6[self._rows], J6[self._rows], bias)

    def pose(self, context: Context) -> np.ndarray:
        """Returns x = k(q), the selected components of the pose (m,)."""
        X_WE = self._frame.CalcPoseInWorld(context)
        x6 = np.empty(6)
        x6[:3] = X_WE.translation()
        if self._uses_angles:
            x6[3:] = angles_from_rotation(X_WE.rotation(), self.singularity_tolerance)
        return x6[self._rows]

    def jacobian(self, context: Context) -> np.ndarray:
        """Returns the analytic Jacobian J(q) = dx/dq (m x n), eq. 7.24."""
        return self.kinematics(context, with_bias=False).J

    def velocity(self, context: Context) -> np.ndarray:
        """Returns x' = J(q) q' (m,), eq. 7.28."""
        return self.jacobian(context) @ self.model.GetVelocities(context)

    def bias_acceleration(self, context: Context) -> np.ndarray:
        """Returns Jdot(q, q') q' (m,): the pose acceleration at q'' = 0, eq. 7.34."""
        return self.kinematics(context).Jdot_v

    def task_force(self, context: Context, force_W: np.ndarray, torque_W: np.ndarray) -> np.ndarray:
        """Returns the task force f (m,) dual to x of a wrench applied at the frame.

        Position components are the world force [N]; angle components are
        E^T times the world torque, so that J^T f is the joint torque.
        """
        f6 = np.empty(6)
        f6[:3] = force_W
        if self._uses_angles:
            f6[3:] = angle_rate_matrix(self._angles(context)).T @ torque_W
        else:
            f6[3:] = 0.0
        return f6[self._rows]

    # -- Operations on pose vectors -----------------------------------------

    def pose_error(self, x_r: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Returns x~ = x_r - x (eq. 7.21) with angle components wrapped to (-pi, pi].

        Works on single poses (m,) and on stacks of them (..., m).
        """
        e = np.asarray(x_r, dtype=float) - np.asarray(x, dtype=float)
        if self._uses_angles:
            e[..., self._is_angle] = wrap_angle(e[..., self._is_angle])
        return e

    def solve_ik(
        self,
        x_r: Sequence[float],
        q_guess: Sequence[float],
        *,
        tolerance: float = 1e-12,
        max_iterations: int = 200,
    ) -> np.ndarray:
        """Returns q with k(q) = x_r, by damped Newton steps from `q_guess`.

        Steps are q += J^+ x~ (the minimum-norm step where m < n), halved
        until the error decreases, and clamped to the joint limits.

        Raises:
            ValueError: if the iteration does not reach |x~| < `tolerance`
                (x_r out of reach, or the guess on the wrong side of a limit).
        """
        model, context = self.model, self._context
        x_r = np.asarray(x_r, dtype=float)
        if x_r.shape != (self.num_axes,) or not np.all(np.isfinite(x_r)):
            raise ValueError(f"x_r must be {self.num_axes} finite numbers {self.axes}, got {x_r}")
        lower, upper = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
        q = np.clip(np.asarray(q_guess, dtype=float), lower, upper)
        if "theta" in self.axes:
            theta = x_r[self.axes.index("theta")]
            if abs(np.cos(theta)) < self.singularity_tolerance:
                raise AngleSingularityError(
                    f"the IK target has theta = {theta:+.6f} rad, where the pose angles "
                    f"are singular (cos(theta) ~ 0); choose an orientation away from it"
                )

        def evaluate(q):
            model.SetPositions(context, q)
            x, J, _ = self.kinematics(context, with_bias=False)
            return self.pose_error(x_r, x), J

        square = self.num_axes == q.size
        error, J = evaluate(q)
        for _ in range(max_iterations):
            norm = math.sqrt(error @ error)
            if norm < tolerance:
                return q
            try:
                step = np.linalg.solve(J, error) if square else np.linalg.lstsq(J, error)[0]
            except np.linalg.LinAlgError:  # exactly singular: the least-squares step
                step = np.linalg.lstsq(J, error)[0]
            for _ in range(30):
                q_new = np.clip(q + step, lower, upper)
                error_new, J_new = evaluate(q_new)
                if math.sqrt(error_new @ error_new) < norm:
                    break
                step *= 0.5
            else:
                break
            q, error, J = q_new, error_new, J_new
        raise ValueError(
            f"inverse kinematics did not converge to x_r = {np.round(x_r, 6).tolist()} "
            f"({self.axes}): residual {np.linalg.norm(error):.3g} after {max_iterations} "
            f"iterations from q_guess {np.round(np.asarray(q_guess, float), 4).tolist()}; "
            f"the target may be out of reach or behind a joint limit"
        )
