"""Oracle tests of drake_control.kinematics.

Every quantity of `TaskSpace` is compared with an independent computation:
rotations built from plain numpy matrices, finite differences of the pose,
Drake's spatial Jacobian and generalized forces of a wrench, and for the
planar arm the closed-form kinematics of a two-link arm.
"""

import functools

import numpy as np
import pytest
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from drake_control import AXES, AngleSingularityError, TaskSpace, make_controller_model
from drake_control.kinematics.damped import damped_inverse, damped_solve
from drake_control.kinematics.task_space import (
    angle_rate_matrix,
    angles_from_rotation,
    rotation_from_angles,
    wrap_angle,
)

ROBOT_AXES = {"arm6": AXES, "planar2": ("x", "z")}
"""The task axes each robot is controlled in (docs/design-facts.md, "The task axes")."""

CASES = [
    ("arm6", AXES),
    ("planar2", ("x", "z")),
    # Extra selections: a shuffled subset (row order must follow `axes`) and
    # the planar arm's in-plane orientation.
    ("arm6", ("z", "psi", "x")),
    ("planar2", ("x", "z", "theta")),
]
CASE_IDS = [f"{robot}-{'-'.join(axes)}" for robot, axes in CASES]
MAIN_CASES = [(robot, axes) for robot, axes in ROBOT_AXES.items()]
MAIN_IDS = list(ROBOT_AXES)

NUM_SAMPLES = 5
"""Random configurations per test."""


# -- Independent helpers ------------------------------------------------------


def Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def R_chapter(phi, theta, psi):
    """R = Rz(phi) Ry(theta) Rx(psi), the chapter's convention, in plain numpy."""
    return Rz(phi) @ Ry(theta) @ Rx(psi)


def wrap(a):
    """Angle(s) wrapped to (-pi, pi] via the complex exponential (independent of wrap_angle)."""
    return -np.angle(np.exp(-1j * np.asarray(a, dtype=float)))


@functools.cache
def model(robot):
    return make_controller_model(robot)


@functools.cache
def task(robot, axes):
    return TaskSpace(model(robot), "tool_tip", axes)


def angle_mask(axes):
    return np.array([a in ("phi", "theta", "psi") for a in axes])


def rotation_in_world(robot, context):
    plant = model(robot)
    return plant.CalcRelativeTransform(
        context, plant.world_frame(), plant.GetFrameByName("tool_tip")
    ).rotation()


def random_configurations(robot, seed, count=NUM_SAMPLES, min_cos_theta=0.3, min_sigma=0.0):
    """Yields (context, q): random q inside the joint limits, |cos(theta)| >= min_cos_theta
    and the smallest singular value of the robot's Jacobian >= min_sigma."""
    plant = model(robot)
    rng = np.random.default_rng(seed)
    lower = np.maximum(plant.GetPositionLowerLimits(), -np.pi) + 0.3
    upper = np.minimum(plant.GetPositionUpperLimits(), np.pi) - 0.3
    ts = task(robot, ROBOT_AXES[robot])
    found = 0
    for _ in range(1000):
        q = rng.uniform(lower, upper)
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, q)
        R = rotation_in_world(robot, context).matrix()
        cos_theta = np.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2)
        if cos_theta < min_cos_theta:
            continue
        if min_sigma > 0 and np.linalg.svd(ts.jacobian(context), compute_uv=False)[-1] < min_sigma:
            continue
        found += 1
        yield context, q
        if found == count:
            return
    raise AssertionError(f"could not sample {count} configurations of {robot}")


def pose_at(robot, axes, q):
    plant = model(robot)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return task(robot, axes).pose(context)


def jacobian_at(robot, axes, q):
    plant = model(robot)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return task(robot, axes).jacobian(context)


def pose_difference(axes, a, b):
    d = np.asarray(a) - np.asarray(b)
    mask = angle_mask(axes)
    d[mask] = wrap(d[mask])
    return d


# -- Angle functions ----------------------------------------------------------


def test_rotation_from_angles_is_Rz_Ry_Rx():
    rng = np.random.default_rng(1)
    for _ in range(20):
        phi, psi = rng.uniform(-np.pi, np.pi, 2)
        theta = rng.uniform(-1.4, 1.4)
        R = rotation_from_angles([phi, theta, psi]).matrix()
        np.testing.assert_allclose(R, R_chapter(phi, theta, psi), atol=1e-14)


