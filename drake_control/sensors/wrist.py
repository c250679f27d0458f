"""The wrist force/torque sensor: the weld's reaction force as the task force f.

Sign convention: f is what the tool exerts on the environment (pushing into
the default wall gives +x; into any face, +n along its normal), dual to the
pose x (see `TaskSpace.task_force`).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    LinearSystem,
    PassThrough,
    TrajectoryLinearSystem,
)
from pydrake.trajectories import PiecewisePolynomial

from drake_control._systems import (
    as_gain,
    check_finite,
    check_positive,
    eval_state_into,
    weak_callback,
)
from drake_control.errors import InputError
from drake_control.kinematics import vector3
from drake_control.kinematics.task_space import TaskSpace
from drake_control.robots.models import SENSOR_JOINT, sensor_joint
from drake_control.sensors.weld_reaction import WeldReaction


class WristForceSensor(Diagram):
    """A six-axis force/torque sensor in the wrist weld ``ft_sensor``.

    It samples the weld's reaction force (the force of the flange on the
    tool, in the weld's child frame Jc) from the simulated plant every
    `period` and holds it; its output expresses the held reading in world at
    the current pose, adds the tool's weight back (the tool's inertia is
    neglected), shifts it to ``tool_tip`` and gives the wrench the tool
    exerts on the environment as the task force f dual to x (m).
    ``ContactResults`` are never read: this is a sensor model.

    Timing, the same whatever the options: the plant must have live output
    ports (``MultibodyPlantConfig(use_sampled_output_ports=False)``), so the
    sample taken at t_k is the reaction of the plant's step from t_k to
    t_k+1, and the output at t_k+1 reports it: the reading is one step old,
    the delay is numeric state (no algebraic loop; the closed loop's step map
    is a function of numeric state alone, which `drake_control.analysis.linearize`
    linearizes). The held reading starts as that of the tool at rest at the
    plant's default pose (set it with ``SetDefaultPositions`` before building
    the sensor), so the output starts at zero.

    Inside, per channel in Jc: the weld's reading (`WeldReaction`), plus
    zero-mean Gaussian noise (`noise_stddev` per channel, drawn from `seed`
    and the sample index, so runs repeat exactly), into one discrete Drake
    ``LinearSystem`` that holds the sample, low-passes it (time constant
    `filter_time_constant`, the exact step over the period) and delays it by
    `delay_steps` more periods; then `SensorOutput`. A tare zeroes the
    sensor at `tare_time` (choose a time when the robot moves slowly in free
    space), which removes what the tool model leaves, such as an unmodelled
    payload; before that time it changes nothing.

    .. pydrake_system::

        name: WristForceSensor
        input_ports:
        - reaction_forces (weld_reading with weld_reading=True)
        - estimated_state
        output_ports:
        - measured_force
        - wrench

    ``wrench`` is the same reading as [torque; force] in world at the tool
    tip [N m, N].

    Args:
        plant: the simulated plant (finalized, live output ports), to find
            the weld's index and the default pose.
        task: the TaskSpace of the controller's model (kinematics, tool mass).
        robot_instance: the robot's model instance in `plant` (if several).
        period: sampling period [s] (default: the plant's time step).
        filter_time_constant: low-pass time constant [s] (0: none).
        noise_stddev: noise standard deviation [N, N m] (0: none).
        seed: the noise seed.
        delay_steps: extra delay of the reading, in periods (0: none).
        tare_time: time [s] of the tare, or None for no tare.
        bias: a constant offset of the reading, [torque; force] in Jc
            [N m, N] (6 numbers; None: none), as a real sensor drifts.
        zero_input: export SensorOutput's ``zero`` input (a tare's wrench,
            set from outside: a live tare) and its ``tip_wrench`` output
            instead of a timed tare.
        weld_reading: take the weld's reading ([torque; force] in Jc, 6) on
            an input ``weld_reading`` instead of ``reaction_forces``, from a
            `WeldReaction` shared with other readers (one read per step).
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
        bias=None,
        zero_input: bool = False,
        weld_reading: bool = False,
    ):
        super().__init__()
        if plant.time_step() > 0 and plant.has_sampled_output_ports():
            raise InputError(
                "WristForceSensor needs the plant's live output ports: build the plant with "
                "MultibodyPlantConfig(use_sampled_output_ports=False) (the sensor holds the "
                "one-step-old reading itself)"
            )
        self.task = task
        self.filter_time_constant = float(
            as_gain("filter_time_constant", filter_time_constant, 1)[0]
        )
        self.noise_stddev = float(as_gain("noise_stddev", noise_stddev, 1)[0])
        self.seed = int(seed)
        self.period = float(
            check_positive("period", plant.time_step() if period is None else period, 1)[0]
        )
        if int(delay_steps) != delay_steps or delay_steps < 0:
            raise InputError(f"delay_steps must be a whole number >= 0, got {delay_steps}")
        self.delay_steps = int(delay_steps)
        if tare_time is not None and not (np.isfinite(tare_time) and tare_time >= 0):
            raise InputError(f"tare_time must be None or a time >= 0 s, got {tare_time}")
        self.tare_time = tare_time
        self.bias = None if bias is None or not len(bias) else as_gain("bias", bias, 6)
        if self.bias is not None and not np.any(self.bias):
            self.bias = None
        if zero_input and tare_time is not None:
            raise InputError("a sensor is zeroed either at tare_time or through its zero input")

        builder = DiagramBuilder()
        tared = tare_time is not None or zero_input
        output = builder.AddNamedSystem("output", SensorOutput(task, tare=tared))
        q_default = (
            plant.GetDefaultPositions()
            if robot_instance is None
            else plant.GetDefaultPositions(robot_instance)
        )
        hold = builder.AddNamedSystem("hold", self._hold(output.rest_reading(q_default)))
        reading = self._reading(builder, plant, robot_instance, weld_reading)
        builder.Connect(reading, hold.get_input_port())
        builder.Connect(hold.get_output_port(), output.get_input_port_reading())
        if tare_time is not None:
            tare = builder.AddNamedSystem("tare", tare_capture(tare_time, self.period))
            builder.Connect(output.get_output_port_tip_wrench(), tare.get_input_port())
            builder.Connect(tare.get_output_port(), output.get_input_port_zero())
        if zero_input:
            builder.ExportInput(output.get_input_port_zero(), "zero")
            builder.ExportOutput(output.get_output_port_tip_wrench(), "tip_wrench")
        builder.ExportInput(output.get_input_port_estimated_state(), "estimated_state")
        builder.ExportOutput(output.get_output_port_measured_force(), "measured_force")
        builder.ExportOutput(output.get_output_port_wrench(), "wrench")
        builder.BuildInto(self)

    def _reading(self, builder, plant, robot_instance, weld_reading: bool):
        """The weld's reading (from an input, or read from the plant's reaction
        forces), with the seeded noise added where there is some."""
        if weld_reading:
            reading = builder.AddNamedSystem("weld_reading", PassThrough(6)).get_output_port()
            builder.ExportInput(reading.get_system().get_input_port(), "weld_reading")
        else:
            joint = (
                plant.GetJointByName(SENSOR_JOINT)
                if robot_instance is None
                else sensor_joint(plant, robot_instance)
            )
            weld = builder.AddNamedSystem("weld", WeldReaction(plant, joint))
            builder.ExportInput(weld.get_input_port(), "reaction_forces")
            reading = weld.get_output_port()
        if self.noise_stddev > 0:
            noise = builder.AddNamedSystem(
                "noise", SeededNoise(6, self.period, self.noise_stddev, self.seed)
            )
            total = builder.AddNamedSystem("noisy", Adder(2, 6))
            builder.Connect(reading, total.get_input_port(0))
            builder.Connect(noise.get_output_port(), total.get_input_port(1))
            reading = total.get_output_port()
        if self.bias is not None:
            offset = builder.AddNamedSystem("bias", ConstantVectorSource(self.bias))
            biased = builder.AddNamedSystem("biased", Adder(2, 6))
            builder.Connect(reading, biased.get_input_port(0))
            builder.Connect(offset.get_output_port(), biased.get_input_port(1))
            reading = biased.get_output_port()
        return reading

    def _hold(self, rest: np.ndarray) -> LinearSystem:
        """The sample-and-hold, low-pass and delay line: state [r_0; ...; r_d] (6 each),
        r_0 <- r_0 + alpha (u - r_0), r_i <- r_(i-1), output r_d."""
        alpha = (
            -np.expm1(-self.period / self.filter_time_constant)
            if self.filter_time_constant > 0
            else 1.0
        )
        d, eye = self.delay_steps, np.eye(6)
        A = np.kron(np.eye(d + 1, k=-1), eye)
        A[:6, :6] = (1.0 - alpha) * eye
        B = np.vstack([alpha * eye, np.zeros((6 * d, 6))])
        C = np.hstack([np.zeros((6, 6 * d)), eye])
        hold = LinearSystem(A, B, C, np.zeros((6, 6)), time_period=self.period)
        hold.configure_default_state(np.tile(rest, d + 1))
        return hold

    def get_input_port_reaction_forces(self):
        return self.GetInputPort("reaction_forces")

    def get_input_port_weld_reading(self):
        return self.GetInputPort("weld_reading")

    def get_input_port_estimated_state(self):
        return self.GetInputPort("estimated_state")

    def get_output_port_measured_force(self):
        return self.GetOutputPort("measured_force")

    def get_output_port_wrench(self):
        return self.GetOutputPort("wrench")


