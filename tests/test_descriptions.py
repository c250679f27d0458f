"""What a user sees of their robot file: the pre-pass's mends, Drake's errors
and warnings on the file's own lines, each file's warnings once, and hints
that name the flange. On the real files of example-robot-data (BSD-2-Clause;
descriptions the project did not write) and small models in tests/data."""

import importlib.metadata
import logging
import re
import subprocess
import sys
from pathlib import Path

import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_control.errors import InputError
from drake_control.robots import description_prepass
from drake_control.robots.description_prepass import prepare_description
from drake_control.robots.models import add_robot, make_controller_model
from drake_control.robots.robot_file import RobotOptions

ROBOTS = Path(
    importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
)
UR5 = str(ROBOTS / "ur_description/urdf/ur5_robot.urdf")
PANDA = str(ROBOTS / "panda_description/urdf/panda.urdf")
XARM7 = str(ROBOTS / "xarm_description/urdf/xarm7.urdf")
Z1 = str(ROBOTS / "z1_description/urdf/z1.urdf")
KINOVA = str(ROBOTS / "kinova_description/robots/kinova.urdf")
SO100 = str(ROBOTS / "so_arm_description/urdf/so100.urdf")
SO101 = str(ROBOTS / "so_arm_description/urdf/so101.urdf")
TALOS_ARM = str(ROBOTS / "talos_data/robots/talos_left_arm.urdf")
DATA = Path(__file__).parent / "data"
PANDA_FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.INFO)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord):
        self.records.append(record)

    def lines(self, level: int) -> list[str]:
        return [r.getMessage() for r in self.records if r.levelno == level]


@pytest.fixture
def reports(monkeypatch):
    """What the library logs on the drake_control logger (INFO and up), in a
    process that has reported nothing yet."""
    monkeypatch.setattr(description_prepass, "_REPORTED", {})
    logger = logging.getLogger("drake_control")
    records, level = _Records(), logger.level
    logger.addHandler(records)
    logger.setLevel(logging.INFO)
    yield records
    logger.removeHandler(records)
    logger.setLevel(level)


def lines_with(path: str, needle: str) -> list[int]:
    """The lines of the file `path` that hold `needle`."""
    text = Path(path).read_text().splitlines()
    return [k + 1 for k, line in enumerate(text) if needle in line]


def plant_with_scene_graph():
    """A plant with a SceneGraph: only then does Drake read the visuals and
    their materials."""
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    return plant


# -- Mends: what Drake refuses though it is harmless, each said in one line ------


def test_kinova_loads_and_its_recolored_material_is_one_line(reports):
    plant, scene_graph = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    add_robot(plant, KINOVA, flange="j2s6s200_end_effector")
    model = make_controller_model(KINOVA, flange="j2s6s200_end_effector")
    assert model.num_positions() == 6 and model.num_actuators() == 6
    mends = [line for line in reports.lines(logging.WARNING) if "material" in line]
    assert len(mends) == 1 and "\n" not in mends[0], mends
    # The file defines carbon_fiber in every visual: the fingers' with another color.
    text = Path(KINOVA).read_text().splitlines()
    colors = {n: text[n].strip() for n in lines_with(KINOVA, '<material name="carbon_fiber">')}
    first = min(colors)
    other = [n for n, color in colors.items() if color != colors[first]]
    assert (first, other) == (52, [353, 390, 427, 464])
    assert mends[0].startswith(
        f"{KINOVA}:353: visuals define material 'carbon_fiber' (lines 353, 390, 427, 464) again "
        f"with other content than its first definition; each keeps its own color"
    ), mends[0]
    # ... which Drake shows: a finger's visual has the finger's color, not the links'.
    inspector = scene_graph.model_inspector()

    def diffuse(body: str):
        geometry = plant.GetVisualGeometriesForBody(plant.GetBodyByName(body))[0]
        return inspector.GetIllustrationProperties(geometry).GetProperty("phong", "diffuse")

    assert diffuse("j2s6s200_link_finger_1").r() == pytest.approx(0.792156862745098)
    assert diffuse("j2s6s200_link_6").r() == pytest.approx(0.3)


