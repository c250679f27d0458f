"""Benchmark section: resident memory over repeated builds."""

from __future__ import annotations

import gc
import importlib.metadata
import tracemalloc
import weakref

from harness import (
    ROBOT,
    Settings,
    add_scene,
    live_python_systems,
    rss_kib,
)
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_control import (
    build_scenario,
    load_scenario,
    simulate,
)

# --------------------------------------------------------------------------
# Section: memory over repeated builds


def _slopes(values: list[float]) -> tuple[float, float]:
    """Growth per iteration over the first and the second half of `values`."""
    half = len(values) // 2
    first = (values[half - 1] - values[0]) / max(half - 1, 1)
    second = (values[-1] - values[half - 1]) / max(len(values) - half, 1)
    return first, second


def _memory_loop(make, count: int, trace: bool = False) -> dict:
    make()
    gc.collect()
    rss, traced = [], []
    if trace:
        tracemalloc.start()
    for _ in range(count):
        make()
        gc.collect()
        rss.append(rss_kib())
        if trace:
            traced.append(tracemalloc.get_traced_memory()[0] / 1024)
    if trace:
        tracemalloc.stop()
    first, second = _slopes(rss)
    out = {
        "rss_kib": rss,
        "rss_growth_first_half_kib_per_build": first,
        "rss_growth_second_half_kib_per_build": second,
        "rss_total_growth_kib": rss[-1] - rss[0],
    }
    if trace:
        t_first, t_second = _slopes(traced)
        out["python_heap_growth_first_half_kib_per_build"] = t_first
        out["python_heap_growth_second_half_kib_per_build"] = t_second
    return out


class _OneInputPort(LeafSystem):
    """The smallest Python system with a port: the upstream probe of bench_memory."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("u", 1)


def pydrake_frees_python_systems() -> dict:
    """Whether pydrake lets gc free (a) a Python LeafSystem with one input port
    and (b) a Diagram holding it: the cause of any growth per build."""
    system = _OneInputPort()
    alone = weakref.ref(system)
    del system
    builder = DiagramBuilder()
    held = weakref.ref(builder.AddSystem(_OneInputPort()))
    diagram = weakref.ref(builder.Build())
    del builder
    gc.collect()
    return {
        "system_with_a_port_freed": alone() is None,
        "diagram_holding_it_freed": diagram() is None and held() is None,
    }


def bench_memory(settings: Settings) -> dict:
    count = settings.memory_builds
    config = load_scenario("force-parallel", robot=ROBOT, duration=0.01)

    def build_and_run():
        simulate(build_scenario(config))

    live_before = live_python_systems()
    builds = _memory_loop(build_and_run, count, trace=True)
    live_after = live_python_systems()

    def plant_only():
        builder = DiagramBuilder()
        add_scene(builder)
        builder.Build()

    baseline = _memory_loop(plant_only, count)
    scenario = build_scenario(config)
    reuse = _memory_loop(lambda: simulate(scenario), count)
    return {
        "builds": count,
        "what": "build_scenario(force-parallel) + simulate(0.01 s), gc.collect() after each",
        "scenario_builds": builds,
        "live_python_systems_added_per_build": (live_after - live_before) / (count + 1),
        "cpp_scene_builds": baseline,
        "simulate_one_built_scenario": reuse,
        "pydrake": pydrake_frees_python_systems(),
    }


def print_memory(r: dict):
    b = r["scenario_builds"]
    print(f"\n== Memory over {r['builds']} iterations of {r['what']}")
    print(
        f"  RSS growth per build: first half {b['rss_growth_first_half_kib_per_build']:.0f} KiB, "
        f"second half {b['rss_growth_second_half_kib_per_build']:.0f} KiB "
        f"(total {b['rss_total_growth_kib'] / 1024:.1f} MiB); Python heap (tracemalloc) "
        f"{b['python_heap_growth_first_half_kib_per_build']:.1f} / "
        f"{b['python_heap_growth_second_half_kib_per_build']:.1f} KiB per build"
    )
    print(
        f"  Python LeafSystem objects that stay alive after gc: "
        f"{r['live_python_systems_added_per_build']:.1f} per build"
    )
    probe = {k: "freed" if v else "never freed" for k, v in r["pydrake"].items()}
    print(
        f"  pydrake {importlib.metadata.version('drake')}: a Python LeafSystem with one input "
        f"port is {probe['system_with_a_port_freed']} by gc, a Diagram holding one is "
        f"{probe['diagram_holding_it_freed']} (so each build keeps its whole diagram)"
    )
    for key, label in (
        ("cpp_scene_builds", "C++-only scene builds (plant, scene graph, wall)"),
        ("simulate_one_built_scenario", "simulate() of one built scenario, repeated"),
    ):
        c = r[key]
        print(
            f"  (anchor) {label}: {c['rss_growth_first_half_kib_per_build']:.0f} / "
            f"{c['rss_growth_second_half_kib_per_build']:.0f} KiB per iteration"
        )
