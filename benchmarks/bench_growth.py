"""Benchmark section: wall time against simulated time."""

from __future__ import annotations

import time

import numpy as np
from harness import (
    ROBOT,
    Settings,
    alternate,
    median,
)
from pydrake.systems.analysis import Simulator

from drake_control import (
    build_scenario,
    load_scenario,
)

# --------------------------------------------------------------------------
# Section: growth in simulated time


def bench_growth(settings: Settings) -> dict:
    durations = settings.growth_durations
    longest = durations[-1]
    settle = settings.growth_settle
    scenario = build_scenario(
        load_scenario("force-parallel", robot=ROBOT, reference="press", duration=settle + longest)
    )
    chunk = longest / 16
    chunks: list[list[float]] = []

    def runner(T):
        def run():
            """Presses for T s after `settle` s; returns (wall, cpu) of those T s."""
            simulator = Simulator(scenario.diagram)
            context = simulator.get_mutable_context()
            plant_context = scenario.plant.GetMyMutableContextFromRoot(context)
            scenario.plant.SetPositions(plant_context, scenario.robot_instance, scenario.q0)
            simulator.Initialize()
            simulator.AdvanceTo(settle)
            cpu, start = time.process_time(), time.perf_counter()
            marks = []
            for k in range(1, 17 if T == longest else 2):
                simulator.AdvanceTo(settle + (k * chunk if T == longest else T))
                marks.append(time.perf_counter() - start)
            if T == longest:
                chunks.append(list(np.diff([0.0] + marks)))
            return marks[-1], time.process_time() - cpu

        return run

    times, cpu = alternate({T: runner(T) for T in durations}, settings.growth_repeats)
    w = [median(times[T]) for T in durations]
    c = [median(cpu[T]) for T in durations]

    def marginal_slopes(x):
        """Wall per simulated second from the first to the second duration, and on."""
        return (
            (x[1] - x[0]) / (durations[1] - durations[0]),
            (x[2] - x[1]) / (durations[2] - durations[1]),
        )

    def marginal_change(x):
        first, second = marginal_slopes(x)
        return second / first - 1.0

    slope_first, slope_second = marginal_slopes(w)
    chunk_medians = np.median(np.array(chunks), axis=0)
    # The verdict: the trend of the cost per simulated second along the longest
    # run (least-squares slope over its length, relative to its mean). Linear
    # wall time means a constant cost per second; this needs no comparison of
    # separate short runs, which the machine's speed swings dominate.
    index = np.arange(chunk_medians.size)
    trend = np.polyfit(index, chunk_medians, 1)[0] * index[-1] / chunk_medians.mean()
    return {
        "scenario": (f"force-parallel, reference 'press', timed after {settle:g} s of pressing"),
        "simulated_s": list(durations),
        "wall_s": {str(T): times[T] for T in durations},
        "wall_median_s": w,
        "wall_per_simulated_s": [wi / T for wi, T in zip(w, durations, strict=True)],
        "slope_first_s_per_s": slope_first,
        "slope_second_s_per_s": slope_second,
        "nonlinearity": float(trend),
        "marginal_cost_change": marginal_change(w),
        "cpu_median_s": c,
        "cpu_nonlinearity": marginal_change(c),
        "nonlinearity_per_repeat": [
            marginal_change([times[T][r] for T in durations])
            for r in range(settings.growth_repeats)
        ],
        "chunk_s": chunk,
        "chunk_wall_s": [float(c) for c in chunk_medians],
    }


def print_growth(r: dict):
    print(f"\n== Growth in simulated time: {r['scenario']}")
    for T, w, per in zip(
        r["simulated_s"], r["wall_median_s"], r["wall_per_simulated_s"], strict=True
    ):
        print(f"  {T:5.1f} s simulated: {w:7.3f} s wall ({per:.3f} s per simulated s)")
    print(
        f"  marginal cost {r['slope_first_s_per_s']:.3f} s/s ({r['simulated_s'][0]:g}-"
        f"{r['simulated_s'][1]:g} s) vs {r['slope_second_s_per_s']:.3f} s/s "
        f"({r['simulated_s'][1]:g}-{r['simulated_s'][2]:g} s): "
        f"{100 * r['marginal_cost_change']:+.1f}% (separate runs: subject to the machine's swings)"
    )
    per_repeat = ", ".join(f"{100 * x:+.0f}%" for x in r["nonlinearity_per_repeat"])
    print(
        f"  (cross-checks) from median CPU times: {100 * r['cpu_nonlinearity']:+.1f}%; "
        f"each repeat alone: {per_repeat}"
    )
    chunks = ", ".join(f"{c:.3f}" for c in r["chunk_wall_s"])
    print(f"  wall time of each {r['chunk_s']:g} s chunk of the longest run (median): {chunks}")
    print(
        f"  trend of the cost per simulated second over the longest run: "
        f"{100 * r['nonlinearity']:+.1f}% (the verdict)"
    )
