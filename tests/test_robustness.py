"""Robustness: model error, effort limits, control rate, sensor imperfections,
singularities, divergence, bad input. (Determinism: tests/test_contracts.py.)"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drake_control import (
    ROBOTS,
    AngleSingularityError,
    InverseJacobianController,
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
    SimulationDiverged,
    TaskInverseDynamicsController,
    TaskPdGravityController,
    TaskSpace,
    TransposedJacobianController,
    WallConfig,
    load_scenario,
    load_scenario_file,
    scenario_names,
    simulate,
)
from drake_control.cli import main
from drake_control.robots.setups import ROBOT_SETUPS

JOINT_LAWS = ("joint-pd", "joint-pd-gravity", "joint-inverse-dynamics")


@pytest.fixture
def payload_runs(scenario_run):
    """A joint law with a 2 kg payload the controller's model lacks, run once per session."""

    def run(robot, law, **overrides):
        return scenario_run(law, robot, payload_mass=2.0, **overrides)

    return run


def test_payload_error_ranks_the_joint_laws_as_the_chapter_argues(robot, payload_runs):
    """A 2 kg payload the controllers' model lacks: PD suffers most, inverse
    dynamics least, and it stays stable."""
    rms = {law: payload_runs(robot, law).metrics["rms_joint_error_rad"] for law in JOINT_LAWS}
    message = ", ".join(f"{law}: {value:.4f} rad" for law, value in rms.items())
    assert rms["joint-pd"] > rms["joint-pd-gravity"] > rms["joint-inverse-dynamics"], message
    final = payload_runs(robot, "joint-inverse-dynamics")
    assert np.abs(final.v[-1]).max() < 0.05, "inverse dynamics comes to rest"


def test_inverse_dynamics_needs_its_pd_terms_under_model_error(robot, payload_runs):
    """7.18: the PD terms 'suppress the error arising because of the imperfectly
    modeled dynamics'; feed-forward alone (Kp = Kd = 0) drifts away."""
    with_pd = payload_runs(robot, "joint-inverse-dynamics").metrics["max_joint_error_rad"]
    # (1.5 s: later the drifting arm runs into the wall.)
    without = payload_runs(robot, "joint-inverse-dynamics", kp=0.0, kd=0.0, duration=1.5)
    assert without.metrics["max_joint_error_rad"] > 5 * with_pd, (with_pd, without.metrics)


@pytest.mark.parametrize(
    "overrides", [dict(model_payload_mass=2.0), dict(model_mass_scale=0.8)], ids=str
)
def test_inverse_dynamics_stays_stable_with_other_model_errors(overrides):
    """The error grows with the model's error (exact: 0.0008 rad at most), but stays
    of the order the PD terms allow (measured 0.094 rad with the believed payload,
    0.024 rad with the masses at 0.8) and the arm comes to rest (0.004 rad/s)."""
    result = simulate(load_scenario("joint-inverse-dynamics", **overrides))
    exact = simulate(load_scenario("joint-inverse-dynamics"))
    assert result.metrics["rms_joint_error_rad"] > 10 * exact.metrics["rms_joint_error_rad"]
    assert result.metrics["max_joint_error_rad"] < 0.15
    assert np.abs(result.v[-1]).max() < 0.01


def test_applied_torques_never_exceed_the_effort_limits(controller_model):
    # Stiff gains and a large initial error saturate the motors.
    offset = [0.6, -0.5, 0.6, 0.5, 0.5, 0.5]
    config = load_scenario(
        "joint-inverse-dynamics",
        reference="hold",
        natural_frequency=40.0,
        initial_offset=offset,
        duration=1.0,
    )
    result = simulate(config)
    limits = controller_model("arm6").GetEffortUpperLimits()
    assert result.metrics["saturation_fraction"] > 0.01, "the test must saturate"
    assert np.all(np.abs(result.actuation) <= limits * (1 + 1e-12))


@pytest.mark.slow
@pytest.mark.parametrize("name", scenario_names())
def test_a_5_ms_control_period_still_converges_with_the_default_gains(name):
    fast = simulate(load_scenario(name, robot="planar2"))
    slow = simulate(load_scenario(name, robot="planar2", control_period=0.005))
    # Sampling and holding u for 5 ms costs at most 2.5 times the error (plus
    # 0.005 rad / 0.05 mm for the laws that track to within a hair at 1 kHz:
    # measured at most 0.0004 rad and 0.04 mm at 5 ms).
    for key, slack in (("rms_joint_error_rad", 0.005), ("rms_position_error_mm", 0.05)):
        assert slow.metrics[key] < 2.5 * fast.metrics[key] + slack, (key, slow.metrics[key])
    if "force_reached" in fast.metrics:
        assert slow.metrics["force_reached"] == 1.0


