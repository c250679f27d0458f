"""Control in internal coordinates, chapter section 7.1."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, InputPort

from drake_control.controller_base import (
    ModelBasedController,
    as_gain,
    raise_for_non_finite_inputs,
)


class _JointController(ModelBasedController):
    """Adds ``desired_state`` ([q_r; v_r], 2n) and validated gains `kp`, `kd`."""

    def __init__(self, model: MultibodyPlant, kp, kd):
        super().__init__(model)
        self.kp = as_gain("kp", kp, self._n)
        self.kd = as_gain("kd", kd, self._n)
        self._desired_state = self.DeclareVectorInputPort("desired_state", 2 * self._n)

    def get_input_port_desired_state(self) -> InputPort:
        return self._desired_state

    def _eval_desired(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        x_r = self._desired_state.Eval(context)
        if not np.isfinite(x_r).all():  # 7.2 and 7.7 do not use v_r: check it here
            raise_for_non_finite_inputs(self, context)
        return x_r[: self._n], x_r[self._n :]


class JointPdController(_JointController):
    """PD control of joint positions, eq. 7.2 (or 7.4 with the reference velocity).

    ``u = Kp (q_r - q) - Kd q'`` (7.2), or with `use_reference_velocity`
    ``u = Kp (q_r - q) + Kd (q'_r - q')`` (7.4).

    .. pydrake_system::

        name: JointPdController
        input_ports:
        - estimated_state
        - desired_state
        output_ports:
        - actuation

    Args:
        model: the controller's model (only its sizes are used).
        kp: position gains [N m/rad], a scalar or one per joint.
        kd: velocity gains [N m s/rad], a scalar or one per joint.
        use_reference_velocity: feed back q'_r - q' (7.4) instead of -q' (7.2).
    """

    def __init__(self, model: MultibodyPlant, kp, kd, use_reference_velocity: bool = False):
        super().__init__(model, kp, kd)
        self.use_reference_velocity = bool(use_reference_velocity)

    def _calc_actuation(self, context: Context) -> np.ndarray:
        x = self._estimated_state.Eval(context)
        q, v = x[: self._n], x[self._n :]
        q_r, v_r = self._eval_desired(context)
        velocity_error = (v_r - v) if self.use_reference_velocity else -v
        return self.kp * (q_r - q) + self.kd * velocity_error


class JointPdGravityController(_JointController):
    """PD control with gravity compensation, eq. 7.7.

    ``u = Kp (q_r - q) - Kd q' + g^(q)``, with g^ from the controller's model.

    .. pydrake_system::

        name: JointPdGravityController
        input_ports:
        - estimated_state
        - desired_state
        output_ports:
        - actuation

    Args:
        model: the controller's model (its gravity term is used).
        kp: position gains [N m/rad], a scalar or one per joint.
        kd: velocity gains [N m s/rad], a scalar or one per joint.
    """

    def _calc_actuation(self, context: Context) -> np.ndarray:
        q, v = self._eval_state(context)
        q_r, _ = self._eval_desired(context)
        return self.kp * (q_r - q) - self.kd * v + self._gravity()


class JointInverseDynamicsController(_JointController):
    """Inverse-dynamics control in joint space, eqs. 7.14 and 7.18.

    ``u = B^(q) y + n^(q, q')`` with
    ``y = q''_r + Kp (q_r - q) + Kd (q'_r - q')``; with a perfect model the
    error obeys ``e'' + Kd e' + Kp e = 0`` (7.19).

    .. pydrake_system::

        name: JointInverseDynamicsController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        output_ports:
        - actuation

    Args:
        model: the controller's model (B^ and n^).
        kp: position gains [1/s^2], a scalar or one per joint.
        kd: velocity gains [1/s], a scalar or one per joint.
    """

    def __init__(self, model: MultibodyPlant, kp, kd):
        super().__init__(model, kp, kd)
        self._desired_acceleration = self.DeclareVectorInputPort("desired_acceleration", self._n)

    def get_input_port_desired_acceleration(self) -> InputPort:
        return self._desired_acceleration

    def _calc_actuation(self, context: Context) -> np.ndarray:
        q, v = self._eval_state(context)
        q_r, v_r = self._eval_desired(context)
        a_r = self._desired_acceleration.Eval(context)
        y = a_r + self.kp * (q_r - q) + self.kd * (v_r - v)
        return self._inverse_dynamics(y)
