"""Benchmark section: our Python joint controllers against Drake's C++ controllers."""

from __future__ import annotations

import numpy as np
from harness import (
    JOINT_NATURAL_FREQUENCY,
    ROBOT,
    TIME_STEP,
    Settings,
    actuation_on,
    add_scene,
    alternate,
    median,
    output_port_actuation,
    run_loop,
    spread,
    us_per_eval,
)
from pydrake.multibody.tree import JointIndex, MultibodyForces
from pydrake.systems.controllers import (
    InverseDynamics,
    InverseDynamicsController,
    JointStiffnessController,
    PidController,
)
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    MatrixGain,
    TrajectorySource,
)

from drake_control import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
    TaskSpace,
    make_controller_model,
)
from drake_control.controllers.gains import joint_gains, unit_gains
from drake_control.robots.setups import ROBOT_SETUPS
from drake_control.scenarios.motions import joint_waypoint_trajectory

# --------------------------------------------------------------------------
# Section: joint-space pairs


def _joint_damping(model) -> np.ndarray:
    damping = np.zeros(model.num_velocities())
    for i in range(model.num_joints()):
        joint = model.get_joint(JointIndex(i))
        if joint.num_velocities():
            start = joint.velocity_start()
            damping[start : start + joint.num_velocities()] = joint.default_damping_vector()
    return damping


def _primitive_pd(kp, kd, name: str):
    """u = [Kp Kd] (x_d - x): C++ primitives, no state (no PID integrator)."""
    n = kp.size
    K = np.hstack([np.diag(kp), np.diag(kd)])
    builder = DiagramBuilder()
    desired = builder.AddSystem(MatrixGain(K))
    estimated = builder.AddSystem(MatrixGain(-K))
    total = builder.AddSystem(Adder(2, n))
    builder.Connect(desired.get_output_port(), total.get_input_port(0))
    builder.Connect(estimated.get_output_port(), total.get_input_port(1))
    builder.ExportInput(estimated.get_input_port(), "estimated_state")
    builder.ExportInput(desired.get_input_port(), "desired_state")
    builder.ExportOutput(total.get_output_port(), "actuation")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def _primitive_inverse_dynamics(model, kp, kd, name: str):
    """u = ID(q, v, a_r + [Kp Kd](x_d - x)): C++ InverseDynamics and primitives, no state."""
    n = kp.size
    K = np.hstack([np.diag(kp), np.diag(kd)])
    builder = DiagramBuilder()
    desired = builder.AddSystem(MatrixGain(K))
    estimated = builder.AddSystem(MatrixGain(-K))
    y = builder.AddSystem(Adder(3, n))
    inverse_dynamics = builder.AddSystem(InverseDynamics(model))
    builder.Connect(desired.get_output_port(), y.get_input_port(0))
    builder.Connect(estimated.get_output_port(), y.get_input_port(1))
    builder.Connect(y.get_output_port(), inverse_dynamics.get_input_port_desired_acceleration())
    builder.ExportInput(estimated.get_input_port(), "estimated_state")
    builder.ConnectInput("estimated_state", inverse_dynamics.get_input_port_estimated_state())
    builder.ExportInput(desired.get_input_port(), "desired_state")
    builder.ExportInput(y.get_input_port(2), "desired_acceleration")
    tau = inverse_dynamics.get_output_port_generalized_force()
    B = model.MakeActuationMatrix()
    if not np.array_equal(B, np.eye(n)):
        to_actuation = builder.AddSystem(MatrixGain(B.T))
        builder.Connect(tau, to_actuation.get_input_port())
        tau = to_actuation.get_output_port()
    builder.ExportOutput(tau, "actuation")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


