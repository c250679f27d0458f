#!/usr/bin/env python
"""Performance benchmark of drake_control: our Python controllers against their anchors.

One process, one command::

    python benchmarks/run.py            # full (a few minutes)
    python benchmarks/run.py --smoke    # short CI mode (< 60 s)
    python benchmarks/run.py --json out.json

Anchors are Drake's C++ controllers and the bare plant. Every comparison
runs its candidates side by side in this process, alternating (A B, B A, ...)
after one untimed warm-up each, and reports medians. Wall time is
``time.perf_counter`` around ``Simulator.AdvanceTo`` after ``Initialize``
(for scenarios: the library's own ``simulate()``, whose ``wall_time_s`` is
exactly that, with its post-processing into a Result skipped).

Sections:

joint
    JointPdController 7.4 vs PidController, JointPdGravityController 7.7 vs
    JointStiffnessController, JointInverseDynamicsController vs
    InverseDynamicsController: the same plant, gains, reference, 1 kHz. Each
    pair is first checked to give the same actuation on the same inputs and
    the same closed-loop trajectory. For information, three more anchors:
    the law from stateless C++ primitives, the leanest Python LeafSystem of
    the law, and Drake's controller followed by a Python pass-through (what
    one Python system in the loop costs by itself).
task / force
    Each task-space scenario and force-direct / force-parallel: microseconds
    per controller evaluation, the closed loop against the plant alone on the
    same scene, the real-time factor, the plant's share of the time, and an
    instrumented run that says which of the library's Python functions the
    rest goes to.
growth
    Wall time for 1, 4 and 16 simulated seconds (force-parallel pressing on
    the wall), and per-second chunks of the longest run.
memory
    Resident memory over 50 ``build_scenario`` + short ``simulate`` calls,
    growth per build in the first and second half.

The targets are checked here, in the printed output (PASS / FAIL per target
with its value) and the JSON, never by timed tests. The exit status is 0
unless a comparison turned out to be unfair (the pair's controllers differ)
or ``--strict`` is given and a target fails.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import datetime
import functools
import gc
import importlib.metadata
import inspect
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc
import types
import weakref
from pathlib import Path
from unittest import mock

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import JointIndex, MultibodyForces
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import (
    InverseDynamics,
    InverseDynamicsController,
    JointStiffnessController,
    PidController,
)
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    MatrixGain,
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

import drake_control
from drake_control import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
    TaskSpace,
    WallConfig,
    add_robot,
    add_wall,
    build_scenario,
    load_scenario,
    make_controller_model,
    simulate,
)
from drake_control import simulation as simulation_module
from drake_control.config import SCENARIOS
from drake_control.config import SECTIONS as CLI_SECTIONS
from drake_control.gains import joint_gains, unit_gains
from drake_control.robot_setups import ROBOT_SETUPS, joint_waypoint_trajectory
from drake_control.scenario import plant_config

ROBOT = "arm6"
TIME_STEP = 1e-3
JOINT_NATURAL_FREQUENCY = SCENARIOS["joint-pd"].natural_frequency
"""[rad/s], the joint scenarios' default."""
TASK_SCENARIOS = CLI_SECTIONS["task"]
FORCE_SCENARIOS = CLI_SECTIONS["force"]
SECTIONS = ("joint", "task", "force", "growth", "memory")

# Targets (the issue): limit, aim.
JOINT_RATIO_LIMIT, JOINT_RATIO_AIM = 1.15, 1.05
CONTACT_RTF_LIMIT, CONTACT_RTF_AIM = 3.0, 5.0
LINEARITY_LIMIT = 0.10
MEMORY_GROWTH_LIMIT_KIB = 32.0
"""Largest RSS growth per build [KiB] in the second half that counts as none
(allocator noise; a C++-only scene build settles below 2 KiB per build)."""
EQUIVALENCE_TOLERANCE = 1e-9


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
    memory_builds: int
    eval_calls: int
    """Evaluations per timing batch of the per-evaluation benchmark."""


FULL = Settings("full", 21, 5, 4.0, None, (1.0, 4.0, 16.0), 5, 50, 2000)
SMOKE = Settings("smoke", 2, 1, 0.5, 0.4, (0.2, 0.8, 3.2), 1, 10, 100)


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
):
    """The scenarios' scene: the discrete plant (SAP, hydroelastic) with arm6 and the wall."""
    plant, _ = AddMultibodyPlant(plant_config(time_step), builder)
    instance = add_robot(plant, ROBOT)
    if payload_mass:
        from drake_control.models import add_payload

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


def us_per_eval(system, values: dict[str, np.ndarray], calls: int, batches: int = 5) -> float:
    """The time of one actuation evaluation [us] on fixed inputs, with caching
    disabled so that every Eval recomputes: the best of `batches` batches of
    `calls` (as timeit does: other load on the machine only adds time)."""
    context = system.CreateDefaultContext()
    fix_inputs(system, context, values)
    context.DisableCaching()
    port = output_port_actuation(system)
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
# Instrumentation: exclusive time of every drake_control function


