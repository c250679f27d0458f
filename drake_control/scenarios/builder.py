"""Scenarios: a robot, the wall, one of the chapter's laws and a reference, wired.

`build_scenario` assembles the diagram of a `ScenarioConfig` (a discrete
MultibodyPlant with hydroelastic contact, the controller with its own model,
the reference, the loggers, optionally MeshCat) with the start state in the
diagram's default context; `drake_control.simulation.simulate` runs it.
"""

from __future__ import annotations

import dataclasses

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
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, TrajectorySource, VectorLogSink

from drake_control.controllers.force import ForceAdmittance, ParallelComposition
from drake_control.controllers.gains import task_inertia
from drake_control.controllers.sample_and_hold import SampleAndHold
from drake_control.errors import InputError
from drake_control.kinematics.task_space import TaskSpace
from drake_control.references.trajectories import (
    force_ramp,
    joint_trajectory,
    task_reference_source,
)
from drake_control.robots.models import (
    add_payload,
    add_robot,
    add_wall,
    make_controller_model,
    sensor_joint,
)
from drake_control.robots.setups import joint_waypoint_trajectory, robot_setup, task_path
from drake_control.scenarios.config import (
    ScenarioConfig,
    default_reference,
    scenario_spec,
    validate,
)
from drake_control.scenarios.laws import LawSetup
from drake_control.sensors.ground_truth import WallForce, wall_weld
from drake_control.sensors.weld_reaction import WeldReaction
from drake_control.sensors.wrist import WristForceSensor


@dataclasses.dataclass
class Scenario:
    """A built scenario: the diagram and named handles into it."""

    config: ScenarioConfig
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


def plant_config(time_step: float) -> MultibodyPlantConfig:
    """The scenarios' plant: discrete at `time_step` [s], hydroelastic contact with
    point-contact fallback, solved by SAP (the "lagged" approximation, with
    Hunt-Crossley dissipation). Its output ports are live (computed from the
    state and input at the time they are read): the wrist sensor holds its
    one-step-old reading in its own numeric state (see WristForceSensor)."""
    return MultibodyPlantConfig(
        time_step=time_step,
        contact_model="hydroelastic_with_fallback",
        discrete_contact_approximation="lagged",
        use_sampled_output_ports=False,
    )


