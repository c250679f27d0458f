#!/usr/bin/env python
"""Benchmark section: resident memory over repeated builds, and over reuse of one build.

Also runs alone, under any interpreter that has the package installed::

    python benchmarks/bench_memory.py [--smoke] [--strict]
    /tmp/venv312/bin/python benchmarks/bench_memory.py
"""

from __future__ import annotations

import gc
import importlib.metadata
import platform
import sys
import tracemalloc
import weakref

from harness import (
    FULL,
    MEMORY_GROWTH_LIMIT_KIB,
    ROBOT,
    SMOKE,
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
from drake_control._systems import weak_callback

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


def _output(context, output):
    output.SetFromVector([0.0])


class _Probe(LeafSystem):
    """The smallest Python system with a port, its callback given three ways."""

    def __init__(self, callback: str):
        super().__init__()
        if callback == "none":
            self.DeclareVectorInputPort("u", 1)
        else:
            calc = self._Calc if callback == "bound method" else weak_callback(self._Calc)
            self.DeclareVectorOutputPort("y", 1, calc)

    def _Calc(self, context, output):
        output.SetFromVector([0.0])


PROBES = {
    "none": "an input port only",
    "bound method": "an output port computed by a bound method",
    "weak_callback": "an output port computed through weak_callback",
}


def pydrake_frees_python_systems() -> dict:
    """For each kind of `_Probe`: whether gc frees it alone and inside a Diagram."""
    freed = {}
    for callback in PROBES:
        alone = weakref.ref(_Probe(callback))
        builder = DiagramBuilder()
        held = weakref.ref(builder.AddSystem(_Probe(callback)))
        diagram = builder.Build()
        del builder, diagram
        gc.collect()
        freed[callback] = {"alone": alone() is None, "in_a_diagram": held() is None}
    return freed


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
        "python": platform.python_version(),
        "what": "build_scenario(force-parallel) + simulate(0.01 s), gc.collect() after each",
        "limit_kib": MEMORY_GROWTH_LIMIT_KIB,
        "per_build_kib": builds["rss_growth_second_half_kib_per_build"],
        "reuse_per_run_kib": reuse["rss_growth_second_half_kib_per_build"],
        "scenario_builds": builds,
        "live_python_systems_added_per_build": (live_after - live_before) / (count + 1),
        "cpp_scene_builds": baseline,
        "simulate_one_built_scenario": reuse,
        "pydrake": pydrake_frees_python_systems(),
    }


def memory_passed(r: dict) -> bool:
    return max(r["per_build_kib"], r["reuse_per_run_kib"]) <= r["limit_kib"]


def print_memory(r: dict):
    b = r["scenario_builds"]
    print(f"\n== Memory over {r['builds']} iterations of {r['what']}, Python {r['python']}")
    print(
        f"  RSS growth per build: first half {b['rss_growth_first_half_kib_per_build']:.0f} KiB, "
        f"second half {b['rss_growth_second_half_kib_per_build']:.0f} KiB "
        f"(total {b['rss_total_growth_kib'] / 1024:.1f} MiB); Python heap (tracemalloc) "
        f"{b['python_heap_growth_first_half_kib_per_build']:.1f} / "
        f"{b['python_heap_growth_second_half_kib_per_build']:.1f} KiB per build"
    )
    print(
        f"  LeafSystem objects that stay alive after gc: "
        f"{r['live_python_systems_added_per_build']:.1f} per build"
    )
    print(f"  pydrake {importlib.metadata.version('drake')}, Python {r['python']}: gc frees")
    for callback, label in PROBES.items():
        freed = r["pydrake"][callback]
        print(
            f"    a Python LeafSystem with {label}: alone {'yes' if freed['alone'] else 'never'}, "
            f"in a Diagram {'yes' if freed['in_a_diagram'] else 'never'}"
        )
    print(
        f"  (anchor) C++-only scene builds (plant, scene graph, wall): "
        f"{r['cpp_scene_builds']['rss_growth_first_half_kib_per_build']:.0f} / "
        f"{r['cpp_scene_builds']['rss_growth_second_half_kib_per_build']:.0f} KiB per iteration"
    )
    limit = r["limit_kib"]
    for value, label in (
        (r["per_build_kib"], "per build (build_scenario + simulate)"),
        (r["reuse_per_run_kib"], "per run of one built scenario (simulate() on new contexts)"),
    ):
        verdict = "PASS" if value <= limit else "FAIL"
        print(
            f"  [{verdict}] RSS growth {label}, second half: {value:.1f} KiB "
            f"(target <= {limit:g} KiB = 64 kB)"
        )
    if r["per_build_kib"] > limit and not r["pydrake"]["weak_callback"]["in_a_diagram"]:
        print(
            "  (upstream limit: this Python frees no Python LeafSystem that has a port in "
            "pydrake 1.51, whatever its callbacks; build once and simulate many times)"
        )


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help=f"{SMOKE.memory_builds} builds")
    parser.add_argument("--strict", action="store_true", help="exit 1 if a target fails")
    args = parser.parse_args(argv)
    result = bench_memory(SMOKE if args.smoke else FULL)
    print_memory(result)
    return 1 if args.strict and not memory_passed(result) else 0


if __name__ == "__main__":
    sys.exit(main())