class Instrument:
    """Wraps every function and method defined in drake_control so that each
    call adds its exclusive time (its own, minus that of wrapped callees) to a
    table. Systems must be built inside the `with` block (their callbacks are
    bound at declaration). Time in C++ that a function triggers (port.Eval of
    an upstream C++ output, MultibodyPlant calls) counts as that function's.
    Closures returned by ``_make*`` factories (port callbacks, the simulation
    monitor) are wrapped too."""

    def __init__(self):
        self.exclusive: dict[str, float] = collections.defaultdict(float)
        self.calls: collections.Counter = collections.Counter()
        self._stack: list[float] = []
        self._patches: list[tuple[object, str, object]] = []
        self._wrappers: dict[int, object] = {}

    def _wrap(self, fn, label: str):
        exclusive, calls, stack, clock = self.exclusive, self.calls, self._stack, time.perf_counter
        factory = fn.__name__.startswith("_make")

        wrap_argument = self._wrap_argument

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            if any(type(a) is types.FunctionType for a in args):
                args = tuple(wrap_argument(a) for a in args)
            stack.append(0.0)
            start = clock()
            try:
                result = fn(*args, **kwargs)
            finally:
                elapsed = clock() - start
                inner = stack.pop()
                exclusive[label] += elapsed - inner
                calls[label] += 1
                if stack:
                    stack[-1] += elapsed
            if factory:
                result = self._wrap_returned(result, label)
            return result

        wrapper._instrumented = True
        return wrapper

    def _wrap_argument(self, value):
        """A closure of the library passed as an argument (e.g. the `compute` of
        check_finite) gets its own line, named by where it is defined."""
        if (
            type(value) is not types.FunctionType
            or getattr(value, "_instrumented", False)
            or not value.__module__.startswith("drake_control")
        ):
            return value
        return self._wrap(value, value.__qualname__.replace(".<locals>", ""))

    def _wrap_returned(self, result, label):
        def wrap_one(value):
            if inspect.isfunction(value):
                return self._wrap(value, value.__qualname__.replace(".<locals>", ""))
            return value

        if isinstance(result, tuple) and not hasattr(result, "_fields"):
            return tuple(wrap_one(v) for v in result)
        return wrap_one(result)

    def _wrapper_of(self, fn):
        key = id(fn)
        if key not in self._wrappers:
            self._wrappers[key] = self._wrap(fn, fn.__qualname__)
        return self._wrappers[key]

    def __enter__(self):
        modules = [
            m
            for name, m in sorted(sys.modules.items())
            if m is not None and (name == "drake_control" or name.startswith("drake_control."))
        ]
        classes = []
        for module in modules:
            for name, value in list(vars(module).items()):
                if inspect.isfunction(value) and value.__module__.startswith("drake_control"):
                    self._patches.append((module, name, value))
                    setattr(module, name, self._wrapper_of(value))
                elif (
                    inspect.isclass(value)
                    and value.__module__.startswith("drake_control")
                    and value not in classes
                ):
                    classes.append(value)
        for cls in classes:
            for name, value in list(vars(cls).items()):
                if inspect.isfunction(value) and not (
                    name.startswith("__") and name.endswith("__")
                ):
                    self._patches.append((cls, name, value))
                    setattr(cls, name, self._wrapper_of(value))
        self.calls.clear()
        self.exclusive.clear()
        return self

    def __exit__(self, *exc):
        for owner, name, value in reversed(self._patches):
            setattr(owner, name, value)
        self._patches.clear()
        return False

    def reset(self):
        self.calls.clear()
        self.exclusive.clear()

    @staticmethod
    def overhead_us(calls: int = 20000) -> float:
        """The cost of one wrapped call [us] (a wrapped no-op minus a bare one)."""
        probe = Instrument()

        def noop():
            return None

        wrapped = probe._wrap(noop, "noop")
        start = time.perf_counter()
        for _ in range(calls):
            noop()
        bare = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(calls):
            wrapped()
        return max(time.perf_counter() - start - bare, 0.0) / calls * 1e6


