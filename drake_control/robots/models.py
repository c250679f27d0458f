"""The shipped models: where they are, how to add them to a plant.

The robots and the wall live in ``models/`` (a ROS package named
``drake_control``), so every file is reachable as
``package://drake_control/<file>`` from a checkout, an editable install and a
built wheel alike.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, SpatialInertia, UnitInertia

from drake_control.errors import InputError
from drake_control.robots.robot_file import (
    TOOL_TIP,
    RobotOptions,
    add_robot_file,
    is_robot_file,
    tool_instance_name,
)

ROBOTS = ("arm6", "planar2")
"""The shipped robots' names; `add_robot` and `make_controller_model` also
take the path of a URDF or SDF file (`drake_control.robots.robot_file`)."""

TOOL_FRAME = TOOL_TIP
SENSOR_JOINT = "ft_sensor"
DRAKE_NAMESPACE = "http://drake.mit.edu"
"""The namespace of Drake's SDF and URDF extensions."""


def models_dir() -> Path:
    """Returns the folder that holds ``package.xml`` and the model files.

    A wheel carries it inside the package (``drake_control/model_files``); a
    checkout or an editable install has it beside the package (``models/``).
    """
    package = Path(__file__).resolve().parent.parent
    for candidate in (package / "model_files", package.parent / "models"):
        if (candidate / "package.xml").is_file():
            return candidate
    raise FileNotFoundError(
        f"drake_control's models/ folder (with package.xml) was not found "
        f"in or beside {package}; reinstall the package."
    )


def make_parser(plant: MultibodyPlant) -> Parser:
    """Returns a Parser for `plant` that resolves ``package://drake_control``."""
    parser = Parser(plant)
    package_map = parser.package_map()
    if not package_map.Contains("drake_control"):
        package_map.AddPackageXml(str(models_dir() / "package.xml"))
    return parser


def check_robot(robot: str) -> str:
    """Returns `robot` if it names a shipped robot or a URDF/SDF file, else
    raises InputError."""
    if robot not in ROBOTS and not is_robot_file(robot):
        raise InputError(
            f"unknown robot {robot!r}; valid robots: {', '.join(ROBOTS)}, or a .urdf or .sdf file"
        )
    return robot


def _edited_sdf(model: str, mass_scale: float, tip_resolution_hint: float | None) -> str:
    """Returns the shipped SDF `model` with every link's mass and inertia times
    `mass_scale` and, if given, the tool tip's hydroelastic resolution hint."""
    if mass_scale == 1.0 and tip_resolution_hint is None:
        return (models_dir() / f"{model}.sdf").read_text()
    ET.register_namespace("drake", DRAKE_NAMESPACE)
    tree = ET.parse(models_dir() / f"{model}.sdf")
    for inertial in tree.iter("inertial"):
        for element in [inertial.find("mass"), *inertial.find("inertia")]:
            element.text = repr(float(element.text) * mass_scale)
    if tip_resolution_hint is not None:
        for hint in tree.iter(f"{{{DRAKE_NAMESPACE}}}mesh_resolution_hint"):
            hint.text = repr(tip_resolution_hint)
    return ET.tostring(tree.getroot(), encoding="unicode")


