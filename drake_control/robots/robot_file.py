"""A robot from the user's own URDF or SDF file, made ready for the scenarios.

`add_robot_file` parses the file into a plant and gives it what the
scenarios assume of a robot: a base welded to world (unless the file welds
it), a chain of revolute and prismatic joints from the base to the flange
with an actuator each (Drake adds actuators only from transmissions), a
damping default, and the scenarios' tool (models/tool.sdf) welded to the
flange by the sensor joint ``ft_sensor``. Joints that do not move the flange
(fingers) must be locked at a position. The file's collision geometry is
left out: as on the shipped arms only the tool's tip touches the wall (and
Drake 1.51 cannot make contact geometry from the .stl meshes most
descriptions use). The pre-pass over the file and Drake's parse of it are in
`drake_control.robots.description_prepass`.
"""

import dataclasses
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex, WeldJoint

from drake_control.errors import InputError
from drake_control.robots.description_prepass import add_description, prepare_description

SUFFIXES = (".urdf", ".sdf")
"""The description files a robot may come from."""

_ARM_JOINTS = ("revolute", "prismatic")
TOOL_TIP = "tool_tip"
"""The frame the scenarios control (`drake_control.models.TOOL_FRAME`)."""


def tool_instance_name(robot_name: str) -> str:
    """The model instance that holds the tool of the robot instance `robot_name`."""
    return f"{robot_name}_tool"


def is_robot_file(robot: str) -> bool:
    """Whether `robot` names a description file rather than a shipped robot."""
    return str(robot).lower().endswith(SUFFIXES)


def robot_label(robot: str) -> str:
    """How titles and progress lines name `robot`: a file by its file name."""
    return Path(robot).name if is_robot_file(robot) else robot


@dataclasses.dataclass
class RobotOptions:
    """What a robot from a file needs beyond the file (all optional)."""

    flange: str = ""
    """The frame where the wrist sensor and the tool are welded (its flange);
    unused for the shipped robots."""

    packages: dict[str, str] = dataclasses.field(default_factory=dict)
    """Folders of the ``package://NAME`` URIs that are not found from the
    file's own folder upward."""

    locked_joints: dict[str, float] = dataclasses.field(default_factory=dict)
    """Joints welded at a position [rad or m] (fingers, a rail)."""

    effort_limits: list[float] = dataclasses.field(default_factory=list)
    """One effort limit per arm joint [N m or N]; empty: the file's limits."""

    joint_damping: float = 0.1
    """Viscous damping [N m s/rad or N s/m] of an arm joint the file gives none."""

    home_pose: list[float] = dataclasses.field(default_factory=list)
    """The tool tip's start pose (task axes); empty: derived, facing the wall."""

    ik_guess: list[float] = dataclasses.field(default_factory=list)
    """A configuration on the intended branch; empty: searched."""

    task_axes: list[str] = dataclasses.field(default_factory=list)
    """The task axes; empty: all six."""

    tool_frame: str = ""
    """A frame of the model to control in place of our tool's tip (its own
    tool); then no tool and no wrist sensor are added and the flange is not
    needed: the joint and task laws run, the force laws refuse."""