def test_angles_from_rotation_inverts_Rz_Ry_Rx():
    rng = np.random.default_rng(2)
    for _ in range(50):
        angles = np.array([rng.uniform(-3.1, 3.1), rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1)])
        recovered = angles_from_rotation(RotationMatrix(R_chapter(*angles)))
        np.testing.assert_allclose(recovered, angles, atol=1e-12)
        # A plain 3x3 array is accepted too.
        np.testing.assert_allclose(angles_from_rotation(R_chapter(*angles)), angles, atol=1e-12)


def test_angles_from_rotation_of_single_axis_rotations():
    # Each angle alone: phi about z, theta about y, psi about x.
    np.testing.assert_allclose(
        angles_from_rotation(RotationMatrix(Rz(0.7))), [0.7, 0, 0], atol=1e-15
    )
    np.testing.assert_allclose(
        angles_from_rotation(RotationMatrix(Ry(0.7))), [0, 0.7, 0], atol=1e-15
    )
    np.testing.assert_allclose(
        angles_from_rotation(RotationMatrix(Rx(0.7))), [0, 0, 0.7], atol=1e-15
    )


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-8])
def test_angles_from_rotation_raises_at_singularity(theta):
    with pytest.raises(AngleSingularityError, match="theta"):
        angles_from_rotation(RotationMatrix(R_chapter(0.3, theta, -0.2)))
    # AngleSingularityError is a ValueError (callers may catch either).
    assert issubclass(AngleSingularityError, ValueError)


def test_angles_from_rotation_tolerance():
    # cos(theta) = 1e-4: fine with the default tolerance 1e-6, singular with 1e-3.
    R = RotationMatrix(Ry(np.arccos(1e-4)))
    np.testing.assert_allclose(angles_from_rotation(R), [0, np.arccos(1e-4), 0], atol=1e-9)
    with pytest.raises(AngleSingularityError):
        angles_from_rotation(R, tolerance=1e-3)


def test_angle_rate_matrix_maps_angle_rates_to_world_angular_velocity():
    # [w]x = Rdot R^T with Rdot from central differences of the numpy rotation.
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(20):
        angles = np.array([rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)])
        rates = rng.normal(size=3)
        Rdot = (R_chapter(*(angles + h * rates)) - R_chapter(*(angles - h * rates))) / (2 * h)
        W = Rdot @ R_chapter(*angles).T
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(W, -W.T, atol=1e-8)
        np.testing.assert_allclose(angle_rate_matrix(angles) @ rates, w, atol=1e-8)


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle(0.0), 0.0)
    # (-pi, pi]: +pi stays, -pi maps to +pi.
    assert wrap_angle(np.pi) == pytest.approx(np.pi, abs=1e-15)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi, abs=1e-15)
    assert wrap_angle(3 * np.pi) == pytest.approx(np.pi, abs=1e-14)
    rng = np.random.default_rng(4)
    a = rng.uniform(-20, 20, 200)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    # Differs from the input by a multiple of 2 pi.
    k = (a - w) / (2 * np.pi)
    np.testing.assert_allclose(k, np.round(k), atol=1e-12)
    np.testing.assert_allclose(w, wrap(a), atol=1e-12)


# -- damped_inverse -----------------------------------------------------------


def random_orthogonal(rng, n):
    Q, R = np.linalg.qr(rng.normal(size=(n, n)))
    return Q * np.sign(np.diag(R))


def test_damped_inverse_is_the_inverse_away_from_singularity():
    rng = np.random.default_rng(5)
    for n in (2, 6):
        U, V = random_orthogonal(rng, n), random_orthogonal(rng, n)
        s = np.linspace(2.0, 0.05, n)  # s_min = 0.05 > threshold
        J = U @ np.diag(s) @ V.T
        np.testing.assert_allclose(
            damped_inverse(J, threshold=0.01, max_damping=0.1), np.linalg.inv(J), rtol=1e-10
        )


def test_damped_inverse_is_the_pseudo_inverse_of_a_wide_matrix():
    rng = np.random.default_rng(6)
    J = rng.normal(size=(2, 6))
    assert np.linalg.svd(J, compute_uv=False)[-1] > 0.1
    np.testing.assert_allclose(damped_inverse(J, 0.01, 0.1), np.linalg.pinv(J), rtol=1e-10)


