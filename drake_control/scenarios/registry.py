"""The one registry of the shipped scenarios, and the configs made from it.

`SCENARIOS` names every scenario with its family, equation, references,
default duration and natural frequency, the factory of its law
(`drake_control.scenarios.laws`) and the force loop it closes; the command
line, the benchmark, the plots and the tests read it and nothing else.
Every way to make a config (`load_scenario`, `load_scenario_file`, a sweep's
points, ``--set``) leaves the scenario's defaults None, and `resolve` fills
them the same way for all, when the scenario is built.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import yaml
from pydrake.common.yaml import yaml_load

from drake_control.errors import InputError
from drake_control.scenarios import laws
from drake_control.scenarios.config import ScenarioConfig, check
from drake_control.scenarios.keys import flatten, with_settings, with_values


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
    force_loop: str | None = None
    """The force loop it closes around the law: "direct" (7.51, x_r = x_c),
    "parallel" (7.50, x_r = x_d + x_c), or None (none)."""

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
        "force", "7.46-7.49, 7.51", _FORCE, 3.0, 40.0, laws.task_inverse_dynamics, "direct"
    ),
    "force-parallel": ScenarioSpec(
        "force", "7.46-7.50", _FORCE[::-1], 4.0, 40.0, laws.task_inverse_dynamics, "parallel"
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


def resolve(config: ScenarioConfig) -> ScenarioConfig:
    """Returns `config`, checked, with its scenario's defaults where it leaves
    them None: the reference, the duration and the gains' natural frequency.
    The same for a config from the command line, a file, a sweep or Python;
    `config` is not changed."""
    check(config)
    spec = scenario_spec(config.controller)
    if config.reference is not None and config.reference not in spec.references:
        raise InputError(
            f"unknown reference {config.reference!r} for {config.controller}; "
            f"valid references: {', '.join(spec.references)}"
        )
    gains = config.gains
    if gains.natural_frequency is None:
        gains = dataclasses.replace(gains, natural_frequency=spec.natural_frequency)
    return dataclasses.replace(
        config,
        reference=config.reference or spec.reference,
        duration=spec.duration if config.duration is None else config.duration,
        gains=gains,
    )


def load_scenario(name: str, **overrides) -> ScenarioConfig:
    """Returns the ScenarioConfig of scenario `name`, with `overrides` applied:
    fields (``duration=6.0``, ``wall=WallConfig(...)``), today's flat names of
    the fields now in sections (``sensor_noise=0.1``), or dotted keys
    (``**{"wall.offset": 0.02}``). The scenario's defaults stay None until
    `resolve`. Raises InputError for an unknown name or key, naming the
    valid ones."""
    if name not in SCENARIOS:
        raise InputError(f"unknown scenario {name!r}; valid scenarios: {', '.join(SCENARIOS)}")
    config = with_values(ScenarioConfig(controller=name), overrides)
    resolve(config)  # the reference must be the scenario's
    return config


def load_scenario_file(filename: str, settings: Mapping[str, object] | None = None):
    """Loads a ScenarioConfig from a YAML file, with `settings` (dotted keys,
    YAML values: ``--set``) applied after it.

    Keys the file leaves out keep their defaults; today's flat keys load as
    aliases of the nested ones (each says its new key once). A file that
    cannot be read, is not YAML, has an unknown key or a bad value is an
    InputError, one line, that names the file and the key.
    """
    try:
        raw = yaml_load(filename=filename)
    except OSError as error:
        raise InputError(f"{filename}: cannot be read ({error.strerror or error})") from error
    except yaml.YAMLError as error:
        raise InputError(f"{filename}: not valid YAML: {' '.join(str(error).split())}") from error
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise InputError(f"{filename}: the YAML must be a mapping of ScenarioConfig keys")
    config = with_settings(ScenarioConfig(), flatten(raw), origin=f"{filename}: ")
    if settings:
        config = with_settings(config, settings, origin="--set ")
    resolve(config)
    return config
