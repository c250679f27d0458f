"""Robots from the user's own description files: a UR5 and a Franka Panda from
the PyPI package example-robot-data (BSD-2-Clause; descriptions the project
did not write), and small models in tests/data for what must be refused."""

import functools
import importlib.metadata
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_control import build_scenario, load_scenario, load_scenario_file, simulate
from drake_control.errors import InputError
from drake_control.robots.models import make_controller_model
from drake_control.robots.robot_file import RobotOptions
from drake_control.robots.setups import HOME_GAP
from drake_control.scenarios.results import CHATTER_TOLERANCE, alternation

ROBOTS = Path(
    importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
)
UR5 = str(ROBOTS / "ur_description/urdf/ur5_robot.urdf")
PANDA = str(ROBOTS / "panda_description/urdf/panda.urdf")
FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
DATA = Path(__file__).parent / "data"


def ur5(name, **overrides):
    return load_scenario(name, robot=UR5, flange="tool0", **overrides)


def panda(name, **overrides):
    options = RobotOptions(locked_joints=FINGERS)
    return load_scenario(
        name, robot=PANDA, flange="panda_link8", robot_options=options, **overrides
    )


@functools.cache
def run(robot, name, **overrides):
    return simulate({"ur5": ur5, "panda": panda}[robot](name, **overrides))


# -- The model ----------------------------------------------------------------


def test_ur5_gets_its_transmissions_actuators_and_our_tool_on_its_flange():
    model = make_controller_model(UR5, flange="tool0")
    assert model.num_positions() == 6 and model.num_actuators() == 6
    limits = [model.get_joint_actuator(a).effort_limit() for a in model.GetJointActuatorIndices()]
    assert limits == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0], "the file's effort limits"
    sensor = model.GetJointByName("ft_sensor")
    assert sensor.parent_body().name() == "tool0" and sensor.child_body().name() == "tool"
    assert model.HasFrameNamed("tool_tip")


def test_panda_gets_actuators_and_damping_where_its_file_has_none():
    model = make_controller_model(
        PANDA, flange="panda_link8", options=RobotOptions(locked_joints=FINGERS)
    )
    assert model.num_positions() == 7, "the fingers are welded"
    limits = [model.get_joint_actuator(a).effort_limit() for a in model.GetJointActuatorIndices()]
    assert limits == [87.0] * 4 + [12.0] * 3, "from the joints' <limit effort>"
    # The locked finger sits at its position: 2 cm from the hand along its axis.
    context = model.CreateDefaultContext()
    finger = model.GetBodyByName("panda_leftfinger").body_frame()
    hand = model.GetBodyByName("panda_hand").body_frame()
    p = finger.CalcPose(context, hand).translation()
    assert abs(abs(p[1]) - 0.02) < 1e-12, p


def test_the_derived_home_faces_the_wall_just_before_it():
    scenario = build_scenario(ur5("force-parallel"))
    x, _ = scenario.task.pose_and_jacobian(scenario.q0)
    wall = scenario.config.wall.distance
    assert x[0] == pytest.approx(wall - scenario.tip_radius - HOME_GAP, abs=1e-9)
    np.testing.assert_allclose(x[3:], [np.pi / 2, 0.0, np.pi / 2], atol=1e-9)
    assert np.all(np.abs(scenario.q0) <= np.pi), "turned toward zero where the limits allow"


# -- The laws on a third-party arm ---------------------------------------------


def test_ur5_joint_inverse_dynamics_error_follows_7_19(critically_damped):
    """As for arm6: e(t) = e0 (1 + w t) exp(-w t) within 2 % of |e0|."""
    omega = 12.0
    offset = [0.05, -0.05, -0.05, 0.05, 0.05, 0.05]
    result = run(
        "ur5", "joint-inverse-dynamics", reference="hold", duration=1.0,
        kp=omega**2, kd=2 * omega, initial_offset=tuple(offset),
    )  # fmt: skip
    assert np.abs(result.force_contact).max() == 0.0, "the arm must stay in free space"
    e0 = -np.asarray(offset)
    error = result.q_desired - result.q
    assert np.abs(error - critically_damped(e0, omega, result.t)).max() < 0.02 * np.abs(e0).max()
    assert np.abs(error[-1]).max() < 1e-3 * np.abs(e0).max()


@pytest.mark.parametrize("reference", ["line", "circle"])
def test_ur5_task_inverse_dynamics_tracks_with_sub_millimetre_error(reference):
    result = run("ur5", "task-inverse-dynamics", reference=reference)
    assert result.metrics["max_position_error_mm"] < 1.0, result.metrics
    assert result.metrics["max_orientation_error_deg"] < 0.1, result.metrics
    assert np.ptp(result.x_desired[:, 1]) + np.ptp(result.x_desired[:, 2]) > 0.1, "it moves"


@pytest.mark.slow
def test_ur5_force_parallel_presses_and_slides_without_chatter():
    result = run("ur5", "force-parallel")
    metrics = result.metrics
    assert abs(metrics["steady_contact_force_N"] - 10.0) < 0.1, metrics
    assert metrics["max_tangential_error_mm"] < 3.0, metrics
    assert np.ptp(result.x_trajectory[:, 1]) > 0.1, "it slides"
    # The force-stability criteria (tests/test_force_stability.py).
    assert metrics["force_ripple_std_N"] < max(0.005 * 10.0, 0.02), metrics
    assert metrics["actuation_chatter_Nm"] < CHATTER_TOLERANCE, metrics
    last, half = result.t >= result.t[-1] - 1.0, result.t >= result.t[-1] - 0.5
    force = result.force_contact[:, :1]
    assert alternation(force[half]) <= 1.5 * alternation(force[last & ~half]) + 1e-3