def test_talos_left_arm_loads_and_its_dropped_transmission_is_one_line(reports):
    options = RobotOptions(locked_joints={"gripper_left_joint": 0.0})
    add_robot(plant_with_scene_graph(), TALOS_ARM, flange="arm_left_7_link", options=options)
    model = make_controller_model(TALOS_ARM, flange="arm_left_7_link", options=options)
    assert model.num_positions() == 6, "arm_left_2_joint ... arm_left_7_joint"
    mends = [line for line in reports.lines(logging.WARNING) if "transmission '" in line]
    assert mends == [
        f"{TALOS_ARM}:348: transmission 'arm_left_1_trans' (line 348, joint 'arm_left_1_joint') "
        f"names a joint the file does not have; dropped it (Drake refuses it)"
    ]
    assert lines_with(TALOS_ARM, '<transmission name="arm_left_1_trans">') == [348]
    assert not any("mimic" in line for line in reports.lines(logging.WARNING)), (
        "the locked gripper's couplings go without a word"
    )


def test_talos_fixed_joints_mimic_is_dropped_in_one_line(reports):
    with pytest.raises(InputError, match="lock them"):
        make_controller_model(TALOS_ARM, flange="arm_left_7_link")
    (mend,) = [line for line in reports.lines(logging.WARNING) if "mimic" in line]
    first = lines_with(TALOS_ARM, '<mimic joint="gripper_left_joint"')[0]
    assert mend.startswith(
        f"{TALOS_ARM}:{first}: fixed joints 'gripper_left_inner_double_joint' (line {first}), "
    ), mend
    assert mend.endswith(
        "have a mimic; dropped them (a fixed joint follows no other; Drake refuses it)"
    )


def test_drake_names_without_their_namespace_are_read_and_said_in_one_line(reports):
    path = str(DATA / "drake_extensions.urdf")
    assert 'xmlns:drake="' not in Path(path).read_text()
    model = make_controller_model(path, flange="flange")
    add_robot(plant_with_scene_graph(), path, flange="flange")
    shoulder = model.GetJointByName("shoulder")
    assert shoulder.acceleration_upper_limits() == [4.0], "<limit drake:acceleration>"
    actuator = model.get_joint_actuator(model.GetJointActuatorIndices()[0])
    assert actuator.name() == "shoulder_motor", "the file's transmission"
    assert (actuator.default_rotor_inertia(), actuator.default_gear_ratio()) == (0.25, 3.0)
    assert reports.lines(logging.WARNING) == [
        f"{path}:16: the file uses drake: names without declaring their namespace; declared "
        f'xmlns:drake="http://drake.mit.edu" (XML tools other than Drake refuse the file '
        f"without it)"
    ]


def test_a_material_repeated_with_the_same_color_is_dropped_in_one_line(reports):
    path = str(DATA / "material_repeat.urdf")
    add_robot(plant_with_scene_graph(), path, flange="arm")
    assert reports.lines(logging.WARNING) == [
        f"{path}:8: material 'grey' (line 8) is defined again at the top level with the same "
        f"content; dropped the repeat (Drake refuses a material defined twice)"
    ]


def test_a_material_repeated_with_another_color_is_one_line_naming_both(reports):
    path = str(DATA / "material_conflict.urdf")
    with pytest.raises(InputError) as error:
        make_controller_model(path, flange="arm")
    message = str(error.value)
    assert message == (
        f"{path}:8: material 'grey' is defined again with other content than at line 5; Drake "
        f"takes one definition per name: rename one of them (and the visuals that use it) or "
        f"remove one"
    )


# -- Drake's messages on the lines of the user's file ---------------------------


def test_a_warning_names_the_line_of_the_users_file(reports):
    path = str(DATA / "shifted_lines.urdf")
    description = prepare_description(Path(path), path, 1.0, set())
    in_text = [k + 1 for k, line in enumerate(description.text.splitlines()) if "safety" in line]
    assert in_text != [36], "the comments and collisions shifted the line Drake sees"
    make_controller_model(path, flange="arm")
    assert lines_with(path, "<safety_controller") == [36]
    assert reports.lines(logging.INFO) == [
        f"{path}:36: warning: The tag 'safety_controller' found as a child of 'joint' is "
        f"currently unsupported and will be ignored."
    ]
    assert reports.lines(logging.WARNING) == [
        "shifted_lines.urdf: 1 warning from Drake's parser (unsupported tag 'safety_controller' x1)"
    ]