def build_scenario(config: ScenarioConfig, meshcat: Meshcat | None = None) -> Scenario:
    """Builds the diagram of `config`; with `meshcat`, visualizes it there.

    Returns:
        The Scenario with the diagram, the simulated plant, the controller,
        the controller's model, the start configuration and the loggers.
    """
    validate(config)
    spec = scenario_spec(config.controller)
    if spec.family == "force" and config.robot_options.tool_frame:
        raise InputError(
            f"{config.controller} needs the scenarios' tool on the flange (its wrist sensor "
            f"and contact tip); robot_options.tool_frame leaves it off"
        )
    reference = default_reference(config)
    robot_model = dict(flange=config.flange, options=config.robot_options)

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(config.time_step), builder)
    robot = add_robot(
        plant,
        config.robot,
        tip_resolution_hint=config.tip_resolution_hint or None,
        **robot_model,
    )
    add_payload(plant, robot, config.payload_mass)
    radius = tip_radius(plant, scene_graph, robot)

    model = make_controller_model(
        config.robot,
        payload_mass=config.model_payload_mass,
        mass_scale=config.model_mass_scale,
        **robot_model,
    )
    setup_of_robot = robot_setup(config, model, radius)
    if config.wall.distance is None:  # the scene's own: where the setup faces
        wall = dataclasses.replace(config.wall, distance=setup_of_robot.wall_distance)
        config = dataclasses.replace(config, wall=wall)
    add_wall(plant, config.wall)
    plant.Finalize()
    task = TaskSpace(model, axes=setup_of_robot.axes)
    home_q = task.solve_ik(setup_of_robot.home_pose, setup_of_robot.ik_guess)
    n = model.num_positions()

    loggers: dict[str, VectorLogSink] = {}
    log_period = config.time_step

    def log(name, port):
        loggers[name] = builder.AddNamedSystem(
            f"log_{name}", VectorLogSink(port.size(), log_period)
        )
        builder.Connect(port, loggers[name].get_input_port())

    # The reference.
    if spec.family == "joint":
        if reference == "hold":
            trajectory = joint_trajectory([home_q], 1.0)  # a constant
        else:
            trajectory = joint_waypoint_trajectory(setup_of_robot, home_q)
        q0 = trajectory.value(0.0).reshape(-1)
        state_source = builder.AddNamedSystem(
            "joint_reference", TrajectorySource(trajectory, output_derivative_order=1)
        )
        acceleration_source = builder.AddNamedSystem(
            "joint_reference_acceleration", TrajectorySource(trajectory.MakeDerivative(2))
        )
        path_source = None
    else:
        path = task_path(config, setup_of_robot, reference, radius)
        q0 = task.solve_ik(path.start, home_q)
        path_source = builder.AddNamedSystem("task_reference", task_reference_source(path))

    if config.initial_offset:
        offset = np.asarray(config.initial_offset, float)
        if offset.shape != (n,) or not np.all(np.isfinite(offset)):
            raise InputError(
                f"ScenarioConfig.initial_offset must be empty or {n} finite numbers, got "
                f"{config.initial_offset}"
            )
        q0 = q0 + offset

    # The start state lives in the diagram's default context, so a plain
    # Simulator(diagram) runs the scenario.
    plant.SetDefaultPositions(robot, q0)
    setup = LawSetup(config, spec.family, spec.natural_frequency, model, task, q0, home_q)
    controller = builder.AddNamedSystem(config.controller, spec.make(setup))
    state_port = plant.get_state_output_port(robot)
    builder.Connect(state_port, controller.get_input_port_estimated_state())

    sensor = admittance = None
    contact = builder.AddNamedSystem(
        "contact_force", WallForce(plant, weld_reading=spec.family == "force")
    )
    if spec.family == "joint":
        builder.Connect(state_source.get_output_port(), controller.get_input_port_desired_state())
        if controller.HasInputPort("desired_acceleration"):
            builder.Connect(
                acceleration_source.get_output_port(),
                controller.get_input_port_desired_acceleration(),
            )
        log("desired_state", state_source.get_output_port())
    elif spec.family == "task":
        builder.Connect(
            path_source.get_output_port_pose(), controller.get_input_port_desired_pose()
        )
        if controller.HasInputPort("desired_velocity"):
            builder.Connect(
                path_source.get_output_port_velocity(),
                controller.get_input_port_desired_velocity(),
            )
            builder.Connect(
                path_source.get_output_port_acceleration(),
                controller.get_input_port_desired_acceleration(),
            )
        log("desired_pose", path_source.get_output_port_pose())
    else:
        sensor, admittance = _add_force_loop(
            builder, config, plant, robot, task, q0, controller, path_source, contact, log
        )

    actuation = controller.get_output_port_actuation()
    if config.control_period > 0:
        hold = builder.AddNamedSystem("dac", SampleAndHold(config.control_period, n))
        builder.Connect(actuation, hold.get_input_port())
        actuation = hold.get_output_port()
    builder.Connect(actuation, plant.get_actuation_input_port(robot))

    log("state", state_port)
    log("actuation", plant.get_net_actuation_output_port(robot))
    if sensor is None:
        builder.Connect(plant.get_reaction_forces_output_port(), contact.get_input_port())
    log("force_contact", contact.get_output_port())

    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
        if spec.family == "force":
            ContactVisualizer.AddToBuilder(
                builder, plant, meshcat, ContactVisualizerParams(newtons_per_meter=200.0)
            )

    diagram = builder.Build()
    diagram.set_name(f"{config.controller}_{plant.GetModelInstanceName(robot)}")
    return Scenario(
        config=config,
        diagram=diagram,
        plant=plant,
        controller=controller,
        controller_model=model,
        task=task,
        robot_instance=robot,
        q0=q0,
        loggers=loggers,
        tip_radius=radius,
        meshcat=meshcat,
        sensor=sensor,
        admittance=admittance,
    )


