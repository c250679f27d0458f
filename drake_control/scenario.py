"""Scenarios: a robot, the wall, one of the chapter's laws and a reference, run and logged.

`load_scenario` gives the `ScenarioConfig` of a named scenario,
`build_scenario` wires the diagram (a discrete MultibodyPlant with
hydroelastic contact, the controller with its own model, the reference, the
loggers, optionally MeshCat), and `simulate` runs it into a `Result`.
"""

import dataclasses
import time
from collections.abc import Callable

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

from drake_control.controller_base import SampleAndHold, as_gain
from drake_control.force_control import ForceAdmittance, ParallelComposition, WristForceSensor
from drake_control.gains import joint_gains, task_gains, task_inertia, unit_gains
from drake_control.joint_control import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
)
from drake_control.kinematics import AXES, TaskSpace
from drake_control.models import (
    WallConfig,
    add_payload,
    add_robot,
    add_wall,
    check_robot,
    make_controller_model,
)
from drake_control.references import (
    Circle,
    Hold,
    PointToPoint,
    Sequence,
    TaskPath,
    force_ramp,
    joint_trajectory,
    task_reference_source,
)
from drake_control.results import ContactForceMonitor, Result, make_result
from drake_control.task_control import (
    InverseJacobianController,
    TaskInverseDynamicsController,
    TaskPdGravityController,
    TransposedJacobianController,
)

# --------------------------------------------------------------------------
# Configuration


@dataclasses.dataclass
class ScenarioConfig:
    """Everything that defines a run; loadable from YAML (`yaml_load_typed`)."""

    robot: str = "arm6"
    """"arm6" or "planar2"."""

    controller: str = "joint-pd"
    """The law, one of `scenario_names()`."""

    reference: str = ""
    """The reference motion: "" for the controller's default, or one of
    "waypoints", "hold" (joint laws); "line" (there and back), "circle",
    "point" (there, then rest), "hold", "position" (aim just inside the
    nominal wall) (task laws); "press", "slide" (force laws)."""

    duration: float = 4.0
    """Simulated time [s]."""

    time_step: float = 1e-3
    """The plant's discrete time step [s]."""

    control_period: float = 0.0
    """Controller sampling period [s]; 0 means every plant step. Otherwise the
    actuation is sampled and held (a digital controller with a DAC)."""

    kp: list[float] | float | int | None = None
    """Position gains (scalar or one per joint/axis); None: derived from
    `natural_frequency` and the robot's inertia."""

    kd: list[float] | float | int | None = None
    """Velocity gains; None: derived from `natural_frequency`, `damping_ratio`."""

    natural_frequency: float = 0.0
    """Closed-loop natural frequency [rad/s] for the default gains; 0: the
    controller's default."""

    damping_ratio: float = 1.0
    """Damping ratio for the default gains."""

    wall: WallConfig = dataclasses.field(default_factory=WallConfig)

    payload_mass: float = 0.0
    """A payload [kg] that the simulated robot carries at tool_tip and that
    the controller's model lacks."""

    model_payload_mass: float = 0.0
    """A payload [kg] that the controller's model believes the robot carries."""

    model_mass_scale: float = 1.0
    """Factor on every link's mass and inertia in the controller's model (1: exact)."""

    tip_resolution_hint: float = 0.0
    """Edge length [m] of the rigid tool tip's hydroelastic mesh; 0: the
    model's own 0.02 m (resolution studies; finer is slower)."""

    initial_offset: list[float] = dataclasses.field(default_factory=list)
    """Joint offset [rad] added to the start configuration (n numbers or empty)."""

    force_reference: float = 10.0
    """Commanded contact force [N] along the wall's inward normal (+x)."""

    admittance_mass: float | None = None
    """Virtual mass B_c of the force axis [kg] (eq. 7.48); None: the arm's
    task-space inertia along the wall's normal at the start pose, Lambda_xx
    (see `drake_control.force_control`: a lighter virtual mass lets the
    one-step-old measured force pump the contact)."""

    admittance_damping: float | None = None
    """Virtual damping F_c of the force axis [N s/m] (eq. 7.48); None:
    max(|force_reference|, 1 N) / approach_speed."""

    approach_speed: float = 0.03
    """[m/s] In free space the admittance moves at f~ / F_c: the speed at
    which the tool approaches the wall when F_c is derived (None)."""

    force_ramp_time: float = 0.3
    """[s] The force reference rises from 0 to `force_reference` over this
    time (a minimum-jerk ramp; 0: a step at t = 0)."""

    position_depth: float = 0.005
    """How far inside the nominal face [m] the task reference "position" aims
    (pure position control against the wall, for comparison with 7.51)."""

    slide_speed: float = 0.05
    """Mean tangential speed [m/s] of the pose trajectory of force-parallel
    (a minimum-jerk profile from rest to rest, peak 1.875 times the mean)."""

    sensor_filter_time_constant: float = 0.0
    """Wrist sensor low-pass time constant [s]."""

    sensor_noise: float = 0.0
    """Wrist sensor noise standard deviation [N, N m]."""

    sensor_delay_steps: int = 0
    """Extra delay of the wrist sensor's reading, in plant steps."""

    sensor_tare_time: float = -1.0
    """Time [s] at which the wrist sensor is zeroed (negative: never)."""

    admittance_continuous: bool = False
    """Integrate the admittance as a continuous state instead of its exact
    discrete step (slower: see benchmarks/)."""

    seed: int = 0
    """Seed of every random source."""