@pytest.mark.parametrize("max_damping", [0.05, 0.2])
def test_damped_inverse_is_bounded_at_a_singularity(max_damping):
    rng = np.random.default_rng(7)
    U, V = random_orthogonal(rng, 3), random_orthogonal(rng, 3)
    # Exactly singular; one singular value equal to lambda, where s/(s^2+lambda^2)
    # reaches its maximum 1/(2 lambda).
    s = np.array([2.0, max_damping, 0.0])
    J = U @ np.diag(s) @ V.T
    J_inv = damped_inverse(J, threshold=0.5, max_damping=max_damping)
    assert np.all(np.isfinite(J_inv))
    norm = np.linalg.norm(J_inv, 2)
    bound = 1.0 / (2.0 * max_damping)
    assert norm <= bound + 1e-9
    assert norm == pytest.approx(bound, rel=1e-9)
    # The null direction of J is neither excited nor amplified.
    np.testing.assert_allclose(J_inv @ U[:, 2], 0.0, atol=1e-12)
    # An exact zero matrix: the damped inverse is zero, not inf/nan.
    np.testing.assert_array_equal(damped_inverse(np.zeros((2, 2)), 0.1, 0.1), np.zeros((2, 2)))


def test_damped_inverse_is_continuous_at_the_threshold():
    rng = np.random.default_rng(8)
    U, V = random_orthogonal(rng, 3), random_orthogonal(rng, 3)
    threshold = 0.1
    below = damped_inverse(U @ np.diag([1.0, 0.5, threshold * (1 - 1e-9)]) @ V.T, threshold, 0.1)
    above = damped_inverse(U @ np.diag([1.0, 0.5, threshold * (1 + 1e-9)]) @ V.T, threshold, 0.1)
    np.testing.assert_allclose(below, above, rtol=1e-8)


# -- TaskSpace: pose ----------------------------------------------------------


def damped_solve_cases():
    rng = np.random.default_rng(9)
    U, V = random_orthogonal(rng, 3), random_orthogonal(rng, 3)
    yield "regular", U @ np.diag([1.5, 0.8, 0.3]) @ V.T
    yield "near-singular", U @ np.diag([1.5, 0.8, 1e-3]) @ V.T
    yield "singular", U @ np.diag([1.5, 0.1, 0.0]) @ V.T
    yield "wide", rng.normal(size=(2, 6))


@pytest.mark.parametrize(
    "name, J", list(damped_solve_cases()), ids=lambda v: v if isinstance(v, str) else ""
)
def test_damped_solve_equals_damped_inverse_times_b(name, J):
    rng = np.random.default_rng(10)
    for _ in range(3):
        b = rng.normal(size=J.shape[0])
        expected = damped_inverse(J, 0.05, 0.1) @ b
        np.testing.assert_allclose(damped_solve(J, b, 0.05, 0.1), expected, rtol=1e-9, atol=1e-12)


def test_damped_solve_of_a_tall_jacobian_is_least_squares():
    J = np.array([[1.0, 0.2], [0.3, 1.0], [0.5, -0.4]])
    b = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(damped_inverse(J, 0.01, 0.1) @ b, np.linalg.pinv(J) @ b, rtol=1e-12)
    np.testing.assert_allclose(damped_solve(J, b, 0.01, 0.1), np.linalg.pinv(J) @ b, rtol=1e-9)


@pytest.mark.parametrize("robot, axes", MAIN_CASES, ids=MAIN_IDS)
def test_pose_equals_frame_translation_and_angles(robot, axes):
    plant = model(robot)
    ts = task(robot, axes)
    assert ts.num_axes == len(axes)
    tip = plant.GetFrameByName("tool_tip")
    for context, _ in random_configurations(robot, seed=10):
        x = ts.pose(context)
        assert x.shape == (len(axes),)
        X_WE = plant.CalcRelativeTransform(context, plant.world_frame(), tip)
        x6 = ts.full_pose(context)
        np.testing.assert_allclose(x6[:3], X_WE.translation(), atol=1e-14)
        # The angles rebuild the frame's rotation matrix with Rz Ry Rx in numpy.
        np.testing.assert_allclose(R_chapter(*x6[3:]), X_WE.rotation().matrix(), atol=1e-12)
        assert abs(x6[4]) <= np.pi / 2
        # pose() selects the named components of the full pose.
        np.testing.assert_allclose(x, x6[[AXES.index(a) for a in axes]], atol=1e-14)


