"""A robot's setup derived from its controller model: the home pose, its IK
branch and the default motions, searched where the arm is farthest from a
singularity (`derive_setup`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drake_control.errors import InputError
from drake_control.kinematics.inverse import UnreachablePose
from drake_control.kinematics.task_space import ANGLE_AXES as ANGLES
from drake_control.kinematics.task_space import (
    AXES,
    AngleSingularityError,
    TaskSpace,
    angles_from_rotation,
    check_axes,
    in_task_axes,
    rotation_from_angles,
)
from drake_control.robots.models import check_robot
from drake_control.robots.robot_file import RobotOptions
from drake_control.robots.setups import (
    CIRCLE_RADIUS,
    HALF_PI,
    HOME_GAP,
    ROBOT_SETUPS,
    SEGMENT,
    STANDARD_REACH,
    RobotSetup,
)
from drake_control.robots.wall import (
    DEFAULT_NORMAL,
    DEFAULT_WALL_DISTANCE,
    face_center,
    on_face,
    surface_frame,
    unit_normal,
)


def robot_setup(
    robot: str,
    options: RobotOptions,
    wall_distance: float | None,
    model,
    tip_radius: float,
    normal=DEFAULT_NORMAL,
) -> RobotSetup:
    """The setup of `robot`: a shipped robot's own before the default wall, or
    the one derived on its controller model `model` (a robot from a file, a
    face of another `normal`; its wall where `wall_distance` is None;
    `tip_radius` [m] is its tool tip's)."""
    check_robot(robot)
    normal = tuple(unit_normal(normal).tolist())
    default = np.allclose(normal, DEFAULT_NORMAL, rtol=0.0, atol=1e-12)
    if robot in ROBOT_SETUPS:
        if default:
            return ROBOT_SETUPS[robot]
        if not options.task_axes:  # a shipped robot keeps its task axes
            options = dataclasses.replace(options, task_axes=list(ROBOT_SETUPS[robot].axes))
    key = (robot, repr(options), wall_distance, tip_radius, normal)
    if key not in _DERIVED:
        _DERIVED[key] = derive_setup(
            model, options, wall_distance, tip_radius, label=Path(robot).name, normal=normal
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
_FACING_WALL = (HALF_PI, 0.0, HALF_PI)
"""(phi, theta, psi) of a tool along +x, into the wall (as arm6's home)."""
_FACING_WALL_ROLLED = (-HALF_PI, 0.0, -HALF_PI)
"""The same, rolled by pi about the tool's axis (for a wrist whose roll cannot reach the first)."""
_HOME_HEIGHTS = np.linspace(0.1, 0.7, 7)
_RANDOM_GUESSES = 12
_NEAREST_GUESSES = 6
"""Guesses per home from the workspace samples, where the seeded ones fail."""
_SHRINKS = (1.0, 0.6, 0.36)
"""A small arm's motions, as shares of arm6's scaled by its reach, tried in turn."""
_CANDIDATE_HOMES = 40
"""Home poses of a small arm tried from its workspace samples."""
_WORKSPACE_SAMPLES = 20000


class _Face:
    """The face a derived setup faces: its normal n and surface frame S; the
    task vectors of S (T^T, `TaskSpace.surface_transform`) in which the
    motions, written for the default wall, are turned to face it; the home
    orientations with the tool along n."""

    def __init__(self, task: TaskSpace, normal):
        self.normal = unit_normal(normal)
        self.default = bool(np.allclose(self.normal, DEFAULT_NORMAL, rtol=0.0, atol=1e-12))
        R_WS = surface_frame(self.normal)
        self.to_task = np.eye(task.num_axes) if self.default else task.surface_transform(R_WS).T
        """Surface-frame task vectors to task vectors (the identity for the default wall)."""
        positions = [i for i, axis in enumerate(task.axes) if axis in ("x", "y", "z")]
        if self.default:
            self.slot = task.axes.index("x") if "x" in task.axes else None
        else:
            self.slot = positions[0]
        """The normal's slot in the surface-frame task vectors (None: no x axis
        before the default wall)."""
        self.normal_task = in_task_axes(task.axes, self.normal)
        self.facings = [
            tuple(angles_from_rotation(R_WS @ rotation_from_angles(f).matrix()))
            for f in (_FACING_WALL, _FACING_WALL_ROLLED)
        ]
        """(phi, theta, psi) of the tool along n, and rolled by pi about it."""

    def turned(self, motions):
        """(name, displacement) of `motions` with the displacements turned to face it."""
        return [(name, self.to_task @ d) for name, d in motions]


def derive_setup(
    model,
    options,
    wall_distance: float | None,
    tip_radius: float,
    label: str = "the robot",
    normal=DEFAULT_NORMAL,
) -> RobotSetup:
    """Derives a robot's setup from its controller model: the home pose faces
    the wall of `normal` 2.5 cm before it, on the IK branch where the arm is
    farthest from a singularity (largest smallest singular value of J) and
    every motion of the scenarios (turned to face the wall) is reachable.

    Before the default wall a standard-size arm's home is searched at y = 0
    and the heights `_HOME_HEIGHTS`, from seeded guesses. A smaller arm (its
    scene scaled by its reach: the wall where `wall_distance` is None, the
    motions), or a face of another normal, gets the best-conditioned poses
    of its own workspace that face it. Raises InputError saying what could
    not be reached, and by how far, where nothing fits.
    """
    n = model.num_positions()
    axes = check_axes(options.task_axes or AXES)
    if len(axes) > n:
        raise InputError(
            f"the robot has {n} joints for {len(axes)} task axes; give "
            f"robot_options.task_axes (at most {n} of {', '.join(AXES)})"
        )
    task = TaskSpace(model, axes=axes)
    face = _Face(task, normal)
    rows = [AXES.index(a) for a in axes]
    workspace = _Workspace(model)
    circle = _circle_plane(axes)
    gap = tip_radius + HOME_GAP
    standard = workspace.reach >= STANDARD_REACH and face.default
    found = (_standard_home if options.home_pose or standard else _workspace_home)(
        model, task, face, workspace, options, wall_distance, gap, label
    )
    home, q, ends = found.best
    distance = wall_distance
    if distance is None:
        near = face.default and (standard or options.home_pose or "x" not in axes)
        distance = DEFAULT_WALL_DISTANCE if near else face.normal_task @ home + gap
    waypoints = [e - q for e in ends[:2]]
    waypoints = [tuple(w) for w in _within_speed_limits(model, np.array(waypoints))]
    line = face.to_task @ (np.array(_LINE_OFFSET)[rows] * _position_scale(rows, found.scale))
    # The slide: along the face, the circle's first direction that is not the normal.
    slide = circle[1] if face.slot is not None and circle[0][face.slot] else circle[0]
    circle = tuple(tuple(face.to_task @ np.array(u)) for u in circle)
    return RobotSetup(
        axes=axes,
        home_pose=tuple(home),
        ik_guess=tuple(q),
        joint_offsets=((0.0,) * n, *waypoints, (0.0,) * n),
        line_offset=tuple(line),
        circle_directions=circle,
        slide_direction=tuple(face.to_task @ np.array(slide)),
        wall_distance=float(distance),
        scale=found.scale,
        face_center=None if face.default else tuple(workspace.face_center(q, face.normal)),
    )


@dataclasses.dataclass
class _Found:
    """A home search's outcome: (home, q, the motions' ends) and the motions' scale."""

    best: tuple
    scale: float


def _standard_home(model, task, face, workspace, options, wall_distance, gap, label) -> _Found:
    """A standard-size arm before the default wall (or the user's home pose):
    homes at x = distance - gap, y = 0 and `_HOME_HEIGHTS`, from seeded
    guesses, then from the workspace's nearest samples in either roll."""
    axes, rows = task.axes, [AXES.index(a) for a in task.axes]
    scale = min(1.0, workspace.reach / STANDARD_REACH)
    motions = face.turned(_motions(rows, _circle_plane(axes), scale))
    search = _HomeSearch(model, task, motions, scale < 1.0)
    distance = DEFAULT_WALL_DISTANCE if wall_distance is None else wall_distance
    if options.home_pose:
        homes = [np.asarray(options.home_pose, float)]
    else:
        homes = [np.array([distance - gap, 0.0, z, *_FACING_WALL])[rows] for z in _HOME_HEIGHTS]
    guesses = [np.asarray(options.ik_guess, float)] if options.ik_guess else _guesses(model)
    best = search.run([(home, guesses) for home in homes])
    if best is None and not (options.ik_guess or options.home_pose):
        # From the workspace's samples nearest each home, in either roll.
        homes += [_rolled(home, axes) for home in homes]
        pairs = [(home, workspace.nearest(task, home, _NEAREST_GUESSES)) for home in homes]
        best = search.run(pairs)
    if best is None:
        where = f"at x = {distance:.3g} m (tool tip {HOME_GAP} m before it, y = 0)"
        raise InputError(_no_home_message(label, axes, where, homes, search))
    return _Found(best, scale)


def _workspace_home(model, task, face, workspace, options, wall_distance, gap, label) -> _Found:
    """The best-conditioned poses of the arm's own workspace that face the wall,
    its motions shrunk (`_SHRINKS`) until some home fits them."""
    rows = [AXES.index(a) for a in task.axes]
    target = None if wall_distance is None else wall_distance - gap
    pairs = workspace.candidate_homes(task, face, target, label)
    for shrink in _SHRINKS:
        scale = min(1.0, workspace.reach / STANDARD_REACH) * shrink
        motions = face.turned(_motions(rows, _circle_plane(task.axes), scale))
        search = _HomeSearch(model, task, motions, True)
        best = search.run(pairs)
        if best is not None:
            return _Found(best, scale)
    where = f"among its workspace's {len(pairs)} best-conditioned poses that face it"
    raise InputError(_no_home_message(label, task.axes, where, [h for h, _ in pairs], search))


class _HomeSearch:
    """Home poses tried from guesses: the IK branches found, ranked by their
    distance from a singularity, and what was missed (the closest miss)."""

    def __init__(self, model, task: TaskSpace, motions, limit_margin: bool = False):
        self.model, self.task, self.motions = model, task, motions
        """(name, displacement from home) of each motion a home must reach."""
        self.limit_margin = limit_margin
        """Whether a branch's rank also weighs its distance from the joint limits."""
        self.reachable: set[int] = set()
        """The homes (by their index in the last run) whose pose has an IK solution."""
        self.home_misses: dict[int, np.ndarray] = {}
        """The closest miss of each home that none reached."""
        self.motion_misses: list[tuple[str, int, np.ndarray]] = []
        """(motion, home, error) of each branch whose motions failed."""

    def run(self, pairs) -> tuple | None:
        """Tries each (home pose, its IK guesses) of `pairs`; returns (home, q,
        the motions' ends) of the best branch whose motions are all
        reachable, or None."""
        homes = [home for home, _ in pairs]
        candidates = []
        for k, (home, guesses) in enumerate(pairs):
            closest = None
            for guess in guesses:
                try:
                    q = _nearest_zero(self.model, self.task.solve_ik(home, guess))
                except UnreachablePose as miss:
                    closest = _closer(closest, miss.error)
                    continue
                except AngleSingularityError:  # the guess's pose has no angles
                    continue
                J = self.task.pose_and_jacobian(q)[1]
                score = np.linalg.svd(J, compute_uv=False)[-1]
                if self.limit_margin:
                    score *= min(1.0, 4.0 * _limit_margin(self.model, q))
                candidates.append((score, k, q))
            if any(c[1] == k for c in candidates):
                self.reachable.add(k)
                self.home_misses.pop(k, None)
            elif closest is not None and k not in self.reachable:
                self.home_misses[k] = _closer(self.home_misses.get(k), closest)
        for _, k, q in sorted(candidates, key=lambda c: -c[0]):
            ends = []
            for name, d in self.motions:
                try:
                    ends.append(self.task.solve_ik(homes[k] + d, q))
                except UnreachablePose as miss:
                    self.motion_misses.append((name, k, miss.error))
                    break
            else:
                return homes[k], q, ends
        return None


_PEAK_SPEED = 1.875
"""A minimum-jerk segment's peak speed over its mean speed."""


def _within_speed_limits(model, waypoints: np.ndarray) -> np.ndarray:
    """The joint `waypoints` (offsets from home, 2 x n), shrunk per joint where
    a segment of `SEGMENT` s between them (from home, to home) would move the
    joint faster than 80 % of its speed limit; unchanged elsewhere."""
    path = np.vstack([np.zeros(waypoints.shape[1]), waypoints, np.zeros(waypoints.shape[1])])
    fastest = _PEAK_SPEED * np.abs(np.diff(path, axis=0)).max(axis=0) / SEGMENT
    limit = 0.8 * np.abs(model.GetVelocityUpperLimits())
    shrink = np.where(fastest > limit, limit / np.where(fastest > 0, fastest, 1.0), 1.0)
    return waypoints * shrink if (shrink < 1.0).any() else waypoints


def _limit_margin(model, q) -> float:
    """The smallest distance of a joint from its limits, as a share of its
    range (0.5 for an unlimited joint)."""
    low, high = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
    span = np.where(np.isfinite(high - low), high - low, np.inf)
    margin = np.minimum(q - low, high - q) / span
    return float(np.min(np.where(np.isfinite(span), margin, 0.5), initial=0.5))


class _Workspace:
    """Where the tool tip of `model` can go: seeded random configurations
    within the joint limits, their tip positions, the reach."""

    def __init__(self, model):
        positions = TaskSpace(model, axes=("x", "y", "z"))
        low, high = model.GetPositionLowerLimits(), model.GetPositionUpperLimits()
        low, high = np.maximum(low, -np.pi), np.minimum(high, np.pi)
        self.model = model
        self.q = np.random.default_rng(0).uniform(low, high, (_WORKSPACE_SAMPLES, low.size))
        self.tips = positions.batch_kinematics(self.q, jacobian=False)[0]
        first = next(
            model.get_joint(i)
            for i in model.GetJointIndices()
            if model.get_joint(i).num_velocities()
        )
        self.shoulder = (
            first.frame_on_child().CalcPoseInWorld(model.CreateDefaultContext()).translation()
        )
        self.reach = float(np.linalg.norm(self.tips - self.shoulder, axis=1).max())

    def nearest(self, task: TaskSpace, pose: np.ndarray, count: int) -> list[np.ndarray]:
        """The `count` sampled configurations whose tool pose is nearest `pose`
        (position error [m] plus a tenth of the reach per radian of angle)."""
        x, _, singular = task.batch_kinematics(self.q, jacobian=False)
        error = task.pose_error(pose, x)
        weight = np.where(
            np.array([a in ("x", "y", "z") for a in task.axes]), 1.0, 0.1 * self.reach
        )
        distance = np.linalg.norm(error * weight, axis=1)
        distance[singular] = np.inf
        return list(self.q[np.argsort(distance)[:count]])

    def face_center(self, q: np.ndarray, normal) -> np.ndarray:
        """Where the face of `normal` is centred for the tool tip at `q`
        (`drake_control.robots.wall.face_center`)."""
        tip = TaskSpace(self.model, axes=("x", "y", "z")).pose_and_jacobian(q)[0]
        return face_center(tip, self.shoulder, normal)

    def candidate_homes(self, task: TaskSpace, face: _Face, target: float | None, label: str):
        """(home pose, [its IK guess]) for the sampled configurations whose tool
        tip is on the face (at n . p = `target` where given, within a tenth of
        the reach) and, where the task has angles, points along its normal n
        within 30 deg: the `_CANDIDATE_HOMES` best conditioned (J's smallest
        singular value times the joint-limit margin), each pose turned to
        face it exactly. The default wall's face is known (1.2 m square in
        front, its lower edge on the floor); another's is placed where the
        home is (`drake_control.robots.wall.face_center`), the home inside
        it by _FACE_MARGIN and above the floor."""
        full = TaskSpace(self.model, axes=AXES)
        x6, _, singular = full.batch_kinematics(self.q, jacobian=False)
        x, J, task_singular = task.batch_kinematics(self.q, jacobian=True)
        tips, (phi, theta, psi) = x6[:, :3], x6[:, 3:].T
        # The tool's axis, R_WT's third column, for R_WT = Rz(phi) Ry(theta) Rx(psi).
        tool_axis = np.column_stack(
            [
                np.cos(phi) * np.sin(theta) * np.cos(psi) + np.sin(phi) * np.sin(psi),
                np.sin(phi) * np.sin(theta) * np.cos(psi) - np.cos(phi) * np.sin(psi),
                np.cos(theta) * np.cos(psi),
            ]
        )
        if face.default:
            on = (tips[:, 2] > _WALL_BOTTOM) & (tips[:, 2] < _WALL_TOP)
            on &= np.abs(tips[:, 1]) < _WALL_HALF_WIDTH
        else:
            centers = face_center(tips, self.shoulder, face.normal)
            on = (tips[:, 2] > _WALL_BOTTOM) & on_face(tips, centers, face.normal, _FACE_MARGIN)
        on &= ~task_singular
        if any(a in ANGLES for a in task.axes):
            on &= ~singular & (tool_axis @ face.normal > _FACING_COSINE)
        depth = tips @ face.normal
        if target is not None:
            on &= np.abs(depth - target) < 0.1 * self.reach
        if not on.any():
            raise InputError(
                f"{label}: in none of {len(self.q)} sampled configurations does its tool tip "
                f"face the wall (along its normal {np.round(face.normal, 3).tolist()} within "
                f"30 deg, on its face); give robot_options.home_pose and robot_options.ik_guess"
            )
        index = np.flatnonzero(on)
        s_min = np.linalg.svd(J[index], compute_uv=False)[:, -1]
        margins = np.array([_limit_margin(self.model, q) for q in self.q[index]])
        best = index[np.argsort(-s_min * np.minimum(1.0, 4.0 * margins))[:_CANDIDATE_HOMES]]
        pairs = []
        for i in best:
            pose = x6[i].copy()
            if target is not None:
                pose[:3] += (target - depth[i]) * face.normal
            pose[3:] = min(
                face.facings,
                key=lambda f: np.linalg.norm(full.pose_error(np.r_[pose[:3], f], pose)),
            )
            pairs.append((pose[[AXES.index(a) for a in task.axes]], [self.q[i]]))
        return pairs


_FACING_COSINE = float(np.cos(np.radians(30.0)))
_WALL_BOTTOM, _WALL_TOP, _WALL_HALF_WIDTH = 0.05, 1.15, 0.4
"""[m] Where on the 1.2 m x 1.2 m wall (bottom edge at z = 0, centred at y = 0)
a home may face it, with a margin (and the lowest home before another face)."""
_FACE_MARGIN = 0.15
"""[m] How far inside the edges of a face of another normal a home lies."""


def _motions(rows, circle, scale: float) -> list[tuple[str, np.ndarray]]:
    """(name, displacement from home) of the motions a home must reach: arm6's,
    scaled (`_position_scale`)."""
    line = np.array(_LINE_OFFSET)[rows] * _position_scale(rows, scale)
    return list(zip(_MOTIONS, _displacements(line, circle, rows, scale), strict=True))


def _position_scale(rows, scale: float) -> np.ndarray:
    """Per task row, the scale of a motion's displacement: arm6's motions for
    a full-size arm (`scale` 1); a small arm's are translations scaled by
    its reach (its wrist may turn little around a pose that faces the wall)."""
    return np.where(np.array(rows) < 3, scale, 1.0 if scale == 1.0 else 0.0)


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
    words = [f"{1e3 * np.linalg.norm(error[positions]):.3g} mm"]
    if angles:
        words.append(f"{np.degrees(np.linalg.norm(error[angles])):.3g} deg")
    return " and ".join(words)


def _rolled(home: np.ndarray, axes) -> np.ndarray:
    """`home` facing the wall in the other roll (`_FACING_WALL_ROLLED`)."""
    rolled = np.array(home, float)
    for axis, angle in zip(ANGLES, _FACING_WALL_ROLLED, strict=True):
        if axis in axes:
            rolled[axes.index(axis)] = angle
    return rolled


def _no_home_message(label, axes, where: str, homes, search: _HomeSearch) -> str:
    """Says what could not be reached, where and by how far (the closest miss)."""
    head = f"{label}: no home pose facing the wall {where}"
    if "z" in axes:
        zs = [home[axes.index("z")] for home in homes]
        head += f", heights z = {min(zs):.2f}-{max(zs):.2f} m"

    def at(k):
        return f" (z = {homes[k][axes.index('z')]:.2f} m)" if "z" in axes else ""

    if search.motion_misses:
        what, k, error = min(search.motion_misses, key=lambda m: np.linalg.norm(m[2]))
        reason = (
            f"the home pose is reachable at {len(search.reachable)} of them, but a default "
            f"motion is not: at best {what} is {_how_far(axes, error)} off{at(k)}"
        )
    else:
        k, error = min(search.home_misses.items(), key=lambda m: np.linalg.norm(m[1]))
        reason = (
            f"the home pose is out of reach at every height; at best {_how_far(axes, error)} "
            f"off{at(k)}"
        )
    return (
        f"{head}: {reason}; move the wall (wall.distance), or give robot_options.home_pose "
        f"and robot_options.ik_guess"
    )


def _displacements(line, circle, rows, scale: float = 1.0):
    """The poses, relative to home, that the default motions pass: the joint
    waypoints, the line's end and the circle's far side and quarters."""
    u, v = (np.array(d) for d in circle)
    r = CIRCLE_RADIUS * scale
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
