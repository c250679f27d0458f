"""The redundancy section: the task-space inverse-dynamics controller of the
force loop (7.40 with 7.46) on a 7-joint arm, whose J^-1 becomes the
dynamically consistent J# with a null-space posture, against a 6-joint arm,
and the 7-joint arm's force loop in plants.

The arms are descriptions of example-robot-data, the same kind of model on
both sides: the Franka Panda (7 joints, fingers locked) against the UR5 (6).
Per evaluation on fixed inputs (caching disabled): the whole controller, and
the linear algebra that differs, J# with the posture (the mass matrix, two
solves) against the square J^-1 (one damped solve).
"""

from __future__ import annotations

import importlib.metadata
import time
from pathlib import Path

import numpy as np
from bench_scenarios import _controller_inputs, bench_scenario
from harness import Settings, us_per_eval

from drake_control import build_scenario, load_scenario
from drake_control.kinematics.damped import damped_solve
from drake_control.robots.robot_file import RobotOptions

NULL_SPACE_COST_LIMIT = 1.20
"""Largest cost per evaluation of the controller on the 7-joint arm over the
6-joint one."""

_ROBOTS = Path(
    importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
)
ARMS = {
    "Panda (7 joints)": dict(
        robot=str(_ROBOTS / "panda_description/urdf/panda.urdf"),
        flange="panda_link8",
        robot_options=RobotOptions(
            locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
        ),
    ),
    "UR5 (6 joints)": dict(
        robot=str(_ROBOTS / "ur_description/urdf/ur5_robot.urdf"), flange="tool0"
    ),
}


def _best_us(function, calls: int, batches: int = 5) -> float:
    """The best of `batches` batches of `calls` calls [us per call]."""
    best = np.inf
    for _ in range(batches):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best = min(best, (time.perf_counter() - start) / calls * 1e6)
    return best


def _inverse_us(scenario, calls: int) -> float:
    """The cost of the law's inverse at the start state: J# with the posture
    for n > m (what `Posture.task_acceleration_with_posture` does, with the
    mass matrix), the damped J^-1 for n = m."""
    controller, task, model = scenario.controller, scenario.task, scenario.controller_model
    context = model.CreateDefaultContext()
    q, v = scenario.q0, np.full(scenario.q0.size, 0.05)
    model.SetPositions(context, q)
    model.SetVelocities(context, v)
    J = task.kinematics(context).J
    b = np.full(task.num_axes, 0.1)
    if controller.posture is None:
        return _best_us(lambda: damped_solve(J, b, 0.02, 0.05), calls)
    return _best_us(
        lambda: controller.posture.task_acceleration_with_posture(
            J, model.CalcMassMatrix(context), b, q, v, 0.02, 0.05
        ),
        calls,
    )


def bench_redundancy(settings: Settings) -> dict:
    arms = {}
    for label, robot in ARMS.items():
        scenario = build_scenario(load_scenario("force-parallel", **robot))
        arms[label] = {
            "joints": scenario.q0.size,
            "controller_us_per_eval": us_per_eval(
                scenario.controller, _controller_inputs(scenario), settings.eval_calls
            ),
            "inverse_us": _inverse_us(scenario, settings.eval_calls),
        }
    seven, six = arms.values()
    panda_loop = bench_scenario("force-parallel", settings, **ARMS["Panda (7 joints)"])
    return {
        "arms": arms,
        "cost_ratio": seven["controller_us_per_eval"] / six["controller_us_per_eval"],
        "panda_force_parallel_in_plants": panda_loop["ratio_to_plant"],
        "panda_force_parallel": {
            key: value for key, value in panda_loop.items() if key != "breakdown"
        },
    }


def print_redundancy(results: dict):
    print("\n== Redundancy: 7.40 + 7.46 (the force loop's controller) on a 7- and a 6-joint arm")
    print(f"{'arm':20} {'us/eval':>8} {'its inverse [us]':>17}")
    for label, r in results["arms"].items():
        print(f"{label:20} {r['controller_us_per_eval']:8.1f} {r['inverse_us']:17.1f}")
    ratio = results["cost_ratio"]
    print(
        f"  7 over 6 joints: {ratio:.3f} per evaluation "
        f"[{'PASS' if ratio <= NULL_SPACE_COST_LIMIT else 'FAIL'}: target <= "
        f"{NULL_SPACE_COST_LIMIT}]; its inverse: J# with the null-space posture (mass matrix, "
        f"two solves) for 7, the damped J^-1 for 6"
    )
    print(
        f"  Panda force-parallel: closed loop / plant alone = "
        f"{results['panda_force_parallel_in_plants']:.2f} plants"
    )
