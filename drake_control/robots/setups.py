"""The robots' scenario setups: start poses, branches and default motions.

A `RobotSetup` says what a scenario needs to know of a robot beyond its
model file: its task axes, the tool's home pose 2.5 cm before the nominal
wall, an IK guess on the intended branch, and the offsets of its motions
(`drake_control.scenarios.motions` turns them into references). The shipped
robots' setups (for the default wall) are written out;
`drake_control.robots.derive.robot_setup` derives one for a robot from a
file, and for any robot in front of a face of another normal.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_control.kinematics.task_space import AXES
from drake_control.robots.wall import DEFAULT_WALL_DISTANCE


@dataclasses.dataclass(frozen=True)
class RobotSetup:
    """What a scenario needs to know of a robot beyond its model file."""

    axes: tuple[str, ...]
    """The task axes of the robot's task scenarios."""

    home_pose: tuple[float, ...]
    """The start pose of the tool tip (task axes), 2.5 cm before the nominal wall."""

    ik_guess: tuple[float, ...]
    """A configuration on the intended branch (elbow up, wrist clear)."""

    joint_offsets: tuple[tuple[float, ...], ...]
    """Waypoints of the joint scenarios, as offsets from home [rad]."""

    line_offset: tuple[float, ...]
    """End of the task line scenarios, as an offset from home (task axes)."""

    circle_directions: tuple[tuple[float, ...], tuple[float, ...]]
    """The circle's plane (two unit vectors of the task axes)."""

    slide_direction: tuple[float, ...]
    """Unit tangent (task axes) along which force-parallel slides."""

    wall_distance: float = DEFAULT_WALL_DISTANCE
    """[m] The nominal face the home pose faces (`wall.distance` where unset)."""

    scale: float = 1.0
    """The size of the motions (the circle, the slide's speed) relative to arm6's."""

    face_center: tuple[float, ...] | None = None
    """[m] The world point on whose projection the face is centred
    (`drake_control.robots.wall.face_center`); None: the default wall,
    standing on the floor in front (`drake_control.robots.wall.wall_pose`)."""


HALF_PI = float(np.pi / 2)
ROBOT_SETUPS: dict[str, RobotSetup] = {
    # The tool points along +x: (phi, theta, psi) = (pi/2, 0, pi/2), far from
    # the angle singularity at theta = +-pi/2.
    "arm6": RobotSetup(
        axes=AXES,
        home_pose=(0.56, 0.10, 0.45, HALF_PI, 0.0, HALF_PI),
        ik_guess=(-0.026, -0.108, 1.595, 1.655, 1.544, 0.0),
        joint_offsets=(
            (0.0,) * 6,
            (-0.45, -0.35, -0.45, -0.40, 0.40, 0.80),
            (0.40, 0.25, 0.35, 0.45, -0.30, -0.60),
            (0.0,) * 6,
        ),
        line_offset=(-0.08, 0.12, 0.10, 0.0, 0.15, -0.25),
        circle_directions=((0, 1, 0, 0, 0, 0), (0, 0, 1, 0, 0, 0)),
        slide_direction=(0, 1, 0, 0, 0, 0),
    ),
    "planar2": RobotSetup(
        axes=("x", "z"),
        home_pose=(0.56, 0.45),
        ik_guess=(0.73, -1.93),
        joint_offsets=((0.0, 0.0), (0.6, -0.4), (-0.4, -0.6), (0.0, 0.0)),
        line_offset=(-0.12, 0.15),
        circle_directions=((1, 0), (0, 1)),
        slide_direction=(0, 1),
    ),
}

SEGMENT = 1.0
"""Duration [s] of each joint-waypoint segment and of each task motion."""
CIRCLE_RADIUS = 0.06
"""[m] of the task scenarios' circle (times `RobotSetup.scale`); it lies
behind home, away from the wall."""
SLIDE_SPEED = 0.05
"""[m/s] Mean speed of force-parallel's slide, where `motion.slide_speed` is
None (times `RobotSetup.scale`)."""

HOME_GAP = 0.025
"""[m] between the tool tip's surface at home and the nominal wall."""

STANDARD_REACH = 0.85
"""[m] The smallest reach (from the first joint to the tool tip) that the
standard scene fits: the wall at 0.6 m, home heights of 0.1-0.7 m and arm6's
motions (arm6 and the UR5 reach 1.05 m with the tool). A smaller arm's scene
is scaled by reach / STANDARD_REACH."""