def test_the_models_own_tool_frame_is_controlled_when_asked():
    options = RobotOptions(tool_frame="tool0")
    config = load_scenario(
        "task-inverse-dynamics", robot=UR5, robot_options=options, reference="line"
    )
    scenario = build_scenario(config)
    tip = scenario.task.model.GetFrameByName("tool_tip")
    assert tip.body().name() == "tool0" and not scenario.plant.HasBodyNamed("tool")
    result = simulate(scenario)
    assert result.metrics["max_position_error_mm"] < 1.0, result.metrics
    assert np.ptp(result.x_desired[:, 1]) > 0.05, "it moves"
    with pytest.raises(InputError, match="needs the scenarios' tool on the flange"):
        build_scenario(load_scenario("force-parallel", robot=UR5, robot_options=options))


# -- A redundant arm with fingers ----------------------------------------------


def test_panda_with_locked_fingers_joint_inverse_dynamics_follows_7_19(critically_damped):
    omega = 12.0
    offset = [0.05, -0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
    result = run(
        "panda", "joint-inverse-dynamics", reference="hold", duration=1.0,
        kp=omega**2, kd=2 * omega, initial_offset=tuple(offset),
    )  # fmt: skip
    assert np.abs(result.force_contact).max() == 0.0
    e0 = -np.asarray(offset)
    error = result.q_desired - result.q
    assert np.abs(error - critically_damped(e0, omega, result.t)).max() < 0.02 * np.abs(e0).max()


def test_panda_task_pd_gravity_brings_the_tool_to_its_pose():
    """7.30 takes a redundant arm as written (J^T); nothing in it acts on the
    self-motion, which only the joints' own damping (0.003 N m s) and the
    task damping through the arm's dynamics slow, so the tool settles slowly:
    within 1.5 mm of the pose 2 s after the move."""
    result = run("panda", "task-pd-gravity", reference="point", duration=3.0)
    assert result.metrics["max_position_error_mm"] > 10.0, "it moved"
    error = np.abs(result.x_desired[-1, :3] - result.x[-1, :3]).max()
    assert error < 1.5e-3, f"position error {error:.2e} m"


# -- What cannot be taken: one line that says why -------------------------------


@pytest.mark.parametrize(
    "robot, flange, options, words",
    [
        (PANDA, "panda_link8", {}, ["panda_finger_joint1", "lock them", "locked_joints"]),
        (UR5, "", {}, ["give the flange frame", "tool0"]),
        (UR5, "gripper", {}, ["no frame 'gripper'", "tool0"]),
        (str(DATA / "floating_base.urdf"), "arm", {}, ["'free'", "floating base"]),
        (str(DATA / "ball_joint.sdf"), "arm", {}, ["'shoulder'", "ball", "revolute or prismatic"]),
        (str(DATA / "broken.urdf"), "a", {}, ["not valid XML"]),
        (str(DATA / "unknown_package.urdf"), "base", {}, ["package 'nowhere_pkg'", "--package"]),
        (str(DATA / "missing.urdf"), "a", {}, ["does not exist"]),
        (PANDA, "panda_link8", {"locked_joints": {"gripper": 0.0}}, ["no joint 'gripper'"]),
        (UR5, "tool0", {"effort_limits": [1.0]}, ["effort_limits has 1 values", "6 arm joints"]),
    ],
)
def test_what_the_laws_cannot_take_is_one_line_naming_it(robot, flange, options, words):
    with pytest.raises(InputError) as error:
        build_scenario(
            load_scenario(
                "joint-pd", robot=robot, flange=flange, robot_options=RobotOptions(**options)
            )
        )
    message = str(error.value)
    assert "\n" not in message, message
    for word in words:
        assert word in message, message


def test_a_package_folder_given_by_the_user_resolves_its_uris():
    options = RobotOptions(packages={"nowhere_pkg": str(DATA)})
    with pytest.raises(InputError, match="no joint moves the flange"):
        make_controller_model(str(DATA / "unknown_package.urdf"), flange="base", options=options)


def test_flange_is_refused_for_a_shipped_robot():
    with pytest.raises(InputError, match="flange is for a robot from a URDF or SDF file"):
        load_scenario("joint-pd", robot="arm6", flange="tool0")


# -- The command line and YAML ---------------------------------------------------


def test_yaml_names_a_robot_file_with_its_options(tmp_path):
    path = tmp_path / "panda.yaml"
    path.write_text(
        f"robot: {PANDA}\nflange: panda_link8\ncontroller: joint-pd-gravity\n"
        "robot_options:\n  locked_joints: {panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}\n"
        "  joint_damping: 0.5\n"
    )
    config = load_scenario_file(str(path))
    assert config.robot == PANDA and config.flange == "panda_link8"
    assert config.robot_options.locked_joints == FINGERS
    assert build_scenario(config).plant.num_positions() == 7


def test_cli_runs_a_robot_file_and_explains_a_missing_lock():
    command = [sys.executable, "-m", "drake_control.cli", "run", "joint-pd-gravity"]
    command += ["--robot", PANDA, "--flange", "panda_link8", "--duration", "0.2", "--no-meshcat"]
    refused = subprocess.run(command, capture_output=True, text=True)
    assert refused.returncode == 2
    assert "lock them at a position (--lock NAME=VALUE" in refused.stderr
    locks = [f"--lock={joint}={value}" for joint, value in FINGERS.items()]
    done = subprocess.run(command + locks, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "joint-pd-gravity on" in done.stdout