def breakdown(scenario_config, steps: int, loop_seconds: float, top: int = 10) -> dict:
    """Builds and runs `scenario_config` once under Instrument; returns where the
    library's Python time goes, per simulation step."""
    with Instrument() as instrument:
        scenario = build_scenario(scenario_config)
        instrument.reset()
        wall, _ = fast_simulate(scenario)
        exclusive = dict(instrument.exclusive)
        calls = dict(instrument.calls)
    python = sum(exclusive.values())
    rows = sorted(exclusive.items(), key=lambda kv: -kv[1])
    total_calls = sum(calls.values())
    return {
        "instrumented_wall_s": wall,
        "uninstrumented_wall_s": loop_seconds,
        "python_s": python,
        "python_share": python / wall,
        "python_us_per_step": python / steps * 1e6,
        "wrapped_calls_per_step": total_calls / steps,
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


# --------------------------------------------------------------------------
# Section: joint-space pairs


def _joint_damping(model) -> np.ndarray:
    damping = np.zeros(model.num_velocities())
    for i in range(model.num_joints()):
        joint = model.get_joint(JointIndex(i))
        if joint.num_velocities():
            start = joint.velocity_start()
            damping[start : start + joint.num_velocities()] = joint.default_damping_vector()
    return damping


def _primitive_pd(kp, kd, name: str):
    """u = [Kp Kd] (x_d - x): C++ primitives, no state (no PID integrator)."""
    n = kp.size
    K = np.hstack([np.diag(kp), np.diag(kd)])
    builder = DiagramBuilder()
    desired = builder.AddSystem(MatrixGain(K))
    estimated = builder.AddSystem(MatrixGain(-K))
    total = builder.AddSystem(Adder(2, n))
    builder.Connect(desired.get_output_port(), total.get_input_port(0))
    builder.Connect(estimated.get_output_port(), total.get_input_port(1))
    builder.ExportInput(estimated.get_input_port(), "estimated_state")
    builder.ExportInput(desired.get_input_port(), "desired_state")
    builder.ExportOutput(total.get_output_port(), "actuation")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def _primitive_inverse_dynamics(model, kp, kd, name: str):
    """u = ID(q, v, a_r + [Kp Kd](x_d - x)): C++ InverseDynamics and primitives, no state."""
    n = kp.size
    K = np.hstack([np.diag(kp), np.diag(kd)])
    builder = DiagramBuilder()
    desired = builder.AddSystem(MatrixGain(K))
    estimated = builder.AddSystem(MatrixGain(-K))
    y = builder.AddSystem(Adder(3, n))
    inverse_dynamics = builder.AddSystem(InverseDynamics(model))
    builder.Connect(desired.get_output_port(), y.get_input_port(0))
    builder.Connect(estimated.get_output_port(), y.get_input_port(1))
    builder.Connect(y.get_output_port(), inverse_dynamics.get_input_port_desired_acceleration())
    builder.ExportInput(estimated.get_input_port(), "estimated_state")
    builder.ConnectInput("estimated_state", inverse_dynamics.get_input_port_estimated_state())
    builder.ExportInput(desired.get_input_port(), "desired_state")
    builder.ExportInput(y.get_input_port(2), "desired_acceleration")
    tau = inverse_dynamics.get_output_port_generalized_force()
    B = model.MakeActuationMatrix()
    if not np.array_equal(B, np.eye(n)):
        to_actuation = builder.AddSystem(MatrixGain(B.T))
        builder.Connect(tau, to_actuation.get_input_port())
        tau = to_actuation.get_output_port()
    builder.ExportOutput(tau, "actuation")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


class _LeanJointController(LeafSystem):
    """The leanest Python LeafSystem of a joint law we could write (no validation,
    no abstraction, one Eval per input): the floor that any Python
    implementation pays for the pybind11 crossings. Assumes B = I."""

    def __init__(self, law: str, model, kp, kd):
        super().__init__()
        n = model.num_velocities()
        self._n, self._kp, self._kd = n, np.asarray(kp), np.asarray(kd)
        self._model = model
        self._context = model.CreateDefaultContext()
        self._forces = MultibodyForces(model)
        self._estimated = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * n)
        if law == "inverse-dynamics":
            self._acceleration = self.DeclareVectorInputPort("desired_acceleration", n)
        calc = {
            "pd-refvel": self._CalcPd,
            "pd-gravity": self._CalcPdGravity,
            "inverse-dynamics": self._CalcInverseDynamics,
        }[law]
        self.DeclareVectorOutputPort(
            "actuation", n, calc, prerequisites_of_calc={self.all_input_ports_ticket()}
        )

    def _CalcPd(self, context, output):
        x, x_r, n = self._estimated.Eval(context), self._desired.Eval(context), self._n
        output.SetFromVector(self._kp * (x_r[:n] - x[:n]) + self._kd * (x_r[n:] - x[n:]))

    def _CalcPdGravity(self, context, output):
        x, x_r, n = self._estimated.Eval(context), self._desired.Eval(context), self._n
        self._model.SetPositions(self._context, x[:n])
        g = self._model.CalcGravityGeneralizedForces(self._context)
        output.SetFromVector(self._kp * (x_r[:n] - x[:n]) - self._kd * x[n:] - g)

    def _CalcInverseDynamics(self, context, output):
        x, x_r, n = self._estimated.Eval(context), self._desired.Eval(context), self._n
        y = self._acceleration.Eval(context) + self._kp * (x_r[:n] - x[:n])
        y += self._kd * (x_r[n:] - x[n:])
        self._model.SetPositionsAndVelocities(self._context, x)
        self._model.CalcForceElementsContribution(self._context, self._forces)
        output.SetFromVector(self._model.CalcInverseDynamics(self._context, y, self._forces))