def add_robot_file(
    plant: MultibodyPlant,
    path: str,
    flange: str,
    options: RobotOptions,
    tool_sdf: str,
    sensor_joint: str,
    X_WB: RigidTransform | None = None,
    mass_scale: float = 1.0,
) -> ModelInstanceIndex:
    """Adds the robot of the URDF or SDF file `path` to `plant`, its root at
    `X_WB` unless the file welds it, with the tool (the SDF text `tool_sdf`)
    welded to its frame `flange` by a weld joint named `sensor_joint`;
    `mass_scale` multiplies the robot's masses and inertias. Raises
    InputError, one line naming the file, for what the scenarios cannot
    take."""
    file = Path(path)
    if not file.is_file():
        raise InputError(f"robot file {path!r} does not exist")
    description = prepare_description(file, path, mass_scale, set(options.locked_joints))
    efforts = description.efforts
    robot = _add_arm(plant, file, path, description, options, X_WB or RigidTransform())
    tool_name = tool_instance_name(plant.GetModelInstanceName(robot))
    if options.tool_frame:
        # The model's own tool: its frame is the tip, and nothing is added.
        frame = _frame(plant, robot, options.tool_frame, "robot_options.tool_frame", path)
        _actuate_arm(plant, robot, frame, options, efforts, path)
        tool = plant.AddModelInstance(tool_name)
        plant.AddFrame(FixedOffsetFrame(TOOL_TIP, frame, RigidTransform(), tool))
        return robot
    flange_frame = _frame(plant, robot, flange, "flange frame (--flange FRAME)", path)
    _actuate_arm(plant, robot, flange_frame, options, efforts, path)
    (tool,) = Parser(plant).AddModelsFromString(tool_sdf, "sdf")
    plant.RenameModelInstance(tool, tool_name)
    tool_frame = plant.GetBodyByName("tool", tool).body_frame()
    mount = tool_mount(file, path, description, options, flange)
    plant.AddJoint(WeldJoint(sensor_joint, flange_frame, tool_frame, mount))
    return robot


def _add_arm(plant, file: Path, path: str, description, options: RobotOptions, X_WB):
    """Parses the prepared `description` into `plant`, locks the locked joints
    and welds the base; returns the robot's model instance."""
    parser = Parser(plant)
    _add_packages(parser, file, description.text, options.packages)
    instances = add_description(parser, description)
    if len(instances) != 1:
        raise InputError(f"{path}: holds {len(instances)} models; a robot file holds one")
    (robot,) = instances
    _lock_joints(plant, robot, options.locked_joints, path)
    _weld_base(plant, robot, X_WB, path)
    return robot


def tool_mount(file: Path, path: str, description, options: RobotOptions, flange: str):
    """The tool's pose in the flange frame: along the flange's z (the convention
    of a tool flange: UR's tool0, the Panda's link8, the xArm's link_eef), or,
    where the wrist's last joint turns about another axis of the flange frame
    (the Unitree Z1's link06: x), along that axis, outward (away from the joint
    before it), so that the tool rolls with the wrist."""
    key = (description.text, flange, tuple(sorted(options.locked_joints.items())))
    if key not in _MOUNTS:
        _MOUNTS[key] = _mount_along_the_last_axis(file, path, description, options, flange)
    return _MOUNTS[key]


_MOUNTS: dict[tuple, RigidTransform] = {}
"""The tool mounts, by description, flange and locks (a parse and a finalize each)."""


def _mount_along_the_last_axis(file, path, description, options, flange) -> RigidTransform:
    model = MultibodyPlant(0.0)
    robot = _add_arm(model, file, path, description, options, RigidTransform())
    frame = _frame(model, robot, flange, "flange frame (--flange FRAME)", path)
    arm = _arm_joints(model, robot, frame, path)
    model.Finalize()
    last = arm[-1]
    if last.type_name() != "revolute":
        return RigidTransform()
    context = model.CreateDefaultContext()
    X_WF = frame.CalcPoseInWorld(context)
    X_WM = last.frame_on_child().CalcPoseInWorld(context)
    axis_W = X_WM.rotation() @ last.revolute_axis()
    axis_F = X_WF.rotation().inverse() @ axis_W
    if abs(axis_F[2]) > 1.0 - 1e-9:  # the flange's z is the wrist's axis
        return RigidTransform()
    before = (
        arm[-2].frame_on_child().CalcPoseInWorld(context).translation() if len(arm) > 1 else None
    )
    outward = 0.0 if before is None else axis_W @ (X_WM.translation() - before)
    if abs(outward) < 1e-9:
        outward = axis_W @ (X_WF.translation() - X_WM.translation())
    if abs(outward) < 1e-9:
        return RigidTransform()
    return RigidTransform(_tool_axes(np.sign(outward) * axis_F), np.zeros(3))