@pytest.mark.parametrize("robot, axes", CASES, ids=CASE_IDS)
def test_pose_selects_axes_in_the_given_order(robot, axes):
    ts = task(robot, axes)
    full = task(robot, AXES) if robot == "arm6" else None
    for context, _ in random_configurations(robot, seed=11, count=2):
        X_WE = model(robot).GetFrameByName("tool_tip").CalcPoseInWorld(context)
        x = ts.pose(context)
        for i, axis in enumerate(axes):
            if axis in ("x", "y", "z"):
                assert x[i] == pytest.approx(X_WE.translation()["xyz".index(axis)], abs=1e-14)
        if full is not None:
            x6 = full.pose(context)
            np.testing.assert_allclose(x, [x6[AXES.index(a)] for a in axes], atol=1e-14)


# Planar arm, closed form (models/planar2.sdf): shoulder at (0, 0, 0.6), links
# 0.5 m and 0.4 m, tool 0.12 m along link 2, both joints about -y so positive
# angles lift the arm in the x-z plane.
L1, L2, Z0 = 0.5, 0.4 + 0.12, 0.6


def test_planar2_pose_and_jacobian_closed_form():
    ts = task("planar2", ("x", "z"))
    for context, (q1, q2) in random_configurations("planar2", seed=12, min_cos_theta=0.0):
        x = np.array(
            [L1 * np.cos(q1) + L2 * np.cos(q1 + q2), Z0 + L1 * np.sin(q1) + L2 * np.sin(q1 + q2)]
        )
        J = np.array(
            [
                [-L1 * np.sin(q1) - L2 * np.sin(q1 + q2), -L2 * np.sin(q1 + q2)],
                [L1 * np.cos(q1) + L2 * np.cos(q1 + q2), L2 * np.cos(q1 + q2)],
            ]
        )
        np.testing.assert_allclose(ts.pose(context), x, atol=1e-12)
        np.testing.assert_allclose(ts.jacobian(context), J, atol=1e-12)


# -- TaskSpace: Jacobian, velocity, bias acceleration -------------------------


@pytest.mark.parametrize("robot, axes", CASES, ids=CASE_IDS)
def test_jacobian_equals_finite_differences_of_pose(robot, axes):
    ts = task(robot, axes)
    h = 1e-6
    for context, q in random_configurations(robot, seed=20):
        J = ts.jacobian(context)
        n = q.size
        assert J.shape == (len(axes), n)
        J_fd = np.empty_like(J)
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = h
            J_fd[:, j] = pose_difference(
                axes, pose_at(robot, axes, q + dq), pose_at(robot, axes, q - dq)
            ) / (2 * h)
        scale = max(1.0, np.abs(J).max())
        np.testing.assert_allclose(J, J_fd, rtol=1e-8, atol=1e-8 * scale)  # measured 3e-10


@pytest.mark.parametrize("robot, axes", CASES, ids=CASE_IDS)
def test_velocity_is_J_v_and_the_pose_rate(robot, axes):
    plant = model(robot)
    ts = task(robot, axes)
    rng = np.random.default_rng(21)
    h = 1e-6
    for context, q in random_configurations(robot, seed=21):
        v = rng.normal(size=plant.num_velocities())
        plant.SetVelocities(context, v)
        xdot = ts.velocity(context)
        np.testing.assert_allclose(xdot, ts.jacobian(context) @ v, rtol=1e-12, atol=1e-14)
        # Also the time derivative of the pose along q(t) = q + v t.
        xdot_fd = pose_difference(
            axes, pose_at(robot, axes, q + h * v), pose_at(robot, axes, q - h * v)
        ) / (2 * h)
        np.testing.assert_allclose(xdot, xdot_fd, rtol=1e-8, atol=1e-8 * np.abs(xdot).max())