def test_an_unstable_gain_and_rate_combination_is_reported():
    config = load_scenario(
        "joint-inverse-dynamics", robot="planar2", natural_frequency=150.0, control_period=0.02
    )
    with pytest.raises(SimulationDiverged, match=r"by t = \d\.\d+ s: the loop is unstable"):
        simulate(config)


def test_deep_penetration_is_reported():
    # Stiff position control 5 cm into a very soft wall goes through it.
    config = load_scenario(
        "task-inverse-dynamics",
        robot="planar2",
        reference="position",
        position_depth=0.05,
        natural_frequency=60.0,
        wall=WallConfig(hydroelastic_modulus=2e4),
        duration=2.0,
    )
    with pytest.raises(SimulationDiverged, match="cm inside the wall"):
        simulate(config)


def _lag(result):
    """Samples by which the measured normal force trails the true contact force."""
    a, b = result.force_contact[:, 0], result.force_measured[:, 0]
    lags = range(0, 10)
    return min(lags, key=lambda k: np.abs(b[k:] - a[: a.size - k]).sum())


def test_sensor_delay_is_configurable():
    """`delay_steps` more steps of delay in the closed loop, which still holds 10 N
    (measured 9.995 N). The lag that best aligns the logged signals is a fit to
    the contact's dynamics, so only the difference of two is compared here; the
    sensor's absolute timing, step by step for every option, is
    tests/test_sensor_timing.py."""
    base = dict(robot="planar2", duration=2.5)  # in contact from 1.1 s
    plain = simulate(load_scenario("force-direct", **base))
    delayed = simulate(load_scenario("force-direct", sensor_delay_steps=3, **base))
    assert _lag(delayed) - _lag(plain) == 3
    assert abs(delayed.metrics["steady_contact_force_N"] - 10.0) < 0.05


# -- Singularities -----------------------------------------------------------------

SINGULAR = {
    # arm6 with the elbow straight (upper arm and forearm aligned); planar2 likewise.
    "arm6": np.array([0.0, 0.3, 0.0, 0.4, 1.2, 0.0]),
    "planar2": np.array([0.5, 0.0]),
}


def test_singular_pose_gives_finite_bounded_torque(robot, controller_model):
    """At an exactly singular pose (cond(J) ~ 1e16) the damped inverses give torques
    of the order of the gains times the error (measured 0.3-32 N m), where a plain
    J^-1 (cond(J) ~ 1e16 here) would be off by orders of magnitude. The bound,
    100 N m, tells the two apart."""
    model = controller_model(robot)
    task = TaskSpace(model, axes=ROBOT_SETUPS[robot].axes)
    context = model.CreateDefaultContext()
    model.SetPositions(context, SINGULAR[robot])
    singular_values = np.linalg.svd(task.jacobian(context), compute_uv=False)
    assert singular_values[-1] < 1e-9, "the test pose must be exactly singular"
    m, n = task.num_axes, model.num_positions()
    x_r = task.pose(context) + 0.01
    state = np.concatenate([SINGULAR[robot], np.zeros(n)])
    for controller, extra in (
        (InverseJacobianController(task, 100.0), {}),
        (
            TaskInverseDynamicsController(task, 100.0, 20.0),
            dict(desired_velocity=np.zeros(m), desired_acceleration=np.zeros(m)),
        ),
    ):
        c = controller.CreateDefaultContext()
        controller.get_input_port_estimated_state().FixValue(c, state)
        controller.get_input_port_desired_pose().FixValue(c, x_r)
        for name, value in extra.items():
            getattr(controller, f"get_input_port_{name}")().FixValue(c, value)
        u = controller.get_output_port_actuation().Eval(c)
        assert np.all(np.isfinite(u)) and np.abs(u).max() < 100.0, (type(controller), u)


# -- Property-based: random states and references to every controller -------------------


