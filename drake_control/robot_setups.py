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
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_control.errors import InputError
from drake_control.inverse_kinematics import UnreachablePose
from drake_control.kinematics import AXES, TaskSpace, check_axes
from drake_control.models import DEFAULT_WALL_DISTANCE, check_robot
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

    wall_distance: float = DEFAULT_WALL_DISTANCE
    """[m] The nominal face the home pose faces (`wall.distance` where unset)."""

    scale: float = 1.0
    """The size of the motions (the circle, the slide's speed) relative to arm6's."""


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
SLIDE_SPEED = 0.05
"""[m/s] Mean speed of force-parallel's slide, where `slide_speed` is None
(scaled with a small arm's `RobotSetup.scale`)."""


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
        radius = _CIRCLE_RADIUS * setup.scale
        return Sequence([hold, Circle(home, radius, u, v, duration=_CIRCLE_TIME)])
    if reference == "position":
        # Pure position control against the wall: aim just inside the nominal face.
        target = home.copy()
        target[setup.axes.index("x")] = config.wall.nominal_x - tip_radius + config.position_depth
        return Sequence([hold, PointToPoint(home, target, _POINT_TIME)])
    if reference == "slide":
        # Press first (the approach takes about a second), then slide along
        # the wall at `slide_speed` on average.
        slide_time = config.duration - _APPROACH
        speed = SLIDE_SPEED * setup.scale if config.slide_speed is None else config.slide_speed
        if slide_time <= 0 or speed == 0:
            return Hold(home)
        end = home + speed * slide_time * np.array(setup.slide_direction)
        return Sequence([Hold(home, _APPROACH), PointToPoint(home, end, slide_time)])
    raise AssertionError(reference)


def joint_waypoint_trajectory(setup: RobotSetup, home_q: np.ndarray) -> PiecewisePolynomial:
    """The joint scenarios' reference "waypoints": the setup's waypoint offsets
    from `home_q`, one segment each after a rest."""
    waypoints = np.asarray(home_q) + np.array(setup.joint_offsets)
    return joint_trajectory(waypoints, _SEGMENT, hold=_HOLD)


HOME_GAP = 0.025
"""[m] between the tool tip's surface at home and the nominal wall."""

STANDARD_REACH = 0.85
"""[m] The smallest reach (from the first joint to the tool tip) that the
standard scene fits: the wall at 0.6 m, home heights of 0.1-0.7 m and arm6's
motions (arm6 and the UR5 reach 1.05 m with the tool). A smaller arm's scene
is scaled by reach / STANDARD_REACH."""


def robot_setup(config: ScenarioConfig, model, tip_radius: float) -> RobotSetup:
    """The setup of `config.robot`: a shipped robot's own, or the one derived
    for a robot from a file on its controller model `model` (its wall where
    `config.wall.distance` is None)."""
    robot = check_robot(config.robot)
    if robot in ROBOT_SETUPS:
        return ROBOT_SETUPS[robot]
    options = config.robot_options
    key = (robot, config.flange, repr(options), config.wall.distance, tip_radius)
    if key not in _DERIVED:
        _DERIVED[key] = derive_setup(
            model, options, config.wall.distance, tip_radius, label=Path(robot).name
        )
    return _DERIVED[key]


_DERIVED: dict[tuple, RobotSetup] = {}
"""The derived setups, by what they are derived from (a search takes ~1 s)."""

# The motions of a derived setup, as for arm6 (task axes x y z phi theta psi):
# away from the wall and back, the circle in the wall's plane, the slide along y.
_LINE_OFFSET = (-0.08, 0.12, 0.10, 0.0, 0.15, -0.25)
_WAYPOINT_DISPLACEMENTS = (_LINE_OFFSET, (-0.10, -0.10, -0.06, 0.0, -0.10, 0.20))
_MOTIONS = (
    "joint waypoint 1",
    "joint waypoint 2",
    "the line's end",
    "the circle's far side",
    "a quarter of the circle",
    "the other quarter of the circle",
)
"""What each of `_displacements` is, for messages."""
_FACING_WALL = (_HALF_PI, 0.0, _HALF_PI)
"""(phi, theta, psi) of a tool along +x, into the wall (as arm6's home)."""
_HOME_HEIGHTS = np.linspace(0.1, 0.7, 7)
_RANDOM_GUESSES = 12
_WORKSPACE_SAMPLES = 2000