def test_an_sdf_warning_names_the_line_of_the_users_file(reports):
    path = str(DATA / "shifted_lines.sdf")
    make_controller_model(path, flange="arm")
    assert lines_with(path, "<self_collide>") == [28]
    assert reports.lines(logging.INFO) == [
        f"{path}:28: warning: Ignoring unsupported SDFormat element in model: self_collide"
    ]


def test_an_error_of_drake_names_the_line_of_the_users_file():
    path = str(DATA / "shifted_error.urdf")
    with pytest.raises(InputError) as error:
        make_controller_model(path, flange="arm")
    message = str(error.value)
    assert lines_with(path, "<mimic") == [31]
    assert message == (
        f"{path}:31: Drake cannot parse it: Joint 'elbow' mimic element specifies joint "
        f"'no_such_joint' which does not exist; remove that mimic or lock the joints it couples "
        f"(--lock NAME=VALUE)"
    )


def test_invalid_xml_names_its_line():
    path = str(DATA / "broken.urdf")
    with pytest.raises(InputError) as error:
        make_controller_model(path, flange="a")
    message = str(error.value)
    assert message.startswith(f"{path}:2: not valid XML (mismatched tag at column ")
    assert "\n" not in message


def test_the_pandas_warnings_are_on_its_own_lines_and_reported_once(reports):
    drake = _Records()
    logging.getLogger("drake").addHandler(drake)
    try:
        options = RobotOptions(locked_joints=PANDA_FINGERS)
        add_robot(plant_with_scene_graph(), PANDA, flange="panda_link8", options=options)
        make_controller_model(PANDA, flange="panda_link8", options=options)
        make_controller_model(PANDA, flange="panda_link8", options=options, mass_scale=2.0)
    finally:
        logging.getLogger("drake").removeHandler(drake)
    assert not drake.records, "Drake's own lines are not printed"
    assert reports.lines(logging.WARNING) == [
        "panda.urdf: 7 warnings from Drake's parser (unsupported tag 'safety_controller' x7)"
    ]
    expected = [
        f"{PANDA}:{line}: warning: The tag 'safety_controller' found as a child of 'joint' is "
        f"currently unsupported and will be ignored."
        for line in lines_with(PANDA, "<safety_controller")
    ]
    assert len(expected) == 7 and reports.lines(logging.INFO) == expected


def test_the_xarm7s_fourteen_warnings_are_summed_up_once(reports):
    make_controller_model(XARM7, flange="link_eef")
    make_controller_model(XARM7, flange="link7")
    assert reports.lines(logging.WARNING) == [
        "xarm7.urdf: 14 warnings from Drake's parser (joint friction x7, gear reduction x7)"
    ]
    assert len(reports.lines(logging.INFO)) == 14


def test_the_summary_points_to_verbose_when_the_details_are_not_shown(monkeypatch):
    monkeypatch.setattr(description_prepass, "_REPORTED", {})
    logger = logging.getLogger("drake_control")
    records, level = _Records(), logger.level
    logger.addHandler(records)
    logger.setLevel(logging.WARNING)
    try:
        make_controller_model(
            Z1, flange="link06", options=RobotOptions(locked_joints={"jointGripper": 0})
        )
    finally:
        logger.removeHandler(records)
        logger.setLevel(level)
    assert [r.getMessage() for r in records.records] == [
        "z1.urdf: 7 warnings from Drake's parser (joint friction x7); --verbose lists them"
    ]


def test_the_pre_pass_keeps_scaling_the_masses():
    def mass(model):
        context, robot = model.CreateDefaultContext(), model.GetModelInstanceByName("ur5")
        return sum(model.get_body(b).get_mass(context) for b in model.GetBodyIndices(robot))

    assert mass(make_controller_model(UR5, flange="tool0", mass_scale=2.0)) == pytest.approx(
        2.0 * mass(make_controller_model(UR5, flange="tool0"))
    )


# -- Hints that name the flange and the joints to lock ---------------------------


