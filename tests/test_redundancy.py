"""Redundant arms (n = 7 joints for m = 6 task axes): the null-space posture of
7.27, 7.40 and the force laws (ours, beyond the chapter), on the Franka
Panda and the UFactory xArm7 of example-robot-data."""

import numpy as np
import pytest
from arms import REDUNDANT, run_redundant
from pydrake.systems.controllers import InverseDynamicsController

from drake_control import (
    InverseJacobianController,
    TaskInverseDynamicsController,
    TaskSpace,
    build_scenario,
    load_scenario,
)
from drake_control.analysis.linearize import linearize
from drake_control.controllers.null_space import null_space_projector
from drake_control.errors import InputError
from drake_control.robots.robot_file import RobotOptions
from drake_control.scenarios.config import PostureConfig
from drake_control.scenarios.results import CHATTER_TOLERANCE


@pytest.fixture(scope="module")
def panda():
    """The Panda's scenario (controller model, task space, home) for oracle tests."""
    return build_scenario(load_scenario("task-inverse-dynamics", **REDUNDANT["panda"]))


def _random_state(scenario, seed):
    rng = np.random.default_rng(seed)
    q = scenario.q0 + rng.uniform(-0.3, 0.3, scenario.q0.size)
    return q, rng.uniform(-1.0, 1.0, q.size)


def _model_terms(model, q, v):
    """B(q), J(q), Jdot q' and x(q) of the model, computed here from Drake."""
    context = model.CreateDefaultContext()
    model.SetPositions(context, q)
    model.SetVelocities(context, v)
    return context, model.CalcMassMatrix(context)


def _actuation(controller, **inputs):
    context = controller.CreateDefaultContext()
    for name, value in inputs.items():
        getattr(controller, f"get_input_port_{name}")().FixValue(context, value)
    return controller.get_output_port_actuation().Eval(context)


# -- The null space -----------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_the_dynamically_consistent_projector_is_idempotent_and_leaves_the_task_alone(panda, seed):
    q, v = _random_state(panda, seed)
    _, B = _model_terms(panda.controller_model, q, v)
    J = panda.task.pose_and_jacobian(q)[1]
    N = null_space_projector(J, B)
    np.testing.assert_allclose(N @ N, N, atol=1e-9 * np.abs(N).max())
    tau_0 = np.random.default_rng(seed).normal(size=q.size) * 10
    acceleration = J @ np.linalg.solve(B, N.T @ tau_0)
    assert np.linalg.norm(acceleration) <= 1e-9 * np.linalg.norm(J) * np.linalg.norm(
        np.linalg.solve(B, tau_0)
    )


@pytest.mark.parametrize("seed", range(3))
def test_task_inverse_dynamics_on_a_redundant_arm_equals_its_formula(panda, seed):
    """u = B^ (J# (x''_cmd - Jdot q') + N y_0) + n^: J# and N written out here,
    B^ y + n^ from Drake's own InverseDynamicsController."""
    q, v = _random_state(panda, seed)
    model, task = panda.controller_model, panda.task
    context, B = _model_terms(model, q, v)
    rng = np.random.default_rng(seed + 10)
    x_r = task.pose_and_jacobian(q)[0] + rng.uniform(-0.05, 0.05, 6)
    xd_r, xdd_r, target = rng.normal(size=6), rng.normal(size=6), q + rng.normal(size=7) * 0.1
    kp, kd, kp0, kd0 = 400.0, 40.0, 100.0, 20.0
    x, J, Jdot_v = task.kinematics(context)
    command = xdd_r + kd * (xd_r - J @ v) + kp * task.pose_error(x_r, x) - Jdot_v
    B_inv_Jt = np.linalg.solve(B, J.T)
    J_sharp = B_inv_Jt @ np.linalg.inv(J @ B_inv_Jt)
    y = J_sharp @ command + (np.eye(7) - J_sharp @ J) @ (kp0 * (target - q) - kd0 * v)
    drake = InverseDynamicsController(model, np.zeros(7), np.zeros(7), np.zeros(7), True)
    drake_context = drake.CreateDefaultContext()
    drake.get_input_port_estimated_state().FixValue(drake_context, np.concatenate([q, v]))
    drake.get_input_port_desired_state().FixValue(drake_context, np.concatenate([q, v]))
    drake.get_input_port_desired_acceleration().FixValue(drake_context, y)
    controller = TaskInverseDynamicsController(
        task, kp, kd, posture_target=target, posture_kp=kp0, posture_kd=kd0
    )
    u = _actuation(
        controller,
        estimated_state=np.concatenate([q, v]),
        desired_pose=x_r,
        desired_velocity=xd_r,
        desired_acceleration=xdd_r,
    )
    expected = drake.get_output_port_control().Eval(drake_context)
    np.testing.assert_allclose(u, expected, rtol=1e-9, atol=1e-8 * np.abs(expected).max())


