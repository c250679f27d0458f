"""What defines a run: `ScenarioConfig`, nested in sections, data only.

The top level holds what every run has (the law, the robot, the reference,
the times, the gains, the payload, the force); the sections hold the rest:
`robot_options` (a robot from a file), `gains` (how default gains are
derived), `posture` (a redundant arm's null space), `model` (the controller's
model and its errors), `motion` (the reference motions), `force` (the force
loop), `sensor` (the wrist sensor), `wall` and `simulation` (Drake's own
`MultibodyPlantConfig` and `SimulatorConfig`). None is the one marker of
"the default": the scenario's, from the registry (`drake_control.scenarios.registry`),
or the derived value that the field's docstring names. `check` validates a
config without changing it; the registry's `resolve` fills its defaults.
"""

import copy
import dataclasses
import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from drake_control.errors import InputError
from drake_control.robots.models import check_robot
from drake_control.robots.robot_file import RobotOptions, is_robot_file
from drake_control.robots.wall import WallConfig


@dataclasses.dataclass
class GainsConfig:
    """How the law's gains are derived where `kp` and `kd` are None."""

    natural_frequency: float | None = None
    """Closed-loop natural frequency [rad/s] of the derived gains; None: the scenario's."""

    damping_ratio: float = 1.0
    """Damping ratio of the derived gains."""

    compensate_implicit_damping: bool | None = None
    """Whether the inverse-dynamics laws (7.14, 7.40, the force laws) make up
    for the discrete plant's implicit joint damping (it applies -D v at the
    velocity that ends each step, which slows a light, strongly damped joint):
    they add time_step D y to B^ y. None: where it slows some joint's response
    by more than 1 % at the start pose (time_step D_i (B^-1)_ii > 0.01)."""


@dataclasses.dataclass
class PostureConfig:
    """The null-space posture of a redundant arm (n joints > m task axes).

    Ours, beyond the chapter (`drake_control.controllers.null_space`): inverse
    dynamics (7.40) and the force laws hold the self-motion with a posture
    torque in the null space of the task; the inverse-Jacobian law (7.27) adds
    the posture error projected into the null space of J, weighed by its own
    kp. Unused where n = m.
    """

    target: list[float] = dataclasses.field(default_factory=list)
    """The posture q_0, one position per joint [rad or m]; empty: the home configuration."""

    kp: list[float] | float | int | None = None
    """Posture gains K_p0 of 7.40 and the force laws [1/s^2] (scalar or one per
    joint); None: w0^2 with w0 half the law's natural frequency (a posture
    slower than the task)."""

    kd: list[float] | float | int | None = None
    """Posture gains K_d0 [1/s]; None: 2 damping_ratio w0."""


@dataclasses.dataclass
class ModelConfig:
    """The controller's own model of the robot (the chapter's hatted model) and its errors."""

    payload_mass: float = 0.0
    """A payload [kg] that the controller's model believes the robot carries at tool_tip."""

    mass_scale: float = 1.0
    """Factor on every link's mass and inertia in the controller's model (1: exact)."""


@dataclasses.dataclass
class MotionConfig:
    """The reference motions, beyond the registry's choice of `reference`."""

    initial_offset: list[float] = dataclasses.field(default_factory=list)
    """Joint offset [rad or m] added to the start configuration (n numbers or empty)."""

    slide_speed: float | None = None
    """Mean tangential speed [m/s] of force-parallel's pose trajectory (a
    minimum-jerk profile from rest to rest, peak 1.875 times the mean); None:
    0.05 m/s, scaled down with a small arm's reach."""

    position_depth: float = 0.005
    """How far inside the nominal face [m] the task reference "position" aims
    (pure position control against the wall, for comparison with 7.51)."""


