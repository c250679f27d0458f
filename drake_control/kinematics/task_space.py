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

from drake_control.errors import InputError
from drake_control.kinematics import inverse as inverse_kinematics
from drake_control.kinematics import vector3
from drake_control.kinematics.batch import JointChain

AXES = ("x", "y", "z", "phi", "theta", "psi")
"""The names of the six pose components, in the chapter's order (contract)."""

ANGLE_AXES = AXES[3:]


class AngleSingularityError(InputError):
    """The pose angles are undefined: cos(theta) ~ 0 (theta = +-pi/2)."""


def check_axes(axes: Sequence[str]) -> tuple[str, ...]:
    """Returns `axes` as a tuple if they are distinct names from `AXES`."""
    if isinstance(axes, str):
        raise InputError(f"axes must be a sequence of names such as ('x', 'z'), not {axes!r}")
    axes = tuple(axes)
    unknown = [a for a in axes if a not in AXES]
    if unknown or not axes:
        raise InputError(
            f"unknown task axes {unknown or list(axes)}; valid axes: {', '.join(AXES)}"
        )
    if len(set(axes)) != len(axes):
        raise InputError(f"task axes {axes} repeat a name; each of {AXES} at most once")
    return axes


def in_task_axes(axes: Sequence[str], vector) -> np.ndarray:
    """A world vector (3,) as a task vector of `axes`: its x, y, z components in
    their slots, zero in the angle slots."""
    return np.array([vector["xyz".index(a)] if a in ("x", "y", "z") else 0.0 for a in axes])


def angles_from_rotation(R: RotationMatrix | np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """Returns [phi, theta, psi] such that R = Rz(phi) Ry(theta) Rx(psi).

    theta is in [-pi/2, pi/2]; phi and psi in (-pi, pi]. Raises
    AngleSingularityError where |cos(theta)| < `tolerance`.
    """
    M = R.matrix() if isinstance(R, RotationMatrix) else np.asarray(R)
    return np.array(_angles_of_rows(M.tolist(), tolerance))  # Python floats: fast


def _angles_of_rows(rows, tolerance: float) -> tuple[float, float, float]:
    """`angles_from_rotation` of R's rows as lists of Python floats (of [R p] too)."""
    (r00, *_), (r10, *_), (r20, r21, r22, *_) = rows
    cos_theta = math.hypot(r00, r10)
    theta = math.atan2(-r20, cos_theta)
    if cos_theta < tolerance:
        raise AngleSingularityError(
            f"the pose angles are singular at theta = {theta:+.6f} rad "
            f"(cos(theta) = {cos_theta:.2e} ~ 0): phi and psi are not defined there; "
            f"choose an orientation away from theta = +-pi/2"
        )
    phi, psi = math.atan2(r10, r00), math.atan2(r21, r22)
    return math.pi if phi == -math.pi else phi, theta, math.pi if psi == -math.pi else psi


def rotation_from_angles(angles: Sequence[float]) -> RotationMatrix:
    """Returns Rz(phi) Ry(theta) Rx(psi) for `angles` = [phi, theta, psi]."""
    phi, theta, psi = angles
    return RotationMatrix(RollPitchYaw(roll=psi, pitch=theta, yaw=phi))


def angle_rate_matrix(angles: Sequence[float]) -> np.ndarray:
    """Returns E with w_W = E [phi', theta', psi'] (angular velocity in world)."""
    return np.array(_angle_rate_rows(float(angles[0]), float(angles[1])))


def _angle_rate_rows(phi: float, theta: float) -> list[list[float]]:
    """`angle_rate_matrix` as rows of Python floats."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return [[0.0, -sf, cf * ct], [0.0, cf, sf * ct], [1.0, 0.0, -st]]


def _pose_rate_map(phi: float, theta: float) -> np.ndarray:
    """Returns T (6 x 6) with x' = T [w_W; v_W] for x = [p; phi theta psi].

    Its position rows pick v_W; its angle rows are E^-1 (the inverse of
    `angle_rate_matrix`) acting on w_W.
    """
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array(
        [
            [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            [tt * cf, tt * sf, 1.0, 0.0, 0.0, 0.0],
            [-sf, cf, 0.0, 0.0, 0.0, 0.0],
            [cf / ct, sf / ct, 0.0, 0.0, 0.0, 0.0],
        ]
    )


def _angle_bias_correction(phi: float, theta: float, rates: Sequence[float]) -> np.ndarray:
    """Returns [0 0 0; E^-1 Edot r] for the angle rates r = [phi' theta' psi'].

    The angles' acceleration is E^-1 (w' - Edot r): this is the second term.
    """
    dphi, dtheta, dpsi = rates
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    # d = Edot r, with Edot = dE/dphi phi' + dE/dtheta theta'.
    d0 = -cf * dphi * dtheta - (sf * ct * dphi + cf * st * dtheta) * dpsi
    d1 = -sf * dphi * dtheta + (cf * ct * dphi - sf * st * dtheta) * dpsi
    d2 = -ct * dtheta * dpsi
    tt = st / ct
    return np.array(
        [0.0, 0.0, 0.0, tt * (cf * d0 + sf * d1) + d2, cf * d1 - sf * d0, (cf * d0 + sf * d1) / ct]
    )


def wrap_angle(angle):
    """Wraps angles [rad] to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)


