"""Scenarios: a robot, the wall, one of the chapter's laws and a reference, wired.

`build_scenario` assembles the diagram of a `ScenarioConfig` (a discrete
MultibodyPlant with hydroelastic contact, the controller with its own model,
the reference, the loggers, optionally MeshCat) with the start state in the
diagram's default context; `drake_control.scenarios.simulation.simulate` runs
it. The wiring follows what the registry entry says the law needs: a joint
or a task reference, and the force loop it closes ("direct" or "parallel").
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
    SceneGraph,
    Sphere,
)
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import (
    Adder,
    Demultiplexer,
    MatrixGain,
    TrajectorySource,
    VectorLogSink,
)

from drake_control.controllers.approach import ApproachDesign, ContactApproach
from drake_control.controllers.force import ForceAdmittance, ForceDeadband, ParallelComposition
from drake_control.controllers.gains import task_inertia_matrix
from drake_control.controllers.sample_and_hold import SampleAndHold
from drake_control.errors import InputError
from drake_control.kinematics.task_space import TaskSpace
from drake_control.references.trajectories import (
    Hold,
    TaskTrajectorySource,
    joint_trajectory,
    task_reference_source,
)
from drake_control.robots.derive import robot_setup
from drake_control.robots.models import (
    SENSOR_JOINT,
    add_payload,
    add_robot,
    make_controller_model,
    sensor_joint,
)
from drake_control.robots.setups import RobotSetup
from drake_control.robots.wall import (
    RIGID_MOUNT,
    WallMount,
    add_wall,
    motion_trajectory,
    surface_frame,
)
from drake_control.scenarios.config import ScenarioConfig, plant_config
from drake_control.scenarios.laws import LawSetup
from drake_control.scenarios.live import (
    LiveInputs,
    LivePorts,
    LiveSlide,
    add_live_inputs,
    live_keys,
)
from drake_control.scenarios.motions import (
    SLIDE_START,
    joint_waypoint_trajectory,
    slide_speed,
    task_path,
)
from drake_control.scenarios.registry import ScenarioSpec, resolve, scenario_spec
from drake_control.sensors.ground_truth import WallForce, wall_joint
from drake_control.sensors.weld_reaction import WeldReaction
from drake_control.sensors.wrist import WristForceSensor


@dataclasses.dataclass
class Scenario:
    """A built scenario: the diagram and named handles into it."""

    config: ScenarioConfig
    """The resolved config (the scenario's defaults filled in)."""
    diagram: Diagram
    plant: MultibodyPlant
    controller: LeafSystem
    controller_model: MultibodyPlant
    task: TaskSpace
    """The robot's task axes on the controller's model (also logged in joint scenarios)."""
    robot_instance: ModelInstanceIndex
    q0: np.ndarray
    """The start configuration."""
    loggers: dict[str, VectorLogSink]
    tip_radius: float
    """Radius of the tool's spherical tip [m], read from the model."""
    meshcat: Meshcat | None = None
    sensor: WristForceSensor | None = None
    admittance: ForceAdmittance | None = None
    approach: ContactApproach | None = None
    surface: np.ndarray | None = None
    """R_WS (3 x 3): the surface frame, its x the wall's normal."""
    live: LiveInputs | None = None
    """The live inputs (`build_scenario`'s `inputs`), logged as ``live``."""


def tip_radius(plant: MultibodyPlant, scene_graph: SceneGraph, robot: ModelInstanceIndex) -> float:
    """Returns the radius [m] of the spherical collision geometry of the robot's
    tool; 0 for the model's own tool frame (a point, `RobotOptions.tool_frame`)."""
    joint = sensor_joint(plant, robot)
    if joint is None:
        return 0.0
    tool = joint.child_body()
    inspector = scene_graph.model_inspector()
    for geometry in plant.GetCollisionGeometriesForBody(tool):
        shape = inspector.GetShape(geometry)
        if isinstance(shape, Sphere):
            return shape.radius()
    raise InputError(f"the tool of {plant.GetModelInstanceName(robot)!r} has no sphere tip")


@dataclasses.dataclass
class _Parts:
    """What the wiring shares while the diagram is built."""

    config: ScenarioConfig
    spec: ScenarioSpec
    builder: DiagramBuilder
    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot: ModelInstanceIndex
    model: MultibodyPlant
    task: TaskSpace
    setup: RobotSetup
    radius: float
    surface: np.ndarray
    """R_WS: the surface frame (`drake_control.robots.wall.surface_frame`)."""
    loggers: dict[str, VectorLogSink] = dataclasses.field(default_factory=dict)
    live: LivePorts | None = None

    def log(self, name: str, port: OutputPort):
        """Logs `port` every plant step as `name`."""
        logger = VectorLogSink(port.size(), self.config.time_step)
        self.loggers[name] = self.builder.AddNamedSystem(f"log_{name}", logger)
        self.builder.Connect(port, self.loggers[name].get_input_port())


def build_scenario(config: ScenarioConfig, meshcat: Meshcat | None = None, inputs=None) -> Scenario:
    """Builds the diagram of `config` (resolved first: `resolve`); with
    `meshcat`, visualizes it there; with `inputs` (an
    `drake_control.scenarios.live.InputSchedule`, or MeshCat's controls of
    `drake_control.live`), takes the live inputs of `live_keys` from it
    while it runs (the face then rides on its track).

    Returns:
        The Scenario with the resolved config, the diagram, the simulated
        plant, the controller, the controller's model, the start
        configuration and the loggers.
    """
    config = resolve(config)
    spec = scenario_spec(config.controller)
    if spec.force_loop and config.robot_options.tool_frame:
        raise InputError(
            f"{config.controller} needs the scenarios' tool on the flange (its wrist sensor "
            f"and contact tip); robot_options.tool_frame leaves it off"
        )
    parts = _scene(config, spec, inputs)
    q0, home_q, references = _references(parts)
    parts.plant.SetDefaultPositions(parts.robot, q0)  # the start state: the default context
    law = LawSetup(config, parts.model, parts.task, q0, home_q, spec.force_loop is not None)
    builder, plant, live = parts.builder, parts.plant, parts.live
    controller = _add_controller(parts, spec.make(law))
    state = plant.get_state_output_port(parts.robot)
    contact = _ground_truth(parts)
    sensor = admittance = approach = None
    if spec.force_loop:
        sensor, admittance, approach = _add_force_loop(parts, controller, references, contact, q0)
    else:
        _connect_references(parts, controller, references)
    _connect_actuation(parts, controller)
    parts.log("state", state)
    parts.log("actuation", plant.get_net_actuation_output_port(parts.robot))
    parts.log("force_contact", contact.get_output_port())
    if live is not None:
        parts.log("live", live.values)
    if meshcat is not None:
        period = 1.0 / config.live.frame_rate if live is not None else None
        _visualize(parts, meshcat, contact_forces=spec.force_loop is not None, period=period)
    diagram = builder.Build()
    diagram.set_name(f"{config.controller}_{plant.GetModelInstanceName(parts.robot)}")
    return Scenario(
        config=parts.config,
        diagram=diagram,
        plant=plant,
        controller=controller,
        controller_model=parts.model,
        task=parts.task,
        robot_instance=parts.robot,
        q0=q0,
        loggers=parts.loggers,
        tip_radius=parts.radius,
        meshcat=meshcat,
        sensor=sensor,
        admittance=admittance,
        approach=approach,
        surface=parts.surface,
        live=None if live is None else live.inputs,
    )


def _add_controller(parts: _Parts, controller: LeafSystem) -> LeafSystem:
    """The law, its state from the plant, and its gains' live scale where the
    session has one."""
    scale = None if parts.live is None else parts.live.gain_scale
    if scale is not None:
        controller.DeclareGainScaleInputPort()
    controller = parts.builder.AddNamedSystem(parts.config.controller, controller)
    if scale is not None:
        parts.builder.Connect(scale, controller.get_input_port_gain_scale())
    state = parts.plant.get_state_output_port(parts.robot)
    parts.builder.Connect(state, controller.get_input_port_estimated_state())
    return controller


def _scene(config: ScenarioConfig, spec: ScenarioSpec, inputs) -> _Parts:
    """The plant with the robot (and payload), the controller's model, the
    robot's setup, then the wall where the setup says (where the config
    leaves its distance None; the config's wall distance is filled in) and
    what moves it, and the live inputs from `inputs` (None: none)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(config), builder)
    options = config.robot_options
    robot = add_robot(
        plant, config.robot, tip_resolution_hint=config.simulation.tip_resolution_hint,
        options=options,
    )  # fmt: skip
    add_payload(plant, robot, config.payload_mass)
    radius = tip_radius(plant, scene_graph, robot)
    model = make_controller_model(
        config.robot,
        payload_mass=config.model.payload_mass,
        mass_scale=config.model.mass_scale,
        options=options,
    )
    setup = robot_setup(
        config.robot, options, config.wall.distance, model, radius, config.wall.normal
    )
    if config.wall.distance is None:  # the scene's own: where the setup faces
        wall = dataclasses.replace(config.wall, distance=setup.wall_distance)
        config = dataclasses.replace(config, wall=wall)
    center = None if setup.face_center is None else np.array(setup.face_center)
    wall = add_wall(plant, config.wall, center, track=True if inputs is not None else None)
    plant.Finalize()
    task = TaskSpace(model, axes=setup.axes)
    surface = surface_frame(config.wall.normal)
    parts = _Parts(
        config, spec, builder, plant, scene_graph, robot, model, task, setup, radius, surface
    )
    if inputs is not None:
        speed = slide_speed(config, setup)
        parts.live = add_live_inputs(builder, config, live_keys(config, speed), inputs)
    if plant.HasJointNamed("wall_motion", wall):
        _drive_wall(parts, wall)
    return parts


def _ground_truth(parts: _Parts):
    """The logged contact force on the wall, from the reaction of the joint
    that holds it (`WallForce`: its weld, or its track with the face's
    acceleration); in a force loop it shares the wrist sensor's read of the
    reaction forces (`_add_sensor`)."""
    builder, plant = parts.builder, parts.plant
    shared = parts.spec.force_loop is not None
    contact = builder.AddNamedSystem("contact_force", WallForce(plant, weld_reading=shared))
    if not shared:
        builder.Connect(plant.get_reaction_forces_output_port(), contact.get_input_port())
    if contact.on_track:
        wall = plant.GetModelInstanceByName("wall")
        builder.Connect(
            plant.get_generalized_acceleration_output_port(wall),
            contact.get_input_port_wall_acceleration(),
        )
    return contact


def _drive_wall(parts: _Parts, wall: ModelInstanceIndex):
    """The face's mount (`WallMount`) on its track: its target s_d(t) is the
    motion (`motion_trajectory`) plus the live offset, its stiffness the
    config's (rigid where None) or the live one."""
    builder, plant, config = parts.builder, parts.plant, parts.config
    motion = motion_trajectory(config.wall, config.duration)
    target = builder.AddNamedSystem(
        "wall_motion", TrajectorySource(motion, output_derivative_order=1)
    ).get_output_port()
    live = parts.live
    mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(wall))
    if live is None:
        stiffness = config.wall.mount_stiffness
        mount = WallMount(mass, RIGID_MOUNT if stiffness is None else stiffness)
        mount = builder.AddNamedSystem("wall_mount", mount)
    else:
        total = builder.AddNamedSystem("wall_target", Adder(2, 2))
        builder.Connect(target, total.get_input_port(0))
        builder.Connect(live.wall_target, total.get_input_port(1))
        target = total.get_output_port()
        mount = builder.AddNamedSystem("wall_mount", WallMount(mass))
        builder.Connect(live.wall_stiffness, mount.get_input_port_stiffness())
    builder.Connect(plant.get_state_output_port(wall), mount.get_input_port_wall_state())
    builder.Connect(target, mount.get_input_port_target())
    builder.Connect(mount.get_output_port(), plant.get_actuation_input_port(wall))


