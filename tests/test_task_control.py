"""Task-space control, chapter 7.2: formulas, oracles and the chapter's claims in closed loop."""

import numpy as np
import pytest
from pydrake.systems.controllers import InverseDynamicsController

from drake_control import (
    AngleSingularityError,
    InverseJacobianController,
    TaskInverseDynamicsController,
    TaskPdGravityController,
    TaskSpace,
    TransposedJacobianController,
    build_scenario,
    joint_gains,
    load_scenario,
    simulate,
)
from drake_control.references.trajectories import TaskTrajectorySource, task_reference_source
from drake_control.robots.setups import ROBOT_SETUPS


@pytest.fixture
def task_of(controller_model):
    """task_of(robot): the TaskSpace of `robot`'s task axes on its controller model."""
    return lambda robot: TaskSpace(controller_model(robot), axes=ROBOT_SETUPS[robot].axes)


def _state_near_home(task, robot, seed):
    setup = ROBOT_SETUPS[robot]
    q_home = task.solve_ik(setup.home_pose, setup.ik_guess)
    rng = np.random.default_rng(seed)
    q = q_home + rng.uniform(-0.2, 0.2, q_home.size)
    v = rng.uniform(-1, 1, q_home.size)
    x_r = np.array(setup.home_pose) + rng.uniform(-0.05, 0.05, task.num_axes)
    return task, q, v, x_r


def _kinematics(task, q, v):
    context = task.model.CreateDefaultContext()
    task.model.SetPositions(context, q)
    task.model.SetVelocities(context, v)
    return context, task.pose(context), task.jacobian(context), task.bias_acceleration(context)


def _fix(controller, context, **values):
    for name, value in values.items():
        getattr(controller, f"get_input_port_{name}")().FixValue(context, value)


def _actuation(controller, **values):
    context = controller.CreateDefaultContext()
    _fix(controller, context, **values)
    return controller.get_output_port_actuation().Eval(context)


@pytest.mark.parametrize("seed", range(3))
def test_laws_equal_their_formulas(robot, seed, task_of):
    task, q, v, x_r = _state_near_home(task_of(robot), robot, seed)
    model = task.model
    context, x, J, _ = _kinematics(task, q, v)
    g = -model.CalcGravityGeneralizedForces(context)
    m, n = task.num_axes, q.size
    kp, kd = np.linspace(100, 300, m), np.linspace(5, 20, m)
    error = task.pose_error(x_r, x)
    state = np.concatenate([q, v])
    cases = [
        (TransposedJacobianController(task, kp), J.T @ (kp * error)),
        (TransposedJacobianController(task, kp, kd), J.T @ (kp * error - kd * (J @ v))),
        (TaskPdGravityController(task, kp, kd), J.T @ (kp * error - kd * (J @ v)) + g),
    ]
    kp_joint = np.linspace(50, 150, n)
    cases.append((InverseJacobianController(task, kp_joint), kp_joint * np.linalg.solve(J, error)))
    for controller, expected in cases:
        u = _actuation(controller, estimated_state=state, desired_pose=x_r)
        np.testing.assert_allclose(u, expected, rtol=1e-10, atol=1e-9, err_msg=type(controller))


@pytest.mark.parametrize("use_measured_force", [False, True])
def test_task_inverse_dynamics_equals_drake_inverse_dynamics_of_its_y(
    robot, use_measured_force, task_of
):
    """u = B^ y + n^ (+ J^T f), y = J^-1 (x''_r + Kd x~' + Kp x~ - Jdot q') (7.40 corrected)."""
    task, q, v, x_r = _state_near_home(task_of(robot), robot, 11)
    model = task.model
    m, n = task.num_axes, q.size
    rng = np.random.default_rng(5)
    xd_r, xdd_r, f = rng.normal(size=m), rng.normal(size=m), rng.normal(size=m) * 10
    kp, kd = 400.0, 40.0
    _, x, J, Jdot_v = _kinematics(task, q, v)
    y = np.linalg.solve(J, xdd_r + kd * (xd_r - J @ v) + kp * task.pose_error(x_r, x) - Jdot_v)
    drake = InverseDynamicsController(model, np.zeros(n), np.zeros(n), np.zeros(n), True)
    drake_context = drake.CreateDefaultContext()
    drake.get_input_port_estimated_state().FixValue(drake_context, np.concatenate([q, v]))
    drake.get_input_port_desired_state().FixValue(drake_context, np.concatenate([q, v]))
    drake.get_input_port_desired_acceleration().FixValue(drake_context, y)
    expected = drake.get_output_port_control().Eval(drake_context)
    controller = TaskInverseDynamicsController(task, kp, kd, use_measured_force=use_measured_force)
    inputs = dict(
        estimated_state=np.concatenate([q, v]),
        desired_pose=x_r,
        desired_velocity=xd_r,
        desired_acceleration=xdd_r,
    )
    if use_measured_force:
        inputs["measured_force"] = f
        expected = expected + J.T @ f
    np.testing.assert_allclose(_actuation(controller, **inputs), expected, rtol=1e-9, atol=1e-8)