_TWO_PI = 2.0 * math.pi
_ORIGIN = np.zeros(3)
_KV = JacobianWrtVariable.kV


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
            raise InputError("TaskSpace needs a finalized MultibodyPlant")
        if not model.HasFrameNamed(frame):
            names = sorted(
                {model.get_frame(FrameIndex(i)).name() for i in range(model.num_frames())}
            )
            raise InputError(f"the model has no frame {frame!r}; its frames: {', '.join(names)}")
        self.model = model
        self.frame_name = frame
        self.axes = check_axes(axes)
        self.num_axes = len(self.axes)
        self.singularity_tolerance = float(singularity_tolerance)
        self._theta = self.axes.index("theta") if "theta" in self.axes else None
        self._frame = model.GetFrameByName(frame)
        self._world = model.world_frame()
        self._rows = np.array([AXES.index(a) for a in self.axes])
        self._angle_rows = np.flatnonzero(self._rows >= 3)
        self._angle_row_list = self._angle_rows.tolist()
        self._uses_angles = self._angle_rows.size > 0
        # Whether x is a selection of [x y z] (or of all six) rather than all of it.
        self._selects = not np.array_equal(self._rows, np.arange(6 if self._uses_angles else 3))
        # Scratch for the per-configuration queries (pose_and_jacobian, poses):
        # set before every read, never state.
        self._context = model.CreateDefaultContext()
        try:
            self._chain = JointChain(model, self._frame)
        except NotImplementedError:
            self._chain = None  # other joint types: one Drake evaluation per configuration

    # -- Kinematics at a context of `model` ---------------------------------

    def full_pose(self, context: Context) -> np.ndarray:
        """Returns all six components [x y z phi theta psi] (angles checked)."""
        X_WE = self._frame.CalcPoseInWorld(context)
        return np.concatenate(
            [X_WE.translation(), angles_from_rotation(X_WE.rotation(), self.singularity_tolerance)]
        )

    def kinematics(
        self, context: Context, with_bias: bool = True, v: np.ndarray | None = None
    ) -> TaskKinematics:
        """Returns x, J and (if `with_bias`) Jdot q', computed together at `context`.

        The frame's pose, its spatial Jacobian and the angle-rate map are
        computed once and shared; the controllers call this once per step,
        passing the velocities `v` of `context` that they already hold.
        """
        model, world, frame = self.model, self._world, self._frame
        # One 3x4 array [R p] and Python floats: fewer pydrake objects per step.
        X_WE = frame.CalcPoseInWorld(context).GetAsMatrix34().tolist()
        J_WE = model.CalcJacobianSpatialVelocity(context, _KV, frame, _ORIGIN, world, world)
        px, py, pz = X_WE[0][3], X_WE[1][3], X_WE[2][3]
        if self._uses_angles:
            phi, theta, psi = _angles_of_rows(X_WE, self.singularity_tolerance)
            T = _pose_rate_map(phi, theta)
            x = np.array((px, py, pz, phi, theta, psi))
            J = T @ J_WE
        else:
            x, J = np.array((px, py, pz)), J_WE[3:]
        bias = None
        if with_bias:
            A = model.CalcBiasSpatialAcceleration(context, _KV, frame, _ORIGIN, world, world)
            A = A.get_coeffs()
            if self._uses_angles:
                rates = J[3:] @ (model.GetVelocities(context) if v is None else v)
                bias = T @ A - _angle_bias_correction(phi, theta, rates.tolist())
            else:
                bias = A[3:]
            if self._selects:
                bias = bias[self._rows]
        if self._selects:
            x, J = x[self._rows], J[self._rows]
        return TaskKinematics(x, J, bias)

    def pose(self, context: Context) -> np.ndarray:
        """Returns x = k(q), the selected components of the pose (m,)."""
        X_WE = self._frame.CalcPoseInWorld(context)
        x6 = np.empty(6)
        x6[:3] = X_WE.translation()
        if self._uses_angles:
            x6[3:] = angles_from_rotation(X_WE.rotation(), self.singularity_tolerance)
        return x6[self._rows]

    def poses(self, q: np.ndarray) -> np.ndarray:
        """Returns x = k(q) (T, m) for each row of the (T, n) `q`, as `pose` does."""
        q = np.asarray(q, dtype=float)
        x, _, singular = self.batch_kinematics(q, jacobian=False)
        if singular.any():
            self.model.SetPositions(self._context, q[np.argmax(singular)])
            self.pose(self._context)  # raises AngleSingularityError
        return x

    def batch_kinematics(self, q: np.ndarray, jacobian: bool):
        """Returns x (T, m), J (T, m, n) or None, and a mask of the singular rows
        (their x and J are not meaningful) for the rows of `q` (T, n)."""
        if self._chain is None:
            return self._kinematics_one_by_one(q, jacobian)
        R, p, J6 = self._chain.evaluate(q, jacobian)
        x6 = np.empty((6, q.shape[0]))
        x6[:3] = p
        singular = np.zeros(q.shape[0], dtype=bool)
        if self._uses_angles:
            # R[j, i] is the matrix element (i, j); see angles_from_rotation.
            cos_theta = np.hypot(R[0, 0], R[0, 1])
            singular = cos_theta < self.singularity_tolerance
            x6[3] = np.arctan2(R[0, 1], R[0, 0])
            x6[4] = np.arctan2(-R[0, 2], cos_theta)
            x6[5] = np.arctan2(R[1, 2], R[2, 2])
            x6[3:][x6[3:] == -np.pi] = np.pi
        x = x6[self._rows].T
        if J6 is None:
            return x, None, singular
        J = np.empty((6, J6.shape[1], q.shape[0]))
        J[:3] = J6[3:]
        if self._uses_angles:  # the rows of _pose_rate_map
            cf, sf, ct, tt = np.cos(x6[3]), np.sin(x6[3]), np.cos(x6[4]), np.tan(x6[4])
            w0, w1, w2 = J6[0], J6[1], J6[2]
            J[3] = tt * cf * w0 + tt * sf * w1 + w2
            J[4] = cf * w1 - sf * w0
            J[5] = (cf * w0 + sf * w1) / ct
        return x, J[self._rows].transpose(2, 0, 1), singular

    def _kinematics_one_by_one(self, q: np.ndarray, jacobian: bool):
        """`_batch_kinematics` by one Drake evaluation per row."""
        x = np.full((q.shape[0], self.num_axes), np.nan)
        J = np.full((q.shape[0], self.num_axes, self.model.num_velocities()), np.nan)
        singular = np.zeros(q.shape[0], dtype=bool)
        for k, qk in enumerate(q):
            try:
                x[k], J[k] = self.pose_and_jacobian(qk)
            except AngleSingularityError:
                singular[k] = True
        return x, J if jacobian else None, singular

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
        R_WE = (
            self._frame.CalcRotationMatrixInWorld(context).matrix().tolist()
            if self._uses_angles
            else None
        )
        return self.task_force_at(R_WE, force_W, torque_W)

    def task_force_at(
        self, R_WE: Sequence[Sequence[float]] | None, force_W: Sequence[float], torque_W
    ) -> np.ndarray:
        """`task_force` where the frame's rotation in world has the rows `R_WE`
        (only read if x has angle components)."""
        if self._uses_angles:
            phi, theta, _ = _angles_of_rows(R_WE, self.singularity_tolerance)
            f = np.array([*force_W, *vector3.rotate_back(_angle_rate_rows(phi, theta), torque_W)])
        else:
            f = np.array(force_W, dtype=float)
        return f[self._rows] if self._selects else f

    def surface_transform(self, R_WS: np.ndarray) -> np.ndarray:
        """Returns T (m x m), a task vector (a pose offset, a velocity, a task
        force) in the surface frame S: its position rows become the components
        along the axes of S that span the task's position axes, in their
        slots, the normal x_S = R_WS[:, 0] first; its angle rows stay. T is
        orthogonal (T^-1 = T^T); T = I for S = world.

        Raises InputError if the task's position axes span no normal and its
        tangents (a planar task whose plane does not hold the normal)."""
        R_WS = np.asarray(R_WS, dtype=float)
        positions = [i for i, axis in enumerate(self.axes) if axis in ("x", "y", "z")]
        world = [AXES.index(self.axes[i]) for i in positions]
        outside = [k for k in range(3) if k not in world]
        spanned = [c for c in range(3) if np.allclose(R_WS[outside, c], 0.0, atol=1e-9)]
        if 0 not in spanned or len(spanned) != len(positions):
            raise InputError(
                f"the surface's normal {np.round(R_WS[:, 0], 6).tolist()} does not lie in the "
                f"span of the task's position axes {[self.axes[i] for i in positions]}; choose "
                f"a normal in it, or task axes that hold it"
            )
        T = np.eye(self.num_axes)
        for slot, column in zip(positions, spanned, strict=True):
            T[slot, positions] = R_WS[world, column]
        return T

    # -- Operations on pose vectors -----------------------------------------

    def check_pose_angles(self, x: np.ndarray, what: str):
        """Raises AngleSingularityError, naming `what`, if the pose `x` (m) has
        |cos(theta)| below `singularity_tolerance` (a non-finite theta passes:
        the caller's finiteness check names it)."""
        if self._theta is None:
            return
        theta = float(x[self._theta])
        if math.isfinite(theta) and abs(math.cos(theta)) < self.singularity_tolerance:
            raise AngleSingularityError(
                f"{what} has theta = {theta:+.6f} rad, where the pose angles are singular "
                f"(cos(theta) ~ 0); choose an orientation away from theta = +-pi/2"
            )

    def pose_error(self, x_r: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Returns x~ = x_r - x (eq. 7.21) with angle components wrapped to (-pi, pi].

        Works on single poses (m,) and on stacks of them (..., m).
        """
        e = np.subtract(x_r, x, dtype=float)
        if self._uses_angles:
            rows = self._angle_rows
            if e.ndim == 1:  # one pose: wrap_angle's formula on Python floats
                values = e.tolist()
                for i in self._angle_row_list:
                    values[i] = math.pi - (math.pi - values[i]) % _TWO_PI
                return np.array(values)
            e[..., rows] = wrap_angle(e[..., rows])
        return e

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Returns k(q) and J(q) at the configuration `q`."""
        self.model.SetPositions(self._context, q)
        x, J, _ = self.kinematics(self._context, with_bias=False)
        return x, J

    def solve_ik(
        self,
        x_r: Sequence[float],
        q_guess: Sequence[float],
        *,
        tolerance: float = 1e-12,
        max_iterations: int = 200,
    ) -> np.ndarray:
        """Returns q with k(q) = x_r (`drake_control.inverse_kinematics.solve_ik`)."""
        return inverse_kinematics.solve_ik(
            self, x_r, q_guess, tolerance=tolerance, max_iterations=max_iterations
        )

    def track_ik(
        self, x_r: np.ndarray, q_start: Sequence[float], *, tolerance: float = 1e-10, stride=100
    ) -> np.ndarray:
        """Returns the IK of every pose of the (T, m) `x_r` from `q_start`, NaN where
        a pose has no solution (`drake_control.inverse_kinematics.track_ik`)."""
        return inverse_kinematics.track_ik(self, x_r, q_start, tolerance=tolerance, stride=stride)