def _references(parts: _Parts):
    """The start and home configurations and the reference sources: a joint
    trajectory (state, acceleration) for the joint laws, a task path source
    otherwise."""
    config, task, setup, builder = parts.config, parts.task, parts.setup, parts.builder
    home_q = task.solve_ik(setup.home_pose, setup.ik_guess)
    if parts.spec.family == "joint":
        hold = config.reference == "hold"
        trajectory = (
            joint_trajectory([home_q], 1.0) if hold else joint_waypoint_trajectory(setup, home_q)
        )
        q0 = trajectory.value(0.0).reshape(-1)
        references = (
            builder.AddNamedSystem(
                "joint_reference", TrajectorySource(trajectory, output_derivative_order=1)
            ),
            builder.AddNamedSystem(
                "joint_reference_acceleration", TrajectorySource(trajectory.MakeDerivative(2))
            ),
        )
    else:
        path = task_path(config, setup, parts.radius)
        q0 = task.solve_ik(path.start, home_q)
        live = parts.live
        if live is not None and live.slide_speed is not None:
            references = _live_slide(parts, path.start)
        else:
            references = builder.AddNamedSystem("task_reference", task_reference_source(path))
    return _offset(config, q0), home_q, references


LIVE_STROKE = 0.1
"""[m] Half the stroke of a live slide (times the robot's scale)."""