@pytest.mark.parametrize(
    "path, flanges",
    [
        (UR5, ["tool0"]),
        (PANDA, ["panda_link8"]),
        (XARM7, ["link_eef", "link7"]),
        (Z1, ["link06"]),
        (KINOVA, ["j2s6s200_end_effector"]),
        (SO100, ["gripper"]),
        (SO101, ["gripper_link"]),
        (TALOS_ARM, ["arm_left_7_link"]),
    ],
)
def test_the_flange_hint_names_the_flange(path, flanges):
    for given, opening in [("", "give the flange frame"), ("nope", "no frame 'nope'")]:
        with pytest.raises(InputError) as error:
            make_controller_model(path, flange=given)
        message = str(error.value)
        assert "\n" not in message and message.startswith(f"{path}: {opening}"), message
        listed = message.split("the last links of its chains, tip first: ")[1].split(", ")
        assert set(flanges) <= set(listed), message


def test_the_flange_hint_lists_the_chains_from_their_tips():
    with pytest.raises(InputError) as error:
        make_controller_model(PANDA, flange="")
    assert str(error.value).endswith(
        "the last links of its chains, tip first: panda_hand_tcp, panda_hand, panda_link8, "
        "panda_link7, panda_link6, panda_leftfinger, panda_rightfinger"
    )


@pytest.mark.parametrize(
    "path, flange, fingers, arm_joints",
    [
        (PANDA, "panda_link8", ["panda_finger_joint1", "panda_finger_joint2"], 7),
        (Z1, "link06", ["jointGripper"], 6),
        (SO100, "gripper", ["gripper"], 5),
        (SO101, "gripper_link", ["gripper"], 5),
        (TALOS_ARM, "arm_left_7_link", ["gripper_left_joint"], 6),
    ],
)
def test_the_lock_hint_names_exactly_the_fingers(path, flange, fingers, arm_joints):
    with pytest.raises(InputError) as error:
        make_controller_model(path, flange=flange)
    message = str(error.value)
    assert "\n" not in message, message
    match = re.fullmatch(
        rf"{re.escape(path)}: joints (.+) do not move the flange '{flange}'; lock them at a "
        rf"position \(--lock NAME=VALUE, robot_options\.locked_joints \{{(.+)\}}\)",
        message,
    )
    assert match, message
    assert match[1].split(", ") == fingers
    assert match[2] == ", ".join(f"{name}: 0.0" for name in fingers)
    options = RobotOptions(locked_joints=dict.fromkeys(fingers, 0.0))
    model = make_controller_model(path, flange=flange, options=options)
    assert model.num_positions() == arm_joints == model.num_actuators()


@pytest.mark.parametrize(
    "path, flange, arm_joints",
    [(UR5, "tool0", 6), (XARM7, "link_eef", 7), (KINOVA, "j2s6s200_end_effector", 6)],
)
def test_arms_without_moving_fingers_need_no_lock(path, flange, arm_joints):
    assert make_controller_model(path, flange=flange).num_positions() == arm_joints


# -- The command line --------------------------------------------------------------


def _run_panda(*extra: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "drake_control.cli", "run", "joint-pd", "--robot", PANDA]
    command += ["--flange", "panda_link8", "--duration", "0.1", "--no-meshcat", "--quiet"]
    command += [f"--lock={joint}={value}" for joint, value in PANDA_FINGERS.items()]
    done = subprocess.run(command + list(extra), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "joint-pd on panda.urdf" in done.stdout
    return done


def test_cli_prints_one_summary_line_of_drakes_warnings():
    assert _run_panda().stderr.splitlines() == [
        "panda.urdf: 7 warnings from Drake's parser (unsupported tag 'safety_controller' x7); "
        "--verbose lists them"
    ]


def test_cli_verbose_lists_each_warning_on_its_line():
    lines = _run_panda("--verbose").stderr.splitlines()
    assert lines[0] == (
        "panda.urdf: 7 warnings from Drake's parser (unsupported tag 'safety_controller' x7)"
    )
    assert lines[1:] == [
        f"{PANDA}:{line}: warning: The tag 'safety_controller' found as a child of 'joint' is "
        f"currently unsupported and will be ignored."
        for line in lines_with(PANDA, "<safety_controller")
    ]
