"""The first contact's peak force: what the approach gives, and the floor under any design.

A tool that meets a surface at the speed v goes on into it until its
reference stops, and the surface pushes back with its force at that depth,
f(d) (the hydroelastic pressure integrated over the contact surface;
`ContactProbe` measures it in the scene). The reference stops at

    d_stop = d(f_c) + v T_d + v^2 / (2 a),

the depth d(f_c) at which the contact is seen (the force f_c), plus what the
delay T_d between that force and the first braking command adds, plus the
braking distance at the deceleration a. The peak of the first contact is
then at least max(f_r, f(d_stop)): the surface's force where the tool
stops, or the reference it has to reach anyway.

* The design's estimate (`impact_peaks`): the approach of
  `drake_control.controllers.approach`, f_c its contact threshold, T_d two
  steps plus the sensor's delay (the sensor samples, the approach acts a
  step later), a its braking a_b (reached within `BRAKE_RISE`); and the
  hand-over, the force loop of 7.48
  on the surface, B_c s^2 + F_c s + k_e (k_e the surface's stiffness at the
  depth of f_r), following the reference's minimum-jerk rise from f_c to
  f_r: its peak, where the loop is underdamped, overshoots f_r
  (`handover_peak`).
* The floor, the physical bound: a noiseless sensor that sees the first
  touch (f_c -> 0), one step of delay T_d = T (the force of a step is read
  in the next), and the largest deceleration the effort limits allow along
  the normal, a = F_max / Lambda_nn (F_max: the largest normal force the
  joints' torque limits give, min_i tau_max,i / |(J^T n)_i|; Lambda_nn the
  arm's inertia along n). No controller that meets the surface at v does
  better.

Both take the surface as it is at rest (no dissipation: the peak comes as
the tool stops) and the tool as following its reference.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from drake_control.analysis.predictions import elastic_normal_force
from drake_control.controllers.approach import BRAKE_RISE, impact_bound
from drake_control.references.trajectories import minimum_jerk
from drake_control.robots.models import tool_tip_frame
from drake_control.scenarios.builder import Scenario, normal_inertia


class ContactProbe:
    """The surface's elastic normal force with the tool tip at a depth d along
    the normal n, from the scene of `scenario` (the tool moved from its
    start configuration along n: joint steps J^+ n dd until the depth is d)."""

    def __init__(self, scenario: Scenario):
        self._plant, self._robot = scenario.plant, scenario.robot_instance
        self._root = scenario.diagram.CreateDefaultContext()  # the geometry query needs it
        self._context = self._plant.GetMyMutableContextFromRoot(self._root)
        self._tip = tool_tip_frame(self._plant, self._robot)
        wall = self._plant.GetModelInstanceByName("wall")
        self._face = self._plant.GetBodyByName("wall", wall)
        self._normal = scenario.config.wall.unit_normal
        self._radius = scenario.tip_radius
        self._q0 = np.asarray(scenario.q0, float)

    def depth(self) -> float:
        """[m] How deep the tip is in the face (negative: before it)."""
        tip = self._tip.CalcPoseInWorld(self._context).translation()
        face = self._face.EvalPoseInWorld(self._context).translation()
        return float((tip - face) @ self._normal + self._radius)

    def force_at_depth(self, depth: float) -> float:
        """[N] The surface's elastic force along n with the tip `depth` [m] deep."""
        plant, context, q = self._plant, self._context, self._q0.copy()
        for _ in range(6):
            plant.SetPositions(context, self._robot, q)
            miss = depth - self.depth()
            if abs(miss) < 1e-9:
                break
            J = plant.CalcJacobianTranslationalVelocity(
                context,
                JacobianWrtVariable.kQDot,
                self._tip,
                [0.0, 0.0, 0.0],
                plant.world_frame(),
                plant.world_frame(),
            )
            J = np.array([plant.GetPositionsFromArray(self._robot, row) for row in J])
            q = q + np.linalg.pinv(J) @ (self._normal * miss)
        return elastic_normal_force(plant, context, self._normal)

    def depth_at(self, force: float) -> float:
        """[m] The depth at which the surface's force is `force` (bisection)."""
        low, high = 0.0, 1e-3
        while self.force_at_depth(high) < force:
            high *= 2.0
        for _ in range(25):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if self.force_at_depth(middle) < force else (low, middle)
        return high

    def stiffness_at(self, force: float, delta: float = 2e-5) -> float:
        """[N/m] k_e = df/dd where the surface's force is `force`."""
        depth = self.depth_at(force)
        return (self.force_at_depth(depth + delta) - self.force_at_depth(depth - delta)) / (
            2 * delta
        )