def _live_slide(parts: _Parts, home: np.ndarray) -> LiveSlide:
    """Force-parallel's slide at the live speed, back and forth from `home`."""
    setup = parts.setup
    slide = parts.builder.AddNamedSystem(
        "task_reference",
        LiveSlide(
            home, setup.slide_direction, LIVE_STROKE * setup.scale, SLIDE_START,
            parts.config.time_step,
        ),
    )  # fmt: skip
    parts.builder.Connect(parts.live.slide_speed, slide.get_input_port())
    return slide


def _offset(config: ScenarioConfig, q0: np.ndarray) -> np.ndarray:
    """`q0` with `motion.initial_offset` added (InputError for a wrong size)."""
    if not config.motion.initial_offset:
        return q0
    offset = np.asarray(config.motion.initial_offset, float)
    if offset.shape != q0.shape:
        raise InputError(
            f"motion.initial_offset must be empty or {q0.size} numbers, got "
            f"{config.motion.initial_offset}"
        )
    return q0 + offset


def _connect_references(parts: _Parts, controller, references):
    """The joint reference to a joint law, or the task path to a task law (its
    velocity and acceleration where the law takes them)."""
    builder = parts.builder
    if parts.spec.family == "joint":
        state, acceleration = references
        builder.Connect(state.get_output_port(), controller.get_input_port_desired_state())
        if controller.HasInputPort("desired_acceleration"):
            builder.Connect(
                acceleration.get_output_port(), controller.get_input_port_desired_acceleration()
            )
        parts.log("desired_state", state.get_output_port())
        return
    builder.Connect(references.get_output_port_pose(), controller.get_input_port_desired_pose())
    if controller.HasInputPort("desired_velocity"):
        _connect_motion(builder, references, controller)
    parts.log("desired_pose", references.get_output_port_pose())


