"""Third-party robot descriptions for the tests: the fixed-base arms of the PyPI
package example-robot-data (BSD-2-Clause; descriptions the project did not
write), with what each needs beyond its file."""

import functools
import importlib.metadata
from pathlib import Path

from drake_control import load_scenario, simulate
from drake_control.robots.robot_file import RobotOptions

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


class Arm:
    """A fixed-base arm of example-robot-data and what it needs beyond its file."""

    def __init__(self, path: str, flange: str, locks: dict | None = None, axes: tuple = ()):
        self.path, self.flange = path, flange
        self.locks = dict(locks or {})
        self.axes = tuple(axes)
        """The task axes for an arm of fewer than six joints (empty: all six)."""

    @property
    def file(self) -> str:
        return str(ROBOTS / self.path)

    def options(self) -> RobotOptions:
        return RobotOptions(locked_joints=self.locks, task_axes=list(self.axes))


_UR = "ur_description/urdf/"
ARMS = {
    arm.path: arm
    for arm in [
        *(
            Arm(f"{_UR}{name}.urdf", "tool0")
            for name in (
                "ur3_robot",
                "ur3_joint_limited_robot",
                "ur3_gripper",
                "ur5_robot",
                "ur5_joint_limited_robot",
                "ur5_gripper",
                "ur10_robot",
                "ur10_joint_limited_robot",
            )
        ),  # fmt: skip
        Arm("panda_description/urdf/panda.urdf", "panda_link8", FINGERS),
        Arm("panda_description/urdf/panda_collision.urdf", "panda_link8", FINGERS),
        Arm("xarm_description/urdf/xarm7.urdf", "link_eef"),
        Arm("z1_description/urdf/z1.urdf", "link06", {"jointGripper": 0.0}),
        Arm("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
        Arm(
            "so_arm_description/urdf/so100.urdf",
            "gripper",
            {"gripper": 0.0},
            ("x", "y", "z", "theta", "psi"),
        ),
        Arm(
            "so_arm_description/urdf/so101.urdf",
            "gripper_link",
            {"gripper": 0.0},
            ("x", "y", "z", "theta", "psi"),
        ),
        Arm(
            "talos_data/robots/talos_left_arm.urdf", "arm_left_7_link", {"gripper_left_joint": 0.0}
        ),
        Arm(
            "finger_edu_description/robots/finger_edu.urdf", "finger_tip_link", axes=("x", "y", "z")
        ),
    ]
}
"""Every fixed-base serial arm of example-robot-data, by its path there."""

NOT_ARMS = {
    "ur_description/urdf/ur3.urdf": "no robot: the file is an empty <robot> (a xacro leftover)",
    **{
        f"double_pendulum_description/urdf/{name}.urdf": "a double pendulum (2 joints), a "
        "swing-up benchmark whose tip stays behind its pivot"
        for name in ("double_pendulum", "double_pendulum_continuous", "double_pendulum_simple")
    },
    "asr_twodof_description/urdf/TwoDofs.urdf": "a two-link planar benchmark (2 joints)",
    "allegro_hand_description": "a hand: four fingers on one palm, not one chain",
    "baxter_description": "two arms and a head on one torso, not one chain",
    **{
        folder: "a legged, flying or mobile robot (a floating base, several chains)"
        for folder in (
            "a1_description",
            "alex_description",
            "alexander_description",
            "anymal_b_simple_description",
            "anymal_c_simple_description",
            "b1_description",
            "bolt_description",
            "borinot_description",
            "cassie_description",
            "centauro_description",
            "g1_description",
            "go1_description",
            "go2_description",
            "hector_description",
            "hextilt_description",
            "human_description",
            "hyq_description",
            "icub_description",
            "iris_description",
            "laikago_description",
            "pr2_description",
            "quadruped_description",
            "romeo_description",
            "simple_humanoid_description",
            "solo_description",
            "tiago_description",
            "tiago_pro_description",
        )
    },  # fmt: skip
    **{
        f"talos_data/robots/{name}.urdf": "the Talos humanoid (its left arm alone is an arm)"
        for name in (
            "talos_full_v2",
            "talos_full_v2_box",
            "talos_reduced",
            "talos_reduced_box",
            "talos_reduced_corrected",
        )
    },  # fmt: skip
}
"""The other descriptions of example-robot-data (by path, or by folder), and why
they are not arms the scenarios take."""


def descriptions() -> list[str]:
    """Every URDF and SDF file of example-robot-data, by its path there."""
    return sorted(
        str(path.relative_to(ROBOTS))
        for suffix in ("urdf", "sdf")
        for path in ROBOTS.rglob(f"*.{suffix}")
    )