@dataclasses.dataclass(frozen=True)
class ImpactPeaks:
    """The first contact's peak [N]: the design's estimate and the physical bound."""

    design: float
    """The design's estimate: the approach's stop and the hand-over's rise by
    7.48 on the surface (an estimate, not a bound: the whole loop is less
    damped than 7.48 alone, and a light touch overshoots it by up to 20 %)."""
    floor: float
    """The physical bound: no design that meets the surface at the approach
    speed peaks lower."""
    reference: float
    """f_r [N]."""

    @property
    def target(self) -> float:
        """The peak the scenarios aim under: the reference plus a quarter of it plus 1 N."""
        return 1.25 * abs(self.reference) + 1.0


def impact_peaks(scenario: Scenario) -> ImpactPeaks:
    """The design's and the physical bound's first-contact peaks for `scenario`
    (a built force scenario)."""
    design, config = scenario.approach.design, scenario.config
    probe = ContactProbe(scenario)
    step = config.time_step
    delay = (2 + config.sensor.delay_steps) * step
    v = design.approach_speed
    f_r = abs(config.force_reference)
    stop = impact_bound(
        probe.force_at_depth, design.threshold, v, design.braking, delay, BRAKE_RISE
    )
    admittance, slot = scenario.admittance, scenario.approach.axis
    mass, damping = float(admittance.mass[slot]), float(admittance.damping[slot])
    handover = handover_peak(
        mass, damping, probe.stiffness_at(f_r), design.threshold, f_r, design.ramp_time
    )
    deceleration = _largest_deceleration(scenario)
    floor = impact_bound(probe.force_at_depth, 1e-6, v, deceleration, step)
    return ImpactPeaks(design=max(stop, handover), floor=max(f_r, floor), reference=f_r)


def handover_peak(
    mass: float, damping: float, stiffness: float, start: float, force: float, ramp_time: float
) -> float:
    """[N] The peak of f = k_e x under B_c x'' + F_c x' + k_e x = f_ref(t), the
    admittance (7.48) on a surface of stiffness k_e, as f_ref rises from
    `start` to `force` (minimum jerk over `ramp_time`) from rest at `start`;
    over the rise and 1 s after it (RK4 steps of 0.1 ms)."""
    h = 1e-4

    def rate(t: float, x: float, v: float) -> tuple[float, float]:
        rise = minimum_jerk(t / ramp_time)[0] if ramp_time > 0 else 1.0
        return v, (start + (force - start) * rise - damping * v - stiffness * x) / mass

    x, v, peak = start / stiffness, 0.0, start
    for k in range(round((ramp_time + 1.0) / h)):
        t = k * h
        k1 = rate(t, x, v)
        k2 = rate(t + h / 2, x + h / 2 * k1[0], v + h / 2 * k1[1])
        k3 = rate(t + h / 2, x + h / 2 * k2[0], v + h / 2 * k2[1])
        k4 = rate(t + h, x + h * k3[0], v + h * k3[1])
        x += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        peak = max(peak, stiffness * x)
    return peak


def _largest_deceleration(scenario: Scenario) -> float:
    """[m/s^2] F_max / Lambda_nn at the start: the largest normal force the
    effort limits give over the arm's inertia along the normal (inf where
    the joints have no limits)."""
    plant, task = scenario.plant, scenario.task
    limits = plant.GetEffortUpperLimits()[
        [
            int(plant.get_joint_actuator(a).input_start())
            for a in plant.GetJointActuatorIndices(scenario.robot_instance)
        ]
    ]
    normal = scenario.config.wall.unit_normal
    J = task.pose_and_jacobian(scenario.q0)[1]
    rows = [i for i, axis in enumerate(task.axes) if axis in ("x", "y", "z")]
    lever = np.abs(J[rows].T @ normal[["xyz".index(task.axes[i]) for i in rows]])
    with np.errstate(divide="ignore"):
        force = float(np.min(np.where(lever > 1e-12, limits / lever, np.inf)))
    if not math.isfinite(force):
        return math.inf
    return force / normal_inertia(task, scenario.q0, normal)