def _connect_motion(builder: DiagramBuilder, source, controller):
    """`source`'s velocity and acceleration to the controller's inputs."""
    builder.Connect(source.get_output_port_velocity(), controller.get_input_port_desired_velocity())
    builder.Connect(
        source.get_output_port_acceleration(), controller.get_input_port_desired_acceleration()
    )


def _connect_actuation(parts: _Parts, controller):
    """The controller's actuation to the plant, sampled and held at
    `control_period` where the config sets one."""
    actuation = controller.get_output_port_actuation()
    if parts.config.control_period is not None:
        hold = parts.builder.AddNamedSystem(
            "dac", SampleAndHold(parts.config.control_period, actuation.size())
        )
        parts.builder.Connect(actuation, hold.get_input_port())
        actuation = hold.get_output_port()
    parts.builder.Connect(actuation, parts.plant.get_actuation_input_port(parts.robot))


def _visualize(parts: _Parts, meshcat: Meshcat, contact_forces: bool, period: float | None):
    """MeshCat: the illustration geometry, and the contact forces of a force
    loop; published every `period` [s] (MeshCat's default where None)."""
    params = MeshcatVisualizerParams(role=Role.kIllustration)
    contact = ContactVisualizerParams(newtons_per_meter=200.0)
    if period is not None:
        params.publish_period = contact.publish_period = period
    MeshcatVisualizer.AddToBuilder(parts.builder, parts.scene_graph, meshcat, params)
    if contact_forces:
        ContactVisualizer.AddToBuilder(parts.builder, parts.plant, meshcat, contact)


def admittance_parameters(
    config: ScenarioConfig, task: TaskSpace, q0, normal
) -> tuple[float, float]:
    """Returns the admittance's (B_c, F_c) of the surface's normal axis (7.48).

    Where `config.force` leaves them None: B_c is the arm's task-space inertia
    along the unit `normal` at the start pose, Lambda_nn = n^T Lambda n with
    Lambda = (J B^-1 J^T)^-1 over the position axes, and F_c = max(|f_r|,
    1 N) / approach_speed. The first keeps the one-step-old measured force
    from pumping the contact (module doc of `drake_control.controllers.force`);
    the second makes the force loop's rate on the wall k_e / F_c about 2 v / d,
    with d the press depth.
    """
    force = config.force
    mass = force.admittance_mass
    if mass is None:
        mass = normal_inertia(task, q0, normal)
    damping = force.admittance_damping
    if damping is None:
        damping = max(abs(config.force_reference), 1.0) / force.approach_speed
    return mass, damping


