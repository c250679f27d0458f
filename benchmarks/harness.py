"""The benchmark's harness: settings, timing helpers, the profile, the machine.

The sections (bench_joint, bench_scenarios, bench_growth, bench_memory) and
run.py import from here.
"""

from __future__ import annotations

import collections
import cProfile
import dataclasses
import gc
import importlib.metadata
import inspect
import math
import os
import platform
import pstats
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path
from unittest import mock

import numpy as np

# Benchmark the checkout this file is in, not whichever drake_control is installed.
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_control import (
    WallConfig,
    add_robot,
    add_wall,
    build_scenario,
    simulate,
)
from drake_control.scenarios import simulation as simulation_module
from drake_control.scenarios.config import ScenarioConfig, plant_config
from drake_control.scenarios.registry import SCENARIOS
from drake_control.scenarios.registry import SECTIONS as CLI_SECTIONS

ROBOT = "arm6"
TIME_STEP = 1e-3
JOINT_NATURAL_FREQUENCY = SCENARIOS["joint-pd"].natural_frequency
"""[rad/s], the joint scenarios' default."""
TASK_SCENARIOS = CLI_SECTIONS["task"]
FORCE_SCENARIOS = CLI_SECTIONS["force"]
SECTIONS = ("joint", "task", "force", "redundancy", "growth", "memory", "live", "sweep")

# Targets (the issue): limit, aim.
JOINT_FLOOR_RATIO_LIMIT = 1.05
"""Largest closed-loop time of our joint law over that of Drake's controller
with one Python pass-through behind it (the one-crossing floor)."""
CONTACT_PLANT_RATIO_LIMIT, CONTACT_PLANT_RATIO_AIM = 2.5, 2.0
"""Largest closed-loop time of a force scenario in plants (the same scene
driven open loop by the loop's recorded actuation)."""
LINEARITY_LIMIT = 0.10
MEMORY_GROWTH_LIMIT_KIB = 62.5
"""Largest RSS growth per build (or per run of one build) [KiB] in the second
half: 64 kB, the issue's target (a C++-only scene build settles below 2 KiB)."""
EQUIVALENCE_TOLERANCE = 1e-9
MAKE_RESULT_SHARE_LIMIT = 0.05
"""Largest cost of simulate()'s post-processing (make_result) relative to the
simulation it follows (the closed loop's median wall time)."""


@dataclasses.dataclass(frozen=True)
class Settings:
    mode: str
    repeats: int
    """Timed runs per candidate of the joint pairs (after one warm-up)."""
    scenario_repeats: int
    """Timed runs per candidate of the task and force scenarios."""
    joint_duration: float
    scenario_duration: float | None
    """Simulated time of task and force scenarios; None: each scenario's default."""
    growth_durations: tuple[float, float, float]
    growth_repeats: int
    growth_settle: float
    """[s] of pressing before the growth timings start: in full mode the
    approach and the force transient are over by then, so every timed second
    does the same work."""
    memory_builds: int
    eval_calls: int
    """Evaluations per timing batch of the per-evaluation benchmark."""


FULL = Settings("full", 21, 5, 4.0, None, (1.0, 4.0, 16.0), 5, 4.0, 50, 2000)
SMOKE = Settings("smoke", 2, 1, 0.5, 0.4, (0.1, 0.2, 0.4), 1, 0.5, 10, 100)


# --------------------------------------------------------------------------
# Small helpers


def median(values) -> float:
    return float(statistics.median(values))


def spread(values) -> float:
    """Interquartile range over median: how noisy the repeats were."""
    if len(values) < 4:
        return (max(values) - min(values)) / median(values)
    q1, _, q3 = statistics.quantiles(values, n=4)
    return (q3 - q1) / median(values)


