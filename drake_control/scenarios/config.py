"""What defines a run: `ScenarioConfig`, the one registry of scenarios, the loaders.

`SCENARIOS` names every shipped scenario with its family, equation, default
reference and duration and the factory of its law (`drake_control.scenarios.laws`);
the command line, the benchmark, the plots and the tests read it and nothing
else. `load_scenario` and `load_scenario_file` give validated configs.
"""

import dataclasses
from collections.abc import Callable

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

from drake_control.errors import InputError
from drake_control.robots.models import WallConfig, check_robot
from drake_control.robots.robot_file import RobotOptions, is_robot_file
from drake_control.scenarios import laws


@dataclasses.dataclass
class PostureConfig:
    """The null-space posture of a redundant arm (n joints > m task axes).

    Ours, beyond the chapter (`drake_control.controllers.null_space`): inverse dynamics
    (7.40) and the force laws hold the self-motion with a posture torque in
    the null space of the task; the inverse-Jacobian law (7.27) adds the
    posture error projected into the null space of J, weighed by its own kp.
    Unused where n = m.
    """

    target: list[float] = dataclasses.field(default_factory=list)
    """The posture q_0, one position per joint [rad or m]; empty: the home configuration."""

    kp: list[float] | float | None = None
    """Posture gains K_p0 of 7.40 and the force laws [1/s^2] (scalar or one per
    joint); None: w0^2 with w0 half the law's natural frequency (a posture
    slower than the task)."""

    kd: list[float] | float | None = None
    """Posture gains K_d0 [1/s]; None: 2 damping_ratio w0."""


@dataclasses.dataclass
class ScenarioConfig:
    """Everything that defines a run; loadable from YAML (`yaml_load_typed`)."""

    robot: str = "arm6"
    """"arm6", "planar2", or the path of a URDF or SDF file (`robot_file`)."""

    flange: str = ""
    """The frame of a robot from a file where the wrist sensor and the tool
    are welded (its flange); unused for the shipped robots."""

    robot_options: RobotOptions = dataclasses.field(default_factory=RobotOptions)
    """What a robot from a file needs beyond the file: package folders,
    locked joints, effort limits, damping, home pose, task axes."""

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

    posture: PostureConfig = dataclasses.field(default_factory=PostureConfig)
    """The null-space posture of a redundant arm (target, gains)."""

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
    (see `drake_control.controllers.force`: a lighter virtual mass lets the
    one-step-old measured force pump the contact)."""

    admittance_damping: float | None = None
    """Virtual damping F_c of the force axis [N s/m] (eq. 7.48); None:
    max(abs(force_reference), 1 N) / approach_speed."""

    approach_speed: float = 0.03
    """[m/s] In free space the admittance moves at f~ / F_c: the speed at
    which the tool approaches the wall when F_c is derived (None)."""

    force_ramp_time: float = 0.3
    """[s] The force reference rises from 0 to `force_reference` over this
    time (a minimum-jerk ramp; 0: a step at t = 0)."""

    position_depth: float = 0.005
    """How far inside the nominal face [m] the task reference "position" aims
    (pure position control against the wall, for comparison with 7.51)."""

    slide_speed: float | None = None
    """Mean tangential speed [m/s] of the pose trajectory of force-parallel
    (a minimum-jerk profile from rest to rest, peak 1.875 times the mean);
    None: 0.05 m/s, scaled down with a small arm's reach."""

    sensor_filter_time_constant: float = 0.0
    """Wrist sensor low-pass time constant [s]."""

    sensor_noise: float = 0.0
    """Wrist sensor noise standard deviation [N, N m]."""

    sensor_delay_steps: int = 0
    """Extra delay of the wrist sensor's reading, in plant steps."""

    sensor_tare_time: float | None = None
    """Time [s] at which the wrist sensor is zeroed; None: never (a negative
    time, the old spelling of never, is read as None)."""

    compensate_implicit_damping: bool | None = None
    """Whether the inverse-dynamics laws (7.14, 7.40, the force laws) make up
    for the discrete plant's implicit joint damping (it applies -D v at the
    velocity that ends each step, which slows a light, strongly damped joint):
    they add time_step D y to B^ y. None: where it slows some joint's response
    by more than 1 % at the start pose (T D_i (B^-1)_ii > 0.01)."""

    admittance_continuous: bool = False
    """Integrate the admittance as a continuous state instead of its exact
    discrete step (slower: see benchmarks/)."""

    seed: int = 0
    """Seed of every random source."""