class SeededNoise(LeafSystem):
    """Zero-mean Gaussian noise, a new sample every `period`, drawn from (`seed`,
    sample index): the same run gives the same noise, with no state.

    .. pydrake_system::

        name: SeededNoise
        output_ports:
        - noise
    """

    def __init__(self, size: int, period: float, stddev: float, seed: int):
        super().__init__()
        self._size, self._period, self._stddev, self._seed = size, period, stddev, seed
        self._output = self.DeclareVectorOutputPort(
            "noise",
            size,
            weak_callback(self._CalcNoise),
            prerequisites_of_calc={self.time_ticket()},
        )

    def get_output_port(self):
        return self._output

    def _CalcNoise(self, context: Context, output: BasicVector):
        step = int(round(context.get_time() / self._period))
        rng = np.random.default_rng((self._seed, step))
        output.SetFromVector(rng.normal(0.0, self._stddev, self._size))


class SensorOutput(LeafSystem):
    """The held weld reading as the wrench the tool exerts on the environment.

    The tool is rigid: its tip, its centre of mass and the sensor frame Jc
    keep fixed offsets in Jc, so the wrench at the tip is the reading
    [torque; force] shifted to the tip plus the weight's, in Jc, then one
    rotation to world at the estimated pose; the task force f follows from
    `TaskSpace.task_force_at`. With `tare_time`, the wrench reported at that
    time becomes the zero (a one-shot event: before it, nothing changes).
    The arithmetic is on Python floats (`drake_control.kinematics.vector3`): it runs
    every step, where numpy's per-call cost would exceed it.

    .. pydrake_system::

        name: SensorOutput
        input_ports:
        - reading
        - estimated_state
        output_ports:
        - measured_force
        - wrench
    """

    def __init__(self, task: TaskSpace, tare: bool = False):
        super().__init__()
        self.task = task
        model = task.model
        sensor_joint = model.GetJointByName(SENSOR_JOINT)
        self._sensor_frame = sensor_joint.frame_on_child()
        tool = sensor_joint.child_body()
        tool_inertia = tool.default_spatial_inertia()
        self._weight_W = (tool_inertia.get_mass() * model.gravity_field().gravity_vector()).tolist()
        # A scratch context of the model, not state: every evaluation sets it
        # from its input before reading it, and no value crosses evaluations,
        # so the Simulator's one-at-a-time evaluations can share it. A cache
        # entry would make it per-Context (for several simulations of one
        # diagram at once, in threads), at a few microseconds per evaluation.
        self._model_context = model.CreateDefaultContext()
        self._continuous = model.time_step() == 0.0
        X_JcTip = model.GetFrameByName(task.frame_name).CalcPose(
            self._model_context, self._sensor_frame
        )
        # The tip is on the tool too: R_WTip = R_WJc R_JcTip, without a second
        # kinematics query per step.
        self._R_JcTip = X_JcTip.rotation().matrix().tolist()
        p_JcCm = (
            tool.body_frame()
            .CalcPose(self._model_context, self._sensor_frame)
            .multiply(tool_inertia.get_com())
        )
        # Offsets in Jc from the tip to Jc and to the tool's centre of mass.
        self._p_TipJc = (-X_JcTip.translation()).tolist()
        self._p_TipCm = (p_JcCm - X_JcTip.translation()).tolist()
        self._reading = self.DeclareVectorInputPort("reading", 6)
        self._estimated_state = self.DeclareVectorInputPort(
            "estimated_state", 2 * model.num_velocities()
        )
        self._zero = self.DeclareVectorInputPort("zero", 6) if tare else None
        tickets = {self.all_input_ports_ticket()}
        self._measured_force = self.DeclareVectorOutputPort(
            "measured_force",
            task.num_axes,
            weak_callback(self._CalcMeasuredForce),
            prerequisites_of_calc=tickets,
        )
        self._wrench = self.DeclareVectorOutputPort(
            "wrench", 6, weak_callback(self._CalcWrench), prerequisites_of_calc=tickets
        )
        # The wrench before the tare depends on the reading and the state, not
        # on the zero: the tare's capture reads it without an algebraic loop.
        untared = {
            self.input_port_ticket(port.get_index())
            for port in (self._reading, self._estimated_state)
        }
        self._tip_wrench = (
            self.DeclareVectorOutputPort(
                "tip_wrench", 6, weak_callback(self._CalcTipWrench), prerequisites_of_calc=untared
            )
            if tare
            else None
        )

    def get_input_port_reading(self):
        return self._reading

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_output_port_measured_force(self):
        return self._measured_force

    def get_output_port_wrench(self):
        return self._wrench

    def get_input_port_zero(self):
        return self._zero

    def get_output_port_tip_wrench(self):
        return self._tip_wrench

    def rest_reading(self, q) -> np.ndarray:
        """The weld's reading [torque; force] in Jc of the tool at rest in free space
        at configuration `q`: it holds the tool's weight, so the tip's wrench is zero."""
        self.task.model.SetPositions(self._model_context, q)
        R_WJc = self._sensor_frame.CalcRotationMatrixInWorld(self._model_context).matrix()
        weight = vector3.rotate_back(R_WJc.tolist(), self._weight_W)
        force = [-w for w in weight]  # holds the weight; the torque cancels the rest
        torque = [-t for t in self._at_tip([0.0, 0.0, 0.0], force, weight)[:3]]
        return np.array(torque + force)

    def _at_tip(self, torque, force, weight) -> list[float]:
        """Returns a reading [torque; force] in Jc shifted to the tip with the weight's
        (in Jc) added: torque + p_TipJc x force + p_TipCm x weight, force + weight."""
        shift, lever = vector3.cross(self._p_TipJc, force), vector3.cross(self._p_TipCm, weight)
        return [
            torque[0] + shift[0] + lever[0],
            torque[1] + shift[1] + lever[1],
            torque[2] + shift[2] + lever[2],
            force[0] + weight[0],
            force[1] + weight[1],
            force[2] + weight[2],
        ]

    def _tip_wrench_Jc(self, context: Context) -> tuple[list[float], list[list[float]]]:
        """Returns ([torque; force] at the tip in Jc before the tare, the rows of R_WJc)."""
        eval_state_into(
            self,
            context,
            self._estimated_state,
            self.task.model,
            self._model_context,
            self._continuous,
        )
        R_WJc = self._sensor_frame.CalcRotationMatrixInWorld(self._model_context).matrix().tolist()
        reading = self._reading.Eval(context).tolist()
        weight = vector3.rotate_back(R_WJc, self._weight_W)  # in Jc
        return self._at_tip(reading[:3], reading[3:], weight), R_WJc

    def _environment_wrench(self, context: Context):
        """Returns (torque_W, force_W) that the tool exerts on the environment, at the
        tip, and the rows of R_WJc."""
        wrench_Jc, R_WJc = self._tip_wrench_Jc(context)
        if self._zero is not None:  # the tare's zero
            zero = self._zero.Eval(context).tolist()
            wrench_Jc = [w - z for w, z in zip(wrench_Jc, zero, strict=True)]
        return vector3.rotate(R_WJc, wrench_Jc[:3]), vector3.rotate(R_WJc, wrench_Jc[3:]), R_WJc

    def _CalcMeasuredForce(self, context: Context, output: BasicVector):
        output.SetFromVector(
            check_finite(self, context, "the measured force", self._force, context)
        )

    def _force(self, context: Context) -> np.ndarray:
        """The task force f (m) that the tool exerts on the environment."""
        torque_W, force_W, R_WJc = self._environment_wrench(context)
        R_WTip = vector3.compose(R_WJc, self._R_JcTip)
        return self.task.task_force_at(R_WTip, force_W, torque_W)

    def _CalcWrench(self, context: Context, output: BasicVector):
        torque_W, force_W, _ = self._environment_wrench(context)
        output.SetFromVector(torque_W + force_W)

    def _CalcTipWrench(self, context: Context, output: BasicVector):
        output.SetFromVector(self._tip_wrench_Jc(context)[0])


def tare_capture(tare_time: float, period: float) -> TrajectoryLinearSystem:
    """The tare's zero: z <- (1 - p) z + p w at every sample, with p = 1 only at
    the first sample at or after `tare_time` and 0 elsewhere: the zero takes
    the tip's wrench w once and holds it. A time-varying linear system in
    C++: pydrake has no one-time timed event (a witness function would need
    the simulator's integrator accuracy), and no Python callback runs per step."""
    sample = math.ceil(tare_time / period - 1e-9) * period
    breaks = [-1.0, sample - period / 2, sample + period / 2, sample + 1.0]
    pulse = (0.0, 1.0, 0.0, 0.0)
    eye, zero = np.eye(6), np.zeros((6, 6))
    A = PiecewisePolynomial.ZeroOrderHold(breaks, [(1.0 - p) * eye for p in pulse])
    B = PiecewisePolynomial.ZeroOrderHold(breaks, [p * eye for p in pulse])
    return TrajectoryLinearSystem(
        A, B, PiecewisePolynomial(eye), PiecewisePolynomial(zero), time_period=period
    )