class _LeanJointController(LeafSystem):
    """The leanest Python LeafSystem of a joint law we could write (no validation,
    no abstraction, one Eval per input): the floor that any Python
    implementation pays for the pybind11 crossings. Assumes B = I."""

    def __init__(self, law: str, model, kp, kd):
        super().__init__()
        n = model.num_velocities()
        self._n, self._kp, self._kd = n, np.asarray(kp), np.asarray(kd)
        self._model = model
        self._context = model.CreateDefaultContext()
        self._forces = MultibodyForces(model)
        self._estimated = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * n)
        if law == "inverse-dynamics":
            self._acceleration = self.DeclareVectorInputPort("desired_acceleration", n)
        calc = {
            "pd-refvel": self._CalcPd,
            "pd-gravity": self._CalcPdGravity,
            "inverse-dynamics": self._CalcInverseDynamics,
        }[law]
        self.DeclareVectorOutputPort(
            "actuation", n, calc, prerequisites_of_calc={self.all_input_ports_ticket()}
        )

    def _CalcPd(self, context, output):
        x, x_r, n = self._estimated.Eval(context), self._desired.Eval(context), self._n
        output.SetFromVector(self._kp * (x_r[:n] - x[:n]) + self._kd * (x_r[n:] - x[n:]))

    def _CalcPdGravity(self, context, output):
        x, x_r, n = self._estimated.Eval(context), self._desired.Eval(context), self._n
        self._model.SetPositions(self._context, x[:n])
        g = self._model.CalcGravityGeneralizedForces(self._context)
        output.SetFromVector(self._kp * (x_r[:n] - x[:n]) - self._kd * x[n:] - g)

    def _CalcInverseDynamics(self, context, output):
        x, x_r, n = self._estimated.Eval(context), self._desired.Eval(context), self._n
        y = self._acceleration.Eval(context) + self._kp * (x_r[:n] - x[:n])
        y += self._kd * (x_r[n:] - x[n:])
        self._model.SetPositionsAndVelocities(self._context, x)
        self._model.CalcForceElementsContribution(self._context, self._forces)
        output.SetFromVector(self._model.CalcInverseDynamics(self._context, y, self._forces))


