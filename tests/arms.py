"""Third-party robot descriptions for the tests: the fixed-base arms of the PyPI
package example-robot-data (BSD-2-Clause; descriptions the project did not
write), with what each needs beyond its file."""

import functools
import importlib.metadata
from pathlib import Path

from drake_control import load_scenario, simulate
from drake_control.robot_file import RobotOptions

ROBOTS = Path(
    importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
)
UR5 = str(ROBOTS / "ur_description/urdf/ur5_robot.urdf")
PANDA = str(ROBOTS / "panda_description/urdf/panda.urdf")
XARM7 = str(ROBOTS / "xarm_description/urdf/xarm7.urdf")
FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}

REDUNDANT = {
    "panda": dict(
        robot=PANDA, flange="panda_link8", robot_options=RobotOptions(locked_joints=FINGERS)
    ),
    "xarm7": dict(robot=XARM7, flange="link_eef"),
}
"""The redundant arms (7 joints for 6 task axes) and their settings."""


@functools.cache
def run_redundant(arm: str, name: str, **overrides):
    """simulate() of scenario `name` on the redundant `arm`, once per session."""
    return simulate(load_scenario(name, **REDUNDANT[arm], **overrides))