@pytest.mark.parametrize("robot, axes", CASES, ids=CASE_IDS)
def test_bias_acceleration_equals_time_derivative_of_J_v(robot, axes):
    # Along q(t) = q0 + v t (q'' = 0): x'' = d/dt (J(q(t)) v) = Jdot q'.
    plant = model(robot)
    ts = task(robot, axes)
    rng = np.random.default_rng(22)
    for context, q0 in random_configurations(robot, seed=22):
        v = rng.normal(size=plant.num_velocities())
        plant.SetVelocities(context, v)
        a = ts.bias_acceleration(context)
        assert a.shape == (len(axes),)
        h = 1e-5
        a_fd = (
            jacobian_at(robot, axes, q0 + h * v) @ v - jacobian_at(robot, axes, q0 - h * v) @ v
        ) / (2 * h)
        scale = max(1.0, np.abs(a_fd).max())
        np.testing.assert_allclose(a, a_fd, rtol=1e-7, atol=1e-7 * scale)  # measured 1e-8
        # Independently of J: the second difference of the pose itself.
        h = 1e-4
        x0 = pose_at(robot, axes, q0)
        a_fd2 = (
            pose_difference(axes, pose_at(robot, axes, q0 + h * v), x0)
            + pose_difference(axes, pose_at(robot, axes, q0 - h * v), x0)
        ) / h**2
        np.testing.assert_allclose(a, a_fd2, rtol=1e-5, atol=1e-5 * scale)  # measured 6e-7


def test_bias_acceleration_is_zero_at_rest():
    for robot, axes in CASES:
        for context, _ in random_configurations(robot, seed=23, count=2):
            np.testing.assert_allclose(
                task(robot, axes).bias_acceleration(context), 0.0, atol=1e-15
            )


@pytest.mark.parametrize("robot, axes", CASES, ids=CASE_IDS)
def test_kinematics_bundles_pose_jacobian_and_bias(robot, axes):
    plant = model(robot)
    ts = task(robot, axes)
    rng = np.random.default_rng(24)
    for context, _ in random_configurations(robot, seed=24, count=2):
        plant.SetVelocities(context, rng.normal(size=plant.num_velocities()))
        k = ts.kinematics(context)
        np.testing.assert_array_equal(k.x, ts.pose(context))
        np.testing.assert_array_equal(k.J, ts.jacobian(context))
        np.testing.assert_allclose(k.Jdot_v, ts.bias_acceleration(context), rtol=1e-14, atol=1e-15)
        k = ts.kinematics(context, with_bias=False)
        assert k.Jdot_v is None
        np.testing.assert_array_equal(k.x, ts.pose(context))


# -- TaskSpace: task force ----------------------------------------------------


def drake_generalized_force(robot, context, force_W, torque_W):
    """Generalized force of a wrench applied at tool_tip, computed by Drake twice."""
    plant = model(robot)
    world = plant.world_frame()
    tip = plant.GetFrameByName("tool_tip")
    J_s = plant.CalcJacobianSpatialVelocity(
        context, JacobianWrtVariable.kV, tip, np.zeros(3), world, world
    )
    tau_jacobian = J_s.T @ np.concatenate([torque_W, force_W])
    forces = MultibodyForces(plant)
    tool = tip.body()
    p_BoP_W = plant.CalcRelativeTransform(context, world, tool.body_frame()).rotation() @ (
        tip.GetFixedPoseInBodyFrame().translation()
    )
    tool.AddInForce(context, p_BoP_W, SpatialForce(torque_W, force_W), world, forces)
    tau_forces = plant.CalcGeneralizedForces(context, forces)
    np.testing.assert_allclose(tau_forces, tau_jacobian, atol=1e-10)
    return tau_forces


TASK_FORCE_CASES = [
    # (robot, axes, which torque components the task can represent)
    ("arm6", AXES, np.ones(3)),
    # The planar arm turns about y only: a force along y and torques about x
    # and z do no work on it; a torque about y does, and x, z cannot express it.
    ("planar2", ("x", "z"), np.array([1.0, 0.0, 1.0])),
    ("planar2", ("x", "z", "theta"), np.ones(3)),
]


