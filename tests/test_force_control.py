"""Contact-force control, chapter 7.3, against the hydroelastic wall.

Ground truth is the hydroelastic contact force on the wall (ContactResults);
the controllers only ever see the wrist sensor.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_control import (
    ForceAdmittance,
    ParallelComposition,
    WallConfig,
    load_scenario,
    simulate,
)
from drake_control.scenarios.results import CHATTER_TOLERANCE

STEADY = 0.5  # [s] averaging window at the end of a run

WALLS = {
    "nominal wall": WallConfig(),
    "wall 2 cm farther": WallConfig(offset=0.02),
    "wall 1 cm nearer": WallConfig(offset=-0.01),
    "wall 30x stiffer (glass)": WallConfig(hydroelastic_modulus=30 * 3.0e6),
    "wall 5x softer (sponge)": WallConfig(hydroelastic_modulus=3.0e6 / 5),
}


def _steady(result, column=0, signal="force_contact"):
    return float(np.mean(getattr(result, signal)[result.t >= result.t[-1] - STEADY, column]))


@pytest.fixture
def force_runs(scenario_run):
    """force-direct on one of `WALLS`, each run once per session."""

    def run(robot, wall_name, **overrides):
        return scenario_run("force-direct", robot, wall=WALLS[wall_name], **overrides)

    return run


def _assert_no_chatter(result, what: str):
    """The steady window's ripple and torque chatter (a mean is not a steady state)."""
    reference = result.metrics["force_reference_N"]
    ripple, chatter = result.metrics["force_ripple_std_N"], result.metrics["actuation_chatter_Nm"]
    assert ripple < max(0.005 * reference, 0.02), f"{what}: force std {ripple:.4f} N"
    assert chatter < CHATTER_TOLERANCE, f"{what}: torque alternation {chatter:.3g} N m"


@pytest.mark.parametrize(
    "wall_name",
    [pytest.param(w, marks=[] if w == "nominal wall" else [pytest.mark.slow]) for w in WALLS],
)
def test_steady_contact_force_within_2_percent(robot, wall_name, force_runs):
    result = force_runs(robot, wall_name)
    force = _steady(result)
    assert abs(force - 10.0) < 0.2, f"{wall_name}: steady contact force {force:.3f} N, wanted 10 N"
    _assert_no_chatter(result, wall_name)


def test_a_second_force_level(robot, force_runs):
    result = force_runs(robot, "nominal wall", force_reference=25.0)
    force = _steady(result)
    assert abs(force - 25.0) < 0.5, f"steady contact force {force:.3f} N, wanted 25 N"
    _assert_no_chatter(result, "25 N")


@pytest.mark.slow
def test_position_control_cannot_hold_the_force_where_force_control_does(robot, force_runs):
    """The chapter's reason for force control, side by side.

    Stiff pure position control (task inverse dynamics at 60 rad/s, aimed
    2 mm inside the nominal face) presses with whatever force the contact's
    stiffness gives; force control (7.46-7.51) is given 10 N. Both then meet
    the same uncertain walls.
    """
    forces = {}
    for wall_name in ("nominal wall", "wall 2 cm farther", "wall 1 cm nearer"):
        position = simulate(
            load_scenario(
                "task-inverse-dynamics",
                robot=robot,
                reference="position",
                position_depth=0.002,
                natural_frequency=60.0,
                duration=2.5,
                wall=WALLS[wall_name],
            )
        )
        forces[wall_name] = (_steady(position), _steady(force_runs(robot, wall_name)))
    table = "; ".join(f"{k}: position {p:.2f} N, force {f:.2f} N" for k, (p, f) in forces.items())
    position_forces = [p for p, _ in forces.values()]
    assert forces["wall 2 cm farther"][0] < 0.1, f"position control loses contact: {table}"
    assert forces["wall 1 cm nearer"][0] > 2.0 * forces["nominal wall"][0], table
    assert max(position_forces) - min(position_forces) > 20.0, table
    for wall_name, (_, force) in forces.items():
        assert abs(force - 10.0) < 0.2, f"{wall_name}: {table}"
        _assert_no_chatter(force_runs(robot, wall_name), wall_name)