@dataclasses.dataclass
class ForceConfig:
    """The force loop: the admittance (7.47-7.49) and its reference."""

    admittance_mass: float | None = None
    """Virtual mass B_c of the force axis [kg] (eq. 7.48); None: the arm's
    task-space inertia along the wall's normal n at the start pose,
    Lambda_nn = n^T Lambda n (see `drake_control.controllers.force`: a lighter virtual mass lets the
    one-step-old measured force pump the contact)."""

    admittance_damping: float | None = None
    """Virtual damping F_c of the force axis [N s/m] (eq. 7.48); None:
    max(abs(force_reference), 1 N) / approach_speed."""

    approach_speed: float = 0.03
    """[m/s] The speed at which the tool approaches the surface near it (from
    `slow_distance` before the nominal face), and the one that derives F_c
    where `admittance_damping` is None."""

    transit_speed: float = 0.1
    """[m/s] The tool's speed toward the surface until `slow_distance` before
    the nominal face."""

    slow_distance: float = 0.015
    """[m] How far before the nominal face the approach slows to
    `approach_speed`: where the face may be at the nearest (a wall.offset of
    -1 cm), with a margin."""

    ramp_time: float = 0.3
    """[s] At contact the force reference rises from the force measured there
    to `force_reference` over this time (a minimum-jerk ramp; 0: a step)."""

    continuous: bool = False
    """Integrate the admittance as a continuous state instead of its exact
    discrete step (slower: see benchmarks/)."""

    contact_threshold: float | None = None
    """[N] The measured normal force that is contact: the approach brakes and
    hands the force over to the admittance (`drake_control.controllers.approach`);
    None: min(0.1 abs(force_reference), 0.5 N), at least 0.05 N, plus 5 times the
    sensor's noise."""

    braking: float = 3.0
    """[m/s^2] The approach's deceleration when it meets the surface: a light
    touch on a hard wall stays under its reference (the stop adds
    v^2 / (2 braking) = 0.15 mm of depth at 3 cm/s, and 0.07 mm more for the
    5 ms in which the deceleration rises); the stop's force Lambda braking
    (45 N on arm6) comes over that rise, its torques moving by at most 4.2 N m
    a step."""

    deadband: float = 0.0
    """[N] Half-width of the deadband with hysteresis on the admittance's
    force error (`drake_control.controllers.force.ForceDeadband`: a sensor
    offset under it moves nothing at rest); 0: none."""


@dataclasses.dataclass
class SensorConfig:
    """The wrist force/torque sensor (`drake_control.sensors.wrist`)."""

    filter_time_constant: float = 0.0
    """Low-pass time constant [s] (0: none)."""

    noise: float = 0.0
    """Noise standard deviation [N, N m] (0: none)."""

    delay_steps: int = 0
    """Extra delay of the reading, in plant steps."""

    tare_time: float | None = None
    """Time [s] at which the sensor is zeroed; None: never. Zero it in free
    space: the force scenarios' approach waits for it (the tool at rest)."""

    bias: list[float] = dataclasses.field(default_factory=list)
    """A constant offset of the reading: [torque; force] in the sensor's frame
    [N m, N] (six numbers), a real sensor's drift; empty: none."""


@dataclasses.dataclass
class LiveConfig:
    """How `drake-control live` and a scripted input schedule reach the loop."""

    poll_period: float = 0.01
    """[s] How often the live inputs (sliders, buttons, a schedule) are read
    and applied: a whole number of time steps."""

    ramp_time: float = 0.5
    """[s] A change of the gains, the wall, the slide's speed or a tare
    settles over this time (a critically damped second-order rise: no step
    in the actuation beyond what the new values ask of the current error);
    the force reference rises over `force.ramp_time`, minimum jerk."""

    frame_rate: float = 30.0
    """[1/s] How often MeshCat shows a live session (the robot and the
    contact forces): a share of the real-time budget."""


