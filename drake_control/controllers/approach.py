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
  admittance stays at rest. Its acceleration (at most the design's) comes
  and goes at the design's jerk: the torques ramp, they never jump.
* When the contact force reaches the contact threshold it brakes the
  reference to rest at the braking deceleration a_b, reached within
  `BRAKE_RISE` (inverse dynamics follows with the feedforward Lambda a),
  and hands over: the force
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
the braking distance, v_a^2 / (2 a_b) + v_a `BRAKE_RISE` / 2
(`impact_bound`; `drake_control.analysis.impact` adds the hand-over).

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
from drake_control.references.trajectories import ReferenceOutputs, minimum_jerk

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
    jerk: float = 10.0
    """[m/s^3], > 0: how fast that acceleration comes and goes (the torques
    move by Lambda jerk T a step: 0.03 N m on arm6 at 1 kHz, no jump)."""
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
        for name in ("approach_speed", "braking", "threshold", "acceleration", "jerk"):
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


class ContactApproach(ReferenceOutputs, Diagram):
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

    With `live`, the input ``live`` [f_r, v_a, dF_c] overrides the design's
    force reference and approach speed while the loop runs, and adds dF_c
    to the admittance's damping: the force reference becomes
    f_ref - dF_c x'_c with the admittance's last speed x'_c (explicit, a
    step late: dF_c T / B_c stays far below 1). A new f_r in contact is
    reached by the same minimum-jerk rise over the ramp time, from the
    reference where it is (ours, beyond the chapter: live tuning). A zero
    f_r does not approach the surface.

    Args:
        num_axes: m, the size of the task vectors.
        design: the speeds, thresholds and times (`ApproachDesign`).
        period: [s] of the update (the plant's step).
        axis: the normal's slot in the task vectors.
        live: add the input ``live``.
    """

    def __init__(
        self, num_axes: int, design: ApproachDesign, period: float, axis: int = 0, live=False
    ):
        super().__init__()
        if int(num_axes) != num_axes or num_axes < 1:
            raise InputError(f"num_axes must be a whole number >= 1, got {num_axes}")
        m = int(num_axes)
        if int(axis) != axis or not 0 <= axis < m:
            raise InputError(f"axis must be a slot of the task vectors, 0 to {m - 1}; got {axis}")
        _number("period", period, strictly_positive=True)
        self.design, self.period, self.axis = design, float(period), int(axis)
        builder = DiagramBuilder()
        core = builder.AddNamedSystem(
            "approach", _Approach(m, design, self.period, self.axis, bool(live))
        )
        split = builder.AddNamedSystem("outputs", Demultiplexer([m, m, m, m, len(_MODE)]))
        builder.Connect(core.get_output_port(), split.get_input_port())
        for name in ("measured_force", "admittance_velocity", "live")[: 3 if live else 2]:
            builder.ExportInput(core.GetInputPort(name), name)
        for i, name in enumerate(("pose", "velocity", "acceleration", "desired_force")):
            builder.ExportOutput(split.get_output_port(i), name)
        builder.BuildInto(self)

    def get_input_port_measured_force(self) -> InputPort:
        return self.GetInputPort("measured_force")

    def get_input_port_admittance_velocity(self) -> InputPort:
        return self.GetInputPort("admittance_velocity")

    def get_input_port_live(self) -> InputPort:
        return self.GetInputPort("live")

    def get_output_port_desired_force(self):
        return self.GetOutputPort("desired_force")


_MODE = [0.0, 0.0, 0.0, -1.0, 0.0]
"""The mode [in contact, the force ramp's start time, its start value, when
the force fell below the release threshold (-1: not), the ramp's end
value]'s initial value: out of contact, never released."""


class _Approach(LeafSystem):
    """`ContactApproach`'s update: its state [pose, velocity, acceleration,
    desired force (m each), mode (`_MODE`)] in one discrete group, its output."""

    def __init__(self, m: int, design: ApproachDesign, period: float, axis: int, live: bool):
        super().__init__()
        self.design, self.period, self.axis, self._m = design, period, axis, m
        self._measured_force = self.DeclareVectorInputPort("measured_force", m)
        self._admittance_velocity = self.DeclareVectorInputPort("admittance_velocity", m)
        self._live = self.DeclareVectorInputPort("live", 3) if live else None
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
        f_r, v_a, extra_damping = (
            (design.force_reference, design.approach_speed, 0.0)
            if self._live is None
            else self._live.Eval(context).tolist()
        )
        # The reading of the period before, less the tool's inertia then.
        force = float(self._measured_force.Eval(context)[axis])
        force -= design.tool_mass * acceleration
        mode = self._next_mode(t, force, f_r, *z[4 * m :].tolist())
        in_contact = mode[0]
        own = 0.0
        if not in_contact or extra_damping:
            own = float(self._admittance_velocity.Eval(context)[axis])
        # The reference moves with the acceleration held over the period: it
        # brakes at once on contact; in free space its acceleration comes and
        # goes at the jerk limit.
        next_offset = offset + T * speed + 0.5 * T * T * acceleration
        next_speed = speed + T * acceleration
        resting = in_contact or t + T < design.start_time or f_r == 0
        target = 0.0 if resting else self._free_speed(next_offset, next_speed, own, v_a)
        if in_contact:  # the braking's deceleration comes in BRAKE_RISE
            limits = (design.braking, design.braking / BRAKE_RISE)
        else:
            limits = (design.acceleration, design.jerk)
        next_acceleration = _jerk_limited(next_speed, acceleration, target, *limits, T)
        reference = 0.0
        if in_contact:
            if mode[4] != f_r:  # a new reference: rise to it from where the ramp is
                mode[1:3], mode[4] = [t, self._ramp(t, mode)], f_r
            reference = self._ramp(t + T, mode) - extra_damping * own
        # Only the normal's slot moves; the others stay at their zeros.
        values = (next_offset, next_speed, next_acceleration, reference)
        for k, value in enumerate(values):
            z[k * m + axis] = value
        z[4 * m :] = mode
        state.get_mutable_vector(0).SetFromVector(z)

    def _next_mode(self, t, force, f_r, in_contact, start, start_value, below_since, end_value):
        """The mode (`_MODE`) after the contact force `force` at `t`: contact
        from the threshold on (the ramp from `force` to `f_r` starts), over
        once the force has stayed below the release threshold for the
        release time."""
        design = self.design
        if not in_contact:
            if force >= design.threshold:
                return [1.0, t, force, -1.0, f_r]
            return [0.0, start, start_value, -1.0, end_value]
        if force >= design.release_threshold:
            return [1.0, start, start_value, -1.0, end_value]
        since = t if below_since < 0 else below_since
        if t - since >= design.release_time - 1e-12:
            return [0.0, start, start_value, -1.0, end_value]
        return [1.0, start, start_value, since, end_value]

    def _ramp(self, t: float, mode) -> float:
        """The force reference's minimum-jerk rise at `t`, from the mode's start
        (time, value) to its end value over the ramp time."""
        ramp_time, start, start_value, end_value = self.design.ramp_time, *mode[1:3], mode[4]
        rise = 1.0 if ramp_time == 0 else minimum_jerk((t - start) / ramp_time)[0]
        return start_value + (end_value - start_value) * rise

    def _free_speed(self, offset: float, speed: float, own: float, v_a: float) -> float:
        """The speed to move at in free space: v_t until slowing down from
        `speed` to v_a (at the design's acceleration, reached and left at its
        jerk) would overrun `slow_at`, then v_a; less the admittance's own
        speed `own` (never below 0, never above either)."""
        design = self.design
        stop = (speed**2 - v_a**2) / (2.0 * design.acceleration)
        stop += speed * design.acceleration / design.jerk
        near = offset + max(stop, 0.0) + speed * self.period >= design.slow_at
        limit = v_a if near else max(design.free_speed_limit, v_a)
        return min(max(limit - own, 0.0), limit)


BRAKE_RISE = 0.005
"""[s] in which the braking's deceleration would rise from 0 to a_b (a jerk
of a_b / BRAKE_RISE): the torques move by at most a fifth of Lambda a_b a
step (4.2 N m on arm6 instead of a 14.7 N m jump), for 0.07 mm more depth
at 3 cm/s."""


def _jerk_limited(speed, acceleration, target, most: float, jerk: float, T: float) -> float:
    """The acceleration for the coming period that brings `speed` to `target`
    without overshoot: toward +-min(`most`, sqrt(2 `jerk` |dv|)) (the most
    that a jerk-limited stop from there allows), moved by at most `jerk` T,
    and never past the target within the period."""
    change = target - speed
    wanted = math.copysign(min(most, math.sqrt(2.0 * jerk * abs(change))), change)
    step = jerk * T
    acceleration = acceleration + min(max(wanted - acceleration, -step), step)
    if change * (change - T * acceleration) < 0:  # it would pass the target
        acceleration = change / T
    return acceleration


def impact_bound(
    force_at_depth,
    threshold: float,
    approach_speed: float,
    braking: float,
    delay: float,
    rise: float = 0.0,
) -> float:
    """The peak contact force of a first contact with `ContactApproach`: the
    surface's force `force_at_depth(d)` at the depth where the reference stops,
    d = d(threshold) + v_a delay + the braking distance, with d(threshold)
    the depth at the contact threshold; the braking distance at a_b reached
    within `rise` (0: at once) is v_a^2 / (2 a_b) + v_a rise / 2, or where
    v_a < a_b rise (a_b is not reached) v_a sqrt(v_a rise / a_b)."""
    low, high = 0.0, 1e-3
    while force_at_depth(high) < threshold:
        high *= 2.0
    for _ in range(60):  # the depth at the threshold, by bisection
        middle = 0.5 * (low + high)
        low, high = (middle, high) if force_at_depth(middle) < threshold else (low, middle)
    v = approach_speed
    if v >= braking * rise:
        stopping = v**2 / (2.0 * braking) + v * rise / 2.0
    else:
        stopping = v * math.sqrt(v * rise / braking)
    return float(force_at_depth(high + v * delay + stopping))