def _settled(name, robot, **overrides):
    scenario = build_scenario(load_scenario(name, robot=robot, reference="hold", **overrides))
    return scenario, simulate(scenario)


def _static_balance(scenario, result):
    """Returns (u_law at rest, g(q) at rest, the steady pose error)."""
    task, model = scenario.task, scenario.controller_model
    context = model.CreateDefaultContext()
    model.SetPositions(context, result.q[-1])
    error = task.pose_error(result.x_desired[-1], task.pose(context))
    J = task.jacobian(context)
    return J, error, -model.CalcGravityGeneralizedForces(context)


def test_transposed_jacobian_at_rest_balances_gravity_with_a_steady_error(robot):
    """7.23 at rest: J^T Kp x~ = g(q). The virtual springs hold the arm up, so x~ != 0.

    The chapter's law is pure P; a task damping term (kd, not in the chapter)
    only shortens the settling here, it vanishes at rest.
    """
    kd = {"arm6": [60, 60, 60, 1, 0.01, 1], "planar2": [60, 60]}[robot]
    scenario, result = _settled("task-transposed-jacobian", robot, kd=kd, duration=3.0)
    J, error, g = _static_balance(scenario, result)
    assert np.abs(result.v[-1]).max() < 5e-3, "at rest"
    np.testing.assert_allclose(
        J.T @ (scenario.controller.kp * error), g, atol=0.01 * np.abs(g).max()
    )
    sag_mm = 1e3 * np.linalg.norm(error[:3] if robot == "arm6" else error)
    assert sag_mm > 1.0, f"a steady error remains: {sag_mm:.2f} mm"


def test_inverse_jacobian_at_rest_balances_gravity_with_a_steady_error(
    robot, controller_model, task_of
):
    """7.27 at rest: Kp J^-1 x~ = g(q).

    A joint damping term (kd, not in the chapter), scaled to each joint's
    inertia, only shortens the settling; it vanishes at rest.
    """
    setup = ROBOT_SETUPS[robot]
    q_home = task_of(robot).solve_ik(setup.home_pose, setup.ik_guess)
    _, kd = joint_gains(controller_model(robot), q_home, 30.0, 0.7)
    scenario, result = _settled("task-inverse-jacobian", robot, kd=list(kd), duration=3.0)
    J, error, g = _static_balance(scenario, result)
    # At rest to 1e-13 rad/s, the balance holds to 7e-13 N m: the bounds leave room
    # for another drake's settling (the fast suite also runs on Python 3.12).
    assert np.abs(result.v[-1]).max() < 1e-9, "at rest"
    np.testing.assert_allclose(
        scenario.controller.kp * np.linalg.solve(J, error), g, atol=1e-10 * np.abs(g).max()
    )
    assert np.linalg.norm(error) > 1e-3


@pytest.mark.slow
def test_pure_transposed_jacobian_law_settles_through_joint_damping(robot):
    """Without any damping term, 7.23 comes to rest only through the joints' viscous friction.

    After 12 s arm6 is still settling (0.001 rad/s, the balance off by 0.08 of
    16 N m); the bounds are set by it, planar2 is at rest (1e-6 rad/s, 3e-5 N m)."""
    scenario, result = _settled("task-transposed-jacobian", robot, duration=12.0)
    J, error, g = _static_balance(scenario, result)
    assert np.abs(result.v[-1]).max() < 0.02
    np.testing.assert_allclose(
        J.T @ (scenario.controller.kp * error), g, atol=0.05 * np.abs(g).max()
    )


def test_task_pd_gravity_reaches_a_static_pose_without_steady_error(robot):
    """7.29-7.30 (with the corrected damping sign): no steady error, bounded overshoot."""
    result = simulate(
        load_scenario("task-pd-gravity", robot=robot, reference="point", duration=5.5)
    )
    target = result.x_desired[-1]
    final_error = task_error = np.abs(result.x[-1] - target)
    assert final_error[:3].max() < 1e-6, f"steady position error {final_error} m"  # 2e-8
    assert task_error.max() < 1e-6, f"steady pose error {task_error}"  # measured 9e-8
    start = result.x_desired[0]
    step = target - start
    positions = [i for i, a in enumerate(result.axes) if a in "xyz"]
    progress = (result.x[:, positions] - start[positions]) @ step[positions]
    overshoot = progress.max() / (step[positions] @ step[positions]) - 1.0
    assert overshoot < 0.05, f"overshoot {100 * overshoot:.1f}% along the motion"


@pytest.mark.parametrize("reference", ["line", "circle"])
def test_task_inverse_dynamics_tracks_with_sub_millimetre_error(robot, reference):
    result = simulate(load_scenario("task-inverse-dynamics", robot=robot, reference=reference))
    assert result.metrics["max_position_error_mm"] < 1.0, result.metrics
    assert np.ptp(result.x_desired[:, 0]) + np.ptp(result.x_desired[:, 1]) > 0.1, "it moves"
    if robot == "arm6":
        assert result.metrics["max_orientation_error_deg"] < 0.1


