"""The approach to a surface and the hand-over to the admittance (ours, beyond the chapter).

The chapter's admittance (7.47-7.49) regulates a force in contact; it also
moves in free space, at f~ / F_c, and arrives at the surface with the speed
and the virtual mass B_c (the arm's own inertia Lambda along the normal),
which it cannot shed before the contact force has overshot: at 2 N on a
hard wall, 9 times the reference. `ContactApproach` takes the free-space
motion off the admittance:

* In free space it moves the reference toward the surface, at the transit
  speed v_t until it nears the expected surface (the offset `slow_at`,
  slowing down ahead of it), then at the approach speed v_a (no faster:
  less the admittance's own speed there); it commands no force, so the
  admittance stays at rest.
* When the contact force reaches the contact threshold it brakes the
  reference to rest at the braking deceleration a_b (inverse dynamics
  follows with the feedforward Lambda a_b), and hands over: the force
  reference rises from the force at contact to f_r, minimum jerk over the
  ramp time, and the admittance regulates it as the chapter writes.
* When the contact force stays below the release threshold (half the
  contact threshold) for the release time, the surface has gone: the force
  reference drops to zero and the approach resumes, past `slow_at` at v_a.

The contact force is the measured normal force less the tool's inertia m a
at the reference's acceleration of the period before (what the wrist
sensor reads of the tool while the approach speeds up, slows down or
brakes); the release time keeps a transient of the reading from ending the
contact.

The peak force of a first contact is then bounded by the surface's force at
the depth where the reference stops: the depth at the threshold, plus v_a
times the two steps of delay (the sensor's sample and this system's), plus
the braking distance v_a^2 / (2 a_b) (`impact_bound`;
`drake_control.analysis.impact` adds the hand-over).

Everything is along the surface's normal, the first position axis of the
surface frame's task vector
(`drake_control.kinematics.task_space.TaskSpace.surface_transform`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, InputPort, LeafSystem
from pydrake.systems.primitives import Demultiplexer

from drake_control._systems import weak_callback
from drake_control.errors import InputError
from drake_control.references.trajectories import minimum_jerk

RELEASE_SHARE = 0.5
"""The release threshold over the contact threshold (hysteresis)."""


@dataclasses.dataclass(frozen=True)
class ApproachDesign:
    """How `ContactApproach` meets a surface (speeds along its normal)."""

    force_reference: float
    """f_r [N] along the normal."""
    approach_speed: float
    """v_a [m/s], > 0: the speed near the surface (from `slow_at` on)."""
    braking: float
    """a_b [m/s^2], > 0: the deceleration at contact."""
    threshold: float
    """[N], > 0: the contact force that is contact."""
    ramp_time: float
    """[s] of the force reference's rise after contact (0: a step)."""
    acceleration: float = 0.3
    """[m/s^2], > 0: of speeding up and slowing down in free space."""
    transit_speed: float | None = None
    """v_t [m/s] before `slow_at` (None: v_a throughout)."""
    slow_at: float = 0.0
    """[m] The offset along the normal from which the speed is v_a (where
    the nearest surface the scene allows may be)."""
    start_time: float = 0.0
    """[s] When the approach starts, the tool at rest before (a sensor
    zeroed then reads no inertia)."""
    tool_mass: float = 0.0
    """[kg] of the tool beyond the wrist sensor, whose inertia m a the
    approach takes off the reading."""
    release_time: float = 0.01
    """[s] How long the contact force stays below the release threshold
    before the contact is over."""

    def __post_init__(self):
        for name in ("approach_speed", "braking", "threshold", "acceleration"):
            _number(name, getattr(self, name), strictly_positive=True)
        if self.transit_speed is not None:
            _number("transit_speed", self.transit_speed, strictly_positive=True)
        for name in ("ramp_time", "tool_mass", "release_time", "start_time"):
            _number(name, getattr(self, name), strictly_positive=False)
        _number("force_reference", self.force_reference)
        _number("slow_at", self.slow_at)

    @property
    def free_speed_limit(self) -> float:
        """v_t, or v_a where no transit speed is set."""
        return self.approach_speed if self.transit_speed is None else self.transit_speed

    @property
    def release_threshold(self) -> float:
        return RELEASE_SHARE * self.threshold