def _check_finite_number(name: str, value, *, minimum: float | None = None, strict=False):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"ScenarioConfig.{name} must be a number, got {value!r}") from None
    if not np.isfinite(value):
        raise ValueError(f"ScenarioConfig.{name} must be finite, got {value}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        relation = ">" if strict else ">="
        raise ValueError(f"ScenarioConfig.{name} must be {relation} {minimum}, got {value}")
    return value


def validate(config: ScenarioConfig) -> ScenarioConfig:
    """Checks every field of `config`; raises ValueError naming the first bad one."""
    if not isinstance(config, ScenarioConfig):
        raise ValueError(f"expected a ScenarioConfig, got {config!r}")
    check_robot(config.robot)
    spec = _controller_spec(config.controller)
    if config.reference and config.reference not in spec.references:
        raise ValueError(
            f"unknown reference {config.reference!r} for {config.controller}; "
            f"valid references: {', '.join(spec.references)}"
        )
    _check_finite_number("duration", config.duration, minimum=0.0, strict=True)
    _check_finite_number("time_step", config.time_step, minimum=0.0, strict=True)
    _check_finite_number("control_period", config.control_period, minimum=0.0)
    if 0 < config.control_period < config.time_step * (1 - 1e-9):
        raise ValueError(
            f"ScenarioConfig.control_period ({config.control_period}) must be 0 or >= "
            f"time_step ({config.time_step})"
        )
    for name in (
        "natural_frequency",
        "damping_ratio",
        "payload_mass",
        "model_payload_mass",
        "slide_speed",
        "force_ramp_time",
        "sensor_filter_time_constant",
        "sensor_noise",
    ):
        _check_finite_number(name, getattr(config, name), minimum=0.0)
    if config.admittance_mass is not None:
        _check_finite_number("admittance_mass", config.admittance_mass, minimum=0.0, strict=True)
    if config.admittance_damping is not None:
        _check_finite_number("admittance_damping", config.admittance_damping, minimum=0.0)
    _check_finite_number("approach_speed", config.approach_speed, minimum=0.0, strict=True)
    _check_finite_number("model_mass_scale", config.model_mass_scale, minimum=0.0, strict=True)
    _check_finite_number("tip_resolution_hint", config.tip_resolution_hint, minimum=0.0)
    _check_finite_number("force_reference", config.force_reference)
    if not isinstance(config.wall, WallConfig):
        raise ValueError(f"ScenarioConfig.wall must be a WallConfig, got {config.wall!r}")
    config.wall.__post_init__()
    return config


# --------------------------------------------------------------------------
# Robots: the start pose and default motions of each


@dataclasses.dataclass(frozen=True)
class RobotSetup:
    """What a scenario needs to know of a robot beyond its model file."""

    axes: tuple[str, ...]
    """The task axes of the robot's task scenarios."""

    home_pose: tuple[float, ...]
    """The start pose of the tool tip (task axes), 2.5 cm before the nominal wall."""

    ik_guess: tuple[float, ...]
    """A configuration on the intended branch (elbow up, wrist clear)."""

    joint_offsets: tuple[tuple[float, ...], ...]
    """Waypoints of the joint scenarios, as offsets from home [rad]."""

    line_offset: tuple[float, ...]
    """End of the task line scenarios, as an offset from home (task axes)."""

    circle_directions: tuple[tuple[float, ...], tuple[float, ...]]
    """The circle's plane (two unit vectors of the task axes)."""

    slide_direction: tuple[float, ...]
    """Unit tangent (task axes) along which force-parallel slides."""


_HALF_PI = float(np.pi / 2)
ROBOT_SETUPS: dict[str, RobotSetup] = {
    # The tool points along +x: (phi, theta, psi) = (pi/2, 0, pi/2), far from
    # the angle singularity at theta = +-pi/2.
    "arm6": RobotSetup(
        axes=AXES,
        home_pose=(0.56, 0.10, 0.45, _HALF_PI, 0.0, _HALF_PI),
        ik_guess=(-0.026, -0.108, 1.595, 1.655, 1.544, 0.0),
        joint_offsets=(
            (0.0,) * 6,
            (-0.45, -0.35, -0.45, -0.40, 0.40, 0.80),
            (0.40, 0.25, 0.35, 0.45, -0.30, -0.60),
            (0.0,) * 6,
        ),
        line_offset=(-0.08, 0.12, 0.10, 0.0, 0.15, -0.25),
        circle_directions=((0, 1, 0, 0, 0, 0), (0, 0, 1, 0, 0, 0)),
        slide_direction=(0, 1, 0, 0, 0, 0),
    ),
    "planar2": RobotSetup(
        axes=("x", "z"),
        home_pose=(0.56, 0.45),
        ik_guess=(0.73, -1.93),
        joint_offsets=((0.0, 0.0), (0.6, -0.4), (-0.4, -0.6), (0.0, 0.0)),
        line_offset=(-0.12, 0.15),
        circle_directions=((1, 0), (0, 1)),
        slide_direction=(0, 1),
    ),
}

_SEGMENT = 1.0
"""Duration [s] of each joint-waypoint segment and of each task motion."""
_HOLD = 0.5
"""Rest [s] before a reference starts to move."""
_APPROACH = 1.5
"""Time [s] force-parallel presses before it starts to slide."""
_CIRCLE_RADIUS = 0.06
"""[m]; the circle lies behind home, away from the wall."""


# --------------------------------------------------------------------------
# The laws


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """One entry of the registry of laws."""

    family: str
    """"joint", "task" or "force"."""
    equation: str
    references: tuple[str, ...]
    natural_frequency: float
    make: Callable


def _pd(use_reference_velocity: bool):
    def make(setup: "_Setup"):
        kp, kd = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()))
        return JointPdController(setup.model, kp, kd, use_reference_velocity)

    return make


