"""The wrist sensor's timing, directly: its reading at step k is the weld's wrench
at step k-1, whatever its options (filter, noise, delay, tare), and it starts
from the reading of the tool at rest (docs/design-facts.md, "Sampled and live
output ports").

The rig: planar2 on a discrete plant with live output ports, held against
gravity by its exact gravity torque plus a sine on each joint, so that the
weld's reaction changes every step. A `WeldReaction` beside the sensor reads
the same weld: w_k, read at t_k, is the reaction of the step from t_k to
t_k+1 (a live port). The expected held reading r_k is built here from the
w_k alone: r_k = s_(k-d) with s_0 the rest reading and
s_(j+1) = s_j + alpha (w_j + n_j - s_j), so with no filter and no delay
r_k = w_(k-1) (+ its noise).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, Sine

from drake_control import TaskSpace, WristForceSensor, add_robot, make_controller_model
from drake_control.robots.models import sensor_joint
from drake_control.robots.setups import ROBOT_SETUPS
from drake_control.sensors.weld_reaction import WeldReaction
from drake_control.sensors.wrist import SensorOutput

ROBOT = "planar2"
STEP = 1e-3  # [s] the plant's step, the sensor's period
STEPS = 40
TARE_TIME = 0.0104  # [s] between samples: the tare takes the sample at 11 ms
Q0 = np.array([0.4, 1.2])  # [rad] a pose in front of the robot, the tool tilted

OPTIONS = {
    "plain": {},
    "filter": dict(filter_time_constant=0.004),
    "noise": dict(noise_stddev=0.3, seed=5),
    "delay": dict(delay_steps=3),
    "tare": dict(tare_time=TARE_TIME),
    "every option": dict(
        filter_time_constant=0.004, noise_stddev=0.3, seed=5, delay_steps=2, tare_time=TARE_TIME
    ),
}


def _rig(options: dict):
    """The plant (planar2 alone), the sensor with `options` and a WeldReaction of its weld."""
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=STEP, use_sampled_output_ports=False)
    plant, _ = AddMultibodyPlant(config, builder)
    robot = add_robot(plant, ROBOT)
    plant.Finalize()
    plant.SetDefaultPositions(robot, Q0)  # the sensor's rest reading is taken here
    model = make_controller_model(ROBOT)
    task = TaskSpace(model, axes=ROBOT_SETUPS[ROBOT].axes)
    context = model.CreateDefaultContext()
    model.SetPositions(context, Q0)
    gravity = builder.AddSystem(ConstantVectorSource(-model.CalcGravityGeneralizedForces(context)))
    wobble = builder.AddSystem(Sine(np.array([2.0, 1.0]), np.array([30.0, 45.0]), np.zeros(2)))
    torque = builder.AddSystem(Adder(2, 2))
    builder.Connect(gravity.get_output_port(), torque.get_input_port(0))
    builder.Connect(wobble.get_output_port(0), torque.get_input_port(1))
    builder.Connect(torque.get_output_port(), plant.get_actuation_input_port(robot))
    sensor = builder.AddSystem(WristForceSensor(plant, task, robot_instance=robot, **options))
    reactions = plant.get_reaction_forces_output_port()
    builder.Connect(reactions, sensor.get_input_port_reaction_forces())
    builder.Connect(plant.get_state_output_port(robot), sensor.get_input_port_estimated_state())
    weld = builder.AddSystem(WeldReaction(plant, sensor_joint(plant, robot)))
    builder.Connect(reactions, weld.get_input_port())
    return builder.Build(), plant, robot, task, sensor, weld


def _record(options: dict):
    """Steps the rig; returns per step k: the weld's w_k, the reading the sensor's
    output stage holds, its wrench and measured force, and the robot's state."""
    diagram, plant, robot, task, sensor, weld = _rig(options)
    simulator = Simulator(diagram)
    simulator.Initialize()
    root = simulator.get_context()
    output = sensor.GetSubsystemByName("output")
    record = {key: [] for key in ("w", "held", "wrench", "force", "state")}
    for k in range(STEPS):
        if k:
            simulator.AdvanceTo(k * STEP)
        assert root.get_time() == pytest.approx(k * STEP, abs=1e-12)
        record["w"].append(weld.get_output_port().Eval(weld.GetMyContextFromRoot(root)))
        out_context = output.GetMyContextFromRoot(root)
        record["held"].append(output.get_input_port_reading().Eval(out_context))
        sensor_context = sensor.GetMyContextFromRoot(root)
        record["wrench"].append(sensor.get_output_port_wrench().Eval(sensor_context))
        record["force"].append(sensor.get_output_port_measured_force().Eval(sensor_context))
        plant_context = plant.GetMyContextFromRoot(root)
        record["state"].append(plant.GetPositionsAndVelocities(plant_context, robot))
    return {key: np.array(value) for key, value in record.items()}, task, sensor