def admittance_parameters(config: ScenarioConfig, task: TaskSpace, q0) -> tuple[float, float]:
    """Returns the admittance's (B_c, F_c) of the wall's normal axis (7.48).

    Where `config` leaves them None: B_c is the arm's task-space inertia
    along the normal at the start pose, Lambda_xx = ((J B^-1 J^T)^-1)_xx, and
    F_c = max(|f_r|, 1 N) / approach_speed. The first keeps the one-step-old
    measured force from pumping the contact (module doc of force_control);
    the second makes the free-space approach speed f_r / F_c the same for
    every force, and the force loop's rate on the wall k_e / F_c about
    2 v / d, with d the press depth.
    """
    normal_axis = task.axes.index("x")
    mass = config.admittance_mass or float(task_inertia(task, q0, "task")[normal_axis])
    damping = config.admittance_damping
    if damping is None:
        damping = max(abs(config.force_reference), 1.0) / config.approach_speed
    return mass, damping


def _add_force_loop(builder, config, plant, robot, task, q0, controller, path_source, contact, log):
    """Wires 7.46-7.51: sensor -> admittance -> (parallel composition) -> controller.

    The wrist sensor and the ground truth `contact` (a WallForce) share one
    read of the plant's reaction forces: the sensor's weld and the wall's.
    """
    m = task.num_axes
    normal_axis = task.axes.index("x")
    mass, damping = admittance_parameters(config, task, q0)
    selection = np.zeros(m, bool)
    selection[normal_axis] = True
    reactions = builder.AddNamedSystem(
        "weld_reactions", WeldReaction(plant, [sensor_joint(plant, robot), wall_weld(plant)])
    )
    builder.Connect(plant.get_reaction_forces_output_port(), reactions.get_input_port())
    readings = builder.AddNamedSystem("weld_readings", Demultiplexer([6, 6]))
    builder.Connect(reactions.get_output_port(), readings.get_input_port())
    builder.Connect(readings.get_output_port(1), contact.get_input_port())
    sensor = builder.AddNamedSystem(
        "wrist_sensor",
        WristForceSensor(
            plant,
            task,
            robot_instance=robot,
            filter_time_constant=config.sensor_filter_time_constant,
            noise_stddev=config.sensor_noise,
            seed=config.seed,
            delay_steps=config.sensor_delay_steps,
            tare_time=config.sensor_tare_time,
            weld_reading=True,
        ),
    )
    builder.Connect(readings.get_output_port(0), sensor.get_input_port_weld_reading())
    builder.Connect(plant.get_state_output_port(robot), sensor.get_input_port_estimated_state())
    f_r = np.zeros(m)
    f_r[normal_axis] = config.force_reference
    desired_force = builder.AddNamedSystem(
        "desired_force", TrajectorySource(force_ramp(f_r, config.force_ramp_time))
    )

    direct = config.controller == "force-direct"
    start_pose = path_source.path.start
    admittance = builder.AddNamedSystem(
        "admittance",
        ForceAdmittance(
            m,
            mass=np.where(selection, mass, 1.0),
            damping=np.where(selection, damping, 0.0),
            selection=selection,
            initial_pose=start_pose if direct else np.zeros(m),
            period=0.0 if config.admittance_continuous else config.time_step,
        ),
    )
    builder.Connect(desired_force.get_output_port(), admittance.get_input_port_desired_force())
    builder.Connect(
        sensor.get_output_port_measured_force(), admittance.get_input_port_measured_force()
    )
    builder.Connect(
        sensor.get_output_port_measured_force(), controller.get_input_port_measured_force()
    )

    if direct:
        # 7.51: x_r = x_c; the pose trajectory is not used.
        reference = admittance
    else:
        reference = builder.AddNamedSystem("parallel_composition", ParallelComposition(m))
        for quantity in ("pose", "velocity", "acceleration"):
            builder.Connect(
                getattr(path_source, f"get_output_port_{quantity}")(),
                getattr(reference, f"get_input_port_desired_{quantity}")(),
            )
            builder.Connect(
                getattr(admittance, f"get_output_port_{quantity}")(),
                getattr(reference, f"get_input_port_force_{quantity}")(),
            )
    builder.Connect(reference.get_output_port_pose(), controller.get_input_port_desired_pose())
    builder.Connect(
        reference.get_output_port_velocity(), controller.get_input_port_desired_velocity()
    )
    builder.Connect(
        reference.get_output_port_acceleration(), controller.get_input_port_desired_acceleration()
    )
    log("desired_pose", reference.get_output_port_pose())
    log("trajectory_pose", path_source.get_output_port_pose())
    log("force_measured", sensor.get_output_port_measured_force())
    log("force_desired", desired_force.get_output_port())
    return sensor, admittance