def test_wrist_sensor_matches_ground_truth_and_reads_positive_when_pushing(robot, force_runs):
    result = force_runs(robot, "nominal wall")
    measured, truth = _steady(result, signal="force_measured"), _steady(result)
    assert measured > 0 and truth > 0, "pushing into the wall (+x) reads positive"
    assert abs(measured - truth) < 0.03 * truth, f"sensor {measured:.4f} N vs contact {truth:.4f} N"
    # In free space (before contact) the sensor reads no weight (the tool's is
    # removed) and only the tool's inertia: the flange pushes its 0.3 kg at
    # the acceleration a of the approach, m a.
    free = (result.t > 0.05) & (result.t < result.metrics["time_to_contact_s"] - 0.01)
    assert np.abs(result.force_contact[free]).max() == 0.0
    t, position = result.t, result.along_normal(result.x)
    acceleration = np.gradient(np.gradient(position, t), t)
    # Over 10 ms (the acceleration steps in a sample, which the sensor reports a
    # sample later): the reading is that inertia within 0.05 N (the tool also
    # turns a little; the acceleration is a finite difference).
    mean = np.ones(10) / 10
    inertia = np.convolve(0.3 * acceleration[free], mean, "valid")
    reading = np.convolve(result.force_measured[free, 0], mean, "valid")
    assert np.abs(reading - inertia).max() < 0.05
    assert np.abs(result.force_measured[free, 1:]).max() < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["force-direct", "force-parallel"])
def test_the_run_starts_in_equilibrium(robot, controller, scenario_run):
    """No start transient: the approach's acceleration comes at its jerk limit
    and the sensor starts from the tool at rest, so over the first 50 ms
    (free space) no torque moves by more than 0.1 N m a step (a ramp of
    Lambda J T a step, 0.049 N m on arm6; the first design jumped by 22 N m)
    and the sensor reads only the tool's inertia m a, which the approach's
    acceleration keeps under INERTIA_SHARE of the contact threshold
    (0.125 N; 1 % for the sensor's model of the tool; it read 1.5 N)."""
    from drake_control.scenarios.builder import INERTIA_SHARE, contact_threshold

    result = scenario_run(controller, robot)
    start = result.t < 0.05
    assert np.abs(result.force_contact[start]).max() == 0.0, "free space"
    steps = np.abs(np.diff(result.actuation[start], axis=0)).max()
    assert steps < 0.1, f"torque step {steps:.3g} N m"
    inertia = INERTIA_SHARE * contact_threshold(load_scenario(controller, robot=robot))
    assert np.abs(result.force_measured[start]).max() < 1.01 * inertia
    assert result.force_desired[0].max() == 0.0


@pytest.mark.slow
def test_parallel_composition_slides_while_pressing(robot):
    result = simulate(load_scenario("force-parallel", robot=robot))
    sliding = result.t > 1.6
    assert (
        np.ptp(result.x_trajectory[:, result.axes.index("z" if robot == "planar2" else "y")]) > 0.1
    )
    error_mm = result.metrics["max_tangential_error_mm"]
    assert error_mm < 3.0, f"tangential tracking error {error_mm:.3f} mm"
    force = result.force_contact[sliding, 0]
    assert np.abs(force - 10.0).max() < 1.0, (
        f"force while sliding {force.min():.2f}..{force.max():.2f} N"
    )
    _assert_no_chatter(result, "sliding")


@pytest.mark.slow
def test_direct_force_control_does_not_follow_the_tangential_trajectory(robot):
    """After 7.51: x_r = x_c, the pose is set by the force error alone."""
    result = simulate(load_scenario("force-direct", robot=robot, reference="slide", duration=4.0))
    error_mm = result.metrics["max_tangential_error_mm"]
    assert error_mm > 50.0, f"direct force control followed the slide to {error_mm:.1f} mm"
    assert abs(_steady(result) - 10.0) < 0.2
    _assert_no_chatter(result, "direct force control on the slide reference")


# -- The admittance and the composition on their own ---------------------------------