@pytest.mark.parametrize(
    "robot, axes, torque_mask",
    TASK_FORCE_CASES,
    ids=[f"{r}-{'-'.join(a)}" for r, a, _ in TASK_FORCE_CASES],
)
def test_task_force_transposed_jacobian_is_the_wrench_generalized_force(robot, axes, torque_mask):
    ts = task(robot, axes)
    rng = np.random.default_rng(30)
    for context, _ in random_configurations(robot, seed=30):
        force_W = rng.normal(scale=10.0, size=3)
        torque_W = rng.normal(size=3)
        if robot == "planar2" and "theta" not in axes:
            torque_W[1] = 0.0
        f = ts.task_force(context, force_W, torque_W)
        assert f.shape == (len(axes),)
        tau = drake_generalized_force(robot, context, force_W, torque_W)
        assert np.abs(tau).max() > 1e-3
        np.testing.assert_allclose(ts.jacobian(context).T @ f, tau, rtol=1e-9, atol=1e-9)
        # Position components are the world force itself.
        for i, axis in enumerate(axes):
            if axis in ("x", "y", "z"):
                assert f[i] == force_W["xyz".index(axis)]


# -- TaskSpace: pose error ----------------------------------------------------


def test_pose_error_wraps_angles_only():
    ts = task("arm6", AXES)
    x_r = np.array([10.0, -7.0, 0.5, np.pi - 0.01, -1.5, 3.0])
    x = np.array([0.0, 0.0, 0.0, -np.pi + 0.01, 1.5, -3.0])
    e = ts.pose_error(x_r, x)
    # Positions: plain differences, even beyond pi.
    np.testing.assert_allclose(e[:3], [10.0, -7.0, 0.5], atol=1e-15)
    # Angles: the short way round, in (-pi, pi].
    np.testing.assert_allclose(e[3:], [-0.02, -3.0, 6.0 - 2 * np.pi], atol=1e-12)
    assert ts.pose_error(x_r, x_r) == pytest.approx(np.zeros(6), abs=0)
    # A half-turn error is +pi, never -pi.
    e = ts.pose_error(np.array([0, 0, 0, np.pi, 0, 0.0]), np.zeros(6))
    assert e[3] == pytest.approx(np.pi, abs=1e-15)
    e = ts.pose_error(np.zeros(6), np.array([0, 0, 0, np.pi, 0, 0.0]))
    assert e[3] == pytest.approx(np.pi, abs=1e-15)


def test_pose_error_follows_the_axes():
    e = task("arm6", ("z", "psi", "x")).pose_error(
        [5.0, np.pi - 0.01, 0.0], [-2.0, -np.pi + 0.01, 4.0]
    )
    np.testing.assert_allclose(e, [7.0, -0.02, -4.0], atol=1e-12)
    # The planar arm has no angle axis: nothing is wrapped.
    e = task("planar2", ("x", "z")).pose_error([7.0, -7.0], [0.0, 0.0])
    np.testing.assert_allclose(e, [7.0, -7.0], rtol=0, atol=0)


def test_pose_error_of_stacked_poses():
    ts = task("arm6", AXES)
    rng = np.random.default_rng(25)
    x_r = rng.uniform(-np.pi, np.pi, size=(4, 6))
    x = rng.uniform(-np.pi, np.pi, size=(4, 6))
    e = ts.pose_error(x_r, x)
    assert e.shape == (4, 6)
    for i in range(4):
        np.testing.assert_allclose(e[i], ts.pose_error(x_r[i], x[i]), atol=0)
    np.testing.assert_allclose(e[:, :3], x_r[:, :3] - x[:, :3], rtol=0, atol=0)
    np.testing.assert_allclose(e[:, 3:], wrap(x_r[:, 3:] - x[:, 3:]), atol=1e-12)


# -- TaskSpace: inverse kinematics --------------------------------------------


IK_CASES = [case for case in CASES if case[0] == "planar2" or len(case[1]) == 6]
"""Tasks with a unique nearby solution (the redundant arm6 subset is left out)."""


@pytest.mark.parametrize("robot, axes", IK_CASES, ids=[f"{r}-{'-'.join(a)}" for r, a in IK_CASES])
def test_solve_ik_round_trip(robot, axes):
    ts = task(robot, axes)
    rng = np.random.default_rng(40)
    for context, q in random_configurations(robot, seed=40, min_sigma=0.05):
        x_r = ts.pose(context)
        q_guess = q + rng.uniform(-0.1, 0.1, size=q.size)
        q_ik = ts.solve_ik(x_r, q_guess)
        x_ik = pose_at(robot, axes, q_ik)
        np.testing.assert_allclose(pose_difference(axes, x_ik, x_r), 0.0, atol=1e-8)
        # From a guess this close, Newton stays on the same branch.
        np.testing.assert_allclose(q_ik, q, atol=1e-10)  # measured 8e-13