def normal_slot(task: TaskSpace) -> int:
    """The normal's slot in surface-frame task vectors: the first position axis
    (`TaskSpace.surface_transform`)."""
    return next(i for i, axis in enumerate(task.axes) if axis in ("x", "y", "z"))


def normal_inertia(task: TaskSpace, q0, normal) -> float:
    """Lambda_nn [kg]: the task-space inertia of the tool tip along the unit `normal`."""
    positions = [i for i, axis in enumerate(task.axes) if axis in ("x", "y", "z")]
    world = ["xyz".index(task.axes[i]) for i in positions]
    Lambda = task_inertia_matrix(task, q0)[np.ix_(positions, positions)]
    n = np.asarray(normal, float)[world]
    return float(n @ Lambda @ n)


def approach_design(parts: _Parts, q0) -> ApproachDesign:
    """The approach of the config's force loop (`ContactApproach`): from the
    start `q0`, at the transit speed until `force.slow_distance` before the
    nominal face, the tool's inertia and the start as `approach_acceleration`
    and `approach_start` say."""
    config, force = parts.config, parts.config.force
    return ApproachDesign(
        force_reference=config.force_reference,
        approach_speed=force.approach_speed,
        braking=force.braking,
        threshold=contact_threshold(config),
        ramp_time=force.ramp_time,
        acceleration=approach_acceleration(config, parts.model),
        transit_speed=force.transit_speed,
        slow_at=max(0.0, face_distance(parts, q0) - force.slow_distance),
        start_time=approach_start(config),
        tool_mass=_tool_mass(parts.model),
    )


def _tool_mass(model) -> float:
    """[kg] The tool beyond the wrist sensor in the controller's model."""
    return model.GetJointByName(SENSOR_JOINT).child_body().default_mass()


def face_distance(parts: _Parts, q0) -> float:
    """[m] From the tool tip's surface at `q0` to the nominal face, along the normal."""
    tip = TaskSpace(parts.model, axes=("x", "y", "z")).pose_and_jacobian(q0)[0]
    normal = parts.config.wall.unit_normal
    return parts.config.wall.nominal_x - tip @ normal - parts.radius


THRESHOLD_FLOOR = 0.05
"""[N] The default contact threshold's least value (a reference near 0 N)."""


def contact_threshold(config: ScenarioConfig) -> float:
    """[N] The approach's contact threshold: `force.contact_threshold`, or
    min(0.1 |f_r|, 0.5 N) (at least THRESHOLD_FLOOR) plus 5 times the
    sensor's noise."""
    if config.force.contact_threshold is not None:
        return config.force.contact_threshold
    return _threshold_over_noise(config) + 5.0 * config.sensor.noise


def _threshold_over_noise(config: ScenarioConfig) -> float:
    """[N] The contact threshold less 5 times the sensor's noise (InputError if none is left)."""
    if config.force.contact_threshold is None:
        return max(min(0.1 * abs(config.force_reference), 0.5), THRESHOLD_FLOOR)
    left = config.force.contact_threshold - 5.0 * config.sensor.noise
    if left <= 0:
        raise InputError(
            f"force.contact_threshold ({config.force.contact_threshold:g} N) must exceed 5 times "
            f"the sensor's noise ({5.0 * config.sensor.noise:g} N): the noise would be contact"
        )
    return left


APPROACH_ACCELERATION = 1.0
"""[m/s^2] The approach's largest free-space acceleration."""


def approach_start(config: ScenarioConfig) -> float:
    """[s] When the approach starts: at once, or where the sensor is zeroed
    during the run (`sensor.tare_time`), a step after the tare's sample, so
    that the tool is at rest when it is zeroed."""
    tare = config.sensor.tare_time
    if tare is None or tare >= config.duration:
        return 0.0
    return (math.ceil(tare / config.time_step - 1e-9) + 1) * config.time_step


INERTIA_SHARE = 0.25
"""The tool's inertia m a in free space, as a share of the contact threshold."""