def _pd_gravity(setup: "_Setup"):
    kp, kd = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()))
    return JointPdGravityController(setup.model, kp, kd)


def _joint_inverse_dynamics(setup: "_Setup"):
    kp, kd = setup.gains(unit_gains(setup.model.num_velocities(), *setup.bandwidth()))
    return JointInverseDynamicsController(setup.model, kp, kd)


def _transposed_jacobian(setup: "_Setup"):
    kp, _ = setup.gains(
        task_gains(setup.task, setup.q0, *setup.bandwidth(), inertia="task"), uses_kd=False
    )
    return TransposedJacobianController(setup.task, kp, setup.optional_kd())


def _inverse_jacobian(setup: "_Setup"):
    kp, _ = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()), uses_kd=False)
    return InverseJacobianController(setup.task, kp, setup.optional_kd())


def _task_pd_gravity(setup: "_Setup"):
    kp, kd = setup.gains(task_gains(setup.task, setup.q0, *setup.bandwidth()))
    return TaskPdGravityController(setup.task, kp, kd)


def _task_inverse_dynamics(setup: "_Setup"):
    kp, kd = setup.gains(unit_gains(setup.task.num_axes, *setup.bandwidth()))
    return TaskInverseDynamicsController(
        setup.task, kp, kd, use_measured_force=setup.spec.family == "force"
    )


_JOINT_REFERENCES = ("waypoints", "hold")
_TASK_REFERENCES = ("line", "circle", "point", "hold", "position")
_FORCE_REFERENCES = ("press", "slide")

