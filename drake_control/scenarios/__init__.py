"""A scenario: its configuration (`config`, read by `keys`), the registry of
the shipped scenarios and their laws (`registry`, `laws`), the reference
motions (`motions`), the diagram (`builder`), the run (`simulation`) and what
it leaves (`results`)."""

from drake_control.scenarios.config import (
    ForceConfig,
    GainsConfig,
    ModelConfig,
    MotionConfig,
    PostureConfig,
    ScenarioConfig,
    SensorConfig,
    SimulationConfig,
    check,
    control_period,
)
from drake_control.scenarios.registry import (
    COMPARE_REFERENCES,
    SCENARIOS,
    SECTIONS,
    ScenarioSpec,
    load_scenario,
    load_scenario_file,
    resolve,
    scenario_names,
    scenario_spec,
)

__all__ = [
    "COMPARE_REFERENCES",
    "SCENARIOS",
    "SECTIONS",
    "ForceConfig",
    "GainsConfig",
    "ModelConfig",
    "MotionConfig",
    "PostureConfig",
    "ScenarioConfig",
    "ScenarioSpec",
    "SensorConfig",
    "SimulationConfig",
    "check",
    "control_period",
    "load_scenario",
    "load_scenario_file",
    "resolve",
    "scenario_names",
    "scenario_spec",
]
