"""Benchmark section: a live session at real time, and what its parts cost.

For each shipped robot, force-parallel (the scenario with the most live
inputs: the force, the gains, the admittance, the wall, the slide, the tare)
runs free (no real-time pacing) as the loop alone, then with each part of a
live session added in turn: the live inputs (an empty schedule: the poll,
the smoothing, the face on its track), MeshCat's visualizer, the sliders
(`MeshcatControls` as the source) and the recording. Each part's cost is
its added wall time as a share of the loop alone's. Then the session itself:
`LiveSession.run` at real time with MeshCat, the sliders and the recording,
its simulated time over its wall time (the target: at least
LIVE_REALTIME_LIMIT).
"""

from __future__ import annotations

import logging
import time

from harness import Settings, alternate, median
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from drake_control import (
    ROBOTS,
    InputSchedule,
    LiveSession,
    MeshcatControls,
    build_scenario,
    load_scenario,
)

LIVE_REALTIME_LIMIT = 0.98
"""The live session's simulated time over its wall time, at least."""
SCENARIO = "force-parallel"
PARTS = ("loop alone", "+ live inputs", "+ MeshCat", "+ sliders", "+ recording")


def _meshcat() -> Meshcat:
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        return Meshcat()
    finally:
        logger.setLevel(level)


def _free_run(robot: str, part: int, duration: float, meshcat: Meshcat):
    """A runner of `duration` s of the loop with the first `part` parts."""
    config = load_scenario(SCENARIO, robot=robot, duration=duration)
    inputs = None
    if part >= 1:
        inputs = MeshcatControls(meshcat) if part >= 3 else InputSchedule([])
    scenario = build_scenario(config, meshcat=meshcat if part >= 2 else None, inputs=inputs)

    def run():
        if part >= 4:
            meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=True)
        simulator = Simulator(scenario.diagram)
        simulator.Initialize()
        cpu, start = time.process_time(), time.perf_counter()
        simulator.AdvanceTo(duration)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        if part >= 4:
            meshcat.StopRecording()
            meshcat.DeleteRecording()
        return wall, cpu

    return run


def bench_live(settings: Settings) -> dict:
    duration = 10.0 if settings.mode == "full" else 1.0
    free = 2.0 if settings.mode == "full" else 0.3
    repeats = 5 if settings.mode == "full" else 1
    out = {}
    for robot in ROBOTS:
        meshcats = [_meshcat() for _ in PARTS]
        runners = {name: _free_run(robot, k, free, meshcats[k]) for k, name in enumerate(PARTS)}
        wall, _ = alternate(runners, repeats)
        per_second = {name: median(wall[name]) / free for name in PARTS}
        alone = per_second[PARTS[0]]
        shares = {
            name: (per_second[name] - per_second[previous]) / alone
            for previous, name in zip(PARTS, PARTS[1:], strict=False)
        }
        meshcat = _meshcat()
        session = LiveSession(load_scenario(SCENARIO, robot=robot, duration=duration), meshcat)
        meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=True)
        result = session.run()
        meshcat.StopRecording()
        out[robot] = dict(
            scenario=SCENARIO,
            free_run_s=free,
            wall_per_simulated_s=per_second,
            share_of_the_loop=shares,
            session_s=duration,
            session_realtime=float(result.t[-1] / result.metrics["wall_time_s"]),
        )
    return out


def print_live(results: dict):
    print(f"\n== Live ({SCENARIO}, 1 kHz): the parts' cost, and a session at real time")
    for robot, r in results.items():
        costs = ", ".join(
            f"{name} {100 * share:+.0f}%" for name, share in r["share_of_the_loop"].items()
        )
        print(
            f"  {robot}: loop alone {r['wall_per_simulated_s'][PARTS[0]]:.3f} s per simulated s; "
            f"{costs} (of the loop alone)"
        )
        print(
            f"  {robot}: a {r['session_s']:g} s session with MeshCat, the sliders and the "
            f"recording ran at {r['session_realtime']:.3f} of real time"
        )
