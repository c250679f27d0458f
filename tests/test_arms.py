"""Every fixed-base arm of example-robot-data: listed (a new description cannot
go unnoticed), its hints right, and force-parallel from the command line
with the scenario's defaults (only --flange, --lock for its fingers and the
task axes of an arm of fewer than six joints)."""

import csv
import re
import subprocess
import sys

import pytest
from arms import ARMS, NOT_ARMS, descriptions

from drake_control import WallConfig, build_scenario, load_scenario, scenario_names, simulate
from drake_control.errors import InputError
from drake_control.robots.models import make_controller_model
from drake_control.robots.robot_file import RobotOptions


def test_every_description_of_example_robot_data_is_an_arm_or_says_why_not():
    unlisted = [
        path
        for path in descriptions()
        if path not in ARMS and path not in NOT_ARMS and path.split("/")[0] not in NOT_ARMS
    ]
    assert not unlisted, f"new descriptions: list them in tests/arms.py: {unlisted}"
    present = set(descriptions()) | {path.split("/")[0] for path in descriptions()}
    stale = [key for key in (*ARMS, *NOT_ARMS) if key not in present]
    assert not stale, f"listed but gone: {stale}"


@pytest.mark.parametrize("path", sorted(ARMS))
def test_without_a_flange_the_hint_names_the_arms_flange(path):
    arm = ARMS[path]
    with pytest.raises(InputError) as error:
        make_controller_model(arm.file, flange="", options=RobotOptions(locked_joints=arm.locks))
    message = str(error.value)
    assert "\n" not in message and "give the flange frame" in message, message
    assert re.search(rf"\b{re.escape(arm.flange)}\b", message), message


@pytest.mark.parametrize("path", sorted(path for path, arm in ARMS.items() if arm.locks))
def test_without_its_locks_the_hint_names_exactly_its_fingers(path):
    arm = ARMS[path]
    with pytest.raises(InputError) as error:
        make_controller_model(arm.file, flange=arm.flange)
    message = str(error.value)
    assert "\n" not in message and "lock them at a position" in message, message
    named = re.search(r"joints (.*?) do not move the flange", message).group(1).split(", ")
    assert sorted(named) == sorted(arm.locks), message


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(ARMS))
def test_the_arm_presses_with_force_parallel_from_the_command_line(path, tmp_path):
    """The steady contact force within 1 % of the default 10 N."""
    arm = ARMS[path]
    command = [sys.executable, "-m", "drake_control.cli", "run"]
    if arm.axes:  # an arm of fewer than six joints: its task axes in a config file
        config = tmp_path / "arm.yaml"
        config.write_text(
            f"controller: force-parallel\nrobot_options:\n  task_axes: [{', '.join(arm.axes)}]\n"
        )
        command += ["--config", str(config)]
    else:
        command += ["force-parallel"]
    command += ["--robot", arm.file, "--flange", arm.flange, "--no-meshcat", "--quiet"]
    command += [f"--lock={joint}={value}" for joint, value in arm.locks.items()]
    command += ["--csv", str(tmp_path / "run.csv")]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with open(tmp_path / "run.metrics.csv") as file:
        metrics = {row["metric"]: float(row["value"]) for row in csv.DictReader(file)}
    assert metrics["steady_contact_force_N"] == pytest.approx(10.0, rel=0.01), metrics
    assert "Traceback" not in done.stderr


SO100 = "so_arm_description/urdf/so100.urdf"


@pytest.mark.slow
@pytest.mark.parametrize("name", scenario_names())
def test_a_small_arm_of_five_joints_runs_every_law_with_its_defaults(name):
    """The SO-100 (reach 0.54 m, 5 joints, task axes x y z theta psi): its scene
    comes from its own workspace; every law runs without a failure."""
    arm = ARMS[SO100]
    result = simulate(
        load_scenario(name, robot=arm.file, flange=arm.flange, robot_options=arm.options())
    )
    metrics = result.metrics
    if name in ("task-inverse-dynamics", "joint-inverse-dynamics"):
        assert metrics["max_position_error_mm"] < 1.0, metrics
    if name.startswith("force"):
        assert metrics["steady_contact_force_N"] == pytest.approx(10.0, rel=0.01), metrics
    else:
        assert abs(result.force_contact).max() == 0.0, "its motions keep off the wall"


def test_a_wall_out_of_reach_says_what_was_missed_and_by_how_far():
    arm = ARMS["ur_description/urdf/ur5_robot.urdf"]
    config = load_scenario(
        "task-inverse-dynamics", robot=arm.file, flange=arm.flange, wall=WallConfig(distance=1.4)
    )
    with pytest.raises(InputError) as error:
        build_scenario(config)
    message = str(error.value)
    assert "\n" not in message, message
    assert "no home pose facing the wall at x = 1.4 m" in message, message
    assert "heights z = 0.10-0.70 m" in message, message
    assert re.search(r"out of reach at every height; at best \d+(\.\d+)? mm", message), message
    assert "move the wall (wall.distance)" in message, message