CONTROLLERS: dict[str, ControllerSpec] = {
    "joint-pd": ControllerSpec("joint", "7.2", _JOINT_REFERENCES, 12.0, _pd(False)),
    "joint-pd-refvel": ControllerSpec("joint", "7.4", _JOINT_REFERENCES, 12.0, _pd(True)),
    "joint-pd-gravity": ControllerSpec("joint", "7.7", _JOINT_REFERENCES, 12.0, _pd_gravity),
    "joint-inverse-dynamics": ControllerSpec(
        "joint", "7.14, 7.18", _JOINT_REFERENCES, 12.0, _joint_inverse_dynamics
    ),
    "task-transposed-jacobian": ControllerSpec(
        "task", "7.22, 7.23", _TASK_REFERENCES, 30.0, _transposed_jacobian
    ),
    "task-inverse-jacobian": ControllerSpec(
        "task", "7.26, 7.27", _TASK_REFERENCES, 30.0, _inverse_jacobian
    ),
    "task-pd-gravity": ControllerSpec(
        "task", "7.29, 7.30", _TASK_REFERENCES, 30.0, _task_pd_gravity
    ),
    "task-inverse-dynamics": ControllerSpec(
        "task", "7.31, 7.40", _TASK_REFERENCES, 20.0, _task_inverse_dynamics
    ),
    "force-direct": ControllerSpec(
        "force", "7.46-7.49, 7.51", _FORCE_REFERENCES, 40.0, _task_inverse_dynamics
    ),
    "force-parallel": ControllerSpec(
        "force", "7.46-7.50", _FORCE_REFERENCES, 40.0, _task_inverse_dynamics
    ),
}

_DEFAULTS: dict[str, dict] = {
    "joint-pd": dict(reference="waypoints", duration=4.0),
    "joint-pd-refvel": dict(reference="waypoints", duration=4.0),
    "joint-pd-gravity": dict(reference="waypoints", duration=4.0),
    "joint-inverse-dynamics": dict(reference="waypoints", duration=4.0),
    "task-transposed-jacobian": dict(reference="line", duration=5.0),
    "task-inverse-jacobian": dict(reference="line", duration=5.0),
    "task-pd-gravity": dict(reference="line", duration=4.0),
    "task-inverse-dynamics": dict(reference="circle", duration=4.0),
    "force-direct": dict(reference="press", duration=3.0),
    "force-parallel": dict(reference="slide", duration=4.0),
}


def _controller_spec(name: str) -> ControllerSpec:
    if name not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {name!r}; valid controllers: {', '.join(CONTROLLERS)}"
        )
    return CONTROLLERS[name]


def scenario_names() -> list[str]:
    """Returns the names of the shipped scenarios (one per law)."""
    return list(_DEFAULTS)