def _expected_held(w: np.ndarray, rest: np.ndarray, options: dict) -> np.ndarray:
    """r_k from the weld's readings w_k: the sample of step k-1, noisy, low-passed, delayed."""
    tau = options.get("filter_time_constant", 0.0)
    alpha = -np.expm1(-STEP / tau) if tau > 0 else 1.0
    stddev, seed = options.get("noise_stddev", 0.0), options.get("seed", 0)
    s = [rest]
    for j in range(len(w) - 1):
        noise = np.random.default_rng((seed, j)).normal(0.0, stddev, 6) if stddev else 0.0
        s.append(s[-1] + alpha * (w[j] + noise - s[-1]))
    d = options.get("delay_steps", 0)
    return np.array([s[k - d] if k >= d else rest for k in range(len(w))])


def _expected_outputs(task, held, state, options: dict):
    """The wrench and task force of `held` at `state`, through a SensorOutput of our
    own; after the tare's sample m, less the tip's wrench of step m (in Jc)."""
    reference = SensorOutput(task, tare=True)
    context = reference.CreateDefaultContext()
    tare = options.get("tare_time")
    m = int(np.ceil(tare / STEP - 1e-9)) if tare is not None else None
    zero, wrenches, forces = np.zeros(6), [], []
    for k in range(len(held)):
        reference.get_input_port_reading().FixValue(context, held[k])
        reference.get_input_port_estimated_state().FixValue(context, state[k])
        reference.get_input_port_zero().FixValue(context, zero)
        wrenches.append(reference.get_output_port_wrench().Eval(context).copy())
        forces.append(reference.get_output_port_measured_force().Eval(context).copy())
        if k == m:  # the zero from the next step on: the tip's wrench of this one
            zero = reference.get_output_port_tip_wrench().Eval(context).copy()
    return np.array(wrenches), np.array(forces)


@pytest.fixture(scope="module")
def records():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = _record(OPTIONS[name])
        return cache[name]

    return get


def test_the_weld_reading_changes_every_step(records):
    """Else a shift by a step could not show."""
    record, _, _ = records("plain")
    steps = np.abs(np.diff(record["w"], axis=0)).max(axis=1)
    assert steps.min() > 1e-4, f"the weld's reading moves by {steps.min():.2e} at least"


def test_the_plain_reading_is_the_welds_of_the_step_before(records):
    record, _, _ = records("plain")
    np.testing.assert_array_equal(record["held"][1:], record["w"][:-1])


@pytest.mark.parametrize("name", OPTIONS)
def test_the_reading_at_step_k_is_the_weld_at_step_k_minus_1(records, name):
    """For every option: the output stage holds r_k built from w_(k-1) and before,
    and the sensor's outputs are those of r_k at the state of step k."""
    options = OPTIONS[name]
    record, task, sensor = records(name)
    rest = sensor.GetSubsystemByName("output").rest_reading(Q0)
    held = _expected_held(record["w"], rest, options)
    np.testing.assert_allclose(record["held"], held, rtol=0, atol=1e-12)
    wrench, force = _expected_outputs(task, held, record["state"], options)
    np.testing.assert_allclose(record["wrench"], wrench, rtol=0, atol=1e-12)
    np.testing.assert_allclose(record["force"], force, rtol=0, atol=1e-12)


def test_the_tare_zeroes_the_reading_from_the_sample_after_its_time(records):
    plain, _, _ = records("plain")
    tared, _, _ = records("tare")
    m = int(np.ceil(TARE_TIME / STEP))
    np.testing.assert_array_equal(tared["wrench"][: m + 1], plain["wrench"][: m + 1])
    assert np.abs(tared["wrench"][m + 1] - plain["wrench"][m + 1]).max() > 0.1
    # Zeroed: one step of change of the wobbling tool, not its 0.3-1 N reading.
    assert np.abs(tared["force"][m + 1]).max() < 0.5 * np.abs(plain["force"][m + 1]).max()


@pytest.mark.parametrize("name", OPTIONS)
def test_the_held_reading_starts_as_the_tool_at_rest(records, name):
    """At t = 0 the held reading is the weld's reaction of the tool at rest (the first
    step's, with the arm held by its gravity torque: the sine starts at 0), so the
    sensor starts at zero; a flipped sign of the rest reading reads twice the weight."""
    record, _, _ = records(name)
    weight = 9.81 * 0.3  # [N] the tool's weight (0.3 kg), the scale of a wrong start
    np.testing.assert_allclose(record["held"][0], record["w"][0], rtol=0, atol=1e-6 * weight)
    np.testing.assert_allclose(record["wrench"][0], 0.0, atol=1e-9)
    np.testing.assert_allclose(record["force"][0], 0.0, atol=1e-9)
