"""The shipped robots' scenario setups: start poses, branches and default motions.

A `RobotSetup` says what a scenario needs to know of a robot beyond its
model file: its task axes, the tool's home pose 2.5 cm before the nominal
wall, an IK guess on the intended branch, and the offsets of its motions;
`task_path` and `joint_waypoint_trajectory` turn them into references.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_control.kinematics import AXES
from drake_control.models import check_robot
from drake_control.references import (
    Circle,
    Hold,
    PointToPoint,
    Sequence,
    TaskPath,
    joint_trajectory,
)

if TYPE_CHECKING:
    from drake_control.config import ScenarioConfig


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


_HALF_PI = float(np.pi / 2)
ROBOT_SETUPS: dict[str, RobotSetup] = {
    # The tool points along +x: (phi, theta, psi) = (pi/2, 0, pi/2), far from
    # the angle singularity at theta = +-pi/2.
    "arm6": RobotSetup(
        axes=AXES,
        home_pose=(0.56, 0.10, 0.45, _HALF_PI, 0.0, _HALF_PI),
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

_SEGMENT = 1.0
"""Duration [s] of each joint-waypoint segment and of each task motion."""
_HOLD = 0.5
"""Rest [s] before a reference starts to move."""
_APPROACH = 1.5
"""Time [s] force-parallel presses before it starts to slide."""
_CIRCLE_RADIUS = 0.06
"""[m]; the circle lies behind home, away from the wall."""
_CIRCLE_TIME = 3.0
"""[s] of one turn of the circle."""
_LINE_TIME = 1.5
"""[s] of each way of the line (there and back)."""
_POINT_TIME = 1.0
"""[s] of the move of the "point" and "position" references."""


def task_path(
    config: ScenarioConfig, setup: RobotSetup, reference: str, tip_radius: float
) -> TaskPath:
    """Returns the task reference `reference` of a task or force scenario;
    `tip_radius` [m] is the tool tip's (the "position" reference aims its
    surface `config.position_depth` inside the nominal face)."""
    home = np.array(setup.home_pose)
    hold = Hold(home, _HOLD)
    if reference in ("hold", "press"):
        return hold
    if reference == "line":
        end = home + np.array(setup.line_offset)
        return Sequence(
            [
                hold,
                PointToPoint(home, end, _LINE_TIME),
                Hold(end, _HOLD),
                PointToPoint(end, home, _LINE_TIME),
            ]
        )
    if reference == "point":
        end = home + np.array(setup.line_offset)
        return Sequence([hold, PointToPoint(home, end, _POINT_TIME)])
    if reference == "circle":
        u, v = (np.array(d, float) for d in setup.circle_directions)
        # The centre is home - r u: with u along +x the circle lies behind
        # home, away from the wall.
        if "x" in setup.axes and u[setup.axes.index("x")] < 0:
            u = -u
        return Sequence([hold, Circle(home, _CIRCLE_RADIUS, u, v, duration=_CIRCLE_TIME)])
    if reference == "position":
        # Pure position control against the wall: aim just inside the nominal face.
        target = home.copy()
        target[setup.axes.index("x")] = config.wall.distance - tip_radius + config.position_depth
        return Sequence([hold, PointToPoint(home, target, _POINT_TIME)])
    if reference == "slide":
        # Press first (the approach takes about a second), then slide along
        # the wall at `slide_speed` on average.
        slide_time = config.duration - _APPROACH
        if slide_time <= 0 or config.slide_speed == 0:
            return Hold(home)
        end = home + config.slide_speed * slide_time * np.array(setup.slide_direction)
        return Sequence([Hold(home, _APPROACH), PointToPoint(home, end, slide_time)])
    raise AssertionError(reference)


def joint_waypoint_trajectory(robot: str, home_q: np.ndarray) -> PiecewisePolynomial:
    """The joint scenarios' reference "waypoints": the robot's waypoint offsets
    from `home_q`, one segment each after a rest."""
    waypoints = np.asarray(home_q) + np.array(ROBOT_SETUPS[check_robot(robot)].joint_offsets)
    return joint_trajectory(waypoints, _SEGMENT, hold=_HOLD)
