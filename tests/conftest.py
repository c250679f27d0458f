"""Shared fixtures: the robots, the controller models (built once per session),
scenario runs (each once per session) and the helpers of the closed-loop tests."""

import functools

import numpy as np
import pytest

from drake_control import ROBOTS, load_scenario, make_controller_model, simulate


@functools.cache
def _controller_model(robot: str, payload_mass: float = 0.0):
    return make_controller_model(robot, payload_mass=payload_mass)


@pytest.fixture(name="controller_model", scope="session")
def _controller_model_fixture():
    """controller_model(robot, payload_mass=0.0): the controller's model, one per session."""
    return _controller_model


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


def _settle_from_offset(controller: str, robot: str, omega: float, offset):
    return simulate(
        load_scenario(
            controller,
            robot=robot,
            reference="hold",
            duration=1.0,
            kp=omega**2,
            kd=2 * omega,
            initial_offset=offset,
        )
    )


@pytest.fixture(scope="session")
def settle_from_offset():
    """settle_from_offset(controller, robot, omega, offset): `controller`'s scenario
    holding its start pose for 1 s from rest `offset` (rad per joint) away, with
    critical gains kp = w^2, kd = 2 w."""
    return _settle_from_offset


def _critically_damped(e0, omega: float, t: np.ndarray) -> np.ndarray:
    t = np.asarray(t)[:, None]
    return np.asarray(e0) * (1 + omega * t) * np.exp(-omega * t)


@pytest.fixture(name="critically_damped", scope="session")
def _critically_damped_fixture():
    """critically_damped(e0, omega, t): e0 (1 + w t) exp(-w t), the solution of
    e'' + 2 w e' + w^2 e = 0 from rest at e0, at the times `t` (one row per time)."""
    return _critically_damped


def _sequential_ik(task, x_r, q_start):
    out, q = np.full((len(x_r), q_start.size), np.nan), q_start
    for k, target in enumerate(x_r):
        try:
            q = out[k] = task.solve_ik(target, q, tolerance=1e-10)
        except ValueError:
            pass
    return out


@pytest.fixture(scope="session")
def sequential_ik():
    """sequential_ik(task, x_r, q_start): `solve_ik` of each pose of a path from the
    previous solution (NaN where there is none), the reference of the batch IK."""
    return _sequential_ik
