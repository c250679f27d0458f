"""Contracts over the registry of every controller: ports, sizes, determinism (asserted
here, once for the package), caching."""

import dataclasses

import numpy as np
import pytest

from drake_control import (
    ROBOTS,
    WallConfig,
    build_scenario,
    load_scenario,
    scenario_names,
    simulate,
)
from drake_control.scenarios.registry import SCENARIOS

CASES = [(name, robot) for name in scenario_names() for robot in ROBOTS]


def _expected_inputs(name, n, m):
    family = SCENARIOS[name].family
    ports = {"estimated_state": 2 * n}
    if family == "joint":
        ports["desired_state"] = 2 * n
        if name == "joint-inverse-dynamics":
            ports["desired_acceleration"] = n
    else:
        ports["desired_pose"] = m
        if name in ("task-inverse-dynamics", "force-direct", "force-parallel"):
            ports["desired_velocity"] = m
            ports["desired_acceleration"] = m
        if family == "force":
            ports["measured_force"] = m
    return ports


@pytest.mark.parametrize("name, robot", CASES)
def test_ports_names_and_sizes(name, robot):
    scenario = build_scenario(load_scenario(name, robot=robot, duration=0.1))
    controller = scenario.controller
    n, m = scenario.controller_model.num_velocities(), scenario.task.num_axes
    inputs = {
        controller.get_input_port(i).get_name(): controller.get_input_port(i).size()
        for i in range(controller.num_input_ports())
    }
    assert inputs == _expected_inputs(name, n, m)
    assert controller.num_output_ports() == 1
    assert controller.get_output_port(0).get_name() == "actuation"
    assert controller.get_output_port_actuation().size() == n
    for port_name in inputs:
        accessor = getattr(controller, f"get_input_port_{port_name}")
        assert accessor().get_name() == port_name


def _run(name, robot, duration=0.15, **kwargs):
    return simulate(load_scenario(name, robot=robot, duration=duration), **kwargs)


def _assert_identical(a, b):
    for key, value in a.signals().items():
        assert np.array_equal(value, b.signals()[key]), key


MOVING = {"joint": 0.1, "task": 0.1, "force": 0.3}
"""[s] of each family's run: the joint and task laws settle from `START_OFFSET`
(their references move only from 0.5 s); the force tool presses the wall of
`NEAR` (by 0.3 s about 3 N, in contact over a third of the run)."""
START_OFFSET = 0.05
"""[rad] added to every joint of the start: the law moves the arm from t = 0."""
NEAR = WallConfig(offset=-0.024)
"""The wall 1 mm before the tool's start: contact at about 0.2 s."""


NOISE = dict(sensor_noise=0.2, seed=7)
"""A noisy wrist sensor with its seed: determinism includes the seeded noise."""


def _moving_run(controller_model, name, robot, noisy=False, **kwargs):
    """A run in which the arm moves from its first step and, in force scenarios,
    presses the wall (asserted), its sensor `noisy` if asked; short, because a run
    without caching is slow."""
    family = SCENARIOS[name].family
    noise = NOISE if noisy and family == "force" else {}
    config = load_scenario(name, robot=robot, duration=MOVING[family], **noise)
    if family == "force":
        config = dataclasses.replace(config, wall=NEAR)
    else:
        n = controller_model(robot).num_positions()
        motion = dataclasses.replace(config.motion, initial_offset=[START_OFFSET] * n)
        config = dataclasses.replace(config, motion=motion)
    result = simulate(config, **kwargs)
    moved = np.abs(result.x - result.x[0]).max()
    assert moved > 1e-3, f"{name} on {robot} moved only {moved:.2e}"
    if family == "force":
        assert result.metrics["contact_fraction"] > 0.1, "the tool must press the wall"
        assert result.force_contact[-1, 0] > 1.0
    return result


@pytest.mark.parametrize("name, robot", CASES)
def test_two_runs_are_identical(name, robot, controller_model):
    """The same config (and seed) gives bitwise the same run: every scenario, the
    force scenarios with a noisy sensor."""
    first = _moving_run(controller_model, name, robot, noisy=True)
    _assert_identical(first, _moving_run(controller_model, name, robot, noisy=True))


@pytest.mark.parametrize(
    "name, robot",
    [
        pytest.param(
            *case, marks=[pytest.mark.slow] if SCENARIOS[case[0]].family == "force" else []
        )
        for case in CASES
        # An uncached contact run is slow (about 10 s): force-parallel has every
        # system of force-direct (and the pose trajectory), on either robot the
        # same, so the force family is checked there, on arm6.
        if SCENARIOS[case[0]].family != "force" or case == ("force-parallel", "arm6")
    ],
)
def test_caching_disabled_gives_the_same_result(name, robot, controller_model):
    uncached = _moving_run(controller_model, name, robot, disable_caching=True)
    _assert_identical(_moving_run(controller_model, name, robot), uncached)


@pytest.mark.parametrize("name, robot", CASES)
def test_result_arrays_have_the_documented_shapes(name, robot):
    result = _run(name, robot)
    scenario = build_scenario(load_scenario(name, robot=robot))
    n, m, T = scenario.q0.size, scenario.task.num_axes, result.t.size
    shapes = {
        "q": (T, n),
        "v": (T, n),
        "q_desired": (T, n),
        "x": (T, m),
        "x_desired": (T, m),
        "force_measured": (T, m),
        "force_desired": (T, m),
        "force_contact": (T, 3),
        "actuation": (T, n),
    }
    for key, shape in shapes.items():
        assert getattr(result, key).shape == shape, key
        assert np.all(np.isfinite(getattr(result, key))), key
    assert result.t[0] == 0 and result.t[-1] == pytest.approx(0.15)


@pytest.mark.parametrize("name", ["task-inverse-dynamics", "force-direct", "force-parallel"])
def test_a_plain_simulator_of_the_diagram_is_the_scenario(name):
    """The built diagram is self-contained (its start state is in the default
    context): Simulator(diagram).AdvanceTo(T) ends in exactly the state that
    simulate() ends in."""
    from pydrake.systems.analysis import Simulator

    config = load_scenario(name, robot="planar2", duration=1.5)
    scenario = build_scenario(config)
    result = simulate(scenario)
    simulator = Simulator(scenario.diagram)
    simulator.AdvanceTo(config.duration)
    context = simulator.get_context()
    plant_context = scenario.plant.GetMyContextFromRoot(context)
    n = scenario.q0.size
    state = scenario.plant.GetPositionsAndVelocities(plant_context, scenario.robot_instance)
    assert np.array_equal(state[:n], result.q[-1]) and np.array_equal(state[n:], result.v[-1])
    logged = scenario.loggers["state"].FindLog(context).data().T
    assert np.array_equal(logged[:, :n], result.q)


@pytest.mark.parametrize("name", scenario_names())
def test_every_metric_is_documented(name):
    from drake_control.scenarios.results import METRICS

    result = simulate(load_scenario(name, robot="planar2", duration=0.1))
    assert set(result.metrics) <= set(METRICS), set(result.metrics) - set(METRICS)