def load_scenario(name: str, **overrides) -> ScenarioConfig:
    """Returns the ScenarioConfig of scenario `name`, with `overrides` applied.

    Raises ValueError for an unknown name or field, listing the valid ones.
    """
    if name not in _DEFAULTS:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {', '.join(_DEFAULTS)}")
    fields = {f.name for f in dataclasses.fields(ScenarioConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(
            f"unknown ScenarioConfig field(s) {unknown}; valid fields: {', '.join(sorted(fields))}"
        )
    values = dict(controller=name, **_DEFAULTS[name])
    values.update(overrides)
    return validate(ScenarioConfig(**values))


def load_scenario_file(filename: str) -> ScenarioConfig:
    """Loads a ScenarioConfig from a YAML file (`yaml_load_typed`).

    Fields the file leaves out keep their defaults. An unknown key or a value
    of the wrong type is a ValueError that names the key.
    """
    try:
        config = yaml_load_typed(schema=ScenarioConfig, filename=filename)
    except (RuntimeError, ValueError, TypeError) as error:
        raise ValueError(f"{filename}: {_yaml_culprit(filename)}{error}") from None
    return validate(config)


def _yaml_culprit(filename: str) -> str:
    """Returns "key 'K': " for the first top-level key of `filename` that fails alone."""
    raw = yaml_load(filename=filename)
    if not isinstance(raw, dict):
        return ""
    for key, value in raw.items():
        try:
            yaml_load_typed(schema=ScenarioConfig, data=yaml_dump({key: value}))
        except (RuntimeError, ValueError, TypeError):
            return f"key {key!r}: "
    return ""


# --------------------------------------------------------------------------
# Building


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
    robot_instance: object
    q0: np.ndarray
    """The start configuration."""
    loggers: dict[str, VectorLogSink]
    meshcat: Meshcat | None = None
    sensor: WristForceSensor | None = None
    admittance: ForceAdmittance | None = None


@dataclasses.dataclass
class _Setup:
    """What the controller factories need."""

    config: ScenarioConfig
    spec: ControllerSpec
    model: MultibodyPlant
    task: TaskSpace
    q0: np.ndarray

    def bandwidth(self) -> tuple[float, float]:
        omega = self.config.natural_frequency or self.spec.natural_frequency
        return omega, self.config.damping_ratio

    def optional_kd(self):
        """The configured damping of the P laws 7.23 and 7.27 (off unless given)."""
        return 0.0 if self.config.kd is None else self.config.kd

    def gains(self, defaults, uses_kd: bool = True):
        """Returns the configured gains where given, else `defaults`."""
        kp_default, kd_default = defaults
        size = kp_default.size
        kp = kp_default if self.config.kp is None else as_gain("kp", self.config.kp, size)
        if not uses_kd:
            return kp, None
        kd = kd_default if self.config.kd is None else as_gain("kd", self.config.kd, size)
        return kp, kd


def _task_path(config: ScenarioConfig, setup: RobotSetup, reference: str) -> TaskPath:
    """Returns the task reference of a task or force scenario."""
    home = np.array(setup.home_pose)
    hold = Hold(home, _HOLD)
    if reference in ("hold", "press"):
        return hold
    if reference == "line":
        end = home + np.array(setup.line_offset)
        return Sequence(
            [hold, PointToPoint(home, end, 1.5), Hold(end, 0.5), PointToPoint(end, home, 1.5)]
        )
    if reference == "point":
        end = home + np.array(setup.line_offset)
        return Sequence([hold, PointToPoint(home, end, 1.0)])
    if reference == "circle":
        u, v = (np.array(d, float) for d in setup.circle_directions)
        # The centre is home - r u: with u along +x the circle lies behind
        # home, away from the wall.
        if "x" in setup.axes and u[setup.axes.index("x")] < 0:
            u = -u
        return Sequence([hold, Circle(home, _CIRCLE_RADIUS, u, v, duration=3.0)])
    if reference == "position":
        # Pure position control against the wall: aim just inside the nominal face.
        target = home.copy()
        target[setup.axes.index("x")] = config.wall.distance - _TIP_RADIUS + config.position_depth
        return Sequence([hold, PointToPoint(home, target, 1.0)])
    if reference == "slide":
        # Press first (the approach takes about a second), then slide along
        # the wall at `slide_speed` on average.
        slide_time = config.duration - _APPROACH
        if slide_time <= 0 or config.slide_speed == 0:
            return Hold(home)
        end = home + config.slide_speed * slide_time * np.array(setup.slide_direction)
        return Sequence([Hold(home, _APPROACH), PointToPoint(home, end, slide_time)])
    raise AssertionError(reference)


_TIP_RADIUS = 0.015
"""Radius of the tools' spherical tip [m] (models/*.sdf)."""


def _default_reference(config: ScenarioConfig) -> str:
    return config.reference or _DEFAULTS[config.controller]["reference"]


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


def joint_waypoint_trajectory(robot: str, home_q: np.ndarray) -> PiecewisePolynomial:
    """The joint scenarios' reference "waypoints": the robot's waypoint offsets
    from `home_q`, one segment each after a rest."""
    waypoints = np.asarray(home_q) + np.array(ROBOT_SETUPS[check_robot(robot)].joint_offsets)
    return joint_trajectory(waypoints, _SEGMENT, hold=_HOLD)


def build_scenario(config: ScenarioConfig, meshcat: Meshcat | None = None) -> Scenario:
    """Builds the diagram of `config`; with `meshcat`, visualizes it there.

    Returns:
        The Scenario with the diagram, the simulated plant, the controller,
        the controller's model, the start configuration and the loggers.
    """
    validate(config)
    spec = _controller_spec(config.controller)
    robot_setup = ROBOT_SETUPS[config.robot]
    reference = _default_reference(config)

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(config.time_step), builder)
    robot = add_robot(plant, config.robot, tip_resolution_hint=config.tip_resolution_hint or None)
    add_payload(plant, robot, config.payload_mass)
    add_wall(plant, config.wall)
    plant.Finalize()

    model = make_controller_model(
        config.robot, payload_mass=config.model_payload_mass, mass_scale=config.model_mass_scale
    )
    task = TaskSpace(model, axes=robot_setup.axes)
    home_q = task.solve_ik(robot_setup.home_pose, robot_setup.ik_guess)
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
            trajectory = joint_trajectory([home_q], _SEGMENT)
        else:
            trajectory = joint_waypoint_trajectory(config.robot, home_q)
        q0 = trajectory.value(0.0).reshape(-1)
        state_source = builder.AddNamedSystem(
            "joint_reference", TrajectorySource(trajectory, output_derivative_order=1)
        )
        acceleration_source = builder.AddNamedSystem(
            "joint_reference_acceleration", TrajectorySource(trajectory.MakeDerivative(2))
        )
        path_source = None
    else:
        path = _task_path(config, robot_setup, reference)
        q0 = task.solve_ik(path.start, home_q)
        path_source = builder.AddNamedSystem("task_reference", task_reference_source(path))

    if config.initial_offset:
        offset = np.asarray(config.initial_offset, float)
        if offset.shape != (n,) or not np.all(np.isfinite(offset)):
            raise ValueError(
                f"ScenarioConfig.initial_offset must be empty or {n} finite numbers, got "
                f"{config.initial_offset}"
            )
        q0 = q0 + offset

    # The start state lives in the diagram's default context, so a plain
    # Simulator(diagram) runs the scenario.
    plant.SetDefaultPositions(robot, q0)
    setup = _Setup(config, spec, model, task, q0)
    controller = builder.AddNamedSystem(config.controller, spec.make(setup))
    state_port = plant.get_state_output_port(robot)
    builder.Connect(state_port, controller.get_input_port_estimated_state())

    sensor = admittance = None
    if spec.family == "joint":
        builder.Connect(state_source.get_output_port(), controller.get_input_port_desired_state())
        if isinstance(controller, JointInverseDynamicsController):
            builder.Connect(
                acceleration_source.get_output_port(),
                controller.get_input_port_desired_acceleration(),
            )
        log("desired_state", state_source.get_output_port())
    elif spec.family == "task":
        builder.Connect(
            path_source.get_output_port_pose(), controller.get_input_port_desired_pose()
        )
        if isinstance(controller, TaskInverseDynamicsController):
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
            builder, config, plant, robot, task, q0, controller, path_source, log
        )

    actuation = controller.get_output_port_actuation()
    if config.control_period > 0:
        hold = builder.AddNamedSystem("dac", SampleAndHold(config.control_period, n))
        builder.Connect(actuation, hold.get_input_port())
        actuation = hold.get_output_port()
    builder.Connect(actuation, plant.get_actuation_input_port(robot))

    log("state", state_port)
    log("actuation", plant.get_net_actuation_output_port(robot))
    contact = builder.AddNamedSystem("contact_force", ContactForceMonitor(plant))
    builder.Connect(plant.get_contact_results_output_port(), contact.get_input_port())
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
    diagram.set_name(f"{config.controller}_{config.robot}")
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


