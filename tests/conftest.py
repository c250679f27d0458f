"""Shared fixtures: the controller models are built once per test session."""

import functools

import numpy as np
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


def settle_from_offset(controller: str, robot: str, omega: float, offset):
    """`controller`'s scenario holding its start pose for 1 s from rest `offset`
    (rad per joint) away, with critical gains kp = w^2, kd = 2 w."""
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


def critically_damped(e0, omega: float, t: np.ndarray) -> np.ndarray:
    """e(t) = e0 (1 + w t) exp(-w t), the solution of e'' + 2 w e' + w^2 e = 0
    from rest at e0, at the times `t` (one row per time)."""
    t = np.asarray(t)[:, None]
    return np.asarray(e0) * (1 + omega * t) * np.exp(-omega * t)


def sequential_ik(task, x_r, q_start):
    """The reference IK of a path: `solve_ik` of each pose from the previous
    solution (NaN where there is none)."""
    out, q = np.full((len(x_r), q_start.size), np.nan), q_start
    for k, target in enumerate(x_r):
        try:
            q = out[k] = task.solve_ik(target, q, tolerance=1e-10)
        except ValueError:
            pass
    return out