class _PythonPassThrough(LeafSystem):
    """u -> u in Python: behind Drake's controller it measures what one Python
    system in the loop costs by itself (one callback, one Eval, one SetFromVector).
    A Python controller that replaces a stateless C++ one cannot do better."""

    def __init__(self, n: int):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", n)
        self.DeclareVectorOutputPort(
            "actuation",
            n,
            self._CalcActuation,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _CalcActuation(self, context, output):
        output.SetFromVector(self._u.Eval(context))


def _joint_loop(
    controller, trajectory, zero_reference_velocity: bool, python_pass_through: bool = False
):
    """The closed loop of one joint controller: the scene, the reference, 1 kHz
    (optionally with a Python pass-through between the controller and the plant)."""
    builder = DiagramBuilder()
    plant, instance = add_scene(builder)
    n = plant.num_velocities(instance)
    if zero_reference_velocity:
        # [q_r; 0] for both candidates (7.7 and JointStiffnessController with v_d = 0).
        source = builder.AddSystem(TrajectorySource(trajectory))
        stack = builder.AddSystem(MatrixGain(np.vstack([np.eye(n), np.zeros((n, n))])))
        builder.Connect(source.get_output_port(), stack.get_input_port())
        desired_state = stack.get_output_port()
    else:
        source = builder.AddSystem(TrajectorySource(trajectory, output_derivative_order=1))
        desired_state = source.get_output_port()
    builder.AddSystem(controller)
    builder.Connect(
        plant.get_state_output_port(instance), controller.GetInputPort("estimated_state")
    )
    builder.Connect(desired_state, controller.GetInputPort("desired_state"))
    if controller.HasInputPort("desired_acceleration"):
        acceleration = builder.AddSystem(TrajectorySource(trajectory.MakeDerivative(2)))
        builder.Connect(
            acceleration.get_output_port(), controller.GetInputPort("desired_acceleration")
        )
    actuation = output_port_actuation(controller)
    if python_pass_through:
        pass_through = builder.AddSystem(_PythonPassThrough(n))
        builder.Connect(actuation, pass_through.get_input_port())
        actuation = pass_through.get_output_port()
    builder.Connect(actuation, plant.get_actuation_input_port(instance))
    return builder.Build(), plant, instance


def bench_joint(settings: Settings) -> dict:
    setup = ROBOT_SETUPS[ROBOT]
    model = make_controller_model(ROBOT)
    n = model.num_velocities()
    task = TaskSpace(model, axes=setup.axes)
    home = task.solve_ik(setup.home_pose, setup.ik_guess)
    trajectory = joint_waypoint_trajectory(ROBOT, home)
    kp, kd = joint_gains(model, home, JOINT_NATURAL_FREQUENCY, 1.0)
    kp_unit, kd_unit = unit_gains(n, JOINT_NATURAL_FREQUENCY, 1.0)
    damping = _joint_damping(model)
    zero = np.zeros(n)

    pairs = [
        dict(
            key="pd-refvel",
            law="7.4",
            ours=lambda: JointPdController(model, kp, kd, use_reference_velocity=True),
            ours_name="JointPdController(use_reference_velocity=True)",
            drake=lambda: PidController(kp, zero, kd),
            drake_name="PidController(kp, ki=0, kd)",
            primitive=lambda: _primitive_pd(kp, kd, "cpp_primitives_pd"),
            lean=lambda: _LeanJointController("pd-refvel", model, kp, kd),
            zero_reference_velocity=False,
            compared=(
                "u = Kp (q_r - q) + Kd (v_r - v): both get [q_r; v_r] of the arm6 waypoint "
                "spline and per-joint gains (12 rad/s, zeta 1). PidController carries its "
                "(unused, ki = 0) integrator as continuous state, so the simulator "
                "integrates it between plant steps."
            ),
        ),
        dict(
            key="pd-gravity",
            law="7.7",
            ours=lambda: JointPdGravityController(model, kp, kd),
            ours_name="JointPdGravityController",
            drake=lambda: JointStiffnessController(model, kp, kd + damping),
            drake_name="JointStiffnessController(kp, kd + joint damping)",
            primitive=None,
            lean=lambda: _LeanJointController("pd-gravity", model, kp, kd),
            zero_reference_velocity=True,
            compared=(
                "u = Kp (q_r - q) - Kd v + g(q): both get [q_r; 0]. JointStiffnessController "
                "also cancels the force elements (tau = -tau_g - tau_app + Kp e + Kd e'), "
                "i.e. it adds the joint damping D v; with its kd = Kd + D the laws are "
                "identical. Same model, same per-joint gains."
            ),
        ),
        dict(
            key="inverse-dynamics",
            law="7.14, 7.18",
            ours=lambda: JointInverseDynamicsController(model, kp_unit, kd_unit),
            ours_name="JointInverseDynamicsController",
            drake=lambda: InverseDynamicsController(
                model, kp_unit, zero, kd_unit, has_reference_acceleration=True
            ),
            drake_name="InverseDynamicsController(kp, ki=0, kd, reference acceleration)",
            primitive=lambda: _primitive_inverse_dynamics(
                model, kp_unit, kd_unit, "cpp_primitives_inverse_dynamics"
            ),
            lean=lambda: _LeanJointController("inverse-dynamics", model, kp_unit, kd_unit),
            zero_reference_velocity=False,
            compared=(
                "u = B(q) (a_r + Kp e + Kd e') + n(q, v), n with Coriolis, gravity and joint "
                "damping: both get [q_r; v_r] and a_r of the spline, kp = w^2, kd = 2 w. "
                "InverseDynamicsController holds a PidController (continuous integrator "
                "state, ki = 0)."
            ),
        ),
    ]

    rng = np.random.default_rng(0)
    steps = round(settings.joint_duration / TIME_STEP)
    lean = np.array_equal(model.MakeActuationMatrix(), np.eye(n))
    out = {}
    for pair in pairs:
        # 1. Fairness: the same actuation on the same inputs.
        difference = lean_difference = 0.0
        for t in np.linspace(0.5, 3.5, 5):
            q_r = trajectory.value(t).reshape(-1)
            v_r = zero if pair["zero_reference_velocity"] else trajectory.EvalDerivative(t, 1)
            inputs = {
                "estimated_state": np.concatenate(
                    [q_r + rng.uniform(-0.2, 0.2, n), rng.uniform(-1, 1, n)]
                ),
                "desired_state": np.concatenate([q_r, np.reshape(v_r, -1)]),
                "desired_acceleration": trajectory.EvalDerivative(t, 2).reshape(-1),
            }
            u_ours = actuation_on(pair["ours"](), inputs)
            u_drake = actuation_on(pair["drake"](), inputs)
            scale = max(1.0, float(np.abs(u_drake).max()))
            difference = max(difference, float(np.abs(u_ours - u_drake).max()) / scale)
            if lean:
                u_lean = actuation_on(pair["lean"](), inputs)
                lean_difference = max(
                    lean_difference, float(np.abs(u_lean - u_drake).max()) / scale
                )

        # 2. Per evaluation (fixed inputs, caching disabled).
        eval_us = {
            "ours": us_per_eval(pair["ours"](), inputs, settings.eval_calls),
            "drake": us_per_eval(pair["drake"](), inputs, settings.eval_calls),
        }

        # 3. Closed loops, alternating.
        loops = {
            "ours": _joint_loop(pair["ours"](), trajectory, pair["zero_reference_velocity"]),
            "drake": _joint_loop(pair["drake"](), trajectory, pair["zero_reference_velocity"]),
        }
        if pair["primitive"] is not None:
            loops["cpp_primitives"] = _joint_loop(
                pair["primitive"](), trajectory, pair["zero_reference_velocity"]
            )
            eval_us["cpp_primitives"] = us_per_eval(
                pair["primitive"](), inputs, settings.eval_calls
            )
        loops["drake_python_pass_through"] = _joint_loop(
            pair["drake"](), trajectory, pair["zero_reference_velocity"], python_pass_through=True
        )
        if lean:
            loops["python_lean"] = _joint_loop(
                pair["lean"](), trajectory, pair["zero_reference_velocity"]
            )
            eval_us["python_lean"] = us_per_eval(pair["lean"](), inputs, settings.eval_calls)
        finals = {}

        def runner(name, loops=loops, finals=finals):
            def run():
                diagram, plant, instance = loops[name]
                q0 = trajectory.value(0).reshape(-1)
                seconds, final, _ = run_loop(diagram, plant, instance, q0, settings.joint_duration)
                finals[name] = final
                return seconds

            return run

        times, cpu = alternate({name: runner(name) for name in loops}, settings.repeats)
        medians = {name: median(values) for name, values in times.items()}
        cpu_medians = {name: median(values) for name, values in cpu.items()}
        entry = {
            "law": pair["law"],
            "ours": pair["ours_name"],
            "drake": pair["drake_name"],
            "compared": pair["compared"],
            "max_relative_actuation_difference": difference,
            "closed_loop_final_state_difference": float(
                np.abs(finals["ours"] - finals["drake"]).max()
            ),
            "simulated_s": settings.joint_duration,
            "ours_s": times["ours"],
            "drake_s": times["drake"],
            "ours_median_s": medians["ours"],
            "drake_median_s": medians["drake"],
            "ratio": medians["ours"] / medians["drake"],
            "ratio_of_minimums": min(times["ours"]) / min(times["drake"]),
            "ours_cpu_median_s": cpu_medians["ours"],
            "drake_cpu_median_s": cpu_medians["drake"],
            "cpu_ratio": cpu_medians["ours"] / cpu_medians["drake"],
            "extra_us_per_step": (medians["ours"] - medians["drake"]) / steps * 1e6,
            "ours_spread": spread(times["ours"]),
            "drake_spread": spread(times["drake"]),
            "python_floor_median_s": medians["drake_python_pass_through"],
            "python_floor_ratio": medians["drake_python_pass_through"] / medians["drake"],
            "python_floor_us_per_step": (medians["drake_python_pass_through"] - medians["drake"])
            / steps
            * 1e6,
            "ours_us_per_eval": eval_us["ours"],
            "drake_us_per_eval": eval_us["drake"],
        }
        if "cpp_primitives" in medians:
            entry["cpp_primitives_median_s"] = medians["cpp_primitives"]
            entry["ratio_to_cpp_primitives"] = medians["ours"] / medians["cpp_primitives"]
            entry["cpp_primitives_us_per_eval"] = eval_us["cpp_primitives"]
        if "python_lean" in medians:
            entry["python_lean_median_s"] = medians["python_lean"]
            entry["python_lean_ratio"] = medians["python_lean"] / medians["drake"]
            entry["python_lean_us_per_eval"] = eval_us["python_lean"]
            entry["python_lean_actuation_difference"] = lean_difference
        out[pair["key"]] = entry
    return out


def print_joint(results: dict):
    print("\n== Joint space: our Python controllers vs Drake's C++ controllers (1 kHz, arm6)")
    print(
        f"{'pair':17} {'ours [s]':>8} {'C++ [s]':>8} {'ratio':>6} {'CPU ratio':>9} "
        f"{'+us/step':>8} {'noise':>5} {'us/eval ours':>12} {'C++':>5}  {'|du|/|u|':>8} "
        f"{'|dx| loop':>9}"
    )
    for key, r in results.items():
        print(
            f"{key:17} {r['ours_median_s']:8.4f} {r['drake_median_s']:8.4f} {r['ratio']:6.3f} "
            f"{r['cpu_ratio']:9.3f} {r['extra_us_per_step']:8.1f} "
            f"{100 * max(r['ours_spread'], r['drake_spread']):4.0f}% {r['ours_us_per_eval']:12.1f} "
            f"{r['drake_us_per_eval']:5.1f}  {r['max_relative_actuation_difference']:8.1e} "
            f"{r['closed_loop_final_state_difference']:9.1e}"
        )
    for key, r in results.items():
        print(f"  {key}: {r['ours']} vs {r['drake']}. {r['compared']}")
        if "ratio_to_cpp_primitives" in r:
            print(
                f"    (info) stateless C++ primitives of the same law: "
                f"{r['cpp_primitives_median_s']:.4f} s, ours / primitives = "
                f"{r['ratio_to_cpp_primitives']:.3f}, {r['cpp_primitives_us_per_eval']:.1f} "
                "us/eval"
            )
        print(
            f"    (info) one Python crossing: Drake's controller + a Python pass-through "
            f"LeafSystem: {r['python_floor_median_s']:.4f} s, ratio "
            f"{r['python_floor_ratio']:.3f} ({r['python_floor_us_per_step']:+.1f} us/step)"
        )
        if "python_lean_ratio" in r:
            print(
                f"    (info) leanest Python LeafSystem of the same law: "
                f"{r['python_lean_median_s']:.4f} s, lean / C++ = {r['python_lean_ratio']:.3f}, "
                f"{r['python_lean_us_per_eval']:.1f} us/eval"
            )
    print(
        "  ratio: of median wall times (the target); CPU ratio: of median process CPU times "
        "(less sensitive to other load); noise: interquartile range / median of the repeats "
        "(the larger of the two); |du|/|u|: largest actuation difference on the same "
        "inputs (5 input sets), relative; |dx| loop: final state difference of the two closed "
        "loops."
    )


# --------------------------------------------------------------------------
# Sections: task-space and force scenarios


def _replay_loop(scenario, actuation: np.ndarray, shift: int):
    """The scenario's scene alone, driven open loop by the recorded actuation, held
    over each step (step j applies logged sample j + shift); with a state logger."""
    config = scenario.config
    builder = DiagramBuilder()
    plant, instance = add_scene(builder, config.wall, config.payload_mass, config.time_step)
    samples = actuation[shift:]
    samples = np.vstack([samples, samples[-1:]])
    breaks = (np.arange(samples.shape[0] + 1) - 0.5) * config.time_step
    breaks[0] = -1.0
    table = np.hstack([samples.T, samples.T[:, -1:]])
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, table)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port(instance))
    state_port = plant.get_state_output_port(instance)
    logger = builder.AddSystem(VectorLogSink(state_port.size(), config.time_step))
    builder.Connect(state_port, logger.get_input_port())
    return builder.Build(), plant, instance, logger


