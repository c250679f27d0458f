"""A dropped scenario is freed: no reference cycle through our systems' callbacks.

Deterministic (weak references after gc.collect(), no memory measurement);
the growth in bytes is measured by benchmarks/bench_memory.py.
"""

import gc
import weakref

import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from drake_control import WallConfig, add_robot, add_wall, build_scenario, load_scenario, simulate
from drake_control.sensors.ground_truth import ContactForceMonitor


def _plain_output(context, output):
    output.SetFromVector([0.0])


class _PlainSystem(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("y", 1, _plain_output)


def _pydrake_frees_python_systems() -> bool:
    """pydrake 1.51 on Python 3.11 never frees a Python LeafSystem that has a port."""
    builder = DiagramBuilder()
    system = weakref.ref(builder.AddSystem(_PlainSystem()))
    builder.Build()
    del builder
    gc.collect()
    return system() is None


pytestmark = pytest.mark.skipif(
    not _pydrake_frees_python_systems(),
    reason="this pydrake frees no Python LeafSystem with a port on this Python (upstream limit)",
)


def _library_systems(diagram: Diagram) -> list:
    """Every system of drake_control inside `diagram`, at any depth."""
    found = []
    for system in diagram.GetSystems():
        if type(system).__module__.startswith("drake_control."):
            found.append(system)
        if isinstance(system, Diagram):
            found += _library_systems(system)
    return found


EVERY_OPTION = dict(control_period=2e-3, sensor_noise=0.1, sensor_tare_time=0.0)
"""Overrides that put every LeafSystem of the scenarios into force-parallel."""


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("force-parallel", EVERY_OPTION),
        ("force-direct", {}),
        ("joint-inverse-dynamics", {}),
        ("task-pd-gravity", dict(robot="planar2")),
    ],
)
def test_a_simulated_scenario_is_freed(name, overrides):
    scenario = build_scenario(load_scenario(name, duration=0.01, **overrides))
    simulate(scenario)
    systems = _library_systems(scenario.diagram)
    if overrides is EVERY_OPTION:
        kinds = {type(s).__name__ for s in systems}
        assert {"SampleAndHold", "SeededNoise", "SensorOutput", "WeldReaction"} <= kinds
    refs = {type(s).__name__: weakref.ref(s) for s in systems}
    refs["diagram"] = weakref.ref(scenario.diagram)
    del scenario, systems
    gc.collect()
    assert [kind for kind, ref in refs.items() if ref() is not None] == []


def test_the_contact_force_monitor_is_freed():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    add_robot(plant, "planar2")
    add_wall(plant, WallConfig())
    plant.Finalize()
    monitor = builder.AddSystem(ContactForceMonitor(plant))
    builder.Connect(plant.get_contact_results_output_port(), monitor.get_input_port())
    diagram = builder.Build()
    monitor.get_output_port().Eval(monitor.GetMyContextFromRoot(diagram.CreateDefaultContext()))
    ref = weakref.ref(monitor)
    del builder, plant, scene_graph, monitor, diagram
    gc.collect()
    assert ref() is None
