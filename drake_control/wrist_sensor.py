"""The wrist force/torque sensor: the weld's reaction force as the task force f.

Sign convention: f is what the tool exerts on the environment (pushing into
the wall gives +x), dual to the pose x (see `TaskSpace.task_force`).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from drake_control.controller_base import as_gain, check_finite, check_positive, eval_state_into
from drake_control.errors import InputError
from drake_control.kinematics import TaskSpace
from drake_control.models import SENSOR_JOINT


def _skew(p: np.ndarray) -> np.ndarray:
    """Returns the matrix [p]x with [p]x b = p x b."""
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class WristForceSensor(LeafSystem):
    """A six-axis force/torque sensor in the wrist weld ``ft_sensor``.

    Every `period` it samples the weld's reaction force (the force of the
    flange on the tool, in the weld's child frame Jc) from the simulated
    plant into its discrete state; its output expresses the held reading in
    world at the current pose, adds the tool's weight back (the tool's
    inertia is neglected), shifts it to ``tool_tip`` and gives the wrench the
    tool exerts on the environment as the task force f dual to x (m).
    ``ContactResults`` are never read: this is a sensor model.

    Timing (the same whatever the options): the plant must have live output
    ports (``MultibodyPlantConfig(use_sampled_output_ports=False)``), so the
    sample taken at t_k is the reaction of the plant's step from t_k to
    t_k+1; the output at t_k+1 reports it: the reading is one step old, and
    the delay is numeric state of this system (no algebraic loop, and the
    closed loop's step map is a function of numeric state alone, which
    `drake_control.analysis` linearizes). At initialization the state is set
    to the reading of the tool at rest in free space (at the plant's default
    pose in the default context, at the context's pose at initialization),
    so the output starts at zero.

    Options, applied per sensor channel in Jc, in this order: zero-mean
    Gaussian noise (`noise_stddev` per channel, drawn from `seed` and the
    sample index, so runs repeat exactly), a first-order low-pass (time
    constant `filter_time_constant`, its exact step over the period), and a
    transport delay of `delay_steps` more periods. A tare zeroes the sensor
    at the first sample at or after `tare_time` (choose a time when the robot
    moves slowly in free space), which removes what the tool model leaves,
    such as an unmodelled payload; before that time the tare changes nothing.

    .. pydrake_system::

        name: WristForceSensor
        input_ports:
        - reaction_forces
        - estimated_state
        output_ports:
        - measured_force
        - wrench

    ``wrench`` is the same reading as [torque; force] in world at the tool
    tip [N m, N].

    Args:
        plant: the simulated plant (finalized, live output ports), to find
            the weld's index.
        task: the TaskSpace of the controller's model (kinematics, tool mass).
        robot_instance: the robot's model instance in `plant` (if several).
        period: sampling period [s] (default: the plant's time step).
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
        if plant.time_step() > 0 and plant.has_sampled_output_ports():
            raise InputError(
                "WristForceSensor needs the plant's live output ports: build the plant with "
                "MultibodyPlantConfig(use_sampled_output_ports=False) (the sensor holds the "
                "one-step-old reading itself)"
            )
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
        # The reaction of a tool at rest in free space holds its weight:
        # reaction_to_tip F + weight_to_tip w = 0, so F = -tip_to_reaction w.
        self._rest_reading = -np.linalg.solve(self._reaction_to_tip, self._weight_to_tip)
        self._n = model.num_velocities()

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
            raise InputError(f"delay_steps must be a whole number >= 0, got {delay_steps}")
        self.delay_steps = int(delay_steps)
        if tare_time is not None and not (np.isfinite(tare_time) and tare_time >= 0):
            raise InputError(f"tare_time must be None or a time >= 0 s, got {tare_time}")
        self.tare_time = tare_time
        self._alpha = (
            -np.expm1(-self.period / self.filter_time_constant)
            if self.filter_time_constant > 0
            else 1.0
        )
        # [newest filtered reading, ..., the reading delay_steps periods old], in Jc;
        # by default the reading at rest at the plant's default pose.
        q_default = (
            plant.GetDefaultPositions()
            if robot_instance is None
            else plant.GetDefaultPositions(robot_instance)
        )
        model.SetPositions(self._model_context, q_default)
        R_WJc = self._sensor_frame.CalcRotationMatrixInWorld(self._model_context).matrix()
        rest = self._rest_reading @ (self._weight_W @ R_WJc)
        self._readings = self.DeclareDiscreteState(np.tile(rest, self.delay_steps + 1))
        self._tare = self.DeclareDiscreteState(7)  # [zero offset at the tip in Jc; 1 once tared]
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._UpdateReading)
        self.DeclareInitializationDiscreteUpdateEvent(self._InitializeReading)
        output_tickets = {
            self.xd_ticket(),
            self.input_port_ticket(self._estimated_state.get_index()),
        }
        self._measured_force = self.DeclareVectorOutputPort(
            "measured_force",
            task.num_axes,
            self._CalcMeasuredForce,
            prerequisites_of_calc=output_tickets,
        )
        self._wrench = self.DeclareVectorOutputPort(
            "wrench", 6, self._CalcWrench, prerequisites_of_calc=output_tickets
        )

    def get_input_port_reaction_forces(self):
        return self._reaction_forces

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_output_port_measured_force(self):
        return self._measured_force

    def get_output_port_wrench(self):
        return self._wrench

    def _rotation(self, context: Context) -> np.ndarray:
        """Returns R_WJc at the estimated state (set into the model context)."""
        eval_state_into(self, context, self._estimated_state, self.task.model, self._model_context)
        return self._sensor_frame.CalcRotationMatrixInWorld(self._model_context).matrix()

    def _tip_wrench_Jc(self, reading_Jc: np.ndarray, R_WJc: np.ndarray) -> np.ndarray:
        """Returns [torque; force] at the tip in Jc that the tool exerts on the
        environment, for the weld reading `reading_Jc` at orientation `R_WJc`."""
        return self._reaction_to_tip @ reading_Jc + self._weight_to_tip @ (self._weight_W @ R_WJc)

    def _environment_wrench(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        """Returns (torque_W, force_W) that the tool exerts on the environment, at the tip."""
        R_WJc = self._rotation(context)
        state = context.get_discrete_state(self._readings).get_value()
        tare = context.get_discrete_state(self._tare).get_value()
        wrench_Jc = self._tip_wrench_Jc(state[-6:], R_WJc) - tare[:6]
        torque_W, force_W = wrench_Jc.reshape(2, 3) @ R_WJc.T
        return torque_W, force_W

    def _CalcMeasuredForce(self, context: Context, output: BasicVector):
        def reading():
            torque_W, force_W = self._environment_wrench(context)
            return self.task.task_force(self._model_context, force_W, torque_W)

        output.SetFromVector(check_finite(self, context, "the measured force", reading))

    def _CalcWrench(self, context: Context, output: BasicVector):
        torque_W, force_W = self._environment_wrench(context)
        output.SetFromVector(np.concatenate([torque_W, force_W]))

    def _InitializeReading(self, context: Context, discrete_state):
        rest = self._rest_reading @ (self._weight_W @ self._rotation(context))
        discrete_state.set_value(self._readings, np.tile(rest, self.delay_steps + 1))

    def _UpdateReading(self, context: Context, discrete_state):
        reading = self._reaction_forces.Eval(context)[self._joint_index].get_coeffs()
        if self.noise_stddev > 0:
            step = int(round(context.get_time() / self.period))
            rng = np.random.default_rng((self.seed, step))
            reading = reading + rng.normal(0.0, self.noise_stddev, reading.size)
        fifo = context.get_discrete_state(self._readings).get_value()
        newest = fifo[:6]
        newest = newest + self._alpha * (reading - newest)
        discrete_state.set_value(self._readings, np.concatenate([newest, fifo[:-6]]))
        tare = context.get_discrete_state(self._tare).get_value()
        if (
            self.tare_time is not None
            and tare[-1] == 0.0
            and context.get_time() >= self.tare_time - 1e-12
        ):
            # Zero the reading this sample reports (the output's, at the current pose).
            offset = self._tip_wrench_Jc(fifo[-6:], self._rotation(context))
            discrete_state.set_value(self._tare, np.concatenate([offset, [1.0]]))
