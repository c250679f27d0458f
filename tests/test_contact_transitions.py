"""Contact that starts, ends and moves: faces of any orientation (a table, inclined
faces), a face that retreats and returns, one that moves as a sinusoid, and
the one-line errors of a bad surface. Judged from the true contact force
along the face's normal n (the wall's weld, or for a moving face the contact
results), in the surface frame S (x_S = n)."""

import math
import subprocess
import sys

import numpy as np
import pytest
from fingerprints import ur5

from drake_control import load_scenario, simulate
from drake_control.analysis.impact import impact_peaks
from drake_control.analysis.linearize import format_report, linearize
from drake_control.errors import InputError
from drake_control.reports.export import csv_columns
from drake_control.scenarios.builder import build_scenario
from drake_control.scenarios.results import CHATTER_TOLERANCE

F_R = 10.0  # [N] the default force reference
TABLE = [0.0, 0.0, -1.0]


def inclined(degrees: float) -> list[float]:
    """The normal of a face inclined by `degrees` from the vertical wall, toward a table."""
    angle = math.radians(degrees)
    return [math.cos(angle), 0.0, -math.sin(angle)]


FACES = {"table": TABLE, "inclined 30 deg": inclined(30.0), "inclined 60 deg": inclined(60.0)}
ROBOT_FILES = {"arm6": {}, "planar2": {}, "ur5": {"flange": "tool0"}}


def _robot(name: str) -> dict:
    return {"robot": ur5() if name == "ur5" else name, **ROBOT_FILES[name]}


def _face_cases():
    for robot in ("arm6", "ur5"):
        for face in FACES:
            fast = robot == "arm6" and face == "table"
            marks = () if fast else (pytest.mark.slow,)
            yield pytest.param(robot, face, marks=marks, id=f"{robot}-{face.replace(' ', '')}")
    yield pytest.param("planar2", "table", id="planar2-table")


@pytest.fixture(scope="module")
def press_and_slide():
    """force-parallel on a face, each (robot, face) run once: its config and Result."""
    runs = {}

    def run(robot: str, face: str):
        if (robot, face) not in runs:
            face_settings = {"wall.normal": FACES[face]}
            config = load_scenario("force-parallel", **_robot(robot), **face_settings)
            runs[robot, face] = (config, simulate(config))
        return runs[robot, face]

    return run


@pytest.mark.parametrize("robot, face", list(_face_cases()))
def test_force_parallel_presses_any_face_and_slides_along_it(robot, face, press_and_slide):
    config, result = press_and_slide(robot, face)
    m = result.metrics
    report = ", ".join(f"{k} {m[k]:.4g}" for k in m if "force" in k or "tangential" in k)
    # 10 N within 1 %, judged from the true contact force along n.
    assert abs(m["steady_contact_force_N"] - F_R) <= 0.01 * F_R, report
    # No chatter: ripple under 0.5 %, no step-to-step alternation of force or torque.
    assert m["force_ripple_std_N"] < 0.005 * F_R, report
    assert m["force_chatter_N"] < 0.01 and m["actuation_chatter_Nm"] < CHATTER_TOLERANCE, report
    # The slide follows its path along the face within 1 mm, and it is a
    # slide: its path moves along the face (not into it) by 5 cm or more.
    assert m["max_tangential_error_mm"] < 1.0, report
    path = result.x_trajectory - result.x_trajectory[0]
    assert np.abs(result.along_normal(path)).max() < 1e-9
    assert np.linalg.norm(result.tangential(path)[-1]) > 0.05, "the path slides along the face"
    # The face was where the normal says: the force the tool exerts is along +n.
    steady = result.t > result.t[-1] - 0.5
    assert result.force_normal[steady].min() > 0.9 * F_R
    # The first contact: within 1.5 s, and the impact target.
    assert m["time_to_contact_s"] <= 1.5, report
    assert m["impact_peak_force_N"] <= 1.25 * F_R + 1.0, report