def add_robot(
    plant: MultibodyPlant,
    robot: str,
    X_WB: RigidTransform | None = None,
    *,
    mass_scale: float = 1.0,
    tip_resolution_hint: float | None = None,
    flange: str = "",
    options: RobotOptions | None = None,
) -> ModelInstanceIndex:
    """Adds `robot` to `plant`, base welded to world.

    Args:
        plant: an unfinalized plant.
        robot: one of `ROBOTS`, or a URDF or SDF file whose robot gets the
            scenarios' tool on its frame `flange` (`drake_control.robots.robot_file`).
        X_WB: pose of the robot's base in world (identity by default; a file
            that welds its base to world itself keeps its own).
        mass_scale: factor on every link's mass and inertia (a model error).
        tip_resolution_hint: edge length [m] of the rigid tip's hydroelastic
            mesh; None keeps the model's 0.02 m (the contact force of the
            force scenarios is within 0.1 % of that at 0.005 m, see
            tests/test_force_control.py).
        flange, options: the flange frame (default: `options.flange`) and the
            `RobotOptions` of a robot from a file.

    Returns:
        The model instance, named after the robot.
    """
    check_robot(robot)
    mass_scale = float(mass_scale)
    if not (np.isfinite(mass_scale) and mass_scale > 0):
        raise InputError(f"mass_scale must be finite and > 0, got {mass_scale}")
    if tip_resolution_hint is not None:
        tip_resolution_hint = float(tip_resolution_hint)
        if not (np.isfinite(tip_resolution_hint) and tip_resolution_hint > 0):
            raise InputError(
                f"tip_resolution_hint must be finite and > 0 m, got {tip_resolution_hint}"
            )
    if is_robot_file(robot):
        tool = _edited_sdf("tool", mass_scale, tip_resolution_hint)
        options = options or RobotOptions()
        flange = flange or options.flange
        return add_robot_file(plant, robot, flange, options, tool, SENSOR_JOINT, X_WB, mass_scale)
    # Parsed from its text: Drake 1.51 parses an SDF file ~25x slower than the
    # same text (about 95 ms against 4 ms for arm6).
    sdf = _edited_sdf(robot, mass_scale, tip_resolution_hint)
    (instance,) = make_parser(plant).AddModelsFromString(sdf, "sdf")
    plant.WeldFrames(
        plant.world_frame(),
        plant.GetFrameByName("base_link", instance),
        X_WB if X_WB is not None else RigidTransform(),
    )
    return instance


def add_payload(plant: MultibodyPlant, instance: ModelInstanceIndex, mass: float):
    """Welds a point mass of `mass` kg at the robot's ``tool_tip`` frame.

    Does nothing for a zero mass; a negative or non-finite one is an error.
    """
    mass = float(mass)
    if not np.isfinite(mass) or mass < 0:
        raise InputError(f"payload_mass must be finite and >= 0 kg, got {mass}")
    if mass == 0.0:
        return None
    body = plant.AddRigidBody(
        "payload",
        instance,
        SpatialInertia(mass=mass, p_PScm_E=np.zeros(3), G_SP_E=UnitInertia(0.0, 0.0, 0.0)),
    )
    plant.WeldFrames(tool_tip_frame(plant, instance), body.body_frame(), RigidTransform())
    return body


def tool_instance(plant: MultibodyPlant, robot: ModelInstanceIndex) -> ModelInstanceIndex:
    """The model instance that holds the tool of `robot`: the robot's own for a
    shipped robot, the one `add_robot` added beside a robot from a file."""
    if plant.HasFrameNamed(TOOL_FRAME, robot):
        return robot
    return plant.GetModelInstanceByName(tool_instance_name(plant.GetModelInstanceName(robot)))


def tool_tip_frame(plant: MultibodyPlant, robot: ModelInstanceIndex):
    """The ``tool_tip`` frame of `robot`'s tool."""
    return plant.GetFrameByName(TOOL_FRAME, tool_instance(plant, robot))


def sensor_joint(plant: MultibodyPlant, robot: ModelInstanceIndex):
    """The weld ``ft_sensor`` between `robot`'s flange and its tool, or None for
    a robot whose own tool frame is controlled (`RobotOptions.tool_frame`)."""
    tool = tool_instance(plant, robot)
    return (
        plant.GetJointByName(SENSOR_JOINT, tool)
        if plant.HasJointNamed(SENSOR_JOINT, tool)
        else None
    )


def make_controller_model(
    robot: str,
    *,
    payload_mass: float = 0.0,
    mass_scale: float = 1.0,
    flange: str = "",
    options: RobotOptions | None = None,
) -> MultibodyPlant:
    """Returns the controller's own model of `robot` (the chapter's hatted model).

    A finalized, continuous MultibodyPlant of the robot alone (made as
    `add_robot` makes it, `flange` and `options` for a robot from a file),
    with gravity, joint damping and, if `payload_mass` > 0, a point mass [kg]
    at ``tool_tip``; `mass_scale` multiplies every link's mass and inertia (a
    model error). It has no scene graph and no wall.
    """
    model = MultibodyPlant(time_step=0.0)
    instance = add_robot(model, robot, mass_scale=mass_scale, flange=flange, options=options)
    add_payload(model, instance, payload_mass)
    model.Finalize()
    return model