def _tool_axes(z: np.ndarray) -> RotationMatrix:
    """R_FT whose z is the unit vector `z` of the flange frame F. Along a flange
    axis +-e_i, x is +-e_(i+1) and y is e_(i+2) (cyclic): a tool along +x of a
    flange that stands as world then has arm6's home angles (pi/2, 0, pi/2)."""
    i = int(np.argmax(np.abs(z)))
    if abs(abs(z[i]) - 1.0) > 1e-9:
        return RotationMatrix.MakeFromOneVector(z, 2)
    sign, x, y = np.sign(z[i]), np.zeros(3), np.zeros(3)
    x[(i + 1) % 3], y[(i + 2) % 3] = sign, 1.0
    return RotationMatrix(np.column_stack([x, y, sign * np.eye(3)[i]]))


def _frame(plant, robot, name: str, what: str, path: str):
    """The model's frame `name`, given as `what`; InputError listing the last
    links of the model's chains if it is empty or missing."""
    ends = f"the last links of its chains, tip first: {', '.join(_chain_ends(plant, robot))}"
    if not name:
        raise InputError(f"{path}: give the {what}; {ends}")
    if not plant.HasFrameNamed(name, robot):
        raise InputError(f"{path}: no frame {name!r} for the {what}; {ends}")
    return plant.GetFrameByName(name, robot)


def _actuate_arm(plant, robot, end, options: RobotOptions, efforts, path: str):
    """Actuators and damping for the joints that move the frame `end`."""
    arm = _arm_joints(plant, robot, end, path)
    _add_actuators(plant, arm, efforts, options.effort_limits, path)
    for joint in arm:
        if joint.default_damping() == 0.0:
            joint.set_default_damping(float(options.joint_damping))


def _add_packages(parser: Parser, file: Path, text: str, packages: dict[str, str]):
    """Makes every ``package://NAME`` and ``model://NAME`` of `text`
    resolvable: from `packages`, else from the first folder, upward from the
    file's, that is named NAME, holds a folder NAME, or holds a package.xml of
    that name."""
    package_map = parser.package_map()
    for name in sorted(set(re.findall(r"(?:package|model)://([^/\"'<>\s]+)", text))):
        if package_map.Contains(name):
            continue
        if name in packages:
            folder = Path(packages[name]).expanduser()
            if not folder.is_dir():
                raise InputError(f"robot package {name!r}: folder {folder} does not exist")
            package_map.Add(name, str(folder.resolve()))
            continue
        folder = _find_package(file.resolve().parent, name)
        if folder is None:
            raise InputError(
                f"{file}: package {name!r} not found from the file's folder upward; give "
                f"its folder (--package {name}=FOLDER, robot_options.packages)"
            )
        package_map.Add(name, str(folder))


def _find_package(start: Path, name: str) -> Path | None:
    for folder in (start, *start.parents):
        if folder.name == name:
            return folder
        if (folder / name).is_dir():
            return folder / name
        manifest = folder / "package.xml"
        if manifest.is_file():
            element = ET.parse(manifest).getroot().find("name")
            if element is not None and (element.text or "").strip() == name:
                return folder
    return None


def _joints(plant: MultibodyPlant, robot: ModelInstanceIndex):
    return [plant.get_joint(index) for index in plant.GetJointIndices(robot)]


def _lock_joints(plant, robot, locked: dict[str, float], path: str):
    """Replaces each joint of `locked` by a weld at its position."""
    for name, value in locked.items():
        if not plant.HasJointNamed(name, robot):
            movable = [j.name() for j in _joints(plant, robot) if j.num_positions()]
            raise InputError(f"{path}: no joint {name!r} to lock; its joints: {', '.join(movable)}")
        joint = plant.GetJointByName(name, robot)
        value = float(value)
        if joint.type_name() == "revolute":
            X_FM = RigidTransform(AngleAxis(value, joint.revolute_axis()), np.zeros(3))
        elif joint.type_name() == "prismatic":
            X_FM = RigidTransform(value * joint.translation_axis())
        else:
            raise InputError(
                f"{path}: joint {name!r} is {joint.type_name()}; only revolute and "
                f"prismatic joints can be locked"
            )
        for actuator in plant.GetJointActuatorIndices():
            if int(plant.get_joint_actuator(actuator).joint().index()) == int(joint.index()):
                plant.RemoveJointActuator(plant.get_joint_actuator(actuator))
        frames = joint.frame_on_parent(), joint.frame_on_child()
        plant.RemoveJoint(joint)
        plant.WeldFrames(*frames, X_FM)