def test_the_csv_and_the_plot_name_the_surface_frame(press_and_slide, tmp_path):
    from drake_control.reports.plotting import plot_result

    _, result = press_and_slide("arm6", "table")
    names, table = csv_columns(result)
    for name in ("force_contact_Sn [N]", "force_measured_Sn [N]", "force_desired_Sn [N]"):
        assert name in names
    assert "tangential_error_Sy [m]" in names and "tangential_error_Sz [m]" in names
    # The force along n is the world contact force dotted with n = -z.
    np.testing.assert_allclose(
        table[:, names.index("force_contact_Sn [N]")],
        -table[:, names.index("force_contact_z [N]")],
        atol=1e-12,
    )
    figure = plot_result(result, tmp_path / "table.png")
    labels = [axes.get_ylabel() for axes in figure.axes]
    assert "force along n = [0, 0, -1] [N]" in labels
    assert "x_d - x along y_S, z_S [mm]" in labels


def test_analyze_works_on_a_table():
    config = load_scenario("force-direct", duration=2.0, **{"wall.normal": TABLE})
    linearization = linearize(config)
    report = format_report(linearization)
    assert linearization.spectral_radius < 1.0, report
    assert linearization.contact_stiffness > 1000.0, report  # along n: pressing down
    assert "force loop on the surface" in report and "bandwidth" in report


@pytest.fixture(scope="module")
def retreat():
    """force-direct on arm6 while the face retreats by 1 cm at 1.5 s and returns."""
    settings = {"wall.motion.kind": "retreat", "wall.motion.distance": 0.01}
    config = load_scenario("force-direct", duration=5.0, **settings)
    scenario = build_scenario(config)
    return scenario, simulate(scenario)


def test_a_retreating_face_is_followed_at_the_approach_speed_and_pressed_again(retreat):
    scenario, result = retreat
    motion, t, force = scenario.config.wall.motion, result.t, result.force_normal
    away = motion.start + motion.transition
    back = away + motion.hold  # the face starts to return
    lost = (t > motion.start) & (force <= 1e-6)
    assert lost.any(), "the retreat loses the contact"
    loss = t[np.flatnonzero(lost)[0]]
    recontact = t[np.flatnonzero((t > loss) & (force > 1e-6))[0]]
    assert recontact < back, f"re-contact at {recontact:.3f} s, before the face returns"
    # Never faster than the approach speed while the contact is lost (the
    # reference is not; the tool follows it within 1 %).
    speed = np.gradient(result.along_normal(result.x), t)
    free = (t >= loss) & (t <= recontact)
    v_a = scenario.approach.design.approach_speed
    assert np.abs(speed[free]).max() <= 1.01 * v_a, f"{np.abs(speed[free]).max():.5f} m/s"
    # Back within 2 % of the reference within 1 s of re-contact, until the return.
    settled = (t >= recontact + 1.0) & (t < back)
    assert settled.any() and np.abs(force[settled] - F_R).max() <= 0.02 * F_R
    # The re-contact's peak: the impact target and within 20 % of the design's estimate.
    peaks = impact_peaks(scenario)
    peak = force[(t >= recontact) & (t < back)].max()
    assert peak <= min(peaks.target, 1.2 * peaks.design), f"{peak:.3f} N vs {peaks}"


def test_a_returning_face_is_yielded_to_under_a_bounded_force_error(retreat):
    """The face pushes the tool back at its speed v; the admittance yields at
    v under a force error of about F_c v (7.48 in steady motion)."""
    scenario, result = retreat
    motion, t, force = scenario.config.wall.motion, result.t, result.force_normal
    back = motion.start + motion.transition + motion.hold
    returning = (t >= back) & (t <= back + motion.return_time + 0.5)
    speed = 1.875 * motion.distance / motion.return_time  # a minimum-jerk move's peak
    damping = float(scenario.admittance.damping[scenario.approach.axis])
    error = force[returning].max() - F_R
    assert 0.5 * damping * speed < error < 1.2 * damping * speed, f"{error:.3f} N"
    assert abs(result.metrics["steady_contact_force_N"] - F_R) < 0.02 * F_R


