"""Contact-force control, chapter section 7.3: the wrist sensor, the admittance, 7.50.

Sign convention: a task force f is what the tool exerts on the environment
(pushing into the wall gives +x), dual to the pose x (see `TaskSpace.task_force`).

Stability of the force loop (measured with `drake_control.analysis`)
--------------------------------------------------------------------
The loop of 7.46-7.51 is sampled: the wrist sensor reports the force of the
previous plant step (period T), and the controller's actuation is applied
over the next. Two paths carry that one-step-old force f back to the
contact:

* The inertia path. 7.48 turns f into the commanded acceleration
  ``x''_c = (f_r - f - F_c x'_c) / B_c`` at once, and inverse dynamics
  (7.40) multiplies it by the arm's task-space inertia
  ``Lambda = (J B^-1 J^T)^-1``; 7.46 adds ``J^T f``. A change df of the
  measured force changes the force the arm applies at the tip by
  ``(1 - Lambda_xx / B_c) df`` along the normal. The tip is held by the
  wall and, sideways, by sticking friction, so a fraction rho of an applied
  change becomes contact force within the same step instead of motion (on
  arm6 at 10 N, rho = 0.22; 0.003 without friction) and the sensor reports
  it one step later. The loop gain per step is about
  ``-rho (Lambda_xx / B_c - 1)``: past -1 the force alternates every step
  (an eigenvalue beyond -1, period-2 chatter at 1 / (2T)). The geared arm6
  has Lambda_xx = 15 kg along x: the old virtual mass B_c = 2 kg gave
  -0.22 x 6.4 = -1.4 (the whole loop's eigenvalue -1.02 at 10 N, -2.17 at
  25 N, at the centre of the orbit the simulation settles on); the
  planar arm (Lambda_xx = 1.6 kg < 2) did not chatter. rho grows with the
  press (the hydroelastic stiffness grows with depth, sticking holds
  harder), which is why 25 N chattered first; a 5 ms low-pass hid it by
  attenuating the loop at 500 Hz tenfold; F_c is not on this path.
  Condition: ``rho |Lambda_xx / B_c - 1| < 1``, met for any wall (rho <= 1)
  by ``B_c >= Lambda_xx / 2``.
* The damper path, the force loop itself: ``F_c x'_c = f~`` integrates the
  force error, so on a wall of stiffness k_e (``dF/dx``) with one step of
  delay the loop gain ``g = k_e T / F_c`` must stay below 1.

The scenarios' design (`scenario.admittance_parameters`): B_c = Lambda_xx of
the controller's model at the start pose, which cancels the inertia path on
the normal axis (the measured force then reaches the torques only through
x_c), and F_c = max(|f_r|, 1 N) / v with v = 0.03 m/s, the free-space
approach speed, the same for every force. For the sphere on the wall
(f ~ d^2 at depth d) that gives g = 2 v T / d, and the force loop's roots
are those of ``B_c s^2 + F_c s + k_e``. Over 2-50 N and 0.1x-30x the
nominal modulus, g stays below 0.3 at T = 2 ms. The cost in force bandwidth:
on arm6 at 10 N on the nominal wall the loop is 14.7 s^2 + 333 s + 8456
(3.8 Hz, damping ratio 0.47) where the old 2 s^2 + 300 s + 8456 had an
overdamped dominant pole at 31 rad/s (4.9 Hz); the free-space admittance
pole F_c / B_c drops from 150 to 23 1/s, so the approach reaches its speed
in about 45 ms instead of 7 ms.

The start: the scenarios used to begin with the full force error in free
space, so the admittance started at x''_c = f_r / B_c (5 m/s^2) and inverse
dynamics jumped the torques by +11 / -22 N m in the first step, while the
sensor read the tool's inertia m a (1.5 N) as force. Now the force reference
rises from zero over 0.3 s (minimum jerk) and the sensor starts from the
reading of the tool at rest: the run starts in equilibrium.

Timing: a discrete plant's sampled output ports (Drake's default) are
updated by an unrestricted update that runs before the discrete updates
of the same time, so a discrete system (the admittance) read a force one
step fresher than a stateless one (the controller). The scenarios use live
output ports and the sensor holds the one-step-old reading in its own
state: every system reads the same sample, and the delay is numeric state.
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
            raise ValueError(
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
            raise ValueError(f"delay_steps must be a whole number >= 0, got {delay_steps}")
        self.delay_steps = int(delay_steps)
        if tare_time is not None and not (np.isfinite(tare_time) and tare_time >= 0):
            raise ValueError(f"tare_time must be None or a time >= 0 s, got {tare_time}")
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