def default_plant_config() -> MultibodyPlantConfig:
    """The scenarios' plant: hydroelastic contact with point-contact fallback,
    solved by SAP (the "lagged" approximation, with Hunt-Crossley
    dissipation), live output ports (the wrist sensor holds its one-step-old
    reading in its own numeric state). Its time step is `ScenarioConfig.time_step`."""
    return MultibodyPlantConfig(
        contact_model="hydroelastic_with_fallback",
        discrete_contact_approximation="lagged",
        use_sampled_output_ports=False,
    )


@dataclasses.dataclass(eq=False)
class SimulationConfig:
    """How the simulation runs: Drake's own plant and simulator configs.

    Equal where every field is (pydrake's config structs compare by identity).
    """

    plant: MultibodyPlantConfig = dataclasses.field(default_factory=default_plant_config)
    """The discrete MultibodyPlant; its time_step is `ScenarioConfig.time_step`
    (leave plant.time_step at its default)."""

    simulator: SimulatorConfig = dataclasses.field(default_factory=SimulatorConfig)
    """The Simulator (its integrator runs only where a system has continuous state)."""

    tip_resolution_hint: float | None = None
    """Edge length [m] of the rigid tool tip's hydroelastic mesh; None: the
    model's own 0.02 m (resolution studies; finer is slower)."""

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, SimulationConfig)
            and _values(self.plant) == _values(other.plant)
            and _values(self.simulator) == _values(other.simulator)
            and self.tip_resolution_hint == other.tip_resolution_hint
        )

    def __getstate__(self) -> dict:
        """Picklable (a sweep sends configs to its workers): the structs by field."""
        return {
            "plant": _fields_of(self.plant),
            "simulator": _fields_of(self.simulator),
            "tip_resolution_hint": self.tip_resolution_hint,
        }

    def __setstate__(self, state: dict):
        self.plant = MultibodyPlantConfig(**state["plant"])
        self.simulator = SimulatorConfig(**state["simulator"])
        self.tip_resolution_hint = state["tip_resolution_hint"]


def _values(struct) -> tuple:
    """The field values of a pydrake config struct (MultibodyPlantConfig, SimulatorConfig)."""
    return tuple(_fields_of(struct).values())


def _fields_of(struct) -> dict:
    return {field.name: getattr(struct, field.name) for field in type(struct).__fields__}


@dataclasses.dataclass
class ScenarioConfig:
    """Everything that defines a run; loadable from YAML (`yaml_load_typed`).

    None marks a default: the scenario's (registry) or the derived value its
    field names. `drake_control.scenarios.keys` reads dotted keys (``wall.offset``)
    and today's flat keys (``sensor_noise``), for YAML, ``--set`` and ``--vary``.
    """

    controller: str = "joint-pd"
    """The law, one of `scenario_names()`."""

    robot: str = "arm6"
    """"arm6", "planar2", or the path of a URDF or SDF file (`robot_options`)."""

    reference: str | None = None
    """The reference motion; None: the scenario's. Joint laws: "waypoints",
    "hold"; task laws: "line" (there and back), "circle", "point" (there,
    then rest), "hold", "position" (aim just inside the nominal wall); force
    laws: "press", "slide"."""

    duration: float | None = None
    """Simulated time [s]; None: the scenario's."""

    time_step: float = 1e-3
    """The plant's discrete time step [s]."""

    control_period: float | None = None
    """Controller sampling period [s] (>= time_step): the actuation is sampled
    and held (a digital controller with a DAC); None: every plant step."""

    kp: list[float] | float | int | None = None
    """Position gains (scalar or one per joint/axis); None: derived (`gains`)."""

    kd: list[float] | float | int | None = None
    """Velocity gains; None: derived (`gains`)."""

    payload_mass: float = 0.0
    """A payload [kg] that the simulated robot carries at tool_tip and that
    the controller's model lacks."""

    force_reference: float = 10.0
    """Commanded contact force [N] along the wall's normal (`wall.normal`: the direction
    in which the tool presses)."""

    seed: int = 0
    """Seed of every random source."""

    robot_options: RobotOptions = dataclasses.field(default_factory=RobotOptions)
    """What a robot from a file needs beyond the file: its flange, package
    folders, locked joints, effort limits, damping, home pose, task axes."""

    gains: GainsConfig = dataclasses.field(default_factory=GainsConfig)
    posture: PostureConfig = dataclasses.field(default_factory=PostureConfig)
    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
    force: ForceConfig = dataclasses.field(default_factory=ForceConfig)
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)
    wall: WallConfig = dataclasses.field(default_factory=WallConfig)
    simulation: SimulationConfig = dataclasses.field(default_factory=SimulationConfig)
    live: LiveConfig = dataclasses.field(default_factory=LiveConfig)

    @property
    def flange(self) -> str:
        """The flange of a robot from a file (`robot_options.flange`)."""
        return self.robot_options.flange


