"""Memory: a dropped scenario is freed (no reference cycle through our systems'
callbacks), and a built scenario simulated again and again makes no system
and keeps almost nothing (the reuse path of docs/design-facts.md, "Memory").

pydrake 1.51 on Python 3.11 frees no Python LeafSystem that has a port, so
there the freeing tests skip and the reuse path is what the docs tell users
to take; it is checked on every Python. The freeing tests are deterministic
(weak references after gc.collect()); the growth in RSS is measured by
benchmarks/bench_memory.py.
"""

import gc
import tracemalloc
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


frees_python_systems = pytest.mark.skipif(
    not _pydrake_frees_python_systems(),
    reason="this pydrake frees no Python LeafSystem with a port on this Python (upstream "
    "limit): test_a_built_scenario_is_reused_without_growth checks the documented path",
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


@frees_python_systems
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


@frees_python_systems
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


REUSE_RUNS = 10
REUSE_HEAP_PER_RUN = 2048
"""[bytes] of Python heap a run of a built scenario may keep: measured 350-740
(tracemalloc, drake 1.51.1, Python 3.11), against about 2.8 MB per build."""


def _live_python_systems() -> int:
    gc.collect()
    return sum(1 for thing in gc.get_objects() if isinstance(thing, LeafSystem))


@pytest.mark.parametrize(
    ("name", "overrides"), [("force-parallel", EVERY_OPTION), ("joint-inverse-dynamics", {})]
)
def test_a_built_scenario_is_reused_without_growth(name, overrides):
    """Build once, simulate many times (new contexts each run): no Python system is
    made by a run, and the Python heap grows by under 2 KiB a run."""
    scenario = build_scenario(load_scenario(name, duration=0.01, **overrides))
    simulate(scenario)
    simulate(scenario)  # caches filled
    systems = _live_python_systems()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for _ in range(REUSE_RUNS):
            result = simulate(scenario)
        del result
        gc.collect()
        growth = (tracemalloc.get_traced_memory()[0] - before) / REUSE_RUNS
    finally:
        tracemalloc.stop()
    assert _live_python_systems() == systems, "a run made Python systems"
    assert growth < REUSE_HEAP_PER_RUN, f"{growth:.0f} bytes per run"
