"""The robots' scenario setups: start poses, branches and default motions.

A `RobotSetup` says what a scenario needs to know of a robot beyond its
model file: its task axes, the tool's home pose 2.5 cm before the nominal
wall, an IK guess on the intended branch, and the offsets of its motions;
`task_path` and `joint_waypoint_trajectory` turn them into references. The
shipped robots' setups are written out; `robot_setup` derives one for a
robot from a file (`derive_setup`).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_control.errors import InputError
from drake_control.kinematics import AXES, TaskSpace, check_axes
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


def joint_waypoint_trajectory(setup: RobotSetup, home_q: np.ndarray) -> PiecewisePolynomial:
    """The joint scenarios' reference "waypoints": the setup's waypoint offsets
    from `home_q`, one segment each after a rest."""
    waypoints = np.asarray(home_q) + np.array(setup.joint_offsets)
    return joint_trajectory(waypoints, _SEGMENT, hold=_HOLD)


HOME_GAP = 0.025
"""[m] between the tool tip's surface at home and the nominal wall."""


def robot_setup(config: ScenarioConfig, model, tip_radius: float) -> RobotSetup:
    """The setup of `config.robot`: a shipped robot's own, or the one derived
    for a robot from a file on its controller model `model`."""
    robot = check_robot(config.robot)
    if robot in ROBOT_SETUPS:
        return ROBOT_SETUPS[robot]
    options = config.robot_options
    key = (robot, config.flange, repr(options), config.wall.distance, tip_radius)
    if key not in _DERIVED:
        _DERIVED[key] = derive_setup(model, options, config.wall.distance, tip_radius)
    return _DERIVED[key]


_DERIVED: dict[tuple, RobotSetup] = {}
"""The derived setups, by what they are derived from (a search takes ~1 s)."""

# The motions of a derived setup, as for arm6 (task axes x y z phi theta psi):
# away from the wall and back, the circle in the wall's plane, the slide along y.
_LINE_OFFSET = (-0.08, 0.12, 0.10, 0.0, 0.15, -0.25)
_WAYPOINT_DISPLACEMENTS = (_LINE_OFFSET, (-0.10, -0.10, -0.06, 0.0, -0.10, 0.20))
_FACING_WALL = (_HALF_PI, 0.0, _HALF_PI)
"""(phi, theta, psi) of a tool along +x, into the wall (as arm6's home)."""
_HOME_HEIGHTS = np.linspace(0.1, 0.7, 7)
_RANDOM_GUESSES = 12


def derive_setup(model, options, wall_distance: float, tip_radius: float) -> RobotSetup:
    """Derives a robot's setup from its controller model: the home pose faces
    the wall 2.5 cm before it, at the height (y = 0) and on the IK branch,
    searched from seeded guesses, where the arm is farthest from a
    singularity (largest smallest singular value of J) and every motion of
    the scenarios is reachable."""
    n = model.num_positions()
    axes = check_axes(options.task_axes or AXES)
    if len(axes) > n:
        raise InputError(
            f"the robot has {n} joints for {len(axes)} task axes; give "
            f"robot_options.task_axes (at most {n} of {', '.join(AXES)})"
        )
    task = TaskSpace(model, axes=axes)
    rows = [AXES.index(a) for a in axes]
    line = np.array(_LINE_OFFSET)[rows]
    circle = (tuple(np.eye(6)[1][rows]), tuple(np.eye(6)[2][rows]))
    guesses = [np.asarray(options.ik_guess, float)] if options.ik_guess else _guesses(model)
    if options.home_pose:
        homes = [np.asarray(options.home_pose, float)]
    else:
        x = wall_distance - tip_radius - HOME_GAP
        homes = [np.array([x, 0.0, z, *_FACING_WALL])[rows] for z in _HOME_HEIGHTS]
    candidates = []
    for home in homes:
        for guess in guesses:
            try:
                q = _nearest_zero(model, task.solve_ik(home, guess))
            except ValueError:
                continue
            score = np.linalg.svd(task.pose_and_jacobian(q)[1], compute_uv=False)[-1]
            candidates.append((score, home, q))
    best = None
    for _, home, q in sorted(candidates, key=lambda c: -c[0]):
        try:
            ends = [task.solve_ik(home + d, q) for d in _displacements(line, circle, rows)]
        except ValueError:
            continue
        best = home, q, ends
        break
    if best is None:
        raise InputError(
            f"no reachable home pose facing the wall at x = {wall_distance} m (tool tip "
            f"{HOME_GAP} m before it, y = 0): move the wall (wall.distance) or give "
            f"robot_options.home_pose and robot_options.ik_guess"
        )
    home, q, ends = best
    return RobotSetup(
        axes=axes,
        home_pose=tuple(home),
        ik_guess=tuple(q),
        joint_offsets=((0.0,) * n, *(tuple(e - q) for e in ends[:2]), (0.0,) * n),
        line_offset=tuple(line),
        circle_directions=circle,
        slide_direction=circle[0],
    )


def _displacements(line, circle, rows):
    """The poses, relative to home, that the default motions pass: the joint
    waypoints, the line's end and the circle's far side and quarters."""
    u, v = (np.array(d) for d in circle)
    r = _CIRCLE_RADIUS
    return [
        *(np.array(d)[rows] for d in _WAYPOINT_DISPLACEMENTS),
        line,
        -2 * r * u,
        r * (v - u),
        -r * (u + v),
    ]


def _guesses(model) -> list[np.ndarray]:
    """Zero, the middle of the joint limits and seeded random configurations."""
    low, high = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
    low, high = np.maximum(low, -np.pi), np.minimum(high, np.pi)
    random = np.random.default_rng(0).uniform(low, high, (_RANDOM_GUESSES, low.size))
    return [np.clip(np.zeros(low.size), low, high), (low + high) / 2, *random]


def _nearest_zero(model, q):
    """`q` with each joint turned by whole turns toward 0 where its limits allow."""
    turns = 2 * np.pi * np.round(q / (2 * np.pi))
    low, high = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
    return np.where((q - turns >= low) & (q - turns <= high), q - turns, q)