def _check_finite_number(name: str, value, *, minimum: float | None = None, strict=False):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"ScenarioConfig.{name} must be a number, got {value!r}") from None
    if not np.isfinite(value):
        raise InputError(f"ScenarioConfig.{name} must be finite, got {value}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        relation = ">" if strict else ">="
        raise InputError(f"ScenarioConfig.{name} must be {relation} {minimum}, got {value}")
    return value


def validate(config: ScenarioConfig) -> ScenarioConfig:
    """Checks every field of `config`; raises InputError naming the first bad one."""
    if not isinstance(config, ScenarioConfig):
        raise InputError(f"expected a ScenarioConfig, got {config!r}")
    check_robot(config.robot)
    if config.flange and not is_robot_file(config.robot):
        raise InputError(
            f"ScenarioConfig.flange is for a robot from a URDF or SDF file; {config.robot} "
            f"has its own"
        )
    _check_robot_options(config.robot_options)
    _check_posture(config.posture)
    spec = scenario_spec(config.controller)
    if config.reference and config.reference not in spec.references:
        raise InputError(
            f"unknown reference {config.reference!r} for {config.controller}; "
            f"valid references: {', '.join(spec.references)}"
        )
    _check_finite_number("duration", config.duration, minimum=0.0, strict=True)
    _check_finite_number("time_step", config.time_step, minimum=0.0, strict=True)
    _check_finite_number("control_period", config.control_period, minimum=0.0)
    if 0 < config.control_period < config.time_step * (1 - 1e-9):
        raise InputError(
            f"ScenarioConfig.control_period ({config.control_period}) must be 0 or >= "
            f"time_step ({config.time_step})"
        )
    for name in (
        "natural_frequency",
        "damping_ratio",
        "payload_mass",
        "model_payload_mass",
        "force_ramp_time",
        "sensor_filter_time_constant",
        "sensor_noise",
    ):
        _check_finite_number(name, getattr(config, name), minimum=0.0)
    if config.slide_speed is not None:
        _check_finite_number("slide_speed", config.slide_speed, minimum=0.0)
    if config.admittance_mass is not None:
        _check_finite_number("admittance_mass", config.admittance_mass, minimum=0.0, strict=True)
    if config.admittance_damping is not None:
        _check_finite_number("admittance_damping", config.admittance_damping, minimum=0.0)
    _check_finite_number("approach_speed", config.approach_speed, minimum=0.0, strict=True)
    _check_finite_number("model_mass_scale", config.model_mass_scale, minimum=0.0, strict=True)
    _check_finite_number("tip_resolution_hint", config.tip_resolution_hint, minimum=0.0)
    _check_finite_number("force_reference", config.force_reference)
    if config.sensor_tare_time is not None:
        tare = _check_finite_number("sensor_tare_time", config.sensor_tare_time)
        config.sensor_tare_time = tare if tare >= 0 else None
    if not isinstance(config.wall, WallConfig):
        raise InputError(f"ScenarioConfig.wall must be a WallConfig, got {config.wall!r}")
    config.wall.__post_init__()
    return config


def _check_robot_options(options: RobotOptions):
    if not isinstance(options, RobotOptions):
        raise InputError(f"ScenarioConfig.robot_options must be a RobotOptions, got {options!r}")
    _check_finite_number("robot_options.joint_damping", options.joint_damping, minimum=0.0)
    for name in ("effort_limits", "home_pose", "ik_guess"):
        for value in getattr(options, name):
            _check_finite_number(f"robot_options.{name}", value)
    for name, value in options.locked_joints.items():
        _check_finite_number(f"robot_options.locked_joints[{name!r}]", value)


def _check_posture(posture: PostureConfig):
    if not isinstance(posture, PostureConfig):
        raise InputError(f"ScenarioConfig.posture must be a PostureConfig, got {posture!r}")
    for value in posture.target:
        _check_finite_number("posture.target", value)
    for name in ("kp", "kd"):
        gains = getattr(posture, name)
        for value in [] if gains is None else np.atleast_1d(gains).tolist():
            _check_finite_number(f"posture.{name}", value, minimum=0.0)


# --------------------------------------------------------------------------
# The registry


@dataclasses.dataclass(frozen=True)
class ScenarioSpec:
    """One shipped scenario: a law of the chapter and how it is run by default."""

    family: str
    """"joint", "task" or "force": the section of the chapter, and of `compare`."""
    equation: str
    """The chapter's equation numbers."""
    references: tuple[str, ...]
    """The reference motions it accepts; the first is its default."""
    duration: float
    """Default simulated time [s]."""
    natural_frequency: float
    """Default closed-loop natural frequency [rad/s] of the derived gains."""
    make: Callable
    """The factory of the law: make(laws.LawSetup) -> the controller system."""

    @property
    def reference(self) -> str:
        return self.references[0]


_JOINT = ("waypoints", "hold")
_TASK = ("line", "circle", "point", "hold", "position")
_FORCE = ("press", "slide")

SCENARIOS: dict[str, ScenarioSpec] = {
    "joint-pd": ScenarioSpec("joint", "7.2", _JOINT, 4.0, 12.0, laws.pd(False)),
    "joint-pd-refvel": ScenarioSpec("joint", "7.4", _JOINT, 4.0, 12.0, laws.pd(True)),
    "joint-pd-gravity": ScenarioSpec("joint", "7.7", _JOINT, 4.0, 12.0, laws.pd_gravity),
    "joint-inverse-dynamics": ScenarioSpec(
        "joint", "7.14, 7.18", _JOINT, 4.0, 12.0, laws.joint_inverse_dynamics
    ),
    "task-transposed-jacobian": ScenarioSpec(
        "task", "7.22, 7.23", _TASK, 5.0, 30.0, laws.transposed_jacobian
    ),
    "task-inverse-jacobian": ScenarioSpec(
        "task", "7.26, 7.27", _TASK, 5.0, 30.0, laws.inverse_jacobian
    ),
    "task-pd-gravity": ScenarioSpec("task", "7.29, 7.30", _TASK, 4.0, 30.0, laws.task_pd_gravity),
    "task-inverse-dynamics": ScenarioSpec(
        "task",
        "7.31, 7.40",
        ("circle", *_TASK[:1], *_TASK[2:]),
        4.0,
        20.0,
        laws.task_inverse_dynamics,
    ),
    "force-direct": ScenarioSpec(
        "force", "7.46-7.49, 7.51", _FORCE, 3.0, 40.0, laws.task_inverse_dynamics
    ),
    "force-parallel": ScenarioSpec(
        "force", "7.46-7.50", _FORCE[::-1], 4.0, 40.0, laws.task_inverse_dynamics
    ),
}

SECTIONS: dict[str, tuple[str, ...]] = {
    family: tuple(name for name, spec in SCENARIOS.items() if spec.family == family)
    for family in ("joint", "task", "force")
}
"""The scenarios of each section of the chapter (`drake-control compare SECTION`)."""

COMPARE_REFERENCES = {"joint": "waypoints", "task": "line", "force": "slide"}
"""The one reference every law of a section follows in `drake-control compare`."""


def scenario_spec(name: str) -> ScenarioSpec:
    """Returns the registry entry of scenario `name`; InputError listing the valid ones."""
    if name not in SCENARIOS:
        raise InputError(f"unknown controller {name!r}; valid controllers: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def scenario_names() -> list[str]:
    """Returns the names of the shipped scenarios (one per law)."""
    return list(SCENARIOS)


def control_period(config: "ScenarioConfig") -> float:
    """The controller's sampling period [s]: `control_period`, or the plant's
    step where the controller runs every step."""
    return config.control_period or config.time_step


def default_reference(config: "ScenarioConfig") -> str:
    """The reference motion `config` runs: its own or its scenario's default."""
    return config.reference or scenario_spec(config.controller).reference


# --------------------------------------------------------------------------
# Loaders


def load_scenario(name: str, **overrides) -> ScenarioConfig:
    """Returns the ScenarioConfig of scenario `name`, with `overrides` applied.

    Raises ValueError for an unknown name or field, listing the valid ones.
    """
    if name not in SCENARIOS:
        raise InputError(f"unknown scenario {name!r}; valid scenarios: {', '.join(SCENARIOS)}")
    fields = {f.name for f in dataclasses.fields(ScenarioConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise InputError(
            f"unknown ScenarioConfig field(s) {unknown}; valid fields: {', '.join(sorted(fields))}"
        )
    spec = SCENARIOS[name]
    values = dict(controller=name, reference=spec.reference, duration=spec.duration)
    values.update(overrides)
    return validate(ScenarioConfig(**values))


def load_scenario_file(filename: str) -> ScenarioConfig:
    """Loads a ScenarioConfig from a YAML file (`yaml_load_typed`).

    Fields the file leaves out keep their defaults. A file that cannot be
    read, is not YAML, has an unknown key or a value of the wrong type is an
    InputError that names the file and, where it can, the key.
    """
    try:
        raw = yaml_load(filename=filename)
    except OSError as error:
        raise InputError(f"{filename}: cannot be read ({error.strerror or error})") from error
    except yaml.YAMLError as error:
        raise InputError(f"{filename}: not valid YAML: {' '.join(str(error).split())}") from error
    if not isinstance(raw, dict):
        raise InputError(f"{filename}: the YAML must be a mapping of ScenarioConfig keys")
    try:
        config = yaml_load_typed(schema=ScenarioConfig, filename=filename)
    except (RuntimeError, ValueError, TypeError) as error:
        raise InputError(f"{filename}: {_yaml_culprit(raw)}{error}") from error
    return validate(config)


def _yaml_culprit(raw: dict) -> str:
    """Returns "key 'K': " for the first top-level key of the YAML mapping `raw`
    that fails alone."""
    for key, value in raw.items():
        try:
            yaml_load_typed(schema=ScenarioConfig, data=yaml_dump({key: value}))
        except (RuntimeError, ValueError, TypeError):
            return f"key {key!r}: "
    return ""