def _admittance_response(period, mass=2.0, damping=30.0, f_r=10.0, f=4.0, T=0.5):
    builder = DiagramBuilder()
    admittance = builder.AddSystem(ForceAdmittance(1, mass, damping, period=period))
    desired = builder.AddSystem(ConstantVectorSource([f_r]))
    measured = builder.AddSystem(ConstantVectorSource([f]))
    builder.Connect(desired.get_output_port(), admittance.get_input_port_desired_force())
    builder.Connect(measured.get_output_port(), admittance.get_input_port_measured_force())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(T)
    context = admittance.GetMyContextFromRoot(simulator.get_context())
    x = admittance.get_output_port_pose().Eval(context)[0]
    v = admittance.get_output_port_velocity().Eval(context)[0]
    a = admittance.get_output_port_acceleration().Eval(context)[0]
    return x, v, a


def _mass_damper(t, mass=2.0, damping=30.0, force=6.0):
    rate = damping / mass
    x = force / damping * t - force * mass / damping**2 * (1 - np.exp(-rate * t))
    v = force / damping * (1 - np.exp(-rate * t))
    return x, v, (force - damping * v) / mass


@pytest.mark.parametrize("period", [1e-3, 0.0], ids=["discrete", "continuous"])
def test_admittance_is_the_mass_damper_of_7_48(period):
    """B_c x'' + F_c x' = f_r - f from rest: the discrete state is its exact sampled solution."""
    # The exact step, or the error-controlled integrator's accuracy; scaled by
    # f~/F_c = 0.2 m/s and f~/B_c = 3 m/s^2.
    tolerance = 1e-12 if period else 1e-3
    scales = (0.2, 0.2, 3.0)
    for actual, expected, scale in zip(
        _admittance_response(period), _mass_damper(0.5), scales, strict=True
    ):
        assert abs(actual - expected) < tolerance * scale


def test_admittance_without_damping_integrates_twice():
    x, v, a = _admittance_response(1e-3, damping=0.0, T=0.5)
    assert (x, v, a) == pytest.approx((0.5 * 3.0 * 0.25, 3.0 * 0.5, 3.0), rel=1e-12)


def test_admittance_holds_unselected_axes_at_their_initial_pose():
    admittance = ForceAdmittance(2, 1.0, 10.0, selection=[True, False], initial_pose=[0.1, 0.2])
    context = admittance.CreateDefaultContext()
    admittance.get_input_port_desired_force().FixValue(context, [5.0, 5.0])
    admittance.get_input_port_measured_force().FixValue(context, [0.0, 0.0])
    simulator = Simulator(admittance, context)
    simulator.AdvanceTo(0.2)
    pose = admittance.get_output_port_pose().Eval(context)
    assert pose[0] > 0.1 and pose[1] == 0.2


@pytest.mark.parametrize(
    "mass, damping, match",
    [
        (0.0, 1.0, "mass must be > 0"),
        (-1.0, 1.0, "mass"),
        (np.nan, 1.0, "mass"),
        (1.0, -1.0, "damping must be >= 0"),
        (1.0, np.inf, "damping must be finite"),
    ],
)
def test_admittance_rejects_bad_mass_and_damping(mass, damping, match):
    with pytest.raises(ValueError, match=match):
        ForceAdmittance(1, mass, damping)


def test_parallel_composition_sums_references():
    composition = ParallelComposition(3)
    context = composition.CreateDefaultContext()
    rng = np.random.default_rng(0)
    values = {}
    for source in ("desired", "force"):
        for quantity in ("pose", "velocity", "acceleration"):
            values[source, quantity] = rng.normal(size=3)
            port = getattr(composition, f"get_input_port_{source}_{quantity}")()
            port.FixValue(context, values[source, quantity])
    for quantity in ("pose", "velocity", "acceleration"):
        out = getattr(composition, f"get_output_port_{quantity}")().Eval(context)
        np.testing.assert_array_equal(out, values["desired", quantity] + values["force", quantity])


def test_sensor_noise_is_seeded_and_filtered():
    """Judged in free space, before the tool reaches the wall (at about 1 s);
    another seed draws other noise (that a seed repeats is among the
    contracts' determinism, tests/test_contracts.py)."""
    base = dict(robot="planar2", duration=0.25)
    noisy = simulate(load_scenario("force-direct", sensor_noise=0.5, seed=3, **base))
    other = simulate(load_scenario("force-direct", sensor_noise=0.5, seed=4, **base))
    filtered = simulate(
        load_scenario(
            "force-direct", sensor_noise=0.5, seed=3, sensor_filter_time_constant=0.01, **base
        )
    )
    free = noisy.t < 0.2
    assert not np.array_equal(noisy.force_measured, other.force_measured)
    raw_std = noisy.force_measured[free, 0].std()
    assert 0.4 < raw_std < 0.6, f"noise std {raw_std:.3f} N, configured 0.5 N"
    assert filtered.force_measured[free, 0].std() < 0.5 * raw_std


