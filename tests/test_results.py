"""make_result's q_desired in task and force scenarios: the inverse kinematics of
x_desired, checked against Drake's forward kinematics and the sequential solver."""

import numpy as np
import pytest

from drake_control import ROBOTS, TaskSpace, make_controller_model

RUNS = [
    ("task-inverse-jacobian", "line"),
    ("task-inverse-dynamics", "circle"),
    ("force-direct", "press"),
    ("force-parallel", "slide"),
]


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name, reference", RUNS, ids=[f"{n}-{r}" for n, r in RUNS])
def test_q_desired_is_the_ik_of_x_desired(scenario_run, sequential_ik, name, reference, robot):
    result = scenario_run(name, robot, reference=reference, duration=1.5)
    task = TaskSpace(make_controller_model(robot), "tool_tip", result.axes)
    # Drake's forward kinematics of q_desired reproduces x_desired at every sample.
    assert np.isfinite(result.q_desired).all()
    assert result.metrics["unreachable_reference_samples"] == 0
    plant = task.model
    context = plant.CreateDefaultContext()
    errors = []
    for q, x in zip(result.q_desired, result.x_desired, strict=True):
        plant.SetPositions(context, q)
        errors.append(np.abs(task.pose_error(x, task.pose(context))).max())
    assert max(errors) < 1e-9
    # The same solution as the sequential solver, from the same start.
    reference_q = sequential_ik(task, result.x_desired, result.q[0])
    np.testing.assert_allclose(result.q_desired, reference_q, rtol=0, atol=1e-9)
