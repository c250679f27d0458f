"""Benchmark section: task and force scenarios, the closed loop against the plant alone."""

from __future__ import annotations

import numpy as np
from harness import (
    MAKE_RESULT_SHARE_LIMIT,
    ROBOT,
    Settings,
    add_scene,
    alternate,
    breakdown,
    fast_simulate,
    median,
    run_loop,
    simulate_timing_make_result,
    spread,
    us_per_eval,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

from drake_control import (
    build_scenario,
    load_scenario,
)
from drake_control.robots.models import sensor_joint
from drake_control.sensors.ground_truth import wall_joint
from drake_control.sensors.weld_reaction import WeldReaction

# --------------------------------------------------------------------------
# Sections: task-space and force scenarios


def _replay_loop(scenario, actuation: np.ndarray, shift: int, weld_read: bool = False):
    """The scenario's scene alone, driven open loop by the recorded actuation, held
    over each step (step j applies logged sample j + shift); with a state logger.
    With `weld_read`, also the force scenarios' one Python read of the reaction
    forces (the wrist sensor's weld and the wall's), logged: the floor of any
    Python sensor in the loop."""
    config = scenario.config
    builder = DiagramBuilder()
    plant, instance = add_scene(
        builder,
        config.wall,
        config.payload_mass,
        config.time_step,
        config.robot,
        config.flange,
        config.robot_options,
    )
    samples = actuation[shift:]
    samples = np.vstack([samples, samples[-1:]])
    breaks = (np.arange(samples.shape[0] + 1) - 0.5) * config.time_step
    breaks[0] = -1.0
    table = np.hstack([samples.T, samples.T[:, -1:]])
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, table)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port(instance))
    state_port = plant.get_state_output_port(instance)
    logger = builder.AddSystem(VectorLogSink(state_port.size(), config.time_step))
    builder.Connect(state_port, logger.get_input_port())
    if weld_read:
        reactions = builder.AddSystem(
            WeldReaction(plant, [sensor_joint(plant, instance), wall_joint(plant)])
        )
        builder.Connect(plant.get_reaction_forces_output_port(), reactions.get_input_port())
        readings = builder.AddSystem(VectorLogSink(12, config.time_step))
        builder.Connect(reactions.get_output_port(), readings.get_input_port())
    return builder.Build(), plant, instance, logger


def _replay_deviation(replay, scenario, q_loop: np.ndarray, duration) -> float:
    """The largest |q| difference of `replay` from the closed loop's logged `q_loop`."""
    diagram, plant, instance, logger = replay
    _, _, context = run_loop(diagram, plant, instance, scenario.q0, duration)
    log = logger.FindLog(context)
    n = scenario.q0.size
    q = log.data().T[:, :n]
    k = min(q.shape[0], q_loop.shape[0]) - 1  # the last sample's step is not logged
    return float(np.abs(q[:k] - q_loop[:k]).max()) if k > 0 else float("nan")


def replay_shift(scenario, actuation: np.ndarray, q_loop: np.ndarray) -> int:
    """The alignment of the logged `actuation` with the steps (see `_replay_loop`)
    that reproduces the closed loop's logged `q_loop` (over its first 50 ms)."""
    duration = min(0.05, scenario.config.duration)
    return min(
        (1, 0),
        key=lambda s: _replay_deviation(
            _replay_loop(scenario, actuation, s), scenario, q_loop, duration
        ),
    )


def _controller_inputs(scenario) -> dict[str, np.ndarray]:
    """Representative inputs near the start pose: a small error, a small motion."""
    task, model = scenario.task, scenario.controller_model
    context = model.CreateDefaultContext()
    model.SetPositions(context, scenario.q0)
    x = task.pose(context)
    m, n = x.size, scenario.q0.size
    force = np.zeros(m)
    force[list(task.axes).index("x")] = 10.0
    return {
        "estimated_state": np.concatenate([scenario.q0, np.full(n, 0.05)]),
        "desired_pose": x + 0.01,
        "desired_velocity": np.full(m, 0.02),
        "desired_acceleration": np.full(m, 0.1),
        "measured_force": force,
    }