def test_the_posture_torque_makes_no_task_acceleration(panda):
    """Two postures, the same task inputs: the torques differ by N^T tau_0, which
    the arm's inertia turns into no task acceleration (J B^-1 du = 0)."""
    q, v = _random_state(panda, 3)
    _, B = _model_terms(panda.controller_model, q, v)
    J = panda.task.pose_and_jacobian(q)[1]
    inputs = dict(
        estimated_state=np.concatenate([q, v]),
        desired_pose=panda.task.pose_and_jacobian(q)[0],
        desired_velocity=np.zeros(6),
        desired_acceleration=np.zeros(6),
    )
    torques = [
        _actuation(
            TaskInverseDynamicsController(panda.task, 400.0, 40.0, posture_target=target),
            **inputs,
        )
        for target in (q + 0.3, q - 0.2)
    ]
    difference = np.linalg.solve(B, torques[0] - torques[1])
    assert np.linalg.norm(difference) > 1e-2, "the postures pull differently"
    assert np.linalg.norm(J @ difference) <= 1e-9 * np.linalg.norm(J) * np.linalg.norm(difference)


def test_inverse_jacobian_on_a_redundant_arm_adds_the_posture_in_the_null_space_of_j(panda):
    """7.27 for n > m: q~ = J^+ x~ + (I - J^+ J)(q_0 - q), u = Kp q~."""
    q, v = _random_state(panda, 4)
    task = panda.task
    x, J = task.pose_and_jacobian(q)
    x_r = x + np.array([0.02, -0.01, 0.03, 0.05, -0.02, 0.04])
    target = q + 0.1
    J_plus = np.linalg.pinv(J)
    expected_q = J_plus @ task.pose_error(x_r, x) + (np.eye(7) - J_plus @ J) @ (target - q)
    controller = InverseJacobianController(task, 50.0, posture_target=target)
    u = _actuation(controller, estimated_state=np.concatenate([q, v]), desired_pose=x_r)
    np.testing.assert_allclose(u, 50.0 * expected_q, rtol=1e-9, atol=1e-9)


# -- In closed loop ---------------------------------------------------------------------


def _redundant_arms(fast_arm="panda"):
    """Both arms, the second one in the slow suite."""
    return [
        arm if arm == fast_arm else pytest.param(arm, marks=pytest.mark.slow) for arm in REDUNDANT
    ]


@pytest.mark.parametrize("arm", _redundant_arms())
@pytest.mark.parametrize("reference", ["line", "circle"])
def test_task_inverse_dynamics_tracks_on_a_redundant_arm(arm, reference):
    result = run_redundant(arm, "task-inverse-dynamics", reference=reference)
    assert result.metrics["max_position_error_mm"] < 1.0, result.metrics
    assert result.metrics["max_orientation_error_deg"] < 0.1, result.metrics
    assert np.ptp(result.x_desired[:, 1]) + np.ptp(result.x_desired[:, 2]) > 0.1, "it moves"


@pytest.mark.parametrize("arm", _redundant_arms())
def test_a_there_and_back_line_returns_every_joint_to_its_start(arm):
    """No self-motion drift: the posture holds the null space."""
    result = run_redundant(arm, "task-inverse-dynamics", reference="line")
    assert np.abs(result.x_desired[-1] - result.x_desired[0]).max() < 1e-9, "back at home"
    assert np.abs(result.q[-1] - result.q[0]).max() < 0.01
    assert np.abs(result.q - result.q[0]).max() > 0.1, "the joints moved on the way"