def derive_setup(
    model, options, wall_distance: float | None, tip_radius: float, label: str = "the robot"
) -> RobotSetup:
    """Derives a robot's setup from its controller model: the home pose faces
    the wall 2.5 cm before it, at the height (y = 0) and on the IK branch,
    searched from seeded guesses, where the arm is farthest from a
    singularity (largest smallest singular value of J) and every motion of
    the scenarios is reachable.

    An arm that reaches less than STANDARD_REACH gets its scene scaled by
    its reach: the wall (where `wall_distance` is None) and the motions, and
    its home heights are searched over its own workspace. Raises InputError
    saying what could not be reached, and by how far, where nothing fits.
    """
    n = model.num_positions()
    axes = check_axes(options.task_axes or AXES)
    if len(axes) > n:
        raise InputError(
            f"the robot has {n} joints for {len(axes)} task axes; give "
            f"robot_options.task_axes (at most {n} of {', '.join(AXES)})"
        )
    task = TaskSpace(model, axes=axes)
    rows = [AXES.index(a) for a in axes]
    workspace = _Workspace(model)
    scale = min(1.0, workspace.reach / STANDARD_REACH)
    distance = DEFAULT_WALL_DISTANCE * scale if wall_distance is None else wall_distance
    line = np.array(_LINE_OFFSET)[rows] * _position_scale(rows, scale)
    circle = _circle_plane(axes)
    guesses = [np.asarray(options.ik_guess, float)] if options.ik_guess else _guesses(model)
    x_home = distance - tip_radius - HOME_GAP
    if options.home_pose:
        homes = [np.asarray(options.home_pose, float)]
    else:
        heights = _HOME_HEIGHTS if scale == 1.0 else workspace.heights(x_home)
        homes = [np.array([x_home, 0.0, z, *_FACING_WALL])[rows] for z in heights]
    candidates, misses = [], []
    for home in homes:
        closest = None
        for guess in guesses:
            try:
                q = _nearest_zero(model, task.solve_ik(home, guess))
            except UnreachablePose as miss:
                closest = _closer(closest, miss.error)
                continue
            score = np.linalg.svd(task.pose_and_jacobian(q)[1], compute_uv=False)[-1]
            candidates.append((score, home, q))
        if closest is not None and not any(c[1] is home for c in candidates):
            misses.append(("the home pose", home, closest))
    best = None
    for _, home, q in sorted(candidates, key=lambda c: -c[0]):
        ends = []
        for name, d in zip(_MOTIONS, _displacements(line, circle, rows, scale), strict=True):
            try:
                ends.append(task.solve_ik(home + d, q))
            except UnreachablePose as miss:
                misses.append((name, home, miss.error))
                break
        else:
            best = home, q, ends
            break
    if best is None:
        raise InputError(_no_home_message(label, axes, distance, homes, candidates, misses))
    home, q, ends = best
    return RobotSetup(
        axes=axes,
        home_pose=tuple(home),
        ik_guess=tuple(q),
        joint_offsets=((0.0,) * n, *(tuple(e - q) for e in ends[:2]), (0.0,) * n),
        line_offset=tuple(line),
        circle_directions=circle,
        slide_direction=circle[0],
        wall_distance=float(distance),
        scale=scale,
    )


