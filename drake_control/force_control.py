"""Contact-force control, chapter section 7.3: the wrist sensor, the admittance, 7.50.

Sign convention: a task force f is what the tool exerts on the environment
(pushing into the wall gives +x), dual to the pose x (see `TaskSpace.task_force`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, Demultiplexer, LinearSystem, Multiplexer

from drake_control.controller_base import (
    as_gain,
    check_finite,
    check_positive,
    eval_state_into,
)
from drake_control.kinematics import TaskSpace
from drake_control.models import SENSOR_JOINT
from drake_control.references import ReferenceOutputs


def _skew(p: np.ndarray) -> np.ndarray:
    """Returns the matrix [p]x with [p]x b = p x b."""
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class WristForceSensor(LeafSystem):
    """A six-axis force/torque sensor in the wrist weld ``ft_sensor``.

    It reads the weld's reaction force from the simulated plant (the force of
    the flange on the tool, in the joint frame), expresses it in world,
    adds the tool's weight back (the tool is at rest or slow, so its inertia
    is neglected), shifts it to ``tool_tip`` and outputs the wrench the tool
    exerts on the environment as the task force f dual to x (m).
    ``ContactResults`` are never read: this is a sensor model.

    On a discrete plant the reaction-force port is sampled: it reports the
    forces of the previous step, so the reading is one step old (which also
    means no algebraic loop through the controller). Before the first step
    the port holds zeros; the sensor then reads zero.

    Optional first-order low-pass (time constant `filter_time_constant`),
    zero-mean Gaussian noise (`noise_stddev` per axis, drawn from `seed` and
    the step index, so runs repeat exactly) and a transport delay of
    `delay_steps` periods make the output a discrete state sampled every
    `period` (a FIFO of the last readings, in the Context). So does a tare:
    the reading at the first sample at or after `tare_time` (choose a time
    when the robot moves slowly in free space) becomes the sensor's zero,
    which removes what the tool model leaves, such as an unmodelled payload.

    .. pydrake_system::

        name: WristForceSensor
        input_ports:
        - reaction_forces
        - estimated_state
        output_ports:
        - measured_force
        - wrench

    ``wrench`` is [torque; force] in world at the tool tip [N m, N] (unfiltered).

    Args:
        plant: the simulated plant (finalized), to find the weld's index.
        task: the TaskSpace of the controller's model (kinematics, tool mass).
        robot_instance: the robot's model instance in `plant` (if several).
        period: sampling period [s] of the filter and noise (default: the
            plant's time step).
        filter_time_constant: low-pass time constant [s] (0: none).
        noise_stddev: noise standard deviation [N, N m] (0: none).
        seed: the noise seed.
        delay_steps: extra delay of the reading, in periods (0: none).
        tare_time: time [s] of the tare, or None for no tare.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        task: TaskSpace,
        *,
        robot_instance: ModelInstanceIndex | None = None,
        period: float | None = None,
        filter_time_constant: float = 0.0,
        noise_stddev: float = 0.0,
        seed: int = 0,
        delay_steps: int = 0,
        tare_time: float | None = None,
    ):
        super().__init__()
        self.task = task
        model = task.model
        args = (SENSOR_JOINT,) if robot_instance is None else (SENSOR_JOINT, robot_instance)
        self._joint_index = int(plant.GetJointByName(*args).index())
        sensor_joint = model.GetJointByName(SENSOR_JOINT)
        self._sensor_frame = sensor_joint.frame_on_child()
        tool = sensor_joint.child_body()
        tool_inertia = tool.default_spatial_inertia()
        self._weight_W = tool_inertia.get_mass() * model.gravity_field().gravity_vector()
        # The tool is rigid: its tip, its centre of mass and the sensor frame Jc
        # keep fixed offsets in Jc, so the wrench at the tip is a constant
        # linear map of the reading and of the weight, both in Jc.
        self._model_context = model.CreateDefaultContext()
        X_JcTip = model.GetFrameByName(task.frame_name).CalcPose(
            self._model_context, self._sensor_frame
        )
        p_JcCm = (
            tool.body_frame()
            .CalcPose(self._model_context, self._sensor_frame)
            .multiply(tool_inertia.get_com())
        )
        p_TipJc, p_TipCm = -X_JcTip.translation(), p_JcCm - X_JcTip.translation()
        # [torque; force] at the tip = _reaction_to_tip [torque; force] at Jc
        # + _weight_to_tip weight (all in Jc): torque + p x force, force.
        self._reaction_to_tip = np.block(
            [[np.eye(3), _skew(p_TipJc)], [np.zeros((3, 3)), np.eye(3)]]
        )
        self._weight_to_tip = np.vstack([_skew(p_TipCm), np.eye(3)])
        self._n = model.num_velocities()
        m = task.num_axes

        self._reaction_forces = self.DeclareAbstractInputPort(
            "reaction_forces", plant.get_reaction_forces_output_port().Allocate()
        )
        self._estimated_state = self.DeclareVectorInputPort("estimated_state", 2 * self._n)

        self.filter_time_constant = float(
            as_gain("filter_time_constant", filter_time_constant, 1)[0]
        )
        self.noise_stddev = float(as_gain("noise_stddev", noise_stddev, 1)[0])
        self.seed = int(seed)
        self.period = float(
            check_positive("period", plant.time_step() if period is None else period, 1)[0]
        )
        if int(delay_steps) != delay_steps or delay_steps < 0:
            raise ValueError(f"delay_steps must be a whole number >= 0, got {delay_steps}")
        self.delay_steps = int(delay_steps)
        if tare_time is not None and not (np.isfinite(tare_time) and tare_time >= 0):
            raise ValueError(f"tare_time must be None or a time >= 0 s, got {tare_time}")
        self.tare_time = tare_time
        self._m = m
        if (
            self.filter_time_constant > 0
            or self.noise_stddev > 0
            or self.delay_steps > 0
            or self.tare_time is not None
        ):
            self._alpha = (
                -np.expm1(-self.period / self.filter_time_constant)
                if self.filter_time_constant > 0
                else 1.0
            )
            # [newest filtered reading, ..., the reading delay_steps periods old]
            self._state = self.DeclareDiscreteState(m * (self.delay_steps + 1))
            self._tare = self.DeclareDiscreteState(m + 1)  # [zero offset; 1 once tared]
            self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._UpdateReading)
            self._measured_force = self.DeclareVectorOutputPort(
                "measured_force",
                m,
                lambda context, output: output.SetFromVector(
                    context.get_discrete_state(0).get_value()[-m:]
                ),
                prerequisites_of_calc={self.xd_ticket()},
            )
        else:
            self._measured_force = self.DeclareVectorOutputPort(
                "measured_force",
                m,
                self._CalcMeasuredForce,
                prerequisites_of_calc={self.all_input_ports_ticket()},
            )
        self._wrench = self.DeclareVectorOutputPort(
            "wrench", 6, self._CalcWrench, prerequisites_of_calc={self.all_input_ports_ticket()}
        )

    def get_input_port_reaction_forces(self):
        return self._reaction_forces

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_output_port_measured_force(self):
        return self._measured_force

    def get_output_port_wrench(self):
        return self._wrench

    def _environment_wrench(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        """Returns (torque_W, force_W) that the tool exerts on the environment, at the tip.

        Before the plant's first step its sampled reaction forces are all zero
        (a stepped weld always carries at least the tool's weight): then zero.
        """
        F_Jc = self._reaction_forces.Eval(context)[self._joint_index].get_coeffs()
        if F_Jc.dot(F_Jc) == 0.0:
            return np.zeros(3), np.zeros(3)
        model, model_context = self.task.model, self._model_context
        eval_state_into(self, context, self._estimated_state, model, model_context)
        R_WJc = self._sensor_frame.CalcRotationMatrixInWorld(model_context).matrix()
        wrench_Jc = self._reaction_to_tip @ F_Jc + self._weight_to_tip @ (self._weight_W @ R_WJc)
        torque_W, force_W = wrench_Jc.reshape(2, 3) @ R_WJc.T
        return torque_W, force_W

    def _raw_reading(self, context: Context) -> np.ndarray:
        def reading():
            torque_W, force_W = self._environment_wrench(context)
            return self.task.task_force(self._model_context, force_W, torque_W)

        return check_finite(self, context, "the measured force", reading)

    def _CalcMeasuredForce(self, context: Context, output: BasicVector):
        output.SetFromVector(self._raw_reading(context))

    def _CalcWrench(self, context: Context, output: BasicVector):
        torque_W, force_W = self._environment_wrench(context)
        output.SetFromVector(np.concatenate([torque_W, force_W]))

    def _UpdateReading(self, context: Context, discrete_state):
        reading = self._raw_reading(context)
        if self.noise_stddev > 0:
            step = int(round(context.get_time() / self.period))
            rng = np.random.default_rng((self.seed, step))
            reading = reading + rng.normal(0.0, self.noise_stddev, reading.size)
        tare = context.get_discrete_state(self._tare).get_value()
        if (
            self.tare_time is not None
            and tare[-1] == 0.0
            and context.get_time() >= self.tare_time - 1e-12
            and self._reaction_forces.Eval(context)[self._joint_index].get_coeffs().any()
        ):
            tare = np.concatenate([reading, [1.0]])
            discrete_state.set_value(self._tare, tare)
        reading = reading - tare[:-1]
        fifo = context.get_discrete_state(0).get_value()
        newest = fifo[: self._m]
        discrete_state.set_value(
            0, np.concatenate([newest + self._alpha * (reading - newest), fifo[: -self._m]])
        )


class ForceAdmittance(ReferenceOutputs, Diagram):
    """The force error drives a virtual mass-damper, eqs. 7.47-7.49.

    ``f~ = f_r - f`` and ``B_c x''_c + F_c x'_c = f~``: the outputs are the
    virtual object's pose x_c, velocity x'_c and acceleration x''_c, the
    references of the task controller (eq. 7.51) or their force part (7.50).
    Only the axes in `selection` are force-controlled; the others keep
    x_c at its initial value.

    The state [x_c; x'_c] lives in the Context, in a Drake ``LinearSystem``
    (C++). With `period` > 0 it is discrete, advanced every period by the
    exact solution of the mass-damper for a force error held over the period
    (one evaluation of the force path per step); with `period` = 0 it is
    continuous and integrated by the simulator, whose error control then
    evaluates the whole force path several times per plant step (measured in
    benchmarks/: the discrete form is the default for that reason).

    .. pydrake_system::

        name: ForceAdmittance
        input_ports:
        - desired_force
        - measured_force
        output_ports:
        - pose
        - velocity
        - acceleration

    Args:
        num_axes: m, the size of the task vectors.
        mass: B_c [kg, kg m^2] per axis, > 0 (scalar or m numbers).
        damping: F_c [N s/m, N m s/rad] per axis, >= 0.
        selection: m booleans, True where force is controlled (default: all).
        initial_pose: x_c at t = 0 (default: zeros, for 7.50).
        period: update period [s] of the discrete state, or 0 for continuous.
    """

    def __init__(
        self,
        num_axes: int,
        mass,
        damping,
        *,
        selection: Sequence[bool] | None = None,
        initial_pose=None,
        period: float = 1e-3,
    ):
        super().__init__()
        m = _check_num_axes(num_axes)
        self.num_axes = m
        self.mass = check_positive("mass", mass, m)
        self.damping = as_gain("damping", damping, m)
        selection = (
            np.ones(m, bool) if selection is None else np.asarray(selection, bool).reshape(-1)
        )
        if selection.shape != (m,):
            raise ValueError(f"selection must have {m} booleans, got {selection.size}")
        self.selection = selection
        initial_pose = np.zeros(m) if initial_pose is None else np.asarray(initial_pose, float)
        if initial_pose.shape != (m,) or not np.all(np.isfinite(initial_pose)):
            raise ValueError(f"initial_pose must be {m} finite numbers, got {initial_pose}")
        self.period = float(as_gain("period", period, 1)[0])

        # State s = [x_c; v_c], input w = [f_r; f], output [x_c; v_c; a_c].
        rate = self.damping / self.mass  # F_c / B_c
        force_gain = np.diag(np.where(selection, 1.0 / self.mass, 0.0))  # f~ -> x''_c
        eye, zero = np.eye(m), np.zeros((m, m))
        to_error = np.hstack([eye, -eye])  # f~ = f_r - f
        if self.period > 0:
            g1, g2 = _mass_damper_step_gains(rate, self.period)
            A = np.block(
                [[eye, np.diag(self.period - g2 * rate)], [zero, np.diag(1.0 - g1 * rate)]]
            )
            B = np.vstack([np.diag(g2) @ force_gain, np.diag(g1) @ force_gain]) @ to_error
        else:
            A = np.block([[zero, eye], [zero, -np.diag(rate)]])
            B = np.vstack([zero, force_gain]) @ to_error
        C = np.vstack(
            [np.hstack([eye, zero]), np.hstack([zero, eye]), np.hstack([zero, -np.diag(rate)])]
        )
        D = np.vstack([zero, zero, force_gain]) @ to_error

        builder = DiagramBuilder()
        dynamics = builder.AddNamedSystem(
            "mass_damper", LinearSystem(A, B, C, D, time_period=self.period)
        )
        dynamics.configure_default_state(np.concatenate([initial_pose, np.zeros(m)]))
        forces = builder.AddNamedSystem("forces", Multiplexer([m, m]))
        builder.Connect(forces.get_output_port(), dynamics.get_input_port())
        builder.ExportInput(forces.get_input_port(0), "desired_force")
        builder.ExportInput(forces.get_input_port(1), "measured_force")
        outputs = builder.AddNamedSystem("outputs", Demultiplexer([m, m, m]))
        builder.Connect(dynamics.get_output_port(), outputs.get_input_port())
        for i, name in enumerate(("pose", "velocity", "acceleration")):
            builder.ExportOutput(outputs.get_output_port(i), name)
        builder.BuildInto(self)

    def get_input_port_desired_force(self):
        return self.GetInputPort("desired_force")

    def get_input_port_measured_force(self):
        return self.GetInputPort("measured_force")


def _check_num_axes(num_axes) -> int:
    m = int(num_axes)
    if m < 1 or m != num_axes:
        raise ValueError(f"num_axes must be a whole number >= 1, got {num_axes}")
    return m


def _mass_damper_step_gains(rate: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns g1 = (1 - e^(-r h)) / r and g2 = (h - g1) / r per axis (r = F_c / B_c).

    Over one period with the force error held, the mass-damper moves from
    (x, v) to (x + h v + g2 a0, v + g1 a0), a0 its acceleration at the start.
    The limits h and h^2 / 2 are used where r h is tiny (F_c = 0 included).
    """
    rh = rate * h
    small = rh < 1e-6
    safe = np.where(small, 1.0, rate)
    g1 = np.where(small, h * (1.0 - rh / 2.0), -np.expm1(-rh) / safe)
    g2 = np.where(small, h * h * (0.5 - rh / 6.0), (h - g1) / safe)
    return g1, g2


class ParallelComposition(ReferenceOutputs, Diagram):
    """Sums the pose references and the force-control references, eq. 7.50.

    ``x_r = x_d + x_c``, ``x'_r = x'_d + x'_c``, ``x''_r = x''_d + x''_c``
    (three Drake ``Adder`` systems).

    .. pydrake_system::

        name: ParallelComposition
        input_ports:
        - desired_pose
        - desired_velocity
        - desired_acceleration
        - force_pose
        - force_velocity
        - force_acceleration
        output_ports:
        - pose
        - velocity
        - acceleration

    Args:
        num_axes: m, the size of every vector.
    """

    _QUANTITIES = ("pose", "velocity", "acceleration")

    def __init__(self, num_axes: int):
        super().__init__()
        m = _check_num_axes(num_axes)
        self.num_axes = m
        builder = DiagramBuilder()
        adders = [builder.AddNamedSystem(f"{q}_sum", Adder(2, m)) for q in self._QUANTITIES]
        for source, index in (("desired", 0), ("force", 1)):
            for quantity, adder in zip(self._QUANTITIES, adders, strict=True):
                builder.ExportInput(adder.get_input_port(index), f"{source}_{quantity}")
        for quantity, adder in zip(self._QUANTITIES, adders, strict=True):
            builder.ExportOutput(adder.get_output_port(), quantity)
        builder.BuildInto(self)

    def get_input_port_desired_pose(self):
        return self.GetInputPort("desired_pose")

    def get_input_port_desired_velocity(self):
        return self.GetInputPort("desired_velocity")

    def get_input_port_desired_acceleration(self):
        return self.GetInputPort("desired_acceleration")

    def get_input_port_force_pose(self):
        return self.GetInputPort("force_pose")

    def get_input_port_force_velocity(self):
        return self.GetInputPort("force_velocity")

    def get_input_port_force_acceleration(self):
        return self.GetInputPort("force_acceleration")