def bench_scenario(name: str, settings: Settings, **config_overrides) -> dict:
    overrides = {"robot": ROBOT, **config_overrides}
    if settings.scenario_duration is not None:
        overrides["duration"] = settings.scenario_duration
    config = load_scenario(name, **overrides)
    scenario = build_scenario(config)
    duration = config.duration
    steps = round(duration / config.time_step)

    # A full simulate(): the Result to replay, the user-facing call time, and the
    # cost of its post-processing (make_result).
    result, simulate_call, make_result_first, make_result_s = simulate_timing_make_result(
        scenario, settings.scenario_repeats
    )

    # The plant alone: the recorded actuation, open loop, aligned with the steps
    # so that it reproduces the closed loop (checked below).
    shift = replay_shift(scenario, result.actuation, result.q)
    replay = _replay_loop(scenario, result.actuation, shift)
    deviation = _replay_deviation(replay, scenario, result.q, duration)

    force = scenario.sensor is not None  # a force scenario: its weld-read floor too
    candidates = {"closed_loop": lambda: fast_simulate(scenario)}
    loops = {"plant_alone": replay}
    if force:
        loops["plant_weld_read"] = _replay_loop(scenario, result.actuation, shift, weld_read=True)
    for key, (diagram, plant, instance, _) in loops.items():
        candidates[key] = lambda d=diagram, p=plant, i=instance: run_loop(
            d, p, i, scenario.q0, duration
        )[0]
    times, cpu = alternate(candidates, settings.scenario_repeats)
    closed, plant = median(times["closed_loop"]), median(times["plant_alone"])
    closed_cpu, plant_cpu = median(cpu["closed_loop"]), median(cpu["plant_alone"])
    inputs = _controller_inputs(scenario)
    eval_us = us_per_eval(scenario.controller, inputs, settings.eval_calls)
    floor = {}
    if force:
        inputs["weld_reading"] = np.zeros(6)
        sensor_us = us_per_eval(
            scenario.sensor, inputs, settings.eval_calls, output="measured_force"
        )
        floor = {
            "plant_weld_read_median_s": median(times["plant_weld_read"]),
            "plant_weld_read_ratio": median(times["plant_weld_read"]) / plant,
            "sensor_us_per_eval": sensor_us,
            "controller_in_plants": eval_us * steps * 1e-6 / plant,
            "sensor_output_in_plants": sensor_us * steps * 1e-6 / plant,
        }
    return {
        **floor,
        "controller": type(scenario.controller).__name__,
        "simulated_s": duration,
        "steps": steps,
        "us_per_eval": eval_us,
        "closed_loop_s": times["closed_loop"],
        "plant_alone_s": times["plant_alone"],
        "closed_loop_median_s": closed,
        "plant_alone_median_s": plant,
        "ratio_to_plant": closed / plant,
        "real_time_factor": duration / closed,
        "plant_real_time_factor": duration / plant,
        "plant_share": plant / closed,
        "closed_loop_spread": spread(times["closed_loop"]),
        "plant_alone_spread": spread(times["plant_alone"]),
        "closed_loop_cpu_median_s": closed_cpu,
        "plant_alone_cpu_median_s": plant_cpu,
        "cpu_ratio_to_plant": closed_cpu / plant_cpu,
        "cpu_real_time_factor": duration / closed_cpu,
        "cpu_plant_share": plant_cpu / closed_cpu,
        "extra_us_per_step": (closed - plant) / steps * 1e6,
        "replay_max_position_deviation_rad": deviation,
        "replay_log_shift": shift,
        "simulate_call_s": simulate_call,
        "simulate_wall_time_s": result.metrics["wall_time_s"],
        "make_result_s": make_result_s,
        "make_result_first_call_s": make_result_first,
        "make_result_share": make_result_s / closed,
        "contact_fraction": float(np.mean(np.linalg.norm(result.force_contact, axis=1) > 1e-6)),
        "breakdown": breakdown(config, steps, closed),
    }