def alternate(candidates: dict, repeats: int, warm_up: bool = True) -> tuple[dict, dict]:
    """Runs each candidate (a callable returning (wall, cpu) seconds) once untimed,
    then `repeats` times, alternating the order every round (A B, B A, ...).

    Returns the wall times and the CPU times of each candidate."""
    names = list(candidates)
    for name in names if warm_up else ():
        candidates[name]()
    wall = {name: [] for name in names}
    cpu = {name: [] for name in names}
    for r in range(repeats):
        for name in names if r % 2 == 0 else names[::-1]:
            w, c = candidates[name]()
            wall[name].append(w)
            cpu[name].append(c)
    return wall, cpu


def add_scene(
    builder: DiagramBuilder,
    wall: WallConfig | None = None,
    payload_mass: float = 0.0,
    time_step: float = TIME_STEP,
    robot: str = ROBOT,
    flange: str = "",
    options=None,
):
    """The scenarios' scene: the discrete plant (SAP, hydroelastic) with the
    robot (arm6 by default; `flange` and `options` for a robot from a file)
    and the wall."""
    plant, _ = AddMultibodyPlant(plant_config(ScenarioConfig(time_step=time_step)), builder)
    instance = add_robot(plant, robot, flange=flange, options=options)
    if payload_mass:
        from drake_control.robots.models import add_payload

        add_payload(plant, instance, payload_mass)
    add_wall(plant, wall if wall is not None else WallConfig())
    plant.Finalize()
    return plant, instance


def run_loop(diagram, plant, instance, q0, duration: float):
    """Runs `diagram` from rest at q0.

    Returns ((wall, cpu) seconds of AdvanceTo, final [q; v], the context)."""
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, instance, q0)
    plant.SetVelocities(plant_context, instance, np.zeros(len(q0)))
    simulator.Initialize()
    cpu = time.process_time()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    elapsed = time.perf_counter() - start
    cpu = time.process_time() - cpu
    return (elapsed, cpu), plant.GetPositionsAndVelocities(plant_context, instance).copy(), context


def fast_simulate(scenario, progress=None, progress_interval: float = 1.0):
    """Runs the library's simulate() and returns (wall, cpu) seconds: its own
    wall_time_s (AdvanceTo only) and the process CPU time of the call.

    The post-processing into a Result (make_result) is skipped: it is not part
    of the simulation and is timed separately."""
    captured = {}

    def skip_result(_scenario, _context, wall_time):
        captured["wall_time"] = wall_time

    cpu = time.process_time()
    start = time.perf_counter()
    with mock.patch.object(simulation_module, "make_result", skip_result):
        simulate(scenario, progress=progress, progress_interval=progress_interval)
    wall = captured.get("wall_time", time.perf_counter() - start)
    return wall, time.process_time() - cpu


def simulate_timing_make_result(scenario, repeats: int):
    """Runs the library's simulate() and times its post-processing, make_result.

    Returns the Result, the wall time of the simulate() call, that of its
    make_result and the median of `repeats` further make_result calls on the
    same final context (the first call also pays one-time imports)."""
    calls, make_result = [], simulation_module.make_result

    def timed(*args):
        start = time.perf_counter()
        result = make_result(*args)
        calls.append((time.perf_counter() - start, args))
        return result

    start = time.perf_counter()
    with mock.patch.object(simulation_module, "make_result", timed):
        result = simulate(scenario)
    call = time.perf_counter() - start
    first, args = calls[0]
    again = []
    for _ in range(repeats):
        start = time.perf_counter()
        make_result(*args)
        again.append(time.perf_counter() - start)
    return result, call, first, median(again)


def output_port_actuation(system):
    for name in ("actuation", "control"):
        if system.HasOutputPort(name):
            return system.GetOutputPort(name)
    raise RuntimeError(f"{system.get_name()} has no actuation output")


def fix_inputs(system, context, values: dict[str, np.ndarray]):
    for name, value in values.items():
        if system.HasInputPort(name):
            system.GetInputPort(name).FixValue(context, value)


def actuation_on(system, values: dict[str, np.ndarray]) -> np.ndarray:
    context = system.CreateDefaultContext()
    fix_inputs(system, context, values)
    return np.array(output_port_actuation(system).Eval(context))