class _PythonPassThrough(LeafSystem):
    """u -> u in Python: behind Drake's controller it measures what one Python
    system in the loop costs by itself (one callback, one Eval, one SetFromVector).
    A Python controller that replaces a stateless C++ one cannot do better."""

    def __init__(self, n: int):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", n)
        self.DeclareVectorOutputPort(
            "actuation",
            n,
            self._CalcActuation,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _CalcActuation(self, context, output):
        output.SetFromVector(self._u.Eval(context))


def _joint_loop(
    controller, trajectory, zero_reference_velocity: bool, python_pass_through: bool = False
):
    """The closed loop of one joint controller: the scene, the reference, 1 kHz
    (optionally with a Python pass-through between the controller and the plant)."""
    builder = DiagramBuilder()
    plant, instance = add_scene(builder)
    n = plant.num_velocities(instance)
    if zero_reference_velocity:
        # [q_r; 0] for both candidates (7.7 and JointStiffnessController with v_d = 0).
        source = builder.AddSystem(TrajectorySource(trajectory))
        stack = builder.AddSystem(MatrixGain(np.vstack([np.eye(n), np.zeros((n, n))])))
        builder.Connect(source.get_output_port(), stack.get_input_port())
        desired_state = stack.get_output_port()
    else:
        source = builder.AddSystem(TrajectorySource(trajectory, output_derivative_order=1))
        desired_state = source.get_output_port()
    builder.AddSystem(controller)
    builder.Connect(
        plant.get_state_output_port(instance), controller.GetInputPort("estimated_state")
    )
    builder.Connect(desired_state, controller.GetInputPort("desired_state"))
    if controller.HasInputPort("desired_acceleration"):
        acceleration = builder.AddSystem(TrajectorySource(trajectory.MakeDerivative(2)))
        builder.Connect(
            acceleration.get_output_port(), controller.GetInputPort("desired_acceleration")
        )
    actuation = output_port_actuation(controller)
    if python_pass_through:
        pass_through = builder.AddSystem(_PythonPassThrough(n))
        builder.Connect(actuation, pass_through.get_input_port())
        actuation = pass_through.get_output_port()
    builder.Connect(actuation, plant.get_actuation_input_port(instance))
    return builder.Build(), plant, instance


def bench_joint(settings: Settings) -> dict:
    setup = ROBOT_SETUPS[ROBOT]
    model = make_controller_model(ROBOT)
    n = model.num_velocities()
    task = TaskSpace(model, axes=setup.axes)
    home = task.solve_ik(setup.home_pose, setup.ik_guess)
    trajectory = joint_waypoint_trajectory(setup, home)
    kp, kd = joint_gains(model, home, JOINT_NATURAL_FREQUENCY, 1.0)
    kp_unit, kd_unit = unit_gains(n, JOINT_NATURAL_FREQUENCY, 1.0)
    damping = _joint_damping(model)
    zero = np.zeros(n)

    pairs = [
        dict(
            key="pd-refvel",
            law="7.4",
            ours=lambda: JointPdController(model, kp, kd, use_reference_velocity=True),
            ours_name="JointPdController(use_reference_velocity=True)",
            drake=lambda: PidController(kp, zero, kd),
            drake_name="PidController(kp, ki=0, kd)",
            primitive=lambda: _primitive_pd(kp, kd, "cpp_primitives_pd"),
            lean=lambda: _LeanJointController("pd-refvel", model, kp, kd),
            zero_reference_velocity=False,
            compared=(
                "u = Kp (q_r - q) + Kd (v_r - v): both get [q_r; v_r] of the arm6 waypoint "
                "spline and per-joint gains (12 rad/s, zeta 1). PidController carries its "
                "(unused, ki = 0) integrator as continuous state, so the simulator "
                "integrates it between plant steps."
            ),
        ),
        dict(
            key="pd-gravity",
            law="7.7",
            ours=lambda: JointPdGravityController(model, kp, kd),
            ours_name="JointPdGravityController",
            drake=lambda: JointStiffnessController(model, kp, kd + damping),
            drake_name="JointStiffnessController(kp, kd + joint damping)",
            primitive=None,
            lean=lambda: _LeanJointController("pd-gravity", model, kp, kd),
            zero_reference_velocity=True,
            compared=(
                "u = Kp (q_r - q) - Kd v + g(q): both get [q_r; 0]. JointStiffnessController "
                "also cancels the force elements (tau = -tau_g - tau_app + Kp e + Kd e'), "
                "i.e. it adds the joint damping D v; with its kd = Kd + D the laws are "
                "identical. Same model, same per-joint gains."
            ),
        ),
        dict(
            key="inverse-dynamics",
            law="7.14, 7.18",
            ours=lambda: JointInverseDynamicsController(model, kp_unit, kd_unit),
            ours_name="JointInverseDynamicsController",
            drake=lambda: InverseDynamicsController(
                model, kp_unit, zero, kd_unit, has_reference_acceleration=True
            ),
            drake_name="InverseDynamicsController(kp, ki=0, kd, reference acceleration)",
            primitive=lambda: _primitive_inverse_dynamics(
                model, kp_unit, kd_unit, "cpp_primitives_inverse_dynamics"
            ),
            lean=lambda: _LeanJointController("inverse-dynamics", model, kp_unit, kd_unit),
            zero_reference_velocity=False,
            compared=(
                "u = B(q) (a_r + Kp e + Kd e') + n(q, v), n with Coriolis, gravity and joint "
                "damping: both get [q_r; v_r] and a_r of the spline, kp = w^2, kd = 2 w. "
                "InverseDynamicsController holds a PidController (continuous integrator "
                "state, ki = 0)."
            ),
        ),
    ]

    rng = np.random.default_rng(0)
    steps = round(settings.joint_duration / TIME_STEP)
    lean = np.array_equal(model.MakeActuationMatrix(), np.eye(n))
    out = {}
    for pair in pairs:
        # 1. Fairness: the same actuation on the same inputs.
        difference = lean_difference = 0.0
        for t in np.linspace(0.5, 3.5, 5):
            q_r = trajectory.value(t).reshape(-1)
            v_r = zero if pair["zero_reference_velocity"] else trajectory.EvalDerivative(t, 1)
            inputs = {
                "estimated_state": np.concatenate(
                    [q_r + rng.uniform(-0.2, 0.2, n), rng.uniform(-1, 1, n)]
                ),
                "desired_state": np.concatenate([q_r, np.reshape(v_r, -1)]),
                "desired_acceleration": trajectory.EvalDerivative(t, 2).reshape(-1),
            }
            u_ours = actuation_on(pair["ours"](), inputs)
            u_drake = actuation_on(pair["drake"](), inputs)
            scale = max(1.0, float(np.abs(u_drake).max()))
            difference = max(difference, float(np.abs(u_ours - u_drake).max()) / scale)
            if lean:
                u_lean = actuation_on(pair["lean"](), inputs)
                lean_difference = max(
                    lean_difference, float(np.abs(u_lean - u_drake).max()) / scale
                )

        # 2. Per evaluation (fixed inputs, caching disabled).
        eval_us = {
            "ours": us_per_eval(pair["ours"](), inputs, settings.eval_calls),
            "drake": us_per_eval(pair["drake"](), inputs, settings.eval_calls),
        }

        # 3. Closed loops, alternating.
        loops = {
            "ours": _joint_loop(pair["ours"](), trajectory, pair["zero_reference_velocity"]),
            "drake": _joint_loop(pair["drake"](), trajectory, pair["zero_reference_velocity"]),
        }
        if pair["primitive"] is not None:
            loops["cpp_primitives"] = _joint_loop(
                pair["primitive"](), trajectory, pair["zero_reference_velocity"]
            )
            eval_us["cpp_primitives"] = us_per_eval(
                pair["primitive"](), inputs, settings.eval_calls
            )
        loops["drake_python_pass_through"] = _joint_loop(
            pair["drake"](), trajectory, pair["zero_reference_velocity"], python_pass_through=True
        )
        if lean:
            loops["python_lean"] = _joint_loop(
                pair["lean"](), trajectory, pair["zero_reference_velocity"]
            )
            eval_us["python_lean"] = us_per_eval(pair["lean"](), inputs, settings.eval_calls)
        finals = {}

        def runner(name, loops=loops, finals=finals):
            def run():
                diagram, plant, instance = loops[name]
                q0 = trajectory.value(0).reshape(-1)
                seconds, final, _ = run_loop(diagram, plant, instance, q0, settings.joint_duration)
                finals[name] = final
                return seconds

            return run

        times, cpu = alternate({name: runner(name) for name in loops}, settings.repeats)
        medians = {name: median(values) for name, values in times.items()}
        cpu_medians = {name: median(values) for name, values in cpu.items()}
        entry = {
            "law": pair["law"],
            "ours": pair["ours_name"],
            "drake": pair["drake_name"],
            "compared": pair["compared"],
            "max_relative_actuation_difference": difference,
            "closed_loop_final_state_difference": float(
                np.abs(finals["ours"] - finals["drake"]).max()
            ),
            "simulated_s": settings.joint_duration,
            "ours_s": times["ours"],
            "drake_s": times["drake"],
            "ours_median_s": medians["ours"],
            "drake_median_s": medians["drake"],
            "ratio": medians["ours"] / medians["drake"],
            "ratio_of_minimums": min(times["ours"]) / min(times["drake"]),
            "ours_cpu_median_s": cpu_medians["ours"],
            "drake_cpu_median_s": cpu_medians["drake"],
            "cpu_ratio": cpu_medians["ours"] / cpu_medians["drake"],
            "extra_us_per_step": (medians["ours"] - medians["drake"]) / steps * 1e6,
            "ours_spread": spread(times["ours"]),
            "drake_spread": spread(times["drake"]),
            "python_floor_median_s": medians["drake_python_pass_through"],
            "python_floor_ratio": medians["drake_python_pass_through"] / medians["drake"],
            "ratio_to_python_floor": medians["ours"] / medians["drake_python_pass_through"],
            "python_floor_us_per_step": (medians["drake_python_pass_through"] - medians["drake"])
            / steps
            * 1e6,
            "ours_us_per_eval": eval_us["ours"],
            "drake_us_per_eval": eval_us["drake"],
        }
        if "cpp_primitives" in medians:
            entry["cpp_primitives_median_s"] = medians["cpp_primitives"]
            entry["ratio_to_cpp_primitives"] = medians["ours"] / medians["cpp_primitives"]
            entry["cpp_primitives_us_per_eval"] = eval_us["cpp_primitives"]
        if "python_lean" in medians:
            entry["python_lean_median_s"] = medians["python_lean"]
            entry["python_lean_ratio"] = medians["python_lean"] / medians["drake"]
            entry["python_lean_floor_ratio"] = (
                medians["python_lean"] / medians["drake_python_pass_through"]
            )
            entry["python_lean_us_per_eval"] = eval_us["python_lean"]
            entry["python_lean_actuation_difference"] = lean_difference
        out[pair["key"]] = entry
    return out


def print_joint(results: dict):
    print("\n== Joint space: our Python controllers vs Drake's C++ controllers (1 kHz, arm6)")
    print(
        f"{'pair':17} {'ours [s]':>8} {'C++ [s]':>8} {'ratio':>6} {'CPU ratio':>9} "
        f"{'+us/step':>8} {'noise':>5} {'us/eval ours':>12} {'C++':>5}  {'|du|/|u|':>8} "
        f"{'|dx| loop':>9}"
    )
    for key, r in results.items():
        print(
            f"{key:17} {r['ours_median_s']:8.4f} {r['drake_median_s']:8.4f} {r['ratio']:6.3f} "
            f"{r['cpu_ratio']:9.3f} {r['extra_us_per_step']:8.1f} "
            f"{100 * max(r['ours_spread'], r['drake_spread']):4.0f}% {r['ours_us_per_eval']:12.1f} "
            f"{r['drake_us_per_eval']:5.1f}  {r['max_relative_actuation_difference']:8.1e} "
            f"{r['closed_loop_final_state_difference']:9.1e}"
        )
    for key, r in results.items():
        print(f"  {key}: {r['ours']} vs {r['drake']}. {r['compared']}")
        if "ratio_to_cpp_primitives" in r:
            print(
                f"    (info) stateless C++ primitives of the same law: "
                f"{r['cpp_primitives_median_s']:.4f} s, ours / primitives = "
                f"{r['ratio_to_cpp_primitives']:.3f}, {r['cpp_primitives_us_per_eval']:.1f} "
                "us/eval"
            )
        print(
            f"    one Python crossing: Drake's controller + a Python pass-through "
            f"LeafSystem: {r['python_floor_median_s']:.4f} s, ratio "
            f"{r['python_floor_ratio']:.3f} ({r['python_floor_us_per_step']:+.1f} us/step); "
            f"ours / that = {r['ratio_to_python_floor']:.3f} (the target)"
        )
        if "python_lean_ratio" in r:
            print(
                f"    (info) leanest Python LeafSystem of the same law: "
                f"{r['python_lean_median_s']:.4f} s, lean / C++ = {r['python_lean_ratio']:.3f}, "
                f"lean / (C++ + pass-through) = {r['python_lean_floor_ratio']:.3f}, "
                f"{r['python_lean_us_per_eval']:.1f} us/eval"
            )
    print(
        "  ratio: of median wall times (the target); CPU ratio: of median process CPU times "
        "(less sensitive to other load); noise: interquartile range / median of the repeats "
        "(the larger of the two); |du|/|u|: largest actuation difference on the same "
        "inputs (5 input sets), relative; |dx| loop: final state difference of the two closed "
        "loops."
    )