def print_scenarios(title: str, results: dict, force: bool):
    print(f"\n== {title}")
    print(
        f"{'scenario':24} {'sim [s]':>7} {'loop [s]':>8} {'plant [s]':>9} {'loop/plant':>10} "
        f"{'RTF':>5} {'(CPU)':>5} {'plant RTF':>9} {'plant %':>7} {'us/eval':>7} {'+us/step':>8}"
    )
    for name, r in results.items():
        print(
            f"{name:24} {r['simulated_s']:7.2f} {r['closed_loop_median_s']:8.3f} "
            f"{r['plant_alone_median_s']:9.3f} {r['ratio_to_plant']:10.2f} "
            f"{r['real_time_factor']:5.2f} {r['cpu_real_time_factor']:5.2f} "
            f"{r['plant_real_time_factor']:9.2f} {100 * r['plant_share']:6.1f}% "
            f"{r['us_per_eval']:7.1f} {r['extra_us_per_step']:8.1f}"
        )
    print(
        "  loop: the scenario's diagram through simulate() (controller, references, sensor, "
        "loggers, health checks); plant: the same scene driven open loop by the loop's recorded "
        "actuation (replay deviation below); us/eval: one evaluation of the controller's "
        "actuation on fixed inputs."
    )
    for name, r in results.items():
        b = r["breakdown"]
        print(
            f"  {name}: replay max |dq| = {r['replay_max_position_deviation_rad']:.1e} rad, "
            f"contact in {100 * r['contact_fraction']:.0f}% of samples; simulate() call "
            f"{r['simulate_call_s']:.2f} s"
        )
        if "plant_weld_read_ratio" in r:
            parts = ("plant_weld_read_ratio", "controller_in_plants", "sensor_output_in_plants")
            rest = r["ratio_to_plant"] - sum(r[part] for part in parts)
            print(
                f"    in plants: the closed loop {r['ratio_to_plant']:.2f} = the plant alone with "
                f"the loop's one Python read of the reaction forces (sensor weld and wall "
                f"weld, logged) {r['plant_weld_read_ratio']:.2f} + the controller's "
                f"evaluations {r['controller_in_plants']:.2f} + the sensor output's "
                f"({r['sensor_us_per_eval']:.0f} us/eval) {r['sensor_output_in_plants']:.2f} "
                f"+ the rest (the diagram's C++ references, admittance and loggers, its "
                f"events and caches) {rest:.2f}"
            )
        share = r["make_result_share"]
        print(
            f"    make_result (post-processing into a Result): {1e3 * r['make_result_s']:.1f} ms "
            f"(median; first call {1e3 * r['make_result_first_call_s']:.1f} ms) = "
            f"{100 * share:.1f}% of the loop's {r['closed_loop_median_s']:.3f} s "
            f"[{'PASS' if share <= MAKE_RESULT_SHARE_LIMIT else 'FAIL'}: target "
            f"<= {100 * MAKE_RESULT_SHARE_LIMIT:g}%]"
        )
        print(
            f"    profiled (cProfile): library Python {b['python_us_per_step']:.0f} us/step = "
            f"{100 * b['python_share']:.0f}% of the loop ({b['wrapped_calls_per_step']:.0f} "
            f"calls/step; profiled loop {b['instrumented_wall_s']:.3f} s vs "
            f"{b['uninstrumented_wall_s']:.3f} s); top exclusive:"
        )
        for row in b["top"][: 8 if force else 5]:
            print(
                f"      {row['us_per_step']:7.1f} us/step {100 * row['share_of_loop']:5.1f}%  "
                f"{row['calls_per_step']:4.1f}x  {row['function']}"
            )
