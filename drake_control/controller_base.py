"""What every controller of the library shares: gains, ports, the hatted model."""

from __future__ import annotations

import math
import warnings
import weakref

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import BasicVector, Context, InputPort, LeafSystem, PortDataType

from drake_control.errors import InputError

# A non-finite input makes numpy warn ("invalid value encountered in matmul")
# in the library's arithmetic on its way to `check_finite`'s error, which
# names that input: those warnings say nothing more. Filtered for this
# package's modules only, once: entering np.errstate on every evaluation cost
# a tenth of a joint law's closed loop.
warnings.filterwarnings(
    "ignore",
    message=r"(invalid value|overflow|divide by zero) encountered",
    category=RuntimeWarning,
    module=r"drake_control(\.|$)",
)


def weak_callback(method):
    """Returns a system's bound `method(context, value)` as a callback that holds
    the system weakly: for ``Declare*OutputPort`` (value: the output) and
    ``Declare*UpdateEvent`` (value: the state).

    A bound method would keep the system alive from its own C++ side, a
    cycle that the garbage collector cannot see in pydrake 1.51: the system
    and its diagram would never be freed.
    """
    function, system = method.__func__, weakref.ref(method.__self__)

    def callback(context, value):
        return function(system(), context, value)

    return callback


def as_gain(name: str, value, size: int) -> np.ndarray:
    """Returns `value` (a scalar or `size` numbers) as a vector of `size` gains.

    Raises ValueError, naming `name`, for a wrong size, a negative or a
    non-finite entry.
    """
    gain = np.array(value, dtype=float).reshape(-1)
    if gain.size == 1:
        gain = np.full(size, gain[0])
    if gain.shape != (size,):
        raise InputError(
            f"{name} must be a scalar or {size} numbers, got {np.asarray(value).size}: {value!r}"
        )
    if not np.all(np.isfinite(gain)):
        raise InputError(f"{name} must be finite, got {gain.tolist()}")
    if np.any(gain < 0):
        raise InputError(f"{name} must be >= 0, got {gain.tolist()}")
    return gain


def check_positive(name: str, value, size: int) -> np.ndarray:
    """Like `as_gain`, but every entry must be > 0."""
    vector = as_gain(name, value, size)
    if np.any(vector <= 0):
        raise InputError(f"{name} must be > 0, got {vector.tolist()}")
    return vector


def all_finite(*vectors: np.ndarray) -> bool:
    """True if every entry of the 1-D `vectors` is finite.

    One dot product per vector (a NaN or an infinity makes it non-finite);
    only if that overflows is the exact, slower test made. This is the
    check the controllers make on every evaluation.
    """
    for vector in vectors:
        if not math.isfinite(vector.dot(vector)) and not np.isfinite(vector).all():
            return False
    return True


def raise_for_non_finite_inputs(system: LeafSystem, context: Context):
    """Raises ValueError naming `system` and its first vector input port that is not finite."""
    for i in range(system.num_input_ports()):
        port = system.get_input_port(i)
        if port.get_data_type() != PortDataType.kVectorValued or not port.HasValue(context):
            continue
        value = port.Eval(context)
        if not np.isfinite(value).all():
            raise InputError(
                f"{system.get_name()}: input port '{port.get_name()}' is not finite: "
                f"{np.asarray(value).tolist()}"
            )


def check_finite(system: LeafSystem, context: Context, what: str, compute, *args):
    """Returns compute(*args) if it is finite; else raises ValueError saying why.

    One check of the result per evaluation, instead of one per input: only
    when the result is not finite (or the linear algebra failed on it) are
    the inputs searched for the non-finite one, which the error then names.
    """
    try:
        value = compute(*args)
        if math.isfinite(value.dot(value)) or all_finite(value):  # all_finite's test, inline
            return value
    except np.linalg.LinAlgError:
        pass
    raise_non_finite(system, context, what)


def raise_non_finite(system: LeafSystem, context: Context, what: str):
    """Raises ValueError naming the non-finite input port of `system`, or if
    every input is finite, saying that `what` (its result) is not."""
    raise_for_non_finite_inputs(system, context)
    raise InputError(f"{system.get_name()}: {what} is not finite although every input is")


def eval_state_into(
    system: LeafSystem,
    context: Context,
    port: InputPort,
    model: MultibodyPlant,
    model_context: Context,
    continuous: bool,
) -> np.ndarray:
    """Returns x = [q; v] of `system`'s input `port`, set into `model_context`.

    A non-finite x is set too (it makes the result non-finite, which the
    result's check reports), except into a discrete model, whose
    SetPositionsAndVelocities would abort the process on it: then it raises
    the ValueError naming the port. `continuous` says whether `model` is
    (the caller asks it once, not every step).
    """
    x = port.Eval(context)
    if continuous:  # [q; v] is the whole state of a continuous model
        model_context.SetContinuousState(x)
    else:
        if not all_finite(x):
            raise_for_non_finite_inputs(system, context)
        model.SetPositionsAndVelocities(model_context, x)
    return x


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


class SampleAndHold(LeafSystem):
    """A digital controller's output stage: samples its input every `period` and holds it.

    At a sample time t_j = j P the output is the input itself (the value
    computed from the state at t_j), held until t_j+1: a sampled-data
    controller without latency. Drake's ``ZeroOrderHold`` changes its output
    only after the events at t_j, which a discrete plant stepping at t_j
    does not see: it would add one plant step of latency (and with
    ``period`` equal to the plant's step, differ from no hold at all). The
    held value is numeric discrete state.

    .. pydrake_system::

        name: SampleAndHold
        input_ports:
        - u
        output_ports:
        - y

    Args:
        period: the sampling period P [s], > 0.
        size: the size of the vector.
    """

    def __init__(self, period: float, size: int):
        super().__init__()
        self.period = float(check_positive("period", period, 1)[0])
        self._input = self.DeclareVectorInputPort("u", size)
        self._held = self.DeclareDiscreteState(size)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, weak_callback(self._Sample))
        self._output = self.DeclareVectorOutputPort(
            "y",
            size,
            weak_callback(self._CalcOutput),
            prerequisites_of_calc={self.all_sources_ticket()},
        )

    def get_input_port(self) -> InputPort:
        return self._input

    def get_output_port(self):
        return self._output

    def _is_sample_time(self, t: float) -> bool:
        return abs(t - round(t / self.period) * self.period) <= 1e-9 * max(1.0, t)

    def _CalcOutput(self, context: Context, output: BasicVector):
        if self._is_sample_time(context.get_time()):
            output.SetFromVector(self._input.Eval(context))
        else:
            output.SetFromVector(context.get_discrete_state(self._held).get_value())

    def _Sample(self, context: Context, discrete_state):
        discrete_state.set_value(self._held, self._input.Eval(context))
