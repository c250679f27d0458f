"""Joint-space control, chapter 7.1: oracles and the chapter's claims in closed loop."""

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.controllers import InverseDynamicsController

from drake_control import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
    build_scenario,
    load_scenario,
    simulate,
)


def _random_inputs(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2, 2, 2 * n), rng.uniform(-2, 2, 2 * n), rng.uniform(-5, 5, n)


def _actuation(controller, x, x_r, a_r=None):
    context = controller.CreateDefaultContext()
    controller.get_input_port_estimated_state().FixValue(context, x)
    controller.get_input_port_desired_state().FixValue(context, x_r)
    if a_r is not None:
        controller.get_input_port_desired_acceleration().FixValue(context, a_r)
    return controller.get_output_port_actuation().Eval(context)


def model_name(model):
    return next(name for name in ("arm6", "planar2") if model.HasModelInstanceNamed(name))


def _gravity_by_jacobians(model, q):
    """g(q) = -sum_i m_i J_v,i(q)^T g_W, from each body's centre of mass (independent of
    CalcGravityGeneralizedForces)."""
    context = model.CreateDefaultContext()
    model.SetPositions(context, q)
    g_W = model.gravity_field().gravity_vector()
    total = np.zeros(model.num_velocities())
    world = model.world_frame()
    for index in model.GetBodyIndices(model.GetModelInstanceByName(model_name(model))):
        body = model.get_body(index)
        mass = body.default_mass()
        p_BoBcm = body.default_spatial_inertia().get_com()
        J = model.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, body.body_frame(), p_BoBcm, world, world
        )
        total -= mass * J.T @ g_W
    return total