def _controllers(model, robot):
    task = TaskSpace(model, axes=ROBOT_SETUPS[robot].axes)
    return (
        model,
        task,
        [
            JointPdController(model, 100.0, 10.0),
            JointPdController(model, 100.0, 10.0, use_reference_velocity=True),
            JointPdGravityController(model, 100.0, 10.0),
            JointInverseDynamicsController(model, 100.0, 20.0),
            TransposedJacobianController(task, 500.0),
            InverseJacobianController(task, 100.0),
            TaskPdGravityController(task, 500.0, 20.0),
            TaskInverseDynamicsController(task, 100.0, 20.0),
            TaskInverseDynamicsController(task, 100.0, 20.0, use_measured_force=True),
        ],
    )


@pytest.fixture(scope="session")
def controllers(controller_model):
    """Every law on each robot, with its model and task (one set per session)."""
    return {robot: _controllers(controller_model(robot), robot) for robot in ROBOTS}


finite = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    robot=st.sampled_from(ROBOTS),
    data=st.data(),
    bad=st.sampled_from([None, np.nan, np.inf]),
)
def test_random_inputs_give_finite_outputs_or_a_clear_error(controllers, robot, data, bad):
    model, task, laws = controllers[robot]
    for controller in laws:
        context = controller.CreateDefaultContext()
        ports = [controller.get_input_port(i) for i in range(controller.num_input_ports())]
        values = {
            port.get_name(): np.array(
                data.draw(st.lists(finite, min_size=port.size(), max_size=port.size()))
            )
            for port in ports
        }
        if bad is not None:
            name = data.draw(st.sampled_from(sorted(values)))
            values[name][data.draw(st.integers(0, values[name].size - 1))] = bad
        for port in ports:
            port.FixValue(context, values[port.get_name()])
        try:
            u = controller.get_output_port_actuation().Eval(context)
        except AngleSingularityError:
            continue
        except ValueError as error:
            assert bad is not None, f"{type(controller).__name__}: {error}"
            assert "is not finite" in str(error) and "input port" in str(error)
            continue
        assert bad is None, f"{type(controller).__name__} accepted a non-finite input"
        assert np.all(np.isfinite(u)), type(controller).__name__


# -- Bad input -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, key",
    [
        ("robot: planar2\nduraton: 1.0\n", "duraton"),
        ("robot: planar2\nduration: fast\n", "duration"),
        ("wall:\n  ofset: 0.01\n", "wall"),
        ("kp: [1.0, oops]\n", "kp"),
    ],
)
def test_yaml_errors_name_the_key(tmp_path, text, key, capsys):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=key):
        load_scenario_file(str(path))
    assert main(["run", "ignored", "--config", str(path), "--no-meshcat"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]


def test_yaml_file_round_trip(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(
        "robot: planar2\ncontroller: force-direct\nduration: 0.3\nkd: 40\n"
        "wall: {offset: 0.01, hydroelastic_modulus: 1.0e7}\n"
    )
    config = load_scenario_file(str(path))
    assert (config.robot, config.controller, config.kd) == ("planar2", "force-direct", 40)
    assert config.wall.surface_x == pytest.approx(0.61)
    assert simulate(config).t[-1] == pytest.approx(0.3)


@pytest.mark.parametrize(
    "overrides, match",
    [
        (dict(duration=-1.0), "duration must be > 0"),
        (dict(duration="long"), "duration must be a number, got 'long'"),
        (dict(time_step=0.0), "time_step must be > 0"),
        (dict(control_period=0.0005), "control_period"),
        (dict(controller="nope"), "valid controllers: joint-pd"),
        (dict(robot="nope"), "valid robots: arm6, planar2"),
        (dict(reference="circle"), "valid references: waypoints, hold"),
        (dict(payload_mass=-1.0), "payload_mass must be >= 0"),
        (dict(force_reference=float("nan")), "force_reference must be finite"),
        (dict(wall=WallConfig(hydroelastic_modulus=1e6, friction=0.3)), None),
        (dict(model_mass_scale=0.0), "model.mass_scale must be > 0"),
        (dict(colour="red"), "unknown key 'colour'"),
        (dict(forse_reference=5.0), "did you mean force_reference"),
        (dict(kp=[1.0, 2.0]), "kp must be a scalar or 6 numbers"),
    ],
)
def test_bad_configs_name_the_field(overrides, match):
    if match is None:
        load_scenario("joint-pd", **overrides)
        return
    with pytest.raises(ValueError, match=match):
        config = load_scenario("joint-pd", **overrides)
        simulate(config)