@pytest.mark.parametrize("robot, axes", MAIN_CASES, ids=MAIN_IDS)
def test_solve_ik_unreachable_target_raises(robot, axes):
    ts = task(robot, axes)
    context, q = next(random_configurations(robot, seed=41, count=1))
    x_r = ts.pose(context)
    x_r[axes.index("x")] += 5.0
    with pytest.raises(ValueError, match="did not converge"):
        ts.solve_ik(x_r, q)


def test_solve_ik_rejects_singular_and_malformed_targets():
    ts = task("arm6", AXES)
    q = np.full(6, 0.3)
    with pytest.raises(AngleSingularityError):
        ts.solve_ik([0.4, 0.1, 0.5, 0.2, np.pi / 2, 0.1], q)
    with pytest.raises(ValueError):
        ts.solve_ik([0.4, 0.1, 0.5], q)
    with pytest.raises(ValueError):
        ts.solve_ik([0.4, 0.1, np.nan, 0.0, 0.0, 0.0], q)


# -- TaskSpace: bad input -----------------------------------------------------


def test_unknown_axis_lists_valid_axes():
    with pytest.raises(ValueError, match="roll") as info:
        TaskSpace(model("arm6"), "tool_tip", ("x", "roll"))
    for axis in AXES:
        assert axis in str(info.value)


@pytest.mark.parametrize("axes", [("x", "x"), ("x", "z", "phi", "z")])
def test_duplicate_axes_raise(axes):
    with pytest.raises(ValueError, match="repeat"):
        TaskSpace(model("arm6"), "tool_tip", axes)


def test_empty_axes_raise():
    with pytest.raises(ValueError):
        TaskSpace(model("arm6"), "tool_tip", ())


@pytest.mark.parametrize("robot", ROBOT_AXES)
def test_unknown_frame_lists_frames(robot):
    with pytest.raises(ValueError, match="no_such_frame") as info:
        TaskSpace(model(robot), "no_such_frame")
    assert "tool_tip" in str(info.value)
    assert "base_link" in str(info.value)


@pytest.mark.parametrize("shoulder_lift", [np.pi / 2, -np.pi / 2])
def test_full_pose_raises_at_theta_singularity(shoulder_lift):
    # arm6 at q = 0 has the tool frame's x axis along world x; turning the
    # shoulder-lift joint (about world y) by +-pi/2 puts it along -+z: theta = +-pi/2.
    plant = model("arm6")
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, [0.0, shoulder_lift, 0.0, 0.0, 0.0, 0.0])
    R = rotation_in_world("arm6", context).matrix()
    assert abs(abs(R[2, 0]) - 1.0) < 1e-12
    ts = task("arm6", AXES)
    with pytest.raises(AngleSingularityError):
        ts.pose(context)
    with pytest.raises(AngleSingularityError):
        ts.jacobian(context)
    # Position-only tasks are unaffected there.
    p = task("arm6", ("x", "y", "z")).pose(context)
    np.testing.assert_allclose(
        p, plant.GetFrameByName("tool_tip").CalcPoseInWorld(context).translation()
    )


# -- TaskSpace: poses and inverse kinematics of many samples -------------------


@pytest.mark.parametrize("robot, axes", CASES, ids=CASE_IDS)
@pytest.mark.parametrize("one_by_one", [False, True], ids=["batch", "one-by-one"])
def test_poses_and_batch_jacobians_equal_drake_row_by_row(robot, axes, one_by_one):
    ts = TaskSpace(model(robot), "tool_tip", axes)
    if one_by_one:
        ts._chain = None  # the path of models with other joint types
    q = np.array([q for _, q in random_configurations(robot, seed=50, count=20)])
    x, J, singular = ts.batch_kinematics(q, jacobian=True)
    assert not singular.any()
    np.testing.assert_allclose(ts.poses(q), x, atol=0)
    for k, qk in enumerate(q):
        np.testing.assert_allclose(x[k], pose_at(robot, axes, qk), rtol=0, atol=1e-14)
        np.testing.assert_allclose(J[k], jacobian_at(robot, axes, qk), rtol=0, atol=1e-13)