def test_the_face_is_where_the_offset_puts_it(scenario_run):
    """wall.offset moves the real face along n (the controllers keep the
    nominal one): pressing the same 10 N, the tool rests 1 cm farther along
    +x on a face 1 cm farther (the same depth at the same force: within
    0.05 mm)."""
    near = scenario_run("force-direct", "planar2", duration=2.5)
    far = scenario_run("force-direct", "planar2", duration=2.5, **{"wall.offset": 0.01})
    for result in (near, far):
        assert abs(result.force_normal[-1] - 10.0) < 0.05, "pressing 10 N"
    assert far.x[-1, 0] - near.x[-1, 0] == pytest.approx(0.01, abs=5e-5)


@pytest.mark.slow
def test_continuous_admittance_gives_the_same_force():
    """The admittance's state may be continuous (integrated) instead of its exact
    discrete step: same physics, same steady force (the discrete one is cheaper)."""
    base = dict(robot="planar2", duration=2.5)
    discrete = simulate(load_scenario("force-direct", **base))
    continuous = simulate(load_scenario("force-direct", admittance_continuous=True, **base))
    assert abs(_steady(continuous) - _steady(discrete)) < 0.01
    assert np.abs(continuous.x - discrete.x).max() < 1e-4


def test_tare_removes_an_unmodelled_payload_from_the_reading():
    """A 0.5 kg payload at the tip lies outside the sensor's tool model: the
    tool holds it up, so the sensor reads the force the tool exerts on it,
    +m g = 4.9 N along z. Zeroing the sensor at 0.1 s, in free space (the
    approach waits for it, at rest), removes that, and the force along x is
    still held."""
    base = dict(robot="planar2", payload_mass=0.5, duration=2.5)
    plain = simulate(load_scenario("force-direct", **base))
    tared = simulate(load_scenario("force-direct", sensor_tare_time=0.1, **base))
    free = (plain.t > 0.15) & (plain.t < 0.5)
    z = plain.axes.index("z")
    assert plain.force_measured[free, z].mean() == pytest.approx(0.5 * 9.81, rel=0.01)
    assert abs(tared.force_measured[free, z].mean()) < 0.05
    # Within 2.5 %: the payload's weight turns with the tool after the tare.
    assert abs(_steady(tared) - 10.0) < 0.25


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["force-direct", "force-parallel"])
def test_steady_contact_force_is_resolved_by_the_tip_mesh(robot, controller, scenario_run):
    """The tip's hydroelastic mesh (0.02 m, chosen for speed) changes the steady
    contact force by less than 1 % against a mesh four times finer (0.005 m)."""
    coarse = scenario_run(controller, robot)
    fine = scenario_run(controller, robot, tip_resolution_hint=0.005)
    f_coarse, f_fine = _steady(coarse), _steady(fine)
    assert abs(f_coarse - f_fine) < 0.01 * f_fine, f"{f_coarse:.4f} N vs {f_fine:.4f} N"