def _replay_deviation(replay, scenario, result, duration) -> float:
    diagram, plant, instance, logger = replay
    _, _, context = run_loop(diagram, plant, instance, scenario.q0, duration)
    log = logger.FindLog(context)
    n = scenario.q0.size
    q = log.data().T[:, :n]
    k = min(q.shape[0], result.q.shape[0]) - 1  # the last sample's step is not logged
    return float(np.abs(q[:k] - result.q[:k]).max()) if k > 0 else float("nan")


def _controller_inputs(scenario) -> dict[str, np.ndarray]:
    """Representative inputs near the start pose: a small error, a small motion."""
    task, model = scenario.task, scenario.controller_model
    context = model.CreateDefaultContext()
    model.SetPositions(context, scenario.q0)
    x = task.pose(context)
    m, n = x.size, scenario.q0.size
    force = np.zeros(m)
    force[list(task.axes).index("x")] = 10.0
    return {
        "estimated_state": np.concatenate([scenario.q0, np.full(n, 0.05)]),
        "desired_pose": x + 0.01,
        "desired_velocity": np.full(m, 0.02),
        "desired_acceleration": np.full(m, 0.1),
        "measured_force": force,
    }


def bench_scenario(name: str, settings: Settings, **config_overrides) -> dict:
    overrides = {"robot": ROBOT, **config_overrides}
    if settings.scenario_duration is not None:
        overrides["duration"] = settings.scenario_duration
    config = load_scenario(name, **overrides)
    scenario = build_scenario(config)
    duration = config.duration
    steps = round(duration / config.time_step)

    # A full simulate(): the Result to replay, and the user-facing call time.
    start = time.perf_counter()
    result = simulate(scenario)
    simulate_call = time.perf_counter() - start

    # The plant alone: the recorded actuation, open loop. Choose the alignment of
    # the log with the steps that reproduces the closed loop (checked below).
    shift = min(
        (1, 0),
        key=lambda s: _replay_deviation(
            _replay_loop(scenario, result.actuation, s), scenario, result, min(0.05, duration)
        ),
    )
    replay = _replay_loop(scenario, result.actuation, shift)
    deviation = _replay_deviation(replay, scenario, result, duration)

    def run_replay():
        diagram, plant, instance, _ = replay
        return run_loop(diagram, plant, instance, scenario.q0, duration)[0]

    times, cpu = alternate(
        {"closed_loop": lambda: fast_simulate(scenario), "plant_alone": run_replay},
        settings.scenario_repeats,
    )
    closed, plant = median(times["closed_loop"]), median(times["plant_alone"])
    closed_cpu, plant_cpu = median(cpu["closed_loop"]), median(cpu["plant_alone"])
    inputs = _controller_inputs(scenario)
    eval_us = us_per_eval(scenario.controller, inputs, settings.eval_calls)
    return {
        "controller": type(scenario.controller).__name__,
        "simulated_s": duration,
        "steps": steps,
        "us_per_eval": eval_us,
        "closed_loop_s": times["closed_loop"],
        "plant_alone_s": times["plant_alone"],
        "closed_loop_median_s": closed,
        "plant_alone_median_s": plant,
        "ratio_to_plant": closed / plant,
        "real_time_factor": duration / closed,
        "plant_real_time_factor": duration / plant,
        "plant_share": plant / closed,
        "closed_loop_spread": spread(times["closed_loop"]),
        "plant_alone_spread": spread(times["plant_alone"]),
        "closed_loop_cpu_median_s": closed_cpu,
        "plant_alone_cpu_median_s": plant_cpu,
        "cpu_ratio_to_plant": closed_cpu / plant_cpu,
        "cpu_real_time_factor": duration / closed_cpu,
        "cpu_plant_share": plant_cpu / closed_cpu,
        "extra_us_per_step": (closed - plant) / steps * 1e6,
        "replay_max_position_deviation_rad": deviation,
        "replay_log_shift": shift,
        "simulate_call_s": simulate_call,
        "simulate_wall_time_s": result.metrics["wall_time_s"],
        "make_result_s": simulate_call - result.metrics["wall_time_s"],
        "contact_fraction": float(np.mean(np.linalg.norm(result.force_contact, axis=1) > 1e-6)),
        "breakdown": breakdown(config, steps, closed),
    }