class _Workspace:
    """Where the tool tip of `model` can go: seeded random configurations
    within the joint limits, their tip positions, the reach."""

    def __init__(self, model):
        positions = TaskSpace(model, axes=("x", "y", "z"))
        low, high = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
        low, high = np.maximum(low, -np.pi), np.minimum(high, np.pi)
        q = np.random.default_rng(0).uniform(low, high, (_WORKSPACE_SAMPLES, low.size))
        self.tips = positions.batch_kinematics(q, jacobian=False)[0]
        first = next(
            model.get_joint(i)
            for i in model.GetJointIndices()
            if model.get_joint(i).num_velocities()
        )
        self.shoulder = (
            first.frame_on_child().CalcPoseInWorld(model.CreateDefaultContext()).translation()
        )
        self.reach = float(np.linalg.norm(self.tips - self.shoulder, axis=1).max())

    def heights(self, x: float, count: int = 7) -> np.ndarray:
        """Heights [m] at which the tip reaches the plane at `x` near y = 0:
        quantiles of the sampled tips within a tenth of the reach of it."""
        near = self.tips[
            (np.abs(self.tips[:, 0] - x) < 0.1 * self.reach)
            & (np.abs(self.tips[:, 1]) < 0.1 * self.reach)
        ]
        if len(near) < count:
            return self.shoulder[2] + self.reach * np.linspace(-0.5, 0.5, count)
        return np.quantile(near[:, 2], np.linspace(0.1, 0.9, count))


def _position_scale(rows, scale: float) -> np.ndarray:
    """Per task row, `scale` for a position axis and 1 for an angle."""
    return np.where(np.array(rows) < 3, scale, 1.0)


def _circle_plane(axes) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Two unit vectors of the task axes: the wall's plane (y, z) where both are
    controlled, else the plane of the first two position axes."""
    positions = [a for a in axes if a in ("x", "y", "z")]
    plane = ("y", "z") if {"y", "z"} <= set(positions) else tuple(positions[:2])
    if len(plane) < 2:
        raise InputError(
            f"the task axes {axes} hold {len(positions)} position axis; the scenarios' motions "
            f"need two of x, y, z"
        )
    eye = np.eye(len(axes))
    return tuple(eye[axes.index(plane[0])]), tuple(eye[axes.index(plane[1])])


def _closer(best: np.ndarray | None, error: np.ndarray) -> np.ndarray:
    """The smaller of two pose errors."""
    return error if best is None or np.linalg.norm(error) < np.linalg.norm(best) else best


def _how_far(axes, error: np.ndarray) -> str:
    """A pose error in words: millimetres and degrees."""
    positions = [i for i, a in enumerate(axes) if a in ("x", "y", "z")]
    angles = [i for i, a in enumerate(axes) if a not in ("x", "y", "z")]
    words = [f"{1e3 * np.linalg.norm(error[positions]):.0f} mm"]
    if angles:
        words.append(f"{np.degrees(np.linalg.norm(error[angles])):.1f} deg")
    return " and ".join(words)


def _no_home_message(label, axes, distance, homes, candidates, misses) -> str:
    """Says what could not be reached, where and by how far (the closest miss)."""
    where = (
        f"{label}: no home pose facing the wall at x = {distance:.3g} m "
        f"(tool tip {HOME_GAP} m before it, y = 0)"
    )
    if "z" in axes:
        zs = [home[axes.index("z")] for home in homes]
        where += f", heights z = {min(zs):.2f}-{max(zs):.2f} m"
    what, home, error = min(misses, key=lambda m: np.linalg.norm(m[2]))
    at = f" (z = {home[axes.index('z')]:.2f} m)" if "z" in axes else ""
    if not candidates:
        reason = (
            f"the home pose is out of reach at every height; at best {_how_far(axes, error)} "
            f"off{at}"
        )
    else:
        reason = (
            f"the home pose is reachable at {len({id(c[1]) for c in candidates})} of them, but a "
            f"default motion is not: at best {what} is {_how_far(axes, error)} off{at}"
        )
    return (
        f"{where}: {reason}; move the wall (wall.distance), or give robot_options.home_pose "
        f"and robot_options.ik_guess"
    )


def _displacements(line, circle, rows, scale: float = 1.0):
    """The poses, relative to home, that the default motions pass: the joint
    waypoints, the line's end and the circle's far side and quarters."""
    u, v = (np.array(d) for d in circle)
    r = _CIRCLE_RADIUS * scale
    position = _position_scale(rows, scale)
    return [
        *(np.array(d)[rows] * position for d in _WAYPOINT_DISPLACEMENTS),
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