@pytest.mark.slow
@pytest.mark.parametrize("arm", list(REDUNDANT))
def test_force_parallel_on_a_redundant_arm_presses_and_slides_without_chatter(arm):
    metrics = run_redundant(arm, "force-parallel").metrics
    assert abs(metrics["steady_contact_force_N"] - 10.0) < 0.1, metrics
    assert metrics["force_ripple_std_N"] < 0.05, metrics
    assert metrics["actuation_chatter_Nm"] < CHATTER_TOLERANCE, metrics
    assert metrics["max_tangential_error_mm"] < 3.0, metrics


@pytest.mark.slow
@pytest.mark.parametrize("arm", list(REDUNDANT))
def test_force_direct_on_a_redundant_arm_holds_its_force(arm):
    metrics = run_redundant(arm, "force-direct").metrics
    assert abs(metrics["steady_contact_force_N"] - 10.0) < 0.1, metrics


@pytest.mark.slow
def test_the_pandas_force_loop_is_stable_and_its_self_motion_is_named():
    """One self-motion (n - m = 1): one pair of eigenvalues in the null space,
    at the posture's predicted s^2 + K_d0 s + K_p0 (critically damped at half the
    task's 40 rad/s: a double root at -20 1/s). A double root splits under the
    contact's coupling, as the square root of it: measured -20.4 +- 3.2j 1/s,
    so the real part is held to 5 % and the split to a quarter of it."""
    lin = linearize(load_scenario("force-parallel", **REDUNDANT["panda"], duration=2.0))
    assert lin.spectral_radius < 1.0
    null_modes = [mode for mode in lin.modes() if mode.null_space]
    assert len(null_modes) == 1, [(m.eigenvalue, m.states) for m in lin.modes()]
    states = null_modes[0].states  # in the arm's joints: "joint 3 angle", "joint 5 speed"
    assert all(x.startswith("joint ") and x.endswith((" angle", " speed")) for x in states)
    (predicted,) = {p.eigenvalue for p in lin.predictions if p.source.startswith("null-space")}
    s, s_predicted = np.log(null_modes[0].eigenvalue) / lin.period, np.log(predicted) / lin.period
    assert s_predicted == pytest.approx(-20.0)
    assert abs(s.real - s_predicted.real) < 0.05 * abs(s_predicted), s
    assert abs(s.imag) < 0.25 * abs(s_predicted), s


# -- Bad input, one line each -------------------------------------------------------


@pytest.mark.parametrize(
    "posture, words",
    [
        (PostureConfig(target=[0.0] * 3), ["posture target must have 7 joint positions, got 3"]),
        (PostureConfig(kp=-1.0), ["posture.kp", ">= 0"]),
        (PostureConfig(kd=[1.0, -2.0]), ["posture.kd", ">= 0"]),
    ],
)
def test_a_bad_posture_is_one_line_naming_it(posture, words):
    with pytest.raises(InputError) as error:
        build_scenario(
            load_scenario("task-inverse-dynamics", **REDUNDANT["panda"], posture=posture)
        )
    message = str(error.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


@pytest.mark.parametrize(
    "axes, words",
    [
        (["x", "q"], ["unknown task axes ['q']", "valid axes: x, y, z, phi, theta, psi"]),
        (["x", "x", "z"], ["repeat a name"]),
    ],
)
def test_bad_task_axes_are_one_line_naming_them(axes, words):
    arm = dict(REDUNDANT["panda"])
    arm["robot_options"] = RobotOptions(
        locked_joints=arm["robot_options"].locked_joints, task_axes=axes
    )
    with pytest.raises(InputError) as error:
        build_scenario(load_scenario("task-inverse-dynamics", **arm))
    message = str(error.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


@pytest.mark.parametrize("law", [InverseJacobianController, TaskInverseDynamicsController])
def test_the_inverse_jacobian_laws_refuse_more_axes_than_joints(law, controller_model):
    task = TaskSpace(controller_model("planar2"), axes=("x", "z", "theta"))
    with pytest.raises(InputError) as error:
        law(task, 1.0, 1.0)
    message = str(error.value)
    assert "\n" not in message and "m = 3 axes for n = 2 joints" in message, message