def print_scenarios(title: str, results: dict, force: bool):
    print(f"\n== {title}")
    print(
        f"{'scenario':24} {'sim [s]':>7} {'loop [s]':>8} {'plant [s]':>9} {'loop/plant':>10} "
        f"{'RTF':>5} {'(CPU)':>5} {'plant RTF':>9} {'plant %':>7} {'us/eval':>7} {'+us/step':>8}"
    )
    for name, r in results.items():
        print(
            f"{name:24} {r['simulated_s']:7.2f} {r['closed_loop_median_s']:8.3f} "
            f"{r['plant_alone_median_s']:9.3f} {r['ratio_to_plant']:10.2f} "
            f"{r['real_time_factor']:5.2f} {r['cpu_real_time_factor']:5.2f} "
            f"{r['plant_real_time_factor']:9.2f} {100 * r['plant_share']:6.1f}% "
            f"{r['us_per_eval']:7.1f} {r['extra_us_per_step']:8.1f}"
        )
    print(
        "  loop: the scenario's diagram through simulate() (controller, references, sensor, "
        "loggers, monitor); plant: the same scene driven open loop by the loop's recorded "
        "actuation (replay deviation below); us/eval: one evaluation of the controller's "
        "actuation on fixed inputs."
    )
    for name, r in results.items():
        b = r["breakdown"]
        print(
            f"  {name}: replay max |dq| = {r['replay_max_position_deviation_rad']:.1e} rad, "
            f"contact in {100 * r['contact_fraction']:.0f}% of samples; simulate() call "
            f"{r['simulate_call_s']:.2f} s of which make_result {r['make_result_s']:.2f} s"
        )
        print(
            f"    instrumented: library Python {b['python_us_per_step']:.0f} us/step = "
            f"{100 * b['python_share']:.0f}% of the loop ({b['wrapped_calls_per_step']:.0f} "
            f"calls/step; instrumented loop {b['instrumented_wall_s']:.3f} s vs "
            f"{b['uninstrumented_wall_s']:.3f} s); top exclusive:"
        )
        for row in b["top"][: 8 if force else 5]:
            print(
                f"      {row['us_per_step']:7.1f} us/step {100 * row['share_of_loop']:5.1f}%  "
                f"{row['calls_per_step']:4.1f}x  {row['function']}"
            )


