"""The scenarios' reference motions, from a robot's setup and the config's
`motion` section: the task paths (hold, line, point, circle, position,
press, slide) and the joint waypoints."""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_control.kinematics.task_space import in_task_axes
from drake_control.references.trajectories import (
    Circle,
    Hold,
    PointToPoint,
    Sequence,
    TaskPath,
    joint_trajectory,
)
from drake_control.robots.setups import CIRCLE_RADIUS, SEGMENT, SLIDE_SPEED, RobotSetup
from drake_control.scenarios.config import ScenarioConfig

_HOLD = 0.5
"""Rest [s] before a reference starts to move."""
_APPROACH = 1.5
"""Time [s] force-parallel presses before it starts to slide."""
_CIRCLE_TIME = 3.0
"""[s] of one turn of the circle."""
_LINE_TIME = 1.5
"""[s] of each way of the line (there and back)."""
_POINT_TIME = 1.0
"""[s] of the move of the "point" and "position" references."""


def task_path(config: ScenarioConfig, setup: RobotSetup, tip_radius: float) -> TaskPath:
    """Returns the task reference `config.reference` of a task or force scenario
    (`config` resolved);
    `tip_radius` [m] is the tool tip's (the "position" reference aims its
    surface `config.motion.position_depth` inside the nominal face)."""
    reference = config.reference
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
        # The centre is home - r u: with u along the normal n the circle lies
        # behind home, away from the wall.
        if u @ in_task_axes(setup.axes, config.wall.unit_normal) < 0:
            u = -u
        radius = CIRCLE_RADIUS * setup.scale
        return Sequence([hold, Circle(home, radius, u, v, duration=_CIRCLE_TIME)])
    if reference == "position":
        # Pure position control against the wall: aim just inside the nominal face.
        normal = in_task_axes(setup.axes, config.wall.unit_normal)
        depth = config.motion.position_depth
        target = home + (config.wall.nominal_x - tip_radius + depth - normal @ home) * normal
        return Sequence([hold, PointToPoint(home, target, _POINT_TIME)])
    if reference == "slide":
        # Press first (the approach takes about a second), then slide along
        # the wall at `slide_speed` on average.
        slide_time = config.duration - _APPROACH
        speed = slide_speed(config, setup)
        if slide_time <= 0 or speed == 0:
            return Hold(home)
        end = home + speed * slide_time * np.array(setup.slide_direction)
        return Sequence([Hold(home, _APPROACH), PointToPoint(home, end, slide_time)])
    raise AssertionError(reference)


def slide_speed(config: ScenarioConfig, setup: RobotSetup) -> float:
    """[m/s] The slide's speed: `motion.slide_speed`, or SLIDE_SPEED times the
    robot's scale."""
    speed = config.motion.slide_speed
    return SLIDE_SPEED * setup.scale if speed is None else float(speed)


SLIDE_START = _APPROACH
"""Time [s] at which force-parallel starts to slide."""


def joint_waypoint_trajectory(setup: RobotSetup, home_q: np.ndarray) -> PiecewisePolynomial:
    """The joint scenarios' reference "waypoints": the setup's waypoint offsets
    from `home_q`, one segment each after a rest."""
    waypoints = np.asarray(home_q) + np.array(setup.joint_offsets)
    return joint_trajectory(waypoints, SEGMENT, hold=_HOLD)