def _number(name: str, value, strictly_positive: bool | None = None):
    """InputError unless `value` is a finite number (> 0 or >= 0 if asked)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    if strictly_positive and not value > 0:
        raise InputError(f"{name} must be > 0, got {value}")
    if strictly_positive is False and value < 0:
        raise InputError(f"{name} must be >= 0, got {value}")


class ContactApproach(Diagram):
    """Approach at v_t, then v_a; brake at a_b on contact; hand the force over to the admittance.

    .. pydrake_system::

        name: ContactApproach
        input_ports:
        - measured_force
        - admittance_velocity
        output_ports:
        - pose
        - velocity
        - acceleration
        - desired_force

    The outputs are task vectors in the surface frame (m): the approach's
    offset along the normal (its slot `axis`) with its derivatives, and the
    force reference of the admittance. Its state is numeric and discrete
    (updated every `period`, one group): the four outputs, then the mode [in
    contact (0 or 1), contact time, force at contact, time since the force
    fell below the release threshold (-1: it has not)]; a Demultiplexer
    splits it into the outputs (one read and one write of the state per
    update: each call into Drake costs microseconds from Python).

    Args:
        num_axes: m, the size of the task vectors.
        design: the speeds, thresholds and times (`ApproachDesign`).
        period: [s] of the update (the plant's step).
        axis: the normal's slot in the task vectors.
    """

    def __init__(self, num_axes: int, design: ApproachDesign, period: float, axis: int = 0):
        super().__init__()
        if int(num_axes) != num_axes or num_axes < 1:
            raise InputError(f"num_axes must be a whole number >= 1, got {num_axes}")
        m = int(num_axes)
        if int(axis) != axis or not 0 <= axis < m:
            raise InputError(f"axis must be a slot of the task vectors, 0 to {m - 1}; got {axis}")
        _number("period", period, strictly_positive=True)
        self.design, self.period, self.axis = design, float(period), int(axis)
        builder = DiagramBuilder()
        core = builder.AddNamedSystem("approach", _Approach(m, design, self.period, self.axis))
        split = builder.AddNamedSystem("outputs", Demultiplexer([m, m, m, m, len(_MODE)]))
        builder.Connect(core.get_output_port(), split.get_input_port())
        for name in ("measured_force", "admittance_velocity"):
            builder.ExportInput(core.GetInputPort(name), name)
        for i, name in enumerate(("pose", "velocity", "acceleration", "desired_force")):
            builder.ExportOutput(split.get_output_port(i), name)
        builder.BuildInto(self)

    def get_input_port_measured_force(self) -> InputPort:
        return self.GetInputPort("measured_force")

    def get_input_port_admittance_velocity(self) -> InputPort:
        return self.GetInputPort("admittance_velocity")

    def get_output_port_pose(self):
        return self.GetOutputPort("pose")

    def get_output_port_velocity(self):
        return self.GetOutputPort("velocity")

    def get_output_port_acceleration(self):
        return self.GetOutputPort("acceleration")

    def get_output_port_desired_force(self):
        return self.GetOutputPort("desired_force")


_MODE = [0.0, 0.0, 0.0, -1.0]
"""The mode's initial value: out of contact, never released."""


class _Approach(LeafSystem):
    """`ContactApproach`'s update: its state [pose, velocity, acceleration,
    desired force (m each), mode (4)] in one discrete group, its output."""

    def __init__(self, m: int, design: ApproachDesign, period: float, axis: int):
        super().__init__()
        self.design, self.period, self.axis, self._m = design, period, axis, m
        self._measured_force = self.DeclareVectorInputPort("measured_force", m)
        self._admittance_velocity = self.DeclareVectorInputPort("admittance_velocity", m)
        group = self.DeclareDiscreteState(np.concatenate([np.zeros(4 * m), _MODE]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, weak_callback(self._Update))
        self.DeclareStateOutputPort("state", group)

    def _Update(self, context: Context, state):
        """One period: the contact mode from the contact force, then the
        reference's speed toward its target (`_free_speed` in free space, 0
        in contact) within the acceleration and braking limits, its offset,
        and the force reference."""
        design, t, T, axis, m = self.design, context.get_time(), self.period, self.axis, self._m
        z = context.get_discrete_state(0).CopyToVector()
        offset, speed, acceleration = z[axis], z[m + axis], z[2 * m + axis]
        # The reading of the period before, less the tool's inertia then.
        force = float(self._measured_force.Eval(context)[axis])
        force -= design.tool_mass * acceleration
        mode = self._next_mode(t, force, *z[4 * m :].tolist())
        in_contact, contact_time, contact_force, _ = mode
        own = 0.0 if in_contact else float(self._admittance_velocity.Eval(context)[axis])
        # Braking on contact; in free space speeding up and slowing down alike.
        up = design.acceleration * T
        down = design.braking * T if in_contact else up
        resting = in_contact or t < design.start_time
        target = 0.0 if resting else self._free_speed(offset, speed, own)
        next_speed = _toward(speed, target, up, down)
        next_offset = offset + 0.5 * T * (speed + next_speed)
        # The acceleration of the coming period, so that the reference's three
        # outputs agree at the next sample (inverse dynamics feeds it forward).
        resting = in_contact or t + T < design.start_time
        next_target = 0.0 if resting else self._free_speed(next_offset, next_speed, own)
        next_acceleration = (_toward(next_speed, next_target, up, down) - next_speed) / T
        reference = 0.0
        if in_contact:
            elapsed = t + T - contact_time
            rise = 1.0 if design.ramp_time == 0 else minimum_jerk(elapsed / design.ramp_time)[0]
            reference = contact_force + (design.force_reference - contact_force) * rise
        # Only the normal's slot moves; the others stay at their zeros.
        values = (next_offset, next_speed, next_acceleration, reference)
        for k, value in enumerate(values):
            z[k * m + axis] = value
        z[4 * m :] = mode
        state.get_mutable_vector(0).SetFromVector(z)

    def _next_mode(self, t, force, in_contact, contact_time, contact_force, below_since):
        """[in contact, contact time, force at contact, below since] after the
        contact force `force` at `t`: contact from the threshold on, over
        once the force has stayed below the release threshold for the
        release time."""
        design = self.design
        if not in_contact:
            if force >= design.threshold:
                return [1.0, t, force, -1.0]
            return [0.0, contact_time, contact_force, -1.0]
        if force >= design.release_threshold:
            return [1.0, contact_time, contact_force, -1.0]
        since = t if below_since < 0 else below_since
        if t - since >= design.release_time - 1e-12:
            return [0.0, contact_time, contact_force, -1.0]
        return [1.0, contact_time, contact_force, since]

    def _free_speed(self, offset: float, speed: float, own: float) -> float:
        """The speed to move at in free space: v_t until slowing down from
        `speed` to v_a (at the design's acceleration) would overrun
        `slow_at`, then v_a; less the admittance's own speed `own` (never
        below 0, never above either)."""
        design = self.design
        stop = (speed**2 - design.approach_speed**2) / (2.0 * design.acceleration)
        near = offset + max(stop, 0.0) + speed * self.period >= design.slow_at
        limit = design.approach_speed if near else design.free_speed_limit
        return min(max(limit - own, 0.0), limit)


def _toward(speed: float, target: float, up: float, down: float) -> float:
    """`speed` moved toward `target` by at most `up` (faster) or `down` (slower)."""
    change = target - speed
    return speed + (min(change, up) if change > 0 else max(change, -down))


def impact_bound(
    force_at_depth, threshold: float, approach_speed: float, braking: float, delay: float
) -> float:
    """The peak contact force of a first contact with `ContactApproach`: the
    surface's force `force_at_depth(d)` at the depth where the reference stops,
    d = d(threshold) + v_a delay + v_a^2 / (2 a_b), with d(threshold) the
    depth at the contact threshold."""
    low, high = 0.0, 1e-3
    while force_at_depth(high) < threshold:
        high *= 2.0
    for _ in range(60):  # the depth at the threshold, by bisection
        middle = 0.5 * (low + high)
        low, high = (middle, high) if force_at_depth(middle) < threshold else (low, middle)
    depth = high + approach_speed * delay + approach_speed**2 / (2.0 * braking)
    return float(force_at_depth(depth))