# --------------------------------------------------------------------------
# Section: growth in simulated time


GROWTH_SETTLE = 4.0
"""[s] of pressing before the growth timings start: the approach and the
force transient are over by then, so every timed second does the same work."""


def bench_growth(settings: Settings) -> dict:
    durations = settings.growth_durations
    longest = durations[-1]
    scenario = build_scenario(
        load_scenario(
            "force-parallel", robot=ROBOT, reference="press", duration=GROWTH_SETTLE + longest
        )
    )
    chunk = longest / 16
    chunks: list[list[float]] = []

    def runner(T):
        def run():
            """Presses for T s after GROWTH_SETTLE s; returns (wall, cpu) of those T s."""
            simulator = Simulator(scenario.diagram)
            context = simulator.get_mutable_context()
            plant_context = scenario.plant.GetMyMutableContextFromRoot(context)
            scenario.plant.SetPositions(plant_context, scenario.robot_instance, scenario.q0)
            simulator.Initialize()
            simulator.AdvanceTo(GROWTH_SETTLE)
            cpu, start = time.process_time(), time.perf_counter()
            marks = []
            for k in range(1, 17 if T == longest else 2):
                simulator.AdvanceTo(GROWTH_SETTLE + (k * chunk if T == longest else T))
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
        "scenario": (
            f"force-parallel, reference 'press', timed after {GROWTH_SETTLE:g} s of pressing "
            "(steady contact)"
        ),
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


# --------------------------------------------------------------------------
# Targets, machine, main