def approach_acceleration(config: ScenarioConfig, model) -> float:
    """[m/s^2] The approach's free-space acceleration: the tool's inertia m a,
    which the wrist sensor reads as a force, at most INERTIA_SHARE of the
    contact threshold (over the noise; the rest is the margin for a payload
    up to the tool's own mass and the sensor's filter), and at most
    APPROACH_ACCELERATION."""
    tool_mass = _tool_mass(model)
    if tool_mass <= 0:
        return APPROACH_ACCELERATION
    allowed = INERTIA_SHARE * _threshold_over_noise(config) / tool_mass
    return min(APPROACH_ACCELERATION, allowed)


def _add_force_loop(parts: _Parts, controller, path: TaskTrajectorySource, contact, q0):
    """Wires 7.46-7.51 in the surface frame S: sensor -> admittance (7.47-7.49)
    and the approach (`ContactApproach`) -> x_c, back to task coordinates ->
    7.50 (x_r = x_d + x_c) or 7.51 (x_r = x_c: x_d held at its start) ->
    controller.

    The wrist sensor and the ground truth `contact` share one read of the
    plant's reaction forces (the sensor's weld and the wall's) where the
    wall is welded.
    """
    config, builder, task = parts.config, parts.builder, parts.task
    sensor = _add_sensor(parts, contact)
    T = task.surface_transform(parts.surface)
    m = task.num_axes
    mass, damping = admittance_parameters(config, task, q0, parts.surface[:, 0])
    axis = normal_slot(task)
    selection = np.arange(m) == axis
    to_surface = builder.AddNamedSystem("to_surface_frame", MatrixGain(T))
    builder.Connect(sensor.get_output_port_measured_force(), to_surface.get_input_port())
    admittance = builder.AddNamedSystem(
        "admittance",
        ForceAdmittance(
            m,
            mass=np.where(selection, mass, 1.0),
            damping=np.where(selection, damping, 0.0),
            selection=selection,
            period=0.0 if config.force.continuous else config.time_step,
        ),
    )
    approach = _add_approach(parts, q0, m, axis)
    measured = to_surface.get_output_port()
    builder.Connect(measured, approach.get_input_port_measured_force())
    builder.Connect(
        _admittance_reading(parts, measured, approach, selection),
        admittance.get_input_port_measured_force(),
    )
    builder.Connect(
        approach.get_output_port_desired_force(), admittance.get_input_port_desired_force()
    )
    builder.Connect(
        admittance.get_output_port_velocity(), approach.get_input_port_admittance_velocity()
    )
    builder.Connect(
        sensor.get_output_port_measured_force(), controller.get_input_port_measured_force()
    )
    offset = _contact_offset(builder, admittance, approach, T.T)
    desired = path if parts.spec.force_loop == "parallel" else _held_start(builder, parts)
    reference = _compose(builder, desired, offset, m)
    builder.Connect(reference.get_output_port_pose(), controller.get_input_port_desired_pose())
    _connect_motion(builder, reference, controller)
    desired_force = builder.AddNamedSystem("force_reference_in_task_frame", MatrixGain(T.T))
    builder.Connect(approach.get_output_port_desired_force(), desired_force.get_input_port())
    parts.log("desired_pose", reference.get_output_port_pose())
    parts.log("trajectory_pose", path.get_output_port_pose())
    parts.log("force_measured", sensor.get_output_port_measured_force())
    parts.log("force_desired", desired_force.get_output_port())
    return sensor, admittance, approach


def _add_approach(parts: _Parts, q0, m: int, axis: int) -> ContactApproach:
    """The approach (`approach_design`), with its live input in a live session."""
    config, live = parts.config, parts.live
    approach = parts.builder.AddNamedSystem(
        "approach",
        ContactApproach(
            m, approach_design(parts, q0), config.time_step, axis=axis, live=live is not None
        ),
    )
    if live is not None:
        parts.builder.Connect(live.approach, approach.get_input_port_live())
    return approach


def _admittance_reading(parts: _Parts, measured: OutputPort, approach, selection) -> OutputPort:
    """The reading the admittance takes: `measured`, or where `force.deadband`
    is set, its play about the approach's force reference (`ForceDeadband`)."""
    config, builder = parts.config, parts.builder
    if config.force.deadband <= 0:
        return measured
    band = builder.AddNamedSystem(
        "force_deadband",
        ForceDeadband(
            selection.size, config.force.deadband, selection=selection, period=config.time_step
        ),
    )
    builder.Connect(measured, band.get_input_port_measured_force())
    builder.Connect(approach.get_output_port_desired_force(), band.get_input_port_desired_force())
    return band.get_output_port()


