"""Shared fixtures: the controller models are built once per test session."""

import functools

import pytest

from drake_control import ROBOTS, make_controller_model


@functools.cache
def controller_model(robot: str, payload_mass: float = 0.0):
    return make_controller_model(robot, payload_mass=payload_mass)


@pytest.fixture(params=ROBOTS)
def robot(request) -> str:
    return request.param