def _add_force_loop(builder, config, plant, robot, task, q0, controller, path_source, log):
    """Wires 7.46-7.51: sensor -> admittance -> (parallel composition) -> controller."""
    m = task.num_axes
    normal_axis = task.axes.index("x")
    mass, damping = admittance_parameters(config, task, q0)
    selection = np.zeros(m, bool)
    selection[normal_axis] = True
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
            tare_time=config.sensor_tare_time if config.sensor_tare_time >= 0 else None,
        ),
    )
    builder.Connect(
        plant.get_reaction_forces_output_port(), sensor.get_input_port_reaction_forces()
    )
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


# --------------------------------------------------------------------------
# Running


class SimulationDiverged(RuntimeError):
    """The simulation left the physically meaningful range; says when and what."""


class _HealthCheck:
    """Says what is physically wrong with the simulated robot's state, if anything.

    Checked every `CHECK_INTERVAL` of simulated time (not every step: a
    Python monitor per step would cost as much as a controller).
    """

    speed_factor = 3.0
    """Joint speeds beyond this many times their limits mean an unstable loop."""
    max_penetration = 0.02
    """[m] deeper than this into the wall means the contact has failed."""

    def __init__(self, scenario: Scenario):
        plant = scenario.plant
        self._plant, self._instance = plant, scenario.robot_instance
        starts = [
            plant.get_joint(j).velocity_start()
            for j in plant.GetJointIndices(scenario.robot_instance)
            if plant.get_joint(j).num_velocities() == 1
        ]
        limits = np.abs(plant.GetVelocityUpperLimits())[starts]
        self._speed_limit = np.where(np.isfinite(limits), self.speed_factor * limits, 1e3)
        self._tip = plant.GetFrameByName("tool_tip", scenario.robot_instance)
        self._surface_x = scenario.config.wall.surface_x
        self._n = scenario.q0.size

    def __call__(self, root_context) -> str | None:
        plant = self._plant
        context = plant.GetMyContextFromRoot(root_context)
        t = root_context.get_time()
        x = plant.GetPositionsAndVelocities(context, self._instance)
        if not np.isfinite(x).all():
            return f"the robot's state became non-finite by t = {t:.3f} s"
        v = x[self._n :]
        too_fast = np.abs(v) > self._speed_limit
        if too_fast.any():
            joint = int(np.argmax(too_fast))
            return (
                f"joint {joint} reached {v[joint]:.3g} rad/s, more than {self.speed_factor:g} "
                f"times its speed limit, by t = {t:.3f} s: the loop is unstable"
            )
        depth = self._tip.CalcPoseInWorld(context).translation()[0] + _TIP_RADIUS - self._surface_x
        if depth > self.max_penetration:
            return (
                f"the tool tip is {100 * depth:.1f} cm inside the wall (more than "
                f"{100 * self.max_penetration:g} cm) by t = {t:.3f} s: the contact has failed"
            )
        return None