def test_a_tare_that_is_never_reached_changes_nothing():
    """The sensor keeps one timing whatever its options: a tare at 100 s in a
    2 s run leaves every signal bitwise as it was."""
    base = dict(robot="planar2", duration=2.0)
    plain = simulate(load_scenario("force-direct", **base))
    never = simulate(load_scenario("force-direct", sensor_tare_time=100.0, **base))
    for key, value in plain.signals().items():
        assert np.array_equal(value, never.signals()[key]), key


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["force-direct", "force-parallel"])
def test_the_logged_contact_force_is_that_of_the_contact_results(robot, controller):
    """The ground truth is read from the wall's weld (the wall is at rest: the
    contact force balances the weld and the wall's weight); it equals the sum
    over Drake's ContactResults on the wall, friction included, to 1e-9 N."""
    from pydrake.systems.analysis import Simulator

    from drake_control import build_scenario
    from drake_control.sensors.ground_truth import ContactForceMonitor

    scenario = build_scenario(load_scenario(controller, robot=robot, duration=2.5))
    monitor = ContactForceMonitor(scenario.plant)
    monitor_context = monitor.CreateDefaultContext()
    simulator = Simulator(scenario.diagram)
    wall_force = scenario.diagram.GetSubsystemByName("contact_force")
    for t in (1.5, 2.0, 2.5):
        simulator.AdvanceTo(t)
        context = simulator.get_context()
        results = scenario.plant.get_contact_results_output_port().Eval(
            scenario.plant.GetMyContextFromRoot(context)
        )
        monitor.get_input_port().FixValue(monitor_context, results)
        truth = monitor.get_output_port().Eval(monitor_context)
        logged = wall_force.get_output_port().Eval(wall_force.GetMyContextFromRoot(context))
        assert truth[0] > 5.0, "in contact"
        np.testing.assert_allclose(logged, truth, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "wall", [{"wall.mount_stiffness": 3e5}, {"wall.motion.kind": "sinusoid"}], ids=str
)
def test_the_logged_contact_force_on_a_track_is_that_of_the_contact_results(wall):
    """A face on its track (a soft mount, or moving): the logged force balances
    the track's reaction, the weight and the face's acceleration; it equals
    the sum over Drake's ContactResults to 1e-9 N while the face moves."""
    from pydrake.systems.analysis import Simulator

    from drake_control import build_scenario
    from drake_control.sensors.ground_truth import ContactForceMonitor

    scenario = build_scenario(load_scenario("force-direct", duration=2.5, **wall))
    monitor = ContactForceMonitor(scenario.plant)
    monitor_context = monitor.CreateDefaultContext()
    simulator = Simulator(scenario.diagram)
    wall_force = scenario.diagram.GetSubsystemByName("contact_force")
    assert wall_force.on_track
    plant = scenario.plant
    track = plant.GetJointByName("wall_motion")
    for t in (1.5, 2.0, 2.5):
        simulator.AdvanceTo(t)
        context = simulator.get_context()
        plant_context = plant.GetMyContextFromRoot(context)
        monitor.get_input_port().FixValue(
            monitor_context, plant.get_contact_results_output_port().Eval(plant_context)
        )
        truth = monitor.get_output_port().Eval(monitor_context)
        logged = wall_force.get_output_port().Eval(wall_force.GetMyContextFromRoot(context))
        assert truth[0] > 5.0, "in contact"
        if "wall.motion.kind" in wall and t >= 2.0:  # the sinusoid starts at 1.5 s
            assert abs(track.get_translation_rate(plant_context)) > 1e-4, "the face moves"
        np.testing.assert_allclose(logged, truth, rtol=0, atol=1e-9)


def test_the_sensor_and_the_ground_truth_share_one_reaction_read(robot):
    """In the force scenarios one WeldReaction reads the plant's reaction forces
    for both the wrist sensor's weld and the wall's (each read converts all of
    them to Python); its reading stacks exactly the two single-joint readings."""
    from pydrake.systems.analysis import Simulator

    from drake_control import build_scenario
    from drake_control.robots.models import sensor_joint
    from drake_control.sensors.ground_truth import wall_joint
    from drake_control.sensors.weld_reaction import WeldReaction

    scenario = build_scenario(load_scenario("force-parallel", robot=robot, duration=1.0))
    diagram, plant = scenario.diagram, scenario.plant
    reaction = (plant, plant.get_reaction_forces_output_port().get_index())
    readers = [
        system for (system, _), source in diagram.connection_map().items() if source == reaction
    ]
    assert [r.get_name() for r in readers] == ["weld_reactions"]

    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    forces = plant.get_reaction_forces_output_port().Eval(plant_context)
    shared = (
        readers[0].get_output_port().Eval(readers[0].GetMyContextFromRoot(simulator.get_context()))
    )
    singles = []
    for joint in (sensor_joint(plant, scenario.robot_instance), wall_joint(plant)):
        single = WeldReaction(plant, joint)
        context = single.CreateDefaultContext()
        single.get_input_port().FixValue(context, forces)
        singles.append(single.get_output_port().Eval(context))
    assert np.abs(singles[1]).max() > 1.0, "the wall is pressed"
    np.testing.assert_array_equal(shared, np.concatenate(singles))