def _weld_base(plant, robot, X_WB: RigidTransform, path: str):
    """Welds the model's root body to world unless the file attaches it."""
    children = {joint.child_body().index() for joint in _joints(plant, robot)}
    roots = [
        plant.get_body(index) for index in plant.GetBodyIndices(robot) if index not in children
    ]
    if len(roots) > 1:
        names = ", ".join(body.name() for body in roots)
        raise InputError(
            f"{path}: {len(roots)} bodies have no parent joint ({names}); a robot is one tree"
        )
    if roots:
        plant.WeldFrames(plant.world_frame(), roots[0].body_frame(), X_WB)


def _chain_ends(plant, robot, depth: int = 5) -> list[str]:
    """The last `depth` links of the chain from the root to each leaf link,
    tip first, each once: where the flange is, also past a gripper's fingers."""
    joints = _joints(plant, robot)
    parent = {joint.child_body().index(): joint.parent_body() for joint in joints}
    has_child = {joint.parent_body().index() for joint in joints}
    names = []
    for index in plant.GetBodyIndices(robot):
        if index in has_child:
            continue
        body = plant.get_body(index)
        for _ in range(depth):
            if body.model_instance() != robot:
                break
            names.append(body.name())
            if body.index() not in parent:
                break
            body = parent[body.index()]
    return list(dict.fromkeys(names))


def _arm_joints(plant, robot, flange, path: str) -> list:
    """Returns the joints from the base to `flange`, checking that they and
    every other movable joint of the model are revolute or prismatic joints
    on that chain."""
    joints = _joints(plant, robot)
    for joint in joints:
        if joint.num_positions() and joint.type_name() not in _ARM_JOINTS:
            kind = (
                "a floating base"
                if "floating" in joint.type_name()
                else "neither revolute nor prismatic"
            )
            raise InputError(
                f"{path}: joint {joint.name()!r} is {joint.type_name()} ({kind}); the laws take "
                f"a fixed base and revolute or prismatic joints"
            )
    parent_joint = {joint.child_body().index(): joint for joint in joints}
    chain, body = [], flange.body()
    while body.index() in parent_joint:
        joint = parent_joint[body.index()]
        chain.append(joint)
        body = joint.parent_body()
    if body.index() != plant.world_body().index():
        raise InputError(f"{path}: the flange {flange.name()!r} is not attached to world")
    arm = [joint for joint in reversed(chain) if joint.num_positions()]
    extra = [j.name() for j in joints if j.num_positions() and j not in arm]
    if extra:
        lock = ", ".join(f"{name}: 0.0" for name in extra)
        raise InputError(
            f"{path}: joints {', '.join(extra)} do not move the flange {flange.name()!r}; "
            f"lock them at a position (--lock NAME=VALUE, robot_options.locked_joints {{{lock}}})"
        )
    if not arm:
        raise InputError(f"{path}: no joint moves the flange {flange.name()!r}")
    return arm


def _add_actuators(plant, arm, efforts: dict[str, float], given: list[float], path: str):
    """Gives every arm joint an actuator, with the given or the file's effort limit."""
    if given and len(given) != len(arm):
        raise InputError(
            f"robot_options.effort_limits has {len(given)} values; {path} has "
            f"{len(arm)} arm joints ({', '.join(j.name() for j in arm)})"
        )
    actuated = {
        int(plant.get_joint_actuator(index).joint().index()): plant.get_joint_actuator(index)
        for index in plant.GetJointActuatorIndices()  # (per instance only once finalized)
    }
    for k, joint in enumerate(arm):
        limit = float(given[k]) if given else efforts.get(joint.name(), np.inf)
        if not limit > 0:
            raise InputError(f"the effort limit of {joint.name()!r} must be > 0, got {limit}")
        if int(joint.index()) in actuated:
            if given:
                actuated[int(joint.index())].set_effort_limit(limit)
        else:
            plant.AddJointActuator(joint.name(), joint, limit)
