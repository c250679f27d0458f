"""Tests of drake_control.robots.models: every shipped model parses and simulates, the
robots carry the contract frames, joints and contact geometry, the wall sits
where WallConfig says, and a built wheel ships the models."""

import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import HydroelasticContactRepresentation
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_control import ROBOTS, WallConfig, add_robot, add_wall, make_controller_model
from drake_control.robots.models import make_parser, models_dir

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
MODEL_FILES = sorted(p.name for p in MODELS.glob("*.sdf"))
GRAVITY = 9.81
TIME_STEP = 1e-3
TIP_RADIUS = 0.015
"""Radius of the tool's spherical tip [m] (both robots carry the same tool)."""


def plant_config():
    return MultibodyPlantConfig(
        time_step=TIME_STEP,
        contact_model="hydroelastic_with_fallback",
        discrete_contact_approximation="lagged",
    )


def sdf_efforts(file_name):
    """Effort limits per joint name, read from the SDF text (independent of Drake)."""
    root = ET.parse(MODELS / file_name).getroot()
    return {
        joint.get("name"): float(joint.find("axis/limit/effort").text)
        for joint in root.iter("joint")
        if joint.get("type") == "revolute"
    }


def mechanical_energy(plant, context):
    return plant.CalcKineticEnergy(context) + plant.CalcPotentialEnergy(context)


def test_models_dir_is_the_checkout_models_folder():
    assert models_dir().resolve() == MODELS.resolve()
    assert (MODELS / "package.xml").is_file()
    assert {"arm6.sdf", "planar2.sdf", "wall.sdf"} <= set(MODEL_FILES)


# -- Every model file parses and simulates ------------------------------------


