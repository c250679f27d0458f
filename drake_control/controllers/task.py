"""Control in external coordinates, chapter section 7.2 (and 7.46 of 7.3).

Every controller here acts on the pose ``x`` of a `TaskSpace` (the selected
components of ``[x y z phi theta psi]`` of the tool tip). Where a law needs
``J^-1`` it uses the damped least-squares inverse of `drake_control.kinematics.damped`: the
exact inverse while the smallest singular value of J is above
`singular_value_threshold`, and a bounded one below it, so a singular pose
gives finite torques, never NaN. On a redundant arm (n joints > m axes) the
J^-1 laws use a generalized inverse and hold a joint posture in the null
space of J (`drake_control.controllers.null_space`: ours, beyond the chapter).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, InputPort

from drake_control._systems import as_gain, check_positive
from drake_control.controllers.base import ModelBasedController
from drake_control.controllers.null_space import Posture, posture_displacement
from drake_control.errors import InputError
from drake_control.kinematics.damped import damped_solve
from drake_control.kinematics.task_space import TaskSpace


class _TaskController(ModelBasedController):
    """Adds the input ``desired_pose`` (m) and the task-space helpers."""

    def __init__(self, task: TaskSpace):
        if not isinstance(task, TaskSpace):
            raise InputError(f"{type(self).__name__} needs a TaskSpace, got {task!r}")
        super().__init__(task.model)
        self.task = task
        self._m = task.num_axes
        self._desired_pose = self.DeclareVectorInputPort("desired_pose", self._m)

    def get_input_port_desired_pose(self) -> InputPort:
        return self._desired_pose

    def _require_right_inverse(self):
        """The J^-1 laws need m <= n: refuses more task axes than joints."""
        if self._m > self._n:
            raise InputError(
                f"{type(self).__name__} needs J^-1 or a right inverse of J, and the task has "
                f"m = {self._m} axes for n = {self._n} joints; give at most {self._n} task axes"
            )

    def _gains_of(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        """(Kp, Kd), scaled by ``gain_scale`` where the controller has that port."""
        scale = self._gain_scale_of(context)
        if scale is None:
            return self.kp, self.kd
        return self.kp * scale[0], self.kd * scale[1]

    def _default_posture(self) -> np.ndarray:
        """q_0 where none is given: the model's default positions."""
        return self._model.GetPositions(self._model.CreateDefaultContext())

    def _pose_error(self, context: Context, x: np.ndarray) -> np.ndarray:
        """Returns x~ = x_r - x (eq. 7.21), angles wrapped.

        Raises AngleSingularityError if x_r has cos(theta) ~ 0.
        """
        x_r = self._desired_pose.Eval(context)  # a non-finite x_r makes u non-finite
        self.task.check_pose_angles(x_r, f"{self.get_name()}: input port 'desired_pose'")
        return self.task.pose_error(x_r, x)


