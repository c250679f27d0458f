"""Running a scenario: the Simulator, the health check that watches it, the Result.

`simulate` advances a built scenario's diagram from its default context (the
start state is in it, so a plain ``Simulator(scenario.diagram)`` runs the
same), pausing every `CHECK_INTERVAL` of simulated time to check that the
robot's state is still physically meaningful.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_control.errors import InputError, SimulationDiverged
from drake_control.robots.models import tool_tip_frame
from drake_control.robots.robot_file import robot_label
from drake_control.scenarios.builder import Scenario, build_scenario
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.results import Result, make_result

CHECK_INTERVAL = 0.01
"""[s] of simulated time between health checks of a running simulation (a
Python check every step would cost as much as a controller)."""


class HealthCheck:
    """Says what is physically wrong with the simulated robot's state, if anything.

    Checked every `CHECK_INTERVAL` of simulated time (not every step: a
    Python monitor per step would cost as much as a controller).
    """

    speed_factor = 3.0
    """Joint speeds beyond this many times their limits mean an unstable loop."""
    max_penetration = 0.02
    """[m] deeper than this into the wall means the contact has failed."""

    def __init__(self, scenario: Scenario):
        plant = scenario.plant
        self._plant, self._instance = plant, scenario.robot_instance
        starts = [
            plant.get_joint(j).velocity_start()
            for j in plant.GetJointIndices(scenario.robot_instance)
            if plant.get_joint(j).num_velocities() == 1
        ]
        limits = np.abs(plant.GetVelocityUpperLimits())[starts]
        self._speed_limit = np.where(np.isfinite(limits), self.speed_factor * limits, 1e3)
        self._tip = tool_tip_frame(plant, scenario.robot_instance)
        self._tip_radius = scenario.tip_radius
        self._normal = scenario.config.wall.unit_normal
        self._wall = plant.GetBodyByName("wall", plant.GetModelInstanceByName("wall"))
        self._n = scenario.q0.size

    def __call__(self, root_context) -> str | None:
        plant = self._plant
        context = plant.GetMyContextFromRoot(root_context)
        t = root_context.get_time()
        x = plant.GetPositionsAndVelocities(context, self._instance)
        if not np.isfinite(x).all():
            return f"the robot's state became non-finite by t = {t:.3f} s"
        v = x[self._n :]
        too_fast = np.abs(v) > self._speed_limit
        if too_fast.any():
            joint = int(np.argmax(too_fast))
            return (
                f"joint {joint + 1} reached {v[joint]:.3g} rad/s, more than {self.speed_factor:g} "
                f"times its speed limit, by t = {t:.3f} s: the loop is unstable"
            )
        # Along the normal, from the face (the wall body's frame is on it; a
        # moving face's where it is now).
        tip = self._tip.CalcPoseInWorld(context).translation()
        face = self._wall.EvalPoseInWorld(context).translation()
        depth = (tip - face) @ self._normal + self._tip_radius
        if depth > self.max_penetration:
            return (
                f"the tool tip is {100 * depth:.1f} cm inside the wall (more than "
                f"{100 * self.max_penetration:g} cm) by t = {t:.3f} s: the contact has failed"
            )
        return None


def diverged(scenario: Scenario, check: HealthCheck, context, error: Exception):
    """The SimulationDiverged for `error` raised while `scenario` ran (what
    `check` finds wrong, or Drake's failure); `error` itself where only an
    input was bad, not the loop."""
    problem = check(context)
    if problem is None and isinstance(error, InputError):
        return error
    problem = problem or f"the simulation failed: {' '.join(str(error).split())}"
    label = f"{scenario.config.controller} on {robot_label(scenario.config.robot)}"
    return SimulationDiverged(f"{label} near t = {context.get_time():.3f} s: {problem}")


def _pauses(duration: float, progress_interval: float | None):
    """Yields (t, check, report): where `simulate` stops the Simulator, in order,
    to check the robot's health (every CHECK_INTERVAL) and to report progress
    (every `progress_interval`, if given), and the end, where both happen.

    Stopping between calls of AdvanceTo costs nothing per step, which a
    Simulator monitor (a Python call every step) would.
    """
    times = {}
    for interval, kind in ((CHECK_INTERVAL, 0), (progress_interval, 1)):
        if not interval:
            continue
        for k in range(1, math.ceil(duration / interval - 1e-9)):
            times.setdefault(round(k * interval, 12), [False, False])[kind] = True
    times[duration] = [True, bool(progress_interval)]
    for t in sorted(times):
        yield (t, *times[t])


def simulate(
    config_or_scenario: ScenarioConfig | Scenario,
    *,
    realtime: bool = False,
    progress: Callable[[float, float, float], None] | None = None,
    progress_interval: float = 1.0,
    disable_caching: bool = False,
) -> Result:
    """Runs a scenario from rest at its start configuration and returns its Result.

    Args:
        config_or_scenario: a ScenarioConfig (built without MeshCat) or a
            built Scenario.
        realtime: run no faster than wall-clock time.
        progress: called as progress(t, duration, real_time_factor) about every
            `progress_interval` seconds of simulated time, and at the end.
        disable_caching: recompute every value on every use (slow; a check
            that no result depends on stale cache entries).

    Raises:
        SimulationDiverged: the state became non-finite, joint speeds ran far
            past their limits, the tool went deep into the wall, or Drake's
            solver failed (the message says when and what; the cause is
            chained).
        InputError: a system refused its input (e.g. a reference at the angle
            singularity).
    """
    scenario = (
        config_or_scenario
        if isinstance(config_or_scenario, Scenario)
        else build_scenario(config_or_scenario)
    )
    config = scenario.config
    label = f"{config.controller} on {robot_label(config.robot)}"
    simulator = Simulator(scenario.diagram)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    context = simulator.get_mutable_context()
    if disable_caching:
        context.DisableCaching()
    if realtime:
        simulator.set_target_realtime_rate(1.0)
    check = HealthCheck(scenario)
    simulator.Initialize()
    start = time.perf_counter()
    problem = None
    pauses = _pauses(config.duration, progress_interval if progress else None)
    try:
        for t, checked, reported in pauses:
            simulator.AdvanceTo(t)
            problem = check(context) if checked else None
            if problem:
                break
            if reported:
                elapsed = time.perf_counter() - start
                progress(t, config.duration, t / elapsed if elapsed > 0 else float("inf"))
    except (InputError, RuntimeError) as error:
        failure = diverged(scenario, check, context, error)
        if failure is error:
            raise  # the input was bad, not the loop
        raise failure from error
    if problem:
        raise SimulationDiverged(f"{label}: {problem}")
    wall_time = time.perf_counter() - start
    return make_result(scenario, simulator.get_context(), wall_time)