def us_per_eval(
    system, values: dict[str, np.ndarray], calls: int, batches: int = 5, output: str | None = None
) -> float:
    """The time of one evaluation [us] of the actuation (or of the output named
    `output`) on fixed inputs, with caching disabled so that every Eval
    recomputes: the best of `batches` batches of `calls` (as timeit does:
    other load on the machine only adds time)."""
    context = system.CreateDefaultContext()
    fix_inputs(system, context, values)
    context.DisableCaching()
    port = output_port_actuation(system) if output is None else system.GetOutputPort(output)
    port.Eval(context)
    per_call = []
    for _ in range(batches):
        start = time.perf_counter()
        for _ in range(calls):
            port.Eval(context)
        per_call.append((time.perf_counter() - start) / calls * 1e6)
    return min(per_call)


def rss_kib() -> float:
    """Current resident set size [KiB]."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1024


def live_python_systems() -> int:
    return sum(1 for o in gc.get_objects() if isinstance(o, LeafSystem))


# --------------------------------------------------------------------------
# Profile: where the library's Python time goes (cProfile)


def _library_functions() -> dict[tuple[str, int], str]:
    """(file, first line) -> qualified name of every function and method of drake_control."""
    names = {}
    for module_name, module in list(sys.modules.items()):
        if module is None or not (
            module_name == "drake_control" or module_name.startswith("drake_control.")
        ):
            continue
        for value in vars(module).values():
            members = vars(value).values() if inspect.isclass(value) else [value]
            for member in members:
                code = getattr(member, "__code__", None)
                if code is not None and code.co_filename == getattr(module, "__file__", None):
                    names[(code.co_filename, code.co_firstlineno)] = member.__qualname__
    return names


_DRIVERS = re.compile(r"\b(AdvanceTo|Initialize)\b")
"""The Simulator calls that run the whole loop (not charged to their caller)."""


def breakdown(scenario_config, steps: int, loop_seconds: float, top: int = 10) -> dict:
    """Runs `scenario_config` once under cProfile; returns where the library's
    Python time goes, per simulation step. A function's time is its own plus
    that of the C++ (pydrake) calls it makes directly, without the Python
    callbacks those trigger (each counted where it is defined)."""
    scenario = build_scenario(scenario_config)
    profiler = cProfile.Profile()
    profiler.enable()
    wall, _ = fast_simulate(scenario)
    profiler.disable()
    names = _library_functions()
    own: dict[str, float] = collections.defaultdict(float)
    calls: collections.Counter = collections.Counter()
    for key, (_, count, tottime, _, callers) in pstats.Stats(profiler).stats.items():
        filename, line, function = key
        label = names.get((filename, line))
        if label is not None:
            own[label] += tottime
            calls[label] += count
        elif filename == "~" and not _DRIVERS.search(function):
            # A built-in (C++ or C): charge its callers in the library. The
            # Simulator's own stepping is the plant's time, not theirs.
            for (caller_file, caller_line, _), edge in callers.items():
                caller = names.get((caller_file, caller_line))
                if caller is not None:
                    own[caller] += edge[2]
    python = sum(own.values())
    rows = sorted(own.items(), key=lambda kv: -kv[1])
    return {
        "instrumented_wall_s": wall,
        "uninstrumented_wall_s": loop_seconds,
        "python_s": python,
        "python_share": python / wall,
        "python_us_per_step": python / steps * 1e6,
        "wrapped_calls_per_step": sum(calls.values()) / steps,
        "top": [
            {
                "function": label,
                "calls_per_step": calls[label] / steps,
                "us_per_step": seconds / steps * 1e6,
                "share_of_loop": seconds / wall,
            }
            for label, seconds in rows[:top]
        ],
    }


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {
        "nproc": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu": cpu,
        "python": platform.python_version(),
        "drake": importlib.metadata.version("drake"),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "library_commit": commit,
        "load_average_start": list(os.getloadavg()),
    }


def _check_finite(value, path="results"):
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{path}.{k}")
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_finite(v, f"{path}[{i}]")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{path} is not finite: {value}")