@pytest.mark.parametrize("seed", range(3))
def test_inverse_dynamics_equals_drake_inverse_dynamics_controller(robot, seed, controller_model):
    model = controller_model(robot)
    n = model.num_positions()
    kp, kd = np.linspace(40, 120, n), np.linspace(5, 25, n)
    ours = JointInverseDynamicsController(model, kp, kd)
    drake = InverseDynamicsController(model, kp, np.zeros(n), kd, has_reference_acceleration=True)
    x, x_r, a_r = _random_inputs(n, seed)
    context = drake.CreateDefaultContext()
    drake.get_input_port_estimated_state().FixValue(context, x)
    drake.get_input_port_desired_state().FixValue(context, x_r)
    drake.get_input_port_desired_acceleration().FixValue(context, a_r)
    expected = drake.get_output_port_control().Eval(context)
    np.testing.assert_allclose(_actuation(ours, x, x_r, a_r), expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_pd_gravity_equals_its_formula(robot, seed, controller_model):
    model = controller_model(robot)
    n = model.num_positions()
    kp, kd = np.linspace(40, 120, n), np.linspace(5, 25, n)
    x, x_r, _ = _random_inputs(n, seed)
    q, v = x[:n], x[n:]
    expected = kp * (x_r[:n] - q) - kd * v + _gravity_by_jacobians(model, q)
    u = _actuation(JointPdGravityController(model, kp, kd), x, x_r)
    np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("use_reference_velocity", [False, True])
def test_pd_equals_its_formula(robot, use_reference_velocity, controller_model):
    model = controller_model(robot)
    n = model.num_positions()
    kp, kd = np.linspace(40, 120, n), 7.0
    x, x_r, _ = _random_inputs(n, 7)
    q, v, q_r, v_r = x[:n], x[n:], x_r[:n], x_r[n:]
    damping = kd * (v_r - v) if use_reference_velocity else -kd * v
    u = _actuation(JointPdController(model, kp, kd, use_reference_velocity), x, x_r)
    np.testing.assert_allclose(u, kp * (q_r - q) + damping, rtol=1e-14, atol=1e-12)


def _offset_away_from_wall(robot):
    # Raises the arm and pulls the tool back: no contact while it returns.
    return {"arm6": [0.05, -0.05, -0.05, 0.05, 0.05, 0.05], "planar2": [0.05, -0.05]}[robot]


def test_inverse_dynamics_error_follows_7_19(robot, settle_from_offset, critically_damped):
    """With a perfect model, e'' + Kd e' + Kp e = 0: from e(0) = e0, e'(0) = 0 and
    critical damping (Kp = w^2, Kd = 2 w), e(t) = e0 (1 + w t) exp(-w t)."""
    omega, offset = 12.0, _offset_away_from_wall(robot)
    result = settle_from_offset("joint-inverse-dynamics", robot, omega, offset)
    assert np.abs(result.force_contact).max() == 0.0, "the arm must stay in free space"
    e0 = -np.asarray(offset)
    analytic = critically_damped(e0, omega, result.t)
    error = result.q_desired - result.q
    # One plant step of discretization (h w = 0.012) bounds the mismatch.
    assert np.abs(error - analytic).max() < 0.02 * np.abs(e0).max()
    assert np.abs(error[-1]).max() < 1e-3 * np.abs(e0).max()


def _settle(name, robot, duration=3.0):
    scenario = build_scenario(load_scenario(name, robot=robot, reference="hold", duration=duration))
    return scenario, simulate(scenario)


def test_pd_at_rest_balances_gravity_with_a_steady_error_7_2(robot):
    """7.2 at rest: Kp (q_r - q) = g(q); the error does not vanish."""
    scenario, result = _settle("joint-pd", robot)
    kp, model = scenario.controller.kp, scenario.controller_model
    q, error = result.q[-1], result.q_desired[-1] - result.q[-1]
    gravity = _gravity_by_jacobians(model, q)
    assert np.abs(result.v[-1]).max() < 1e-7, "the arm is at rest"  # measured 2e-9 rad/s
    # At rest the balance is exact but for the last settling (measured 3e-8 N m).
    np.testing.assert_allclose(kp * error, gravity, atol=1e-7 * np.abs(gravity).max())
    assert np.abs(error).max() > 0.02, f"PD leaves a steady error, got {np.abs(error).max()}"


def test_gravity_compensation_removes_the_steady_error_7_7(robot):
    _, pd = _settle("joint-pd", robot)
    _, compensated = _settle("joint-pd-gravity", robot)
    pd_error = np.abs(pd.q_desired[-1] - pd.q[-1]).max()
    error = np.abs(compensated.q_desired[-1] - compensated.q[-1]).max()
    # Measured 0.0: the law's fixed point is the reference itself; the bound is rounding.
    assert error < 1e-9, f"7.7 steady error {error:.2e} rad"
    assert error < pd_error / 100, f"7.7 {error:.2e} vs 7.2 {pd_error:.2e} rad"


@pytest.fixture(scope="module")
def tracking():
    """The four joint laws on the same waypoint trajectory, per robot."""
    cache = {}

    def run(robot):
        if robot not in cache:
            cache[robot] = {
                name: _scenario_and_result(load_scenario(name, robot=robot))
                for name in (
                    "joint-pd",
                    "joint-pd-refvel",
                    "joint-pd-gravity",
                    "joint-inverse-dynamics",
                )
            }
        return cache[robot]

    return run


def _scenario_and_result(config):
    scenario = build_scenario(config)
    return scenario, simulate(scenario)


def test_reference_velocity_tracks_better_than_pd_7_4(robot, tracking):
    """7.4 tracks a moving reference better than 7.2, which damps hard where
    the reference is fastest."""
    runs = tracking(robot)
    (scenario, pd), (_, refvel) = runs["joint-pd"], runs["joint-pd-refvel"]
    rms_pd, rms_refvel = (r.metrics["rms_joint_error_rad"] for r in (pd, refvel))
    assert rms_refvel < 0.9 * rms_pd, f"7.4 rms {rms_refvel:.4f} vs 7.2 rms {rms_pd:.4f} rad"
    # Where the reference moves fastest, 7.2's velocity term -Kd q' brakes the
    # motion hard, while 7.4's Kd (q'_r - q') nearly vanishes.
    kd = scenario.controller.kd
    v_r = np.gradient(pd.q_desired, pd.t, axis=0)
    speed = np.linalg.norm(v_r, axis=1)
    fastest = speed > 0.8 * speed.max()
    braking_72 = np.linalg.norm(kd * pd.v, axis=1)[fastest].mean()
    braking_74 = np.linalg.norm(kd * (v_r - refvel.v), axis=1)[fastest].mean()
    assert braking_72 > 3 * braking_74, f"|Kd q'| {braking_72:.2f} vs {braking_74:.2f} N m"


def test_tracking_error_ranks_pd_then_gravity_then_inverse_dynamics(robot, tracking):
    runs = tracking(robot)
    rms = {name: r.metrics["rms_joint_error_rad"] for name, (_, r) in runs.items()}
    assert rms["joint-pd"] > rms["joint-pd-gravity"] > rms["joint-inverse-dynamics"], rms
    assert rms["joint-inverse-dynamics"] < 0.25 * rms["joint-pd-gravity"], rms


# -- Bad input ----------------------------------------------------------------


@pytest.mark.parametrize(
    "kp, kd, name",
    [([1.0, 2.0, 3.0], 1.0, "kp"), (1.0, -1.0, "kd"), (np.nan, 1.0, "kp"), (1.0, np.inf, "kd")],
)
def test_bad_gains_name_the_argument(kp, kd, name, controller_model):
    model = controller_model("arm6")
    for make in (
        lambda: JointPdController(model, kp, kd),
        lambda: JointPdGravityController(model, kp, kd),
        lambda: JointInverseDynamicsController(model, kp, kd),
    ):
        with pytest.raises(ValueError, match=rf"^{name} "):
            make()


def test_non_finite_input_is_an_error_naming_system_and_port(controller_model):
    model = controller_model("planar2")
    controller = JointInverseDynamicsController(model, 100.0, 20.0)
    controller.set_name("my_controller")
    x = np.zeros(4)
    x_r = np.array([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="my_controller.*desired_state"):
        _actuation(controller, x, x_r, np.zeros(2))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_an_unused_non_finite_reference_velocity_is_still_an_error(bad, controller_model):
    """7.2 and 7.7 do not use v_r, yet a non-finite v_r is refused naming the port."""
    model = controller_model("planar2")
    x_r = np.array([0.1, 0.2, 0.0, bad])
    for controller in (
        JointPdController(model, 100.0, 10.0),
        JointPdGravityController(model, 100.0, 10.0),
    ):
        controller.set_name("law")
        with pytest.raises(ValueError, match="law: input port 'desired_state' is not finite"):
            _actuation(controller, np.zeros(4), x_r)


def test_a_model_must_be_finalized_and_fully_actuated():
    from pydrake.multibody.plant import MultibodyPlant

    with pytest.raises(ValueError, match="finalized MultibodyPlant"):
        JointPdController(MultibodyPlant(0.0), 1.0, 1.0)


def test_scenario_config_replace_runs(robot):
    config = dataclasses.replace(load_scenario("joint-pd-gravity", robot=robot), duration=0.2)
    assert simulate(config).t[-1] == pytest.approx(0.2)
