"""Shared fixtures: the controller models are built once per test session."""

import functools

import pytest

from drake_control import ROBOTS, load_scenario, make_controller_model, simulate


@functools.cache
def controller_model(robot: str, payload_mass: float = 0.0):
    return make_controller_model(robot, payload_mass=payload_mass)


@pytest.fixture(params=ROBOTS)
def robot(request) -> str:
    return request.param


@pytest.fixture(scope="session")
def scenario_run():
    """simulate(load_scenario(name, robot=robot, **overrides)), each run once per session."""
    cache = {}

    def run(name, robot, **overrides):
        key = (name, robot, repr(sorted(overrides.items())))
        if key not in cache:
            cache[key] = simulate(load_scenario(name, robot=robot, **overrides))
        return cache[key]

    return run