@pytest.mark.slow
def test_a_sinusoidal_face_leaves_the_force_error_the_loop_bandwidth_predicts():
    settings = {"wall.motion.kind": "sinusoid", "wall.motion.amplitude": 0.002}
    config = load_scenario("force-direct", duration=5.0, **settings)
    scenario = build_scenario(config)
    result = simulate(scenario)
    motion = config.wall.motion
    # Two whole periods after the amplitude's rise (one period).
    window = result.t >= motion.start + 1.0 / motion.frequency + 0.5
    window &= result.t < motion.start + 3.0 / motion.frequency + 0.5
    measured = float(np.sqrt(np.mean((result.force_normal[window] - F_R) ** 2)))
    # The prediction from the linearized loop before the motion starts.
    linearization = linearize(scenario, at=motion.start - 0.1)
    amplitude = abs(linearization.surface_following(motion.frequency)) * motion.amplitude
    predicted = amplitude / math.sqrt(2.0)
    assert abs(measured - predicted) < 0.15 * predicted, (
        f"rms force error {measured:.3f} N, predicted {predicted:.3f} N "
        f"(bandwidth {linearization.force_bandwidth_hz:.3g} Hz)"
    )


@pytest.mark.parametrize(
    "settings, needle",
    [
        (["wall.normal=[0, 0, 0]"], "wall.normal must not be zero"),
        (["wall.normal=[.nan, 0, 1]"], "wall.normal must be three finite numbers"),
        (
            ["wall.distance=0.3", "wall.motion.kind=sinusoid", "wall.motion.amplitude=0.4"],
            "wall.motion drives the face through the robot's base",
        ),
        (
            ["wall.motion.kind=retreat", "wall.motion.distance=1.5"],
            "must be smaller than the wall's size",
        ),
    ],
    ids=["zero-normal", "nan-normal", "through-the-base", "retreat-beyond-the-wall"],
)
def test_a_bad_surface_is_refused_in_one_line(settings, needle):
    command = [sys.executable, "-m", "drake_control.cli", "run", "force-direct", "--no-meshcat"]
    for setting in settings:
        command += ["--set", setting]
    run = subprocess.run(command, capture_output=True, text=True, timeout=120)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(lines) == 1 and needle in lines[0], run.stderr


def test_a_normal_outside_a_planar_task_is_refused():
    config = load_scenario("force-direct", robot="planar2", **{"wall.normal": [0, 1, 0]})
    with pytest.raises(InputError, match="does not lie in the span of the task's position axes"):
        build_scenario(config)


@pytest.mark.parametrize("robot", ["arm6", "planar2"])
def test_the_first_contacts_torque_steps_are_those_of_the_braking_rise(robot):
    """At contact the approach brakes at a_b, its deceleration rising over
    BRAKE_RISE. 7.40's y = x''_r + Kd (x'_r - x') + Kp (x_r - x) then moves a
    step by at most a_b T / BRAKE_RISE (the jerk-limited deceleration) +
    Kd a_b T (the reference's speed) + Kp v_a T (its position) along n, and
    asks the torque J^T Lambda n of each unit of it: no torque moves by more
    a step around the first contact (a sudden stop moved them by all of
    J^T Lambda n a_b at once: 14.7 N m on arm6); 10 % for the hand-over's
    own force rise and the pose's change."""
    from drake_control.controllers.gains import task_inertia_matrix
    from drake_control.scenarios.builder import normal_slot

    scenario = build_scenario(load_scenario("force-direct", robot=robot, duration=1.2))
    result = simulate(scenario)
    config, task = scenario.config, scenario.task
    first = int(np.argmax(result.force_normal > 0))
    around = slice(first - 20, first + 60)
    q = result.q[first]
    n = np.zeros(task.num_axes)
    n[normal_slot(task)] = 1.0  # the default wall: n = +x, the slot of x
    J = task.pose_and_jacobian(q)[1]
    slot, T, a_b = normal_slot(task), config.time_step, config.force.braking
    kp, kd = scenario.controller.kp[slot], scenario.controller.kd[slot]
    rise = 0.005  # the design's BRAKE_RISE, stated here: a sudden stop must fail
    demand = a_b * T / rise + kd * a_b * T + kp * config.force.approach_speed * T
    bound = np.abs(J.T @ task_inertia_matrix(task, q) @ n) * demand
    steps = np.abs(np.diff(result.actuation[around], axis=0)).max(axis=0)
    assert np.all(steps <= 1.1 * bound + 1e-3), (steps, bound)
    assert steps.max() > 0.3 * bound.max(), "the braking must show in the steps"