def test_poses_raise_at_the_angle_singularity():
    ts = task("arm6", AXES)
    q = np.array([q for _, q in random_configurations("arm6", seed=51, count=3)])
    # Find a configuration with theta = pi/2: tilt joint 4 until cos(theta) ~ 0.
    plant, context = model("arm6"), model("arm6").CreateDefaultContext()
    for angle in np.linspace(-np.pi, np.pi, 20001):
        q_s = np.array([0.0, -1.0, 1.0, angle, 0.0, 0.0])
        plant.SetPositions(context, q_s)
        R = rotation_in_world("arm6", context).matrix()
        if np.hypot(R[0, 0], R[1, 0]) < 1e-4:
            break
    else:
        pytest.skip("no singular configuration on this line")
    with pytest.raises(AngleSingularityError):
        ts.poses(np.vstack([q, q_s]))


def smooth_joint_path(robot, samples=1500):
    """A smooth joint path (samples, n) around a random well-conditioned configuration."""
    _, q0 = next(random_configurations(robot, seed=52, count=1, min_sigma=0.1))
    t = np.linspace(0.0, 1.5, samples)[:, None]
    return q0 + 0.3 * np.sin(2.0 * t + np.arange(q0.size)) * np.sin(np.pi * t / 1.5)


@pytest.mark.parametrize("robot, axes", MAIN_CASES, ids=MAIN_IDS)
def test_track_ik_equals_the_sequential_solver(robot, axes, sequential_ik):
    ts = task(robot, axes)
    q_path = smooth_joint_path(robot)
    x_r = ts.poses(q_path)
    x_r[300:340] = x_r[300]  # a held pose
    unreachable = np.zeros(len(x_r), dtype=bool)
    unreachable[[0, 701, 702, 703, 900, len(x_r) - 1]] = True  # incl. a coarse sample and the last
    unreachable[1000:1110] = True  # a stretch longer than the coarse stride
    x_r[unreachable, axes.index("x")] += 5.0
    q_start = q_path[0] + 0.01
    q_desired = ts.track_ik(x_r, q_start)
    reference = sequential_ik(ts, x_r, q_start)
    # NaN exactly where a pose has no solution, the same as the sequential solver.
    np.testing.assert_array_equal(np.isnan(q_desired).any(axis=1), unreachable)
    np.testing.assert_array_equal(np.isnan(reference).any(axis=1), unreachable)
    # Elsewhere the same branch (the path's) to the IK tolerance, and Drake's
    # forward kinematics of q_desired reproduces the pose.
    reached = ~unreachable
    expected = q_path.copy()
    expected[300:340] = q_path[300]
    np.testing.assert_allclose(q_desired[reached], reference[reached], rtol=0, atol=1e-9)
    np.testing.assert_allclose(q_desired[reached], expected[reached], rtol=0, atol=1e-9)
    for k in np.flatnonzero(reached):
        error = ts.pose_error(x_r[k], pose_at(robot, axes, q_desired[k]))
        assert np.linalg.norm(error) < 1e-9, k


def test_track_ik_of_no_samples_and_of_malformed_poses():
    ts = task("planar2", ("x", "z"))
    assert ts.track_ik(np.empty((0, 2)), np.zeros(2)).shape == (0, 2)
    q = ts.track_ik(np.array([[np.nan, 0.5], [0.4, 0.5]]), np.array([0.3, 0.3]))
    assert np.isnan(q[0]).all() and np.isfinite(q[1]).all()
    with pytest.raises(ValueError, match=r"\(T, 2\)"):
        ts.track_ik(np.zeros((3, 3)), np.zeros(2))


def test_track_ik_of_a_redundant_task_follows_minimum_norm_steps(sequential_ik):
    # Not unique: each pose from the previous solution, as the sequential solver.
    ts = task("arm6", ("x", "y", "z"))
    q_path = smooth_joint_path("arm6", samples=300)
    x_r = ts.poses(q_path)
    q_start = q_path[0] + 0.01
    q_desired = ts.track_ik(x_r, q_start)
    np.testing.assert_allclose(q_desired, sequential_ik(ts, x_r, q_start), rtol=0, atol=1e-9)
