"""The base of the model-based controllers: the hatted model, its state input, the actuation."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import BasicVector, Context, InputPort, LeafSystem

from drake_control._systems import as_gain, check_finite, eval_state_into, weak_callback
from drake_control.errors import InputError


def joint_damping(model: MultibodyPlant) -> np.ndarray:
    """Returns the viscous damping D [N m s/rad, N s/m] of each of `model`'s
    velocities (by velocity index): its joints' default damping."""
    damping = np.zeros(model.num_velocities())
    for index in model.GetJointIndices():
        joint = model.get_joint(index)
        if joint.num_velocities() == 1:
            damping[joint.velocity_start()] = joint.default_damping()
    return damping


def implicit_damping_share(model: MultibodyPlant, q, step: float) -> float:
    """Returns max_i T D_i (B^-1(q))_ii: by how much (a fraction) a discrete
    plant of step T = `step` [s], which applies the joint damping D
    implicitly, slows the most affected joint's response to a torque at
    configuration `q` (a joint alone: B_i a = u - D_i (v + T a))."""
    context = model.CreateDefaultContext()
    model.SetPositions(context, np.asarray(q, dtype=float))
    mobility = np.diag(np.linalg.inv(model.CalcMassMatrix(context)))
    return float(np.max(step * joint_damping(model) * mobility, initial=0.0))


class ModelBasedController(LeafSystem):
    """Base of the library's controllers: a model, its state input, the actuation output.

    It declares the input ``estimated_state`` ([q; v], 2n) and the output
    ``actuation`` (n), holds the controller's own model of the robot (the
    chapter's hatted model) with one scratch context, and never outputs a
    non-finite actuation: it raises an error naming the non-finite input.
    Subclasses declare their other inputs and implement
    ``_calc_actuation(context) -> u``.
    """

    def __init__(self, model: MultibodyPlant):
        super().__init__()
        if not isinstance(model, MultibodyPlant) or not model.is_finalized():
            raise InputError(
                f"{type(self).__name__} needs a finalized MultibodyPlant as its model "
                f"(see make_controller_model), got {model!r}"
            )
        if model.num_positions() != model.num_velocities():
            raise InputError(f"{type(self).__name__} needs a model with q' = v (no quaternions)")
        B = model.MakeActuationMatrix()
        if B.shape[1] != model.num_velocities() or not np.array_equal(B @ B.T, np.eye(B.shape[0])):
            raise InputError(
                f"{type(self).__name__} needs a fully actuated model (one actuator per joint)"
            )
        self._model = model
        # A scratch context of the model, not state: every evaluation sets it
        # from its input before reading it, and no value crosses evaluations,
        # so the Simulator's one-at-a-time evaluations can share it. A cache
        # entry would make it per-Context (for several simulations of one
        # diagram at once, in threads), at a few microseconds per evaluation.
        self._model_context = model.CreateDefaultContext()
        self._model_is_continuous = model.time_step() == 0.0
        self._forces = MultibodyForces(model)
        self.implicit_damping_step = 0.0
        self._implicit_damping = None
        # u = B^T tau; None where B is the identity (actuators in joint order).
        self._actuation_from_generalized = None if np.array_equal(B, np.eye(B.shape[0])) else B.T
        n = model.num_velocities()
        self._n = n
        self._estimated_state = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._gain_scale = None
        self._actuation = self.DeclareVectorOutputPort(
            "actuation",
            model.num_actuators(),
            weak_callback(self._CalcActuation),
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    @property
    def model(self) -> MultibodyPlant:
        """The controller's own model of the robot."""
        return self._model

    def DeclareGainScaleInputPort(self) -> InputPort:
        """Adds the input ``gain_scale`` [s_p, s_d], which scales the law's Kp
        and Kd while it runs (ours, beyond the chapter: live tuning; smooth
        the scale upstream for a bumpless change). Call it before the
        controller is wired into a diagram."""
        if self._gain_scale is None:
            self._gain_scale = self.DeclareVectorInputPort("gain_scale", 2)
        return self._gain_scale

    def get_input_port_gain_scale(self) -> InputPort:
        if self._gain_scale is None:
            raise RuntimeError("no gain_scale port: call DeclareGainScaleInputPort first")
        return self._gain_scale

    def _gain_scale_of(self, context: Context) -> tuple[float, float] | None:
        """[s_p, s_d] from ``gain_scale``, or None without that port."""
        if self._gain_scale is None:
            return None
        s_p, s_d = self._gain_scale.Eval(context)
        return float(s_p), float(s_d)

    def get_input_port_estimated_state(self) -> InputPort:
        return self._estimated_state

    def get_output_port_actuation(self):
        return self._actuation

    def _eval_state(self, context: Context) -> np.ndarray:
        """Returns x = [q; v] from ``estimated_state``, loaded into the model context."""
        return eval_state_into(
            self,
            context,
            self._estimated_state,
            self._model,
            self._model_context,
            self._model_is_continuous,
        )

    def _use_implicit_damping(self, step: float):
        """Makes `_inverse_dynamics` add T D vdot for the plant step T = `step` [s]
        (0: not), D the model's joint damping (`joint_damping`)."""
        self.implicit_damping_step = float(as_gain("implicit_damping_step", step, 1)[0])
        self._implicit_damping = (
            self.implicit_damping_step * joint_damping(self._model)
            if self.implicit_damping_step > 0
            else None
        )

    def _gravity(self) -> np.ndarray:
        """Returns g^(q) = -tau_g(q) at the model context."""
        tau_g = self._model.CalcGravityGeneralizedForces(self._model_context)
        np.negative(tau_g, out=tau_g)
        return tau_g

    def _inverse_dynamics(self, vdot: np.ndarray) -> np.ndarray:
        """Returns B^(q) vdot + n^(q, v) at the model context (eqs. 7.13, 7.14).

        n^ holds Coriolis and centripetal terms, joint viscous friction and
        gravity: what CalcForceElementsContribution and CalcInverseDynamics
        give together. With an implicit damping step T (`_use_implicit_damping`)
        it adds T D vdot: a discrete plant applies the joint damping -D v at
        the velocity that ends its step, v + T vdot, so that
        (B^ + T D) vdot + n^ is what makes it accelerate by vdot.
        """
        self._model.CalcForceElementsContribution(self._model_context, self._forces)
        tau = self._model.CalcInverseDynamics(self._model_context, vdot, self._forces)
        if self._implicit_damping is not None:
            tau += self._implicit_damping * vdot
        return tau

    def _CalcActuation(self, context: Context, output: BasicVector):
        tau = check_finite(self, context, "the actuation", self._calc_actuation, context)
        B_T = self._actuation_from_generalized
        output.set_value(tau if B_T is None else B_T @ tau)

    def _calc_actuation(self, context: Context) -> np.ndarray:
        raise NotImplementedError