def test_task_inverse_dynamics_error_follows_its_linear_dynamics(
    robot, settle_from_offset, critically_damped
):
    """x~'' + Kd x~' + Kp x~ = 0; from rest with critical gains, x~(t) = x~0 (1 + w t) e^(-w t)."""
    omega = 15.0
    offset = {"arm6": [0.03, -0.03, -0.03, 0.03, 0.03, 0.03], "planar2": [0.03, -0.03]}[robot]
    result = settle_from_offset("task-inverse-dynamics", robot, omega, offset)
    assert np.abs(result.force_contact).max() == 0.0
    task = build_scenario(load_scenario("task-inverse-dynamics", robot=robot)).task
    error = task.pose_error(result.x_desired, result.x)
    analytic = critically_damped(error[0], omega, result.t)
    assert np.abs(error - analytic).max() < 0.02 * np.abs(error[0]).max()


# -- Bad input ----------------------------------------------------------------


def test_bad_task_gains_name_the_argument(controller_model, task_of):
    task = task_of("arm6")
    with pytest.raises(ValueError, match="^kp must be a scalar or 6 numbers"):
        TransposedJacobianController(task, [1.0, 2.0])
    with pytest.raises(ValueError, match="^kd must be >= 0"):
        TaskPdGravityController(task, 1.0, -1.0)
    with pytest.raises(ValueError, match="^kp must be a scalar or 6 numbers"):
        InverseJacobianController(task, np.ones(5))
    with pytest.raises(ValueError, match="TaskSpace"):
        TaskInverseDynamicsController(controller_model("arm6"), 1.0, 1.0)


def test_reference_at_the_angle_singularity_is_an_error_that_names_it(task_of):
    task, q, v, x_r = _state_near_home(task_of("arm6"), "arm6", 0)
    x_r[4] = np.pi / 2
    controller = TaskPdGravityController(task, 10.0, 1.0)
    controller.set_name("pd")
    with pytest.raises(AngleSingularityError, match="pd: input port 'desired_pose'.*theta"):
        _actuation(controller, estimated_state=np.concatenate([q, v]), desired_pose=x_r)


def test_measured_force_port_only_with_force_linearization(task_of):
    task = task_of("planar2")
    with pytest.raises(RuntimeError, match="use_measured_force=True"):
        TaskInverseDynamicsController(task, 1.0, 1.0).get_input_port_measured_force()


def _played(source, t: float) -> list[np.ndarray]:
    context = source.CreateDefaultContext()
    context.SetTime(t)
    ports = (
        source.get_output_port_pose(),
        source.get_output_port_velocity(),
        source.get_output_port_acceleration(),
    )
    return [port.Eval(context) for port in ports]


@pytest.mark.parametrize("shape", ["line", "circle"])
def test_task_paths_play_in_cpp_as_their_exact_definition(shape):
    """Every task path plays in Drake's C++ TrajectorySource: polynomial paths
    (holds, point-to-point) as themselves, the circle as quintic pieces that
    match it at their ends; either way the source outputs x_r, x'_r, x''_r
    of the path's own definition (TaskPath.evaluate), ends held outside it."""
    from drake_control.references.trajectories import Circle, Hold, PointToPoint, Sequence

    home, end = np.array([0.5, 0.4, 0.1]), np.array([0.6, 0.2, -0.3])
    if shape == "line":
        path = Sequence([Hold(home, 0.5), PointToPoint(home, end, 1.5), Hold(end, 0.5)])
        tolerance = (1e-12, 1e-12, 1e-11)
    else:
        path = Sequence([Hold(home, 0.5), Circle(home, 0.05, [1, 0, 0], [0, 1, 0], duration=1.0)])
        tolerance = (1e-11, 1e-9, 1e-6)  # [m, m/s, m/s^2] of the pieces' fit
    source = task_reference_source(path)
    assert isinstance(source, TaskTrajectorySource)
    for t in np.linspace(-0.5, path.duration + 0.5, 57):
        exact = path.evaluate(min(max(t, 0.0), path.duration))
        for played, expected, tol in zip(_played(source, t), exact, tolerance, strict=True):
            np.testing.assert_allclose(played, expected, rtol=0, atol=tol)


def test_a_task_law_pressing_the_wall_reports_its_contact_force():
    """Pure position control aimed into the wall (reference "position"): its
    metrics carry the contact force, and its plot has a contact panel."""
    from drake_control import WallConfig
    from drake_control.reports.plotting import plot_result

    result = simulate(
        load_scenario(
            "task-inverse-dynamics",
            robot="planar2",
            reference="position",
            natural_frequency=60.0,
            duration=2.0,
            wall=WallConfig(offset=-0.01),
        )
    )
    assert result.metrics["steady_contact_force_N"] > 20.0
    assert result.metrics["max_contact_force_N"] >= result.metrics["steady_contact_force_N"]
    assert 0 < result.metrics["contact_fraction"] < 1
    titles = [axes.get_title(loc="left") for axes in plot_result(result, kind="task").axes]
    assert "Contact force along the wall normal" in titles