def _contact_offset(builder: DiagramBuilder, admittance, approach, to_task: np.ndarray):
    """x_c: the admittance's and the approach's offsets (and derivatives),
    summed in the surface frame and turned into task coordinates; a source
    of pose, velocity and acceleration ports."""
    ports = {}
    for quantity in ("pose", "velocity", "acceleration"):
        total = builder.AddNamedSystem(f"contact_{quantity}", Adder(2, to_task.shape[0]))
        builder.Connect(
            getattr(admittance, f"get_output_port_{quantity}")(), total.get_input_port(0)
        )
        builder.Connect(getattr(approach, f"get_output_port_{quantity}")(), total.get_input_port(1))
        rotate = builder.AddNamedSystem(f"contact_{quantity}_in_task_frame", MatrixGain(to_task))
        builder.Connect(total.get_output_port(), rotate.get_input_port())
        ports[quantity] = rotate.get_output_port()
    return _Ports(ports)


class _Ports:
    """Named output ports with the accessors of a reference source."""

    def __init__(self, ports: dict):
        self._ports = ports

    def get_output_port_pose(self):
        return self._ports["pose"]

    def get_output_port_velocity(self):
        return self._ports["velocity"]

    def get_output_port_acceleration(self):
        return self._ports["acceleration"]


def _held_start(builder: DiagramBuilder, parts: _Parts):
    """x_d of 7.51: the path's start (the home pose), held (the trajectory is not used)."""
    home = np.array(parts.setup.home_pose)
    return builder.AddNamedSystem("held_start", task_reference_source(Hold(home)))


def _compose(builder: DiagramBuilder, desired, offset, m: int) -> ParallelComposition:
    """x_r = x_d + x_c, and its derivatives (7.50; 7.51 with x_d held)."""
    composition = builder.AddNamedSystem("parallel_composition", ParallelComposition(m))
    for quantity in ("pose", "velocity", "acceleration"):
        builder.Connect(
            getattr(desired, f"get_output_port_{quantity}")(),
            getattr(composition, f"get_input_port_desired_{quantity}")(),
        )
        builder.Connect(
            getattr(offset, f"get_output_port_{quantity}")(),
            getattr(composition, f"get_input_port_force_{quantity}")(),
        )
    return composition


def _add_sensor(parts: _Parts, contact) -> WristForceSensor:
    """The wrist sensor, reading the weld's reaction from the one read it
    shares with the ground truth `contact`."""
    config, builder, plant, robot = parts.config, parts.builder, parts.plant, parts.robot
    welds = [sensor_joint(plant, robot), wall_joint(plant)]
    reactions = builder.AddNamedSystem("weld_reactions", WeldReaction(plant, welds))
    builder.Connect(plant.get_reaction_forces_output_port(), reactions.get_input_port())
    readings = builder.AddNamedSystem("weld_readings", Demultiplexer([6] * len(welds)))
    builder.Connect(reactions.get_output_port(), readings.get_input_port())
    builder.Connect(readings.get_output_port(1), contact.get_input_port())
    sensor = builder.AddNamedSystem(
        "wrist_sensor",
        WristForceSensor(
            plant,
            parts.task,
            robot_instance=robot,
            filter_time_constant=config.sensor.filter_time_constant,
            noise_stddev=config.sensor.noise,
            seed=config.seed,
            delay_steps=config.sensor.delay_steps,
            tare_time=config.sensor.tare_time,
            bias=config.sensor.bias or None,
            zero_input=parts.live is not None and parts.live.zero is not None,
            weld_reading=True,
        ),
    )
    if parts.live is not None and parts.live.zero is not None:
        builder.Connect(parts.live.zero, sensor.GetInputPort("zero"))
        tip_wrench = parts.live.inputs.GetInputPort("tip_wrench")
        builder.Connect(sensor.GetOutputPort("tip_wrench"), tip_wrench)
    builder.Connect(readings.get_output_port(0), sensor.get_input_port_weld_reading())
    builder.Connect(plant.get_state_output_port(robot), sensor.get_input_port_estimated_state())
    return sensor