def evaluate_targets(results: dict) -> list[dict]:
    targets = []

    def add(name, value, limit, aim, passed, aim_met, unit=""):
        targets.append(
            dict(
                name=name,
                value=value,
                limit=limit,
                aim=aim,
                unit=unit,
                passed=bool(passed),
                aim_met=None if aim_met is None else bool(aim_met),
            )
        )

    for key, r in results.get("joint", {}).items():
        v = r["ratio"]
        add(
            f"joint {key}: ours / C++ time",
            v,
            f"<= {JOINT_RATIO_LIMIT}",
            f"<= {JOINT_RATIO_AIM}",
            v <= JOINT_RATIO_LIMIT,
            v <= JOINT_RATIO_AIM,
        )
    for name, r in results.get("force", {}).items():
        v = r["real_time_factor"]
        add(
            f"{name}: real-time factor",
            v,
            f">= {CONTACT_RTF_LIMIT}",
            f">= {CONTACT_RTF_AIM}",
            v >= CONTACT_RTF_LIMIT,
            v >= CONTACT_RTF_AIM,
            "x",
        )
    if "growth" in results:
        v = results["growth"]["nonlinearity"]
        add(
            "wall time linear in simulated time (cost per simulated s, trend over 16 s)",
            v,
            f"|.| <= {LINEARITY_LIMIT}",
            None,
            abs(v) <= LINEARITY_LIMIT,
            None,
        )
    if "memory" in results:
        v = results["memory"]["scenario_builds"]["rss_growth_second_half_kib_per_build"]
        add(
            f"no memory growth over {results['memory']['builds']} builds (RSS, second half)",
            v,
            f"<= {MEMORY_GROWTH_LIMIT_KIB:g} KiB/build",
            None,
            v <= MEMORY_GROWTH_LIMIT_KIB,
            None,
            " KiB/build",
        )
    return targets


def print_targets(targets: list[dict], mode: str):
    print("\n== Targets" + (" (smoke mode: too short to judge)" if mode == "smoke" else ""))
    for t in targets:
        aim = ""
        if t["aim"] is not None:
            aim = f"; aim {t['aim']}: {'met' if t['aim_met'] else 'missed'}"
        print(
            f"  [{'PASS' if t['passed'] else 'FAIL'}] {t['name']} = {t['value']:.3f}{t['unit']} "
            f"(target {t['limit']}{aim})"
        )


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="short CI mode (< 60 s)")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument(
        "--only", metavar="SECTION", nargs="+", choices=SECTIONS, help="run only these sections"
    )
    parser.add_argument("--repeats", type=int, help="timed runs per candidate")
    parser.add_argument("--strict", action="store_true", help="exit 1 if a target fails")
    args = parser.parse_args(argv)
    settings = SMOKE if args.smoke else FULL
    if args.repeats:
        settings = dataclasses.replace(settings, repeats=args.repeats)
    sections = args.only or SECTIONS

    started = time.perf_counter()
    info = machine()
    print(
        f"drake_control benchmark ({settings.mode}) {datetime.datetime.now():%Y-%m-%d %H:%M} | "
        f"{info['cpu']}, {info['nproc']} CPUs | Python {info['python']}, drake {info['drake']} "
        f"| load {info['load_average_start'][0]:.2f} | drake_control {info['library_commit']}"
    )
    results: dict = {}
    if "joint" in sections:
        results["joint"] = bench_joint(settings)
        print_joint(results["joint"])
    if "task" in sections:
        results["task"] = {name: bench_scenario(name, settings) for name in TASK_SCENARIOS}
        print_scenarios("Task space: closed loop vs the plant alone", results["task"], False)
    if "force" in sections:
        results["force"] = {name: bench_scenario(name, settings) for name in FORCE_SCENARIOS}
        print_scenarios("Force control (contact)", results["force"], True)
        if settings.mode == "full":
            # For information (not a target): the same scenario at 500 Hz, the
            # control rate of UR-class arms such as arm6.
            results["force_500_hz"] = {
                "force-parallel, time_step 2 ms": bench_scenario(
                    "force-parallel", settings, time_step=2e-3
                )
            }
            print_scenarios("Force control at 500 Hz (information)", results["force_500_hz"], True)
    if "growth" in sections:
        results["growth"] = bench_growth(settings)
        print_growth(results["growth"])
    if "memory" in sections:
        results["memory"] = bench_memory(settings)
        print_memory(results["memory"])

    targets = evaluate_targets(results)
    print_targets(targets, settings.mode)
    info["load_average_end"] = list(os.getloadavg())
    info["benchmark_s"] = time.perf_counter() - started
    unfair = [
        key
        for key, r in results.get("joint", {}).items()
        if r["max_relative_actuation_difference"] > EQUIVALENCE_TOLERANCE
    ]
    print(
        f"\n{settings.mode} benchmark took {info['benchmark_s']:.0f} s; load average "
        f"{info['load_average_start'][0]:.2f} -> {info['load_average_end'][0]:.2f} "
        f"({info['nproc']} CPUs; other work on the machine makes the numbers noisy)"
    )
    document = {
        "meta": {
            "date": datetime.datetime.now().isoformat(timespec="seconds"),
            "mode": settings.mode,
            "settings": dataclasses.asdict(settings),
            "machine": info,
            "instrumentation_overhead_us_per_call": Instrument.overhead_us(),
            "drake_control": str(Path(drake_control.__file__).resolve().parent),
        },
        "results": results,
        "targets": targets,
        "unfair_comparisons": unfair,
    }
    _check_finite(document)
    if args.json:
        Path(args.json).write_text(json.dumps(document, indent=1) + "\n")
        print(f"wrote {args.json}")
    if unfair:
        print(
            f"error: the controllers of {', '.join(unfair)} do not give the same actuation "
            "on the same inputs; the comparison is not fair",
            file=sys.stderr,
        )
        return 1
    if args.strict and not all(t["passed"] for t in targets):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
