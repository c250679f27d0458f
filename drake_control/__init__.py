"""drake_control: the classic robot control laws of the chapter "Robot control" as Drake systems.

Joint space (7.1), task space (7.2) and contact-force control (7.3), each law a
``LeafSystem`` that takes the controller's own model of the robot; scenarios
wire them to a discrete MultibodyPlant whose arm touches a compliant wall.
"""

from drake_control import _moved
from drake_control.controllers.approach import ApproachDesign, ContactApproach
from drake_control.controllers.force import ForceAdmittance, ForceDeadband, ParallelComposition
from drake_control.controllers.gains import joint_gains, task_gains, task_inertia, unit_gains
from drake_control.controllers.joint import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
)
from drake_control.controllers.task import (
    InverseJacobianController,
    TaskInverseDynamicsController,
    TaskPdGravityController,
    TransposedJacobianController,
)
from drake_control.errors import InputError, SimulationDiverged
from drake_control.kinematics.task_space import AXES, AngleSingularityError, TaskSpace
from drake_control.live.controls import MeshcatControls
from drake_control.live.session import LiveSession
from drake_control.references.trajectories import (
    Circle,
    Hold,
    PointToPoint,
    Sequence,
    TaskPath,
    TaskTrajectorySource,
    joint_trajectory,
)
from drake_control.robots.models import ROBOTS, add_robot, make_controller_model
from drake_control.robots.robot_file import RobotOptions
from drake_control.robots.wall import WallConfig, WallMotion, WallMount, add_wall
from drake_control.scenarios.builder import Scenario, build_scenario
from drake_control.scenarios.config import (
    ForceConfig,
    GainsConfig,
    LiveConfig,
    ModelConfig,
    MotionConfig,
    PostureConfig,
    ScenarioConfig,
    SensorConfig,
    SimulationConfig,
)
from drake_control.scenarios.live import InputSchedule, LiveInputs, LiveKey, live_keys
from drake_control.scenarios.registry import (
    SCENARIOS,
    load_scenario,
    load_scenario_file,
    resolve,
    scenario_names,
)
from drake_control.scenarios.results import Result
from drake_control.scenarios.simulation import simulate
from drake_control.sensors.wrist import WristForceSensor

__all__ = [
    "AXES",
    "ROBOTS",
    "SCENARIOS",
    "AngleSingularityError",
    "ForceConfig",
    "GainsConfig",
    "ModelConfig",
    "MotionConfig",
    "PostureConfig",
    "SensorConfig",
    "SimulationConfig",
    "InputError",
    "Circle",
    "ForceAdmittance",
    "Hold",
    "InverseJacobianController",
    "RobotOptions",
    "JointInverseDynamicsController",
    "JointPdController",
    "JointPdGravityController",
    "ParallelComposition",
    "PointToPoint",
    "Result",
    "Scenario",
    "ScenarioConfig",
    "Sequence",
    "SimulationDiverged",
    "TaskInverseDynamicsController",
    "TaskPath",
    "TaskPdGravityController",
    "TaskSpace",
    "TaskTrajectorySource",
    "TransposedJacobianController",
    "WallConfig",
    "WristForceSensor",
    "add_robot",
    "add_wall",
    "build_scenario",
    "joint_gains",
    "joint_trajectory",
    "load_scenario",
    "load_scenario_file",
    "make_controller_model",
    "resolve",
    "scenario_names",
    "simulate",
    "task_gains",
    "task_inertia",
    "unit_gains",
    "ApproachDesign",
    "ContactApproach",
    "ForceDeadband",
    "MeshcatControls",
    "LiveSession",
    "WallMotion",
    "WallMount",
    "LiveConfig",
    "InputSchedule",
    "LiveInputs",
    "LiveKey",
    "live_keys",
]

_moved.install()  # the module paths of the flat layout of earlier versions
