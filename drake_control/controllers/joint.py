"""Control in internal coordinates, chapter section 7.1."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, InputPort

from drake_control._systems import as_gain
from drake_control.controllers.base import ModelBasedController


class _JointController(ModelBasedController):
    """Adds ``desired_state`` ([q_r; v_r], 2n) and validated gains `kp`, `kd`.

    The gains are fixed at construction (`kp` and `kd` are read-only); they
    act as one matrix ``[Kp Kd]`` on the state error ``[q_r - q; v_r - v]``.
    """

    def __init__(self, model: MultibodyPlant, kp, kd):
        super().__init__(model)
        n = self._n
        self._gains = np.hstack([np.diag(as_gain("kp", kp, n)), np.diag(as_gain("kd", kd, n))])
        self._gains.flags.writeable = False
        self._desired_state = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._positions_only = np.concatenate([np.ones(n), np.zeros(n)])  # [q_r; v_r] -> [q_r; 0]

    @property
    def kp(self) -> np.ndarray:
        return self._gains[:, : self._n].diagonal()

    @property
    def kd(self) -> np.ndarray:
        return self._gains[:, self._n :].diagonal()

    def get_input_port_desired_state(self) -> InputPort:
        return self._desired_state

    def _gain_matrix(self, context: Context) -> np.ndarray:
        """[Kp Kd], scaled by ``gain_scale`` where the controller has that port."""
        scale = self._gain_scale_of(context)
        if scale is None:
            return self._gains
        n = self._n
        return self._gains * np.repeat(scale, n)

    def _state_error(self, context: Context, x: np.ndarray, use_reference_velocity: bool):
        """Returns [q_r - q; v_r - v], or [q_r - q; -v].

        v_r is unused in the second form, yet a non-finite v_r still makes
        the error non-finite (0 times it is NaN), which the actuation's
        check then reports naming ``desired_state``.
        """
        x_r = self._desired_state.Eval(context)
        if use_reference_velocity:
            return x_r - x
        return x_r * self._positions_only - x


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
        e = self._state_error(context, x, self.use_reference_velocity)
        return self._gain_matrix(context) @ e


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
        e = self._state_error(context, self._eval_state(context), False)
        return self._gain_matrix(context) @ e + self._gravity()


class JointInverseDynamicsController(_JointController):
    """Inverse-dynamics control in joint space, eqs. 7.14 and 7.18.

    ``u = B^(q) y + n^(q, q')`` with
    ``y = q''_r + Kp (q_r - q) + Kd (q'_r - q')``; with a perfect model the
    error obeys ``e'' + Kd e' + Kp e = 0`` (7.19).

    On a discrete plant whose joint damping D is stiff against a joint's
    inertia (T D_i (B^-1)_ii not small at the plant's step T), the plant's
    implicit damping slows that joint's response to u; `implicit_damping_step`
    = T adds T D y to B^ y to make up for it (ours; the chapter's law is
    continuous, T = 0).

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
        implicit_damping_step: the simulated plant's step T [s] over which it
            applies the model's joint damping implicitly; 0: none (7.14).
    """

    def __init__(self, model: MultibodyPlant, kp, kd, *, implicit_damping_step: float = 0.0):
        super().__init__(model, kp, kd)
        self._use_implicit_damping(implicit_damping_step)
        self._desired_acceleration = self.DeclareVectorInputPort("desired_acceleration", self._n)

    def get_input_port_desired_acceleration(self) -> InputPort:
        return self._desired_acceleration

    def _calc_actuation(self, context: Context) -> np.ndarray:
        e = self._state_error(context, self._eval_state(context), True)
        vdot = self._desired_acceleration.Eval(context) + self._gain_matrix(context) @ e
        return self._inverse_dynamics(vdot)