@pytest.mark.parametrize("file_name", MODEL_FILES)
def test_model_parses_finalizes_and_falls_freely(file_name):
    # Parsed alone, the model is a free system: under gravity its centre of
    # mass falls as 0.5 g t^2 whatever its joints do (their damping is internal).
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(plant_config(), builder)
    instances = make_parser(plant).AddModels(url=f"package://drake_control/{file_name}")
    assert len(instances) == 1
    assert plant.GetModelInstanceName(instances[0]) == Path(file_name).stem
    plant.Finalize()
    assert plant.num_bodies() >= 2
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) > 0
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    if plant.num_actuators():
        plant.get_actuation_input_port().FixValue(plant_context, np.zeros(plant.num_actuators()))
    p0 = plant.CalcCenterOfMassPositionInWorld(plant_context)
    simulator.AdvanceTo(1.0)
    state = plant.GetPositionsAndVelocities(plant_context)
    assert np.all(np.isfinite(state))
    p1 = plant.CalcCenterOfMassPositionInWorld(plant_context)
    # Symplectic Euler over n steps: z drop g dt^2 n (n + 1) / 2.
    n = round(1.0 / TIME_STEP)
    expected_drop = GRAVITY * TIME_STEP**2 * n * (n + 1) / 2
    # Exact but for rounding (measured 6e-15 relative, 2e-17 m sideways).
    assert p0[2] - p1[2] == pytest.approx(expected_drop, rel=1e-12)
    np.testing.assert_allclose(p1[:2], p0[:2], rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_welded_robot_simulates_with_zero_actuation(robot):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(plant_config(), builder)
    instance = add_robot(plant, robot)
    assert plant.GetModelInstanceName(instance) == robot
    plant.Finalize()
    assert plant.time_step() == TIME_STEP
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(plant_context, np.zeros(plant.num_actuators()))
    plant.SetPositions(plant_context, np.full(plant.num_positions(), 0.3))
    base = plant.GetBodyByName("base_link", instance)
    energy0 = mechanical_energy(plant, plant_context)
    simulator.AdvanceTo(1.0)
    q, v = plant.GetPositions(plant_context), plant.GetVelocities(plant_context)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    # The robot moved under gravity, its base stayed welded, and the joints'
    # damping dissipated energy (no actuation, nothing else does work).
    assert np.abs(q - 0.3).max() > 0.05
    np.testing.assert_allclose(
        base.EvalPoseInWorld(plant_context).GetAsMatrix4(), np.eye(4), atol=1e-12
    )
    assert mechanical_energy(plant, plant_context) < energy0


def test_robot_falls_against_the_wall_without_passing_through():
    # arm6 tipped towards +x falls onto a wall at x = 0.6: the rigid tool tip
    # touches the compliant wall and slides down its face (only the tool
    # collides) until it drops below the wall's bottom edge at z = 0.
    wall = WallConfig(distance=0.6)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(plant_config(), builder)
    add_robot(plant, "arm6")
    add_wall(plant, wall)
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(plant_context, np.zeros(6))
    plant.SetPositions(plant_context, [0.0, 0.3, 0.0, 0.0, 0.0, 0.0])
    tip = plant.GetFrameByName("tool_tip")
    max_penetration, max_force = -np.inf, 0.0
    for k in range(1, 101):
        simulator.AdvanceTo(0.01 * k)
        p = tip.CalcPoseInWorld(plant_context).translation()
        results = plant.get_contact_results_output_port().Eval(plant_context)
        for i in range(results.num_hydroelastic_contacts()):
            force = results.hydroelastic_contact_info(i).F_Ac_W().translational()
            max_force = max(max_force, np.linalg.norm(force))
        if 0.02 < p[2] < 1.18 and abs(p[1]) < 0.58:  # the tip faces the wall
            max_penetration = max(max_penetration, p[0] + TIP_RADIUS - wall.surface_x)
    assert np.all(np.isfinite(plant.GetPositionsAndVelocities(plant_context)))
    assert max_force > 1.0, "the tool never pressed on the wall"
    # It touched the face and the impact of the falling arm (geared joints:
    # large reflected inertia) sinks it less than a tip diameter (3 cm) into
    # the 10 cm thick wall: it does not pass through.
    assert 0.0 < max_penetration < 0.015


# -- Contract elements of each robot ------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_frames_joints_and_actuators(robot):
    plant = make_controller_model(robot)
    instance = plant.GetModelInstanceByName(robot)
    assert plant.HasFrameNamed("tool_tip", instance)
    sensor = plant.GetJointByName("ft_sensor", instance)
    assert sensor.type_name() == "weld"
    assert sensor.num_velocities() == 0
    # The weld holds the tool: tool_tip is on the sensor's child body.
    assert plant.GetFrameByName("tool_tip").body().index() == sensor.child_body().index()
    assert sensor.child_body().name() == "tool"
    # One actuator per degree of freedom, each with the SDF's positive limit.
    efforts = sdf_efforts(f"{robot}.sdf")
    assert plant.num_actuators() == plant.num_velocities() == len(efforts)
    for index in plant.GetJointActuatorIndices(instance):
        actuator = plant.get_joint_actuator(index)
        limit = actuator.effort_limit()
        assert np.isfinite(limit) and limit > 0
        assert limit == efforts[actuator.joint().name()]
    np.testing.assert_array_equal(plant.GetEffortUpperLimits(), -plant.GetEffortLowerLimits())


def scene(robot=None, wall=None):
    """A discrete plant with scene graph; returns (diagram, plant, scene_graph, contexts)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(plant_config(), builder)
    if robot is not None:
        add_robot(plant, robot)
    if wall is not None:
        add_wall(plant, wall)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, plant, scene_graph, context, plant.GetMyContextFromRoot(context)


@pytest.mark.parametrize("robot", ROBOTS)
def test_tool_collision_is_a_rigid_hydroelastic_sphere_at_tool_tip(robot):
    _, plant, scene_graph, _, plant_context = scene(robot)
    inspector = scene_graph.model_inspector()
    tool = plant.GetBodyByName("tool")
    (geometry,) = plant.GetCollisionGeometriesForBody(tool)
    shape = inspector.GetShape(geometry)
    assert type(shape).__name__ == "Sphere"
    assert shape.radius() == pytest.approx(TIP_RADIUS)
    # The sphere is centred on tool_tip.
    X_TG = inspector.GetPoseInFrame(geometry)
    X_TE = plant.GetFrameByName("tool_tip").GetFixedPoseInBodyFrame()
    np.testing.assert_allclose(X_TG.translation(), X_TE.translation(), atol=1e-12)
    # Rigid hydroelastic: a compliance type, but no modulus (compliant ones need one).
    props = inspector.GetProximityProperties(geometry)
    assert props.HasProperty("hydroelastic", "compliance_type")
    assert not props.HasProperty("hydroelastic", "hydroelastic_modulus")
    # Only the tool collides (DESIGN: "Only the tool tip collides").
    all_collision = [
        g
        for i in range(plant.num_bodies())
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i)))
    ]
    assert all_collision == [geometry]


def _tip_resolution_hint(robot, **kwargs) -> float:
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    add_robot(plant, robot, **kwargs)
    plant.Finalize()
    (geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("tool"))
    props = scene_graph.model_inspector().GetProximityProperties(geometry)
    return props.GetProperty("hydroelastic", "resolution_hint")


@pytest.mark.parametrize("robot", ROBOTS)
def test_tip_resolution_hint_is_the_models_or_the_one_asked_for(robot):
    assert _tip_resolution_hint(robot) == 0.02
    assert _tip_resolution_hint(robot, tip_resolution_hint=0.005) == 0.005
    assert _tip_resolution_hint(robot, tip_resolution_hint=0.005, mass_scale=2.0) == 0.005
    for bad in (0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="tip_resolution_hint must be finite and > 0"):
            _tip_resolution_hint(robot, tip_resolution_hint=bad)


@pytest.mark.parametrize("robot", ROBOTS)
def test_tool_against_wall_gives_rigid_compliant_hydroelastic_surface(robot):
    # Put the wall's face 5 mm inside the tip sphere at the default configuration.
    probe = make_controller_model(robot)
    p_tip = probe.GetFrameByName("tool_tip").CalcPoseInWorld(probe.CreateDefaultContext())
    p_tip = p_tip.translation()
    wall = WallConfig(distance=p_tip[0] + TIP_RADIUS - 0.005)
    _, plant, scene_graph, _, plant_context = scene(robot, wall)
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    surfaces = query.ComputeContactSurfaces(HydroelasticContactRepresentation.kTriangle)
    assert len(surfaces) == 1
    (surface,) = surfaces
    (tool_geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("tool"))
    (wall_geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("wall"))
    assert {surface.id_M(), surface.id_N()} == {tool_geometry, wall_geometry}
    # Only the compliant side carries a pressure field.
    tool_is_M = surface.id_M() == tool_geometry
    assert surface.HasGradE_M() != tool_is_M
    assert surface.HasGradE_N() == tool_is_M
    assert surface.total_area() > 0


# -- The wall -----------------------------------------------------------------


@pytest.mark.parametrize("distance, offset", [(0.6, 0.0), (0.5, -0.01), (0.75, 0.02)])
def test_wall_face_is_at_distance_plus_offset(distance, offset):
    wall = WallConfig(distance=distance, offset=offset, hydroelastic_modulus=2e7, dissipation=3.0)
    _, plant, scene_graph, _, plant_context = scene(None, wall)
    instance = plant.GetModelInstanceByName("wall")
    assert plant.GetModelInstanceName(instance) == "wall"
    inspector = scene_graph.model_inspector()
    (geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("wall", instance))
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    X_WG = query.GetPoseInWorld(geometry)
    box = inspector.GetShape(geometry)
    assert type(box).__name__ == "Box"
    np.testing.assert_allclose(X_WG.rotation().matrix(), np.eye(3), atol=1e-12)
    face_x = X_WG.translation()[0] - box.width() / 2
    assert face_x == pytest.approx(distance + offset, abs=1e-12)
    assert wall.surface_x == pytest.approx(face_x, abs=1e-12), "the config's face is the built one"
    # A point probe: signed distance to the wall is + in front, - behind the face.
    for dx in (0.1, 0.02, -0.02):
        p = np.array([distance + offset - dx, 0.1, 0.6])
        (d,) = [r.distance for r in query.ComputeSignedDistanceToPoint(p) if r.id_G == geometry]
        assert d == pytest.approx(dx, abs=1e-9)
    # The wall is welded: it does not fall.
    assert plant.num_positions() == 0
    # WallConfig's contact values replace those of wall.sdf.
    props = inspector.GetProximityProperties(geometry)
    assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == 2e7
    assert props.GetProperty("material", "hunt_crossley_dissipation") == 3.0
    friction = props.GetProperty("material", "coulomb_friction")
    assert friction.static_friction() == friction.dynamic_friction() == wall.friction


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(hydroelastic_modulus=-1e6),
        dict(hydroelastic_modulus=0.0),
        dict(hydroelastic_modulus=float("nan")),
        dict(hydroelastic_modulus=float("inf")),
        dict(distance=float("nan")),
        dict(offset=float("inf")),
        dict(offset=float("-inf")),
        dict(dissipation=-1.0),
        dict(dissipation=float("nan")),
        dict(friction=-0.1),
    ],
    ids=lambda kwargs: ",".join(f"{k}={v}" for k, v in kwargs.items()),
)
def test_wall_config_rejects_bad_values(kwargs):
    (name,) = kwargs
    with pytest.raises(ValueError, match=name):
        WallConfig(**kwargs)


def test_wall_config_defaults_are_valid():
    wall = WallConfig()
    assert wall.hydroelastic_modulus > 0 and wall.dissipation >= 0
    assert wall.distance is None and wall.nominal_x == 0.6, "None: the default face"
    assert wall.surface_x == 0.6, "the face 0.6 m in front of the robot"


# -- The controller model -----------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_controller_model_is_a_finalized_continuous_robot_alone(robot):
    model = make_controller_model(robot)
    assert isinstance(model, MultibodyPlant)
    assert model.is_finalized()
    assert model.time_step() == 0.0
    assert model.HasModelInstanceNamed(robot)
    assert not model.HasModelInstanceNamed("wall")
    assert not model.HasBodyNamed("payload")
    assert model.num_positions() == {"arm6": 6, "planar2": 2}[robot]
    np.testing.assert_array_equal(model.gravity_field().gravity_vector(), [0, 0, -GRAVITY])
    # Joint damping is part of the hatted model (n^ includes viscous friction).
    for index in model.GetJointIndices(model.GetModelInstanceByName(robot)):
        joint = model.get_joint(index)
        if joint.num_velocities():
            assert np.all(joint.default_damping_vector() > 0)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("payload", [0.5, 2.0])
def test_payload_adds_a_point_mass_at_tool_tip(robot, payload):
    bare = make_controller_model(robot)
    loaded = make_controller_model(robot, payload_mass=payload)
    assert loaded.time_step() == 0.0 and loaded.is_finalized()
    assert loaded.num_positions() == bare.num_positions()
    q = np.linspace(0.2, 0.7, bare.num_positions())
    contexts = []
    for plant in (bare, loaded):
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, q)
        contexts.append(context)
    M0, M1 = bare.CalcTotalMass(contexts[0]), loaded.CalcTotalMass(contexts[1])
    assert M1 - M0 == pytest.approx(payload, abs=1e-12)
    assert loaded.GetBodyByName("payload").default_mass() == payload
    # The mass sits at tool_tip: (M0 + m) c1 = M0 c0 + m p_tip.
    c0 = bare.CalcCenterOfMassPositionInWorld(contexts[0])
    c1 = loaded.CalcCenterOfMassPositionInWorld(contexts[1])
    p_tip = bare.GetFrameByName("tool_tip").CalcPoseInWorld(contexts[0]).translation()
    np.testing.assert_allclose(M1 * c1, M0 * c0 + payload * p_tip, atol=1e-12)
    # Its weight adds J_v^T m g to the gravity torques.
    g0 = bare.CalcGravityGeneralizedForces(contexts[0])
    g1 = loaded.CalcGravityGeneralizedForces(contexts[1])
    world = bare.world_frame()
    J_v = bare.CalcJacobianTranslationalVelocity(
        contexts[0],
        JacobianWrtVariable.kV,
        bare.GetFrameByName("tool_tip"),
        np.zeros(3),
        world,
        world,
    )
    np.testing.assert_allclose(g1 - g0, J_v.T @ [0, 0, -payload * GRAVITY], atol=1e-10)


@pytest.mark.parametrize("mass", [-0.1, float("nan"), float("inf")])
def test_payload_mass_rejects_bad_values(mass):
    with pytest.raises(ValueError, match="payload_mass"):
        make_controller_model("arm6", payload_mass=mass)


def test_unknown_robot_lists_valid_robots():
    with pytest.raises(ValueError, match="arm6, planar2"):
        make_controller_model("ur10")
    with pytest.raises(ValueError, match="arm6, planar2"):
        add_robot(MultibodyPlant(0.0), "ur10")


# -- The wheel ----------------------------------------------------------------


def build_wheel(tmp_path):
    """Builds the wheel from a copy of the working tree (so no build/ lands in the repo).

    Offline first (--no-build-isolation, needs setuptools with bdist_wheel in
    the venv); if that fails, with build isolation (fetches setuptools, wheel).
    """
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        if (REPO / name).exists():
            shutil.copy2(REPO / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("drake_control", "models"):
        shutil.copytree(REPO / name, source / name, ignore=ignore)
    out = tmp_path / "dist"
    base = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out)]
    logs = []
    for extra in (["--no-build-isolation"], []):
        run = subprocess.run(
            base + extra + [str(source)], capture_output=True, text=True, timeout=600
        )
        wheels = list(out.glob("drake_control-*.whl"))
        if run.returncode == 0 and wheels:
            return wheels[0]
        logs.append(f"pip wheel {' '.join(extra)}: rc {run.returncode}\n{run.stderr[-2000:]}")
    pytest.fail("could not build the wheel:\n" + "\n".join(logs))


@pytest.mark.slow
def test_wheel_ships_the_models_and_loads_them(tmp_path):
    wheel = build_wheel(tmp_path)
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        for model in ("package.xml", "arm6.sdf", "planar2.sdf", "wall.sdf"):
            assert f"drake_control/model_files/{model}" in names, sorted(names)
        assert "drake_control/robots/models.py" in names
        assert not any(n.startswith("drake_control/models/") for n in names), "no shadowed name"
        site = tmp_path / "site"
        archive.extractall(site)
    # Run from an empty folder with only the extracted wheel and the venv's
    # site-packages (for pydrake) on the path; -S skips .pth files, so the
    # editable install of the checkout is not visible.
    script = textwrap.dedent(
        """
        import sys
        from pathlib import Path
        import drake_control, drake_control.robots.models as m
        site = Path(sys.argv[1]).resolve()
        assert Path(drake_control.__file__).resolve().is_relative_to(site), drake_control.__file__
        d = m.models_dir().resolve()
        assert d == site / "drake_control" / "model_files", d
        from pydrake.multibody.plant import MultibodyPlant
        plant = MultibodyPlant(0.0)
        (instance,) = m.make_parser(plant).AddModels(url="package://drake_control/arm6.sdf")
        plant.Finalize()
        assert plant.num_positions() == 6 + 7, plant.num_positions()
        model = m.make_controller_model("planar2")
        assert model.num_positions() == 2
        print("OK", d)
        """
    )
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    paths = sysconfig.get_paths()
    site_packages = dict.fromkeys([paths["purelib"], paths["platlib"]])
    env["PYTHONPATH"] = os.pathsep.join([str(site), *site_packages])
    run = subprocess.run(
        [sys.executable, "-S", "-c", script, str(site)],
        cwd=run_dir,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("OK")