CHECK_INTERVAL = 0.01
"""[s] of simulated time between health checks of a running simulation."""


def simulate(
    config_or_scenario: ScenarioConfig | Scenario,
    *,
    realtime: bool = False,
    progress: Callable[[float, float, float], None] | None = None,
    progress_interval: float = 1.0,
    disable_caching: bool = False,
) -> Result:
    """Runs a scenario from rest at its start configuration and returns its Result.

    Args:
        config_or_scenario: a ScenarioConfig (built without MeshCat) or a
            built Scenario.
        realtime: run no faster than wall-clock time.
        progress: called as progress(t, duration, real_time_factor) about every
            `progress_interval` seconds of simulated time.
        disable_caching: recompute every value on every use (slow; a check
            that no result depends on stale cache entries).

    Raises:
        SimulationDiverged: the state became non-finite, joint speeds ran far
            past their limits or the tool went deep into the wall (checked every
            `CHECK_INTERVAL`; the message says when and what).
    """
    scenario = (
        config_or_scenario
        if isinstance(config_or_scenario, Scenario)
        else build_scenario(config_or_scenario)
    )
    config = scenario.config
    simulator = Simulator(scenario.diagram)
    context = simulator.get_mutable_context()
    if disable_caching:
        context.DisableCaching()
    if realtime:
        simulator.set_target_realtime_rate(1.0)
    check = _HealthCheck(scenario)
    simulator.Initialize()

    start = time.perf_counter()
    t, next_report = 0.0, progress_interval
    while t < config.duration - 1e-12:
        t = min(t + CHECK_INTERVAL, config.duration)
        try:
            simulator.AdvanceTo(t)
        except (RuntimeError, ValueError) as error:
            problem = check(context)
            if problem is None and not isinstance(error, RuntimeError):
                raise  # a user error (e.g. a reference at the angle singularity)
            problem = problem or f"the simulation failed: {' '.join(str(error).split())}"
            raise SimulationDiverged(
                f"{config.controller} on {config.robot} near t = {context.get_time():.3f} s: "
                f"{problem}"
            ) from None
        problem = check(context)
        if problem:
            raise SimulationDiverged(f"{config.controller} on {config.robot}: {problem}")
        if progress is not None and (t >= next_report - 1e-12 or t >= config.duration - 1e-12):
            next_report += progress_interval
            elapsed = time.perf_counter() - start
            progress(t, config.duration, t / elapsed if elapsed > 0 else float("inf"))
    wall_time = time.perf_counter() - start
    return make_result(scenario, simulator.get_context(), wall_time)