CONFIG_SECTIONS = {
    "robot_options": RobotOptions,
    "gains": GainsConfig,
    "posture": PostureConfig,
    "model": ModelConfig,
    "motion": MotionConfig,
    "force": ForceConfig,
    "sensor": SensorConfig,
    "wall": WallConfig,
    "simulation": SimulationConfig,
    "live": LiveConfig,
}
"""The sections of a ScenarioConfig and their types."""


# --------------------------------------------------------------------------
# Checks: pure, one line naming the key


def _number(key: str, value, *, minimum: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"{key} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{key} must be finite, got {value}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise InputError(f"{key} must be {'>' if strict else '>='} {minimum:g}, got {value:g}")
    return value


def _numbers(key: str, values, *, minimum: float | None = None) -> None:
    """`values`: a number or a list of numbers (a gain), each checked."""
    if values is None:
        return
    for value in values if isinstance(values, list | tuple) else [values]:
        _number(key, value, minimum=minimum)


def check(config: ScenarioConfig) -> ScenarioConfig:
    """Returns `config` if every value is valid; else raises InputError, one line
    naming the first bad key and what it takes. Does not change `config`."""
    if not isinstance(config, ScenarioConfig):
        raise InputError(f"expected a ScenarioConfig, got {config!r}")
    check_robot(config.robot)
    if config.duration is not None:
        _number("duration", config.duration, minimum=0.0, strict=True)
    _number("time_step", config.time_step, minimum=0.0, strict=True)
    if config.control_period is not None:
        period = _number("control_period", config.control_period, minimum=0.0, strict=True)
        if period < config.time_step * (1 - 1e-9):
            raise InputError(
                f"control_period ({period:g} s) must be >= time_step ({config.time_step:g} s), "
                f"or None (every plant step)"
            )
    _numbers("kp", config.kp, minimum=0.0)
    _numbers("kd", config.kd, minimum=0.0)
    _number("payload_mass", config.payload_mass, minimum=0.0)
    _number("force_reference", config.force_reference)
    if isinstance(config.seed, bool) or not isinstance(config.seed, int) or config.seed < 0:
        raise InputError(f"seed must be a whole number >= 0, got {config.seed!r}")
    for name, section in CONFIG_SECTIONS.items():
        if not isinstance(getattr(config, name), section):
            raise InputError(f"{name} must be a {section.__name__}, got {getattr(config, name)!r}")
    _check_robot_options(config)
    _check_sections(config)
    config.wall.__post_init__()  # WallConfig checks itself
    return config


def _check_robot_options(config: ScenarioConfig):
    options = config.robot_options
    if options.flange and not is_robot_file(config.robot):
        raise InputError(
            f"robot_options.flange is for a robot from a URDF or SDF file; {config.robot} "
            f"has its own"
        )
    _number("robot_options.joint_damping", options.joint_damping, minimum=0.0)
    for name in ("effort_limits", "home_pose", "ik_guess"):
        for value in getattr(options, name):
            _number(f"robot_options.{name}", value)
    for name, value in options.locked_joints.items():
        _number(f"robot_options.locked_joints[{name!r}]", value)


def _check_sections(config: ScenarioConfig):
    gains, force, sensor = config.gains, config.force, config.sensor
    if gains.natural_frequency is not None:
        _number("gains.natural_frequency", gains.natural_frequency, minimum=0.0, strict=True)
    _number("gains.damping_ratio", gains.damping_ratio, minimum=0.0)
    for value in config.posture.target:
        _number("posture.target", value)
    _numbers("posture.kp", config.posture.kp, minimum=0.0)
    _numbers("posture.kd", config.posture.kd, minimum=0.0)
    _number("model.payload_mass", config.model.payload_mass, minimum=0.0)
    _number("model.mass_scale", config.model.mass_scale, minimum=0.0, strict=True)
    for value in config.motion.initial_offset:
        _number("motion.initial_offset", value)
    if config.motion.slide_speed is not None:
        _number("motion.slide_speed", config.motion.slide_speed, minimum=0.0)
    _number("motion.position_depth", config.motion.position_depth)
    if force.admittance_mass is not None:
        _number("force.admittance_mass", force.admittance_mass, minimum=0.0, strict=True)
    if force.admittance_damping is not None:
        _number("force.admittance_damping", force.admittance_damping, minimum=0.0)
    _number("force.approach_speed", force.approach_speed, minimum=0.0, strict=True)
    _number("force.ramp_time", force.ramp_time, minimum=0.0)
    if force.contact_threshold is not None:
        _number("force.contact_threshold", force.contact_threshold, minimum=0.0, strict=True)
    _number("force.braking", force.braking, minimum=0.0, strict=True)
    _number("force.transit_speed", force.transit_speed, minimum=0.0, strict=True)
    _number("force.slow_distance", force.slow_distance, minimum=0.0)
    _number("sensor.filter_time_constant", sensor.filter_time_constant, minimum=0.0)
    _number("sensor.noise", sensor.noise, minimum=0.0)
    if isinstance(sensor.delay_steps, bool) or not isinstance(sensor.delay_steps, int):
        raise InputError(f"sensor.delay_steps must be a whole number, got {sensor.delay_steps!r}")
    if sensor.delay_steps < 0:
        raise InputError(f"sensor.delay_steps must be >= 0, got {sensor.delay_steps}")
    if sensor.tare_time is not None:
        _number("sensor.tare_time", sensor.tare_time, minimum=0.0)
    if sensor.bias:
        if len(sensor.bias) != 6:
            raise InputError(
                f"sensor.bias must be empty or six numbers [torque; force], got {sensor.bias}"
            )
        for value in sensor.bias:
            _number("sensor.bias", value)
    _number("force.deadband", force.deadband, minimum=0.0)
    live = config.live
    _number("live.ramp_time", live.ramp_time, minimum=0.0, strict=True)
    _number("live.frame_rate", live.frame_rate, minimum=0.0, strict=True)
    steps = _number("live.poll_period", live.poll_period, minimum=0.0, strict=True) / (
        config.time_step
    )
    if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0) or round(steps) < 1:
        raise InputError(
            f"live.poll_period ({live.poll_period:g} s) must be a whole number of time steps "
            f"({config.time_step:g} s)"
        )
    hint = config.simulation.tip_resolution_hint
    if hint is not None:
        _number("simulation.tip_resolution_hint", hint, minimum=0.0, strict=True)
    if config.simulation.plant.time_step != MultibodyPlantConfig().time_step:
        raise InputError(
            f"simulation.plant.time_step ({config.simulation.plant.time_step:g}) is set from "
            f"time_step; set time_step instead"
        )


def control_period(config: ScenarioConfig) -> float:
    """The controller's sampling period [s]: `control_period`, or the plant's
    step where the controller runs every step."""
    return config.control_period or config.time_step


def plant_config(config: ScenarioConfig) -> MultibodyPlantConfig:
    """The plant's config: `simulation.plant` at `time_step`."""
    plant = copy.deepcopy(config.simulation.plant)
    plant.time_step = config.time_step
    return plant