class _DampedInverse:
    """The damped inverse's settings, validated (shared by two laws)."""

    def __init__(self, singular_value_threshold: float, max_damping: float):
        self.singular_value_threshold = float(
            check_positive("singular_value_threshold", singular_value_threshold, 1)[0]
        )
        self.max_damping = float(check_positive("max_damping", max_damping, 1)[0])

    def solve(self, J: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Returns the damped J^-1 b."""
        return damped_solve(J, b, self.singular_value_threshold, self.max_damping)


class TransposedJacobianController(_TaskController):
    """Task-space P control through the transposed Jacobian, eqs. 7.22-7.23.

    ``u = J^T(q) (Kp x~ - Kd x')``. With the default ``kd = 0`` this is the
    chapter's pure P law: virtual springs on the tool tip, which settle only
    through the robot's joint damping, and at rest balance gravity with a
    steady error, ``J^T Kp x~ = g(q)``.

    .. pydrake_system::

        name: TransposedJacobianController
        input_ports:
        - estimated_state
        - desired_pose
        output_ports:
        - actuation

    Args:
        task: the controlled TaskSpace (m axes) of the controller's model.
        kp: stiffness per axis [N/m, N m/rad], a scalar or m numbers.
        kd: optional task damping [N s/m, N m s/rad] (not in the chapter).
    """

    def __init__(self, task: TaskSpace, kp, kd=0.0):
        super().__init__(task)
        self.kp = as_gain("kp", kp, self._m)
        self.kd = as_gain("kd", kd, self._m)

    def _calc_actuation(self, context: Context) -> np.ndarray:
        v = self._eval_state(context)[self._n :]
        x, J, _ = self.task.kinematics(self._model_context, with_bias=False)
        kp, kd = self._gains_of(context)
        f = kp * self._pose_error(context, x) - kd * (J @ v)
        return J.T @ f


class InverseJacobianController(_TaskController):
    """Task-space P control through the inverse Jacobian, eqs. 7.26-7.27.

    ``q~ = J^-1(q) x~`` and ``u = Kp q~ - Kd q'``. With the default
    ``kd = 0`` this is the chapter's pure P law; at rest
    ``Kp J^-1 x~ = g(q)``. J^-1 is damped near singularities (module doc).
    On a redundant arm (n > m; ours, beyond the chapter)
    ``q~ = J^+ x~ + (I - J^+ J) (q_0 - q)``: the damped right
    pseudo-inverse plus the posture error in the null space of J
    (`drake_control.controllers.null_space`), weighed by the same Kp.

    .. pydrake_system::

        name: InverseJacobianController
        input_ports:
        - estimated_state
        - desired_pose
        output_ports:
        - actuation

    Args:
        task: the controlled TaskSpace (m <= n axes) of the controller's model.
        kp: joint gains [N m/rad], a scalar or n numbers.
        kd: optional joint damping [N m s/rad] (not in the chapter).
        singular_value_threshold: smallest singular value of J below which
            the inverse is damped.
        max_damping: the damping factor at an exact singularity.
        posture_target: q_0 for n > m [rad or m], n numbers (default: the
            model's default positions); unused for n = m.
    """

    def __init__(
        self,
        task: TaskSpace,
        kp,
        kd=0.0,
        singular_value_threshold: float = 0.02,
        max_damping: float = 0.05,
        *,
        posture_target=None,
    ):
        super().__init__(task)
        self._require_right_inverse()
        self.kp = as_gain("kp", kp, self._n)
        self.kd = as_gain("kd", kd, self._n)
        self._inverse = _DampedInverse(singular_value_threshold, max_damping)
        self.posture = (
            Posture.for_model(self._n, posture_target, 0.0, 0.0, self._default_posture())
            if self._n > self._m
            else None
        )

    def _calc_actuation(self, context: Context) -> np.ndarray:
        x_state = self._eval_state(context)
        v = x_state[self._n :]
        x, J, _ = self.task.kinematics(self._model_context, with_bias=False)
        x_error = self._pose_error(context, x)
        if self.posture is None:
            q_error = self._inverse.solve(J, x_error)
        else:
            inverse = self._inverse
            q_error = posture_displacement(
                J,
                x_error,
                self.posture.target - x_state[: self._n],
                inverse.singular_value_threshold,
                inverse.max_damping,
            )
        kp, kd = self._gains_of(context)
        return kp * q_error - kd * v


class TaskPdGravityController(_TaskController):
    """Task-space PD control with gravity compensation, eqs. 7.29-7.30.

    ``f = Kp x~ - Kd x'`` and ``u = J^T(q) f + g^(q)``. Erratum: the chapter
    prints ``f = Kp x~ - Kd x~'``, which with ``x~' = x'_r - x'`` would be
    positive velocity feedback; its text ("analogous to 7.2", x' = J q' in
    7.28) means the damping on ``x' = J q'`` implemented here.

    .. pydrake_system::

        name: TaskPdGravityController
        input_ports:
        - estimated_state
        - desired_pose
        output_ports:
        - actuation

    Args:
        task: the controlled TaskSpace (m axes) of the controller's model.
        kp: stiffness per axis [N/m, N m/rad], a scalar or m numbers.
        kd: damping per axis [N s/m, N m s/rad], a scalar or m numbers.
    """

    def __init__(self, task: TaskSpace, kp, kd):
        super().__init__(task)
        self.kp = as_gain("kp", kp, self._m)
        self.kd = as_gain("kd", kd, self._m)

    def _calc_actuation(self, context: Context) -> np.ndarray:
        v = self._eval_state(context)[self._n :]
        x, J, _ = self.task.kinematics(self._model_context, with_bias=False)
        kp, kd = self._gains_of(context)
        f = kp * self._pose_error(context, x) - kd * (J @ v)
        return J.T @ f + self._gravity()


class TaskInverseDynamicsController(_TaskController):
    """Inverse-dynamics control in task space, eqs. 7.31 and 7.40 (7.46 with force).

    ``u = B^(q) y + n^(q, q')`` with
    ``y = J^-1 (x''_r + Kd x~' + Kp x~ - Jdot q')``, so that with a perfect
    model ``x~'' + Kd x~' + Kp x~ = 0``. Erratum: the chapter's 7.38-7.40
    print ``x~''_r`` and ``Jdot x~'`` where ``x''_r`` and ``Jdot q'`` are
    meant (from 7.34); the corrected form is implemented.

    With `use_measured_force` the input ``measured_force`` f (m, the task
    force the tool exerts on the environment) is added as ``+ J^T f``
    (eq. 7.46), which cancels the contact force's effect on the arm (7.44).

    On a redundant arm (n > m; ours, beyond the chapter) J^-1 becomes the
    dynamically consistent J# = B^-1 J^T (J B^-1 J^T)^-1 and a posture
    torque N^T B^ y_0 with N = I - J# J, y_0 = K_p0 (q_0 - q) - K_d0 q' holds
    the self-motion, leaving the task dynamics above unchanged
    (`drake_control.controllers.null_space`). `implicit_damping_step` makes up for a
    discrete plant's implicit joint damping, as in
    `JointInverseDynamicsController`.

    .. pydrake_system::

        name: TaskInverseDynamicsController
        input_ports:
        - estimated_state
        - desired_pose
        - desired_velocity
        - desired_acceleration
        - measured_force (only with use_measured_force)
        output_ports:
        - actuation

    Args:
        task: the controlled TaskSpace (m <= n axes) of the controller's model.
        kp: position gains [1/s^2], a scalar or m numbers.
        kd: velocity gains [1/s], a scalar or m numbers.
        use_measured_force: add J^T f of the measured force (7.46).
        singular_value_threshold, max_damping: of the damped J^-1.
        posture_target: q_0 for n > m [rad or m], n numbers (default: the
            model's default positions); unused for n = m.
        posture_kp, posture_kd: K_p0 [1/s^2] and K_d0 [1/s], scalars or n
            numbers (default: a posture at half the task's bandwidth, the
            mean of kp / 4 and of kd / 2).
        implicit_damping_step: the simulated plant's step T [s] over which it
            applies the model's joint damping implicitly; 0: none (7.40).
    """

    def __init__(
        self,
        task: TaskSpace,
        kp,
        kd,
        use_measured_force: bool = False,
        singular_value_threshold: float = 0.02,
        max_damping: float = 0.05,
        *,
        posture_target=None,
        posture_kp=None,
        posture_kd=None,
        implicit_damping_step: float = 0.0,
    ):
        super().__init__(task)
        self._require_right_inverse()
        self._use_implicit_damping(implicit_damping_step)
        self.kp = as_gain("kp", kp, self._m)
        self.kd = as_gain("kd", kd, self._m)
        self.posture = (
            Posture.for_model(
                self._n,
                posture_target,
                self.kp.mean() / 4 if posture_kp is None else posture_kp,
                self.kd.mean() / 2 if posture_kd is None else posture_kd,
                self._default_posture(),
            )
            if self._n > self._m
            else None
        )
        self.use_measured_force = bool(use_measured_force)
        self._inverse = _DampedInverse(singular_value_threshold, max_damping)
        self._desired_velocity = self.DeclareVectorInputPort("desired_velocity", self._m)
        self._desired_acceleration = self.DeclareVectorInputPort("desired_acceleration", self._m)
        self._measured_force = (
            self.DeclareVectorInputPort("measured_force", self._m)
            if self.use_measured_force
            else None
        )

    def get_input_port_desired_velocity(self) -> InputPort:
        return self._desired_velocity

    def get_input_port_desired_acceleration(self) -> InputPort:
        return self._desired_acceleration

    def get_input_port_measured_force(self) -> InputPort:
        if self._measured_force is None:
            raise RuntimeError(
                "this TaskInverseDynamicsController has no measured_force port; "
                "construct it with use_measured_force=True"
            )
        return self._measured_force

    def _calc_actuation(self, context: Context) -> np.ndarray:
        x_state = self._eval_state(context)
        v = x_state[self._n :]
        x, J, Jdot_v = self.task.kinematics(self._model_context, v=v)
        velocity_error = self._desired_velocity.Eval(context) - J @ v
        kp, kd = self._gains_of(context)
        x_ddot = (
            self._desired_acceleration.Eval(context)
            + kd * velocity_error
            + kp * self._pose_error(context, x)
        )
        if self.posture is None:
            y = self._inverse.solve(J, x_ddot - Jdot_v)
        else:
            inverse = self._inverse
            y = self.posture.task_acceleration_with_posture(
                J,
                self._model.CalcMassMatrix(self._model_context),
                x_ddot - Jdot_v,
                x_state[: self._n],
                v,
                inverse.singular_value_threshold,
                inverse.max_damping,
            )
        u = self._inverse_dynamics(y)
        if self._measured_force is not None:
            u = u + J.T @ self._measured_force.Eval(context)
        return u
