"""Contracts over the registry of every controller: ports, sizes, determinism, caching."""

import numpy as np
import pytest

from drake_control import ROBOTS, build_scenario, load_scenario, scenario_names, simulate
from drake_control.scenario import CONTROLLERS

CASES = [(name, robot) for name in scenario_names() for robot in ROBOTS]


def _expected_inputs(name, n, m):
    family = CONTROLLERS[name].family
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


@pytest.mark.parametrize("name, robot", CASES)
def test_two_runs_are_identical(name, robot):
    _assert_identical(_run(name, robot), _run(name, robot))


@pytest.mark.parametrize("name, robot", CASES)
def test_caching_disabled_gives_the_same_result(name, robot):
    # 50 steps: every cache entry is used many times (and it is slow uncached).
    _assert_identical(_run(name, robot, 0.05), _run(name, robot, 0.05, disable_caching=True))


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
