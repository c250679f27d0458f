"""Contact-force control, chapter section 7.3: the admittance (7.47-7.49), 7.50.

The wrist sensor lives in `drake_control.sensors.wrist` (imported here too).

Sign convention: a task force f is what the tool exerts on the environment
(pushing into the default wall gives +x), dual to the pose x (see
`TaskSpace.task_force`). The scenarios run the admittance in the surface
frame S (`TaskSpace.surface_transform`): its normal axis is the face's
normal n, whatever the face's orientation.

Stability of the force loop (measured with `drake_control.analysis.linearize`)
--------------------------------------------------------------------
The loop of 7.46-7.51 is sampled: the wrist sensor reports the force of the
previous plant step (period T), and the controller's actuation is applied
over the next. Two paths carry that one-step-old force f back to the
contact:

* The inertia path. 7.48 turns f into the commanded acceleration
  ``x''_c = (f_r - f - F_c x'_c) / B_c`` at once, and inverse dynamics
  (7.40) multiplies it by the arm's task-space inertia
  ``Lambda = (J B^-1 J^T)^-1``; 7.46 adds ``J^T f``. A change df of the
  measured force changes the force the arm applies at the tip by
  ``(1 - Lambda_nn / B_c) df`` along the normal. The tip is held by the
  wall and, sideways, by sticking friction, so a fraction rho of an applied
  change becomes contact force within the same step instead of motion (on
  arm6 at 10 N, rho = 0.22; 0.003 without friction) and the sensor reports
  it one step later. The loop gain per step is about
  ``-rho (Lambda_nn / B_c - 1)``: past -1 the force alternates every step
  (an eigenvalue beyond -1, period-2 chatter at 1 / (2T)). The geared arm6
  has Lambda_nn = 15 kg along the default wall's normal: the old virtual mass B_c = 2 kg gave
  -0.22 x 6.4 = -1.4 (the whole loop's eigenvalue -1.02 at 10 N, -2.17 at
  25 N, at the centre of the orbit the simulation settles on); the
  planar arm (Lambda_nn = 1.6 kg < 2) did not chatter. rho grows with the
  press (the hydroelastic stiffness grows with depth, sticking holds
  harder), which is why 25 N chattered first; a 5 ms low-pass hid it by
  attenuating the loop at 500 Hz tenfold; F_c is not on this path.
  Condition: ``rho |Lambda_nn / B_c - 1| < 1``, met for any wall (rho <= 1)
  by ``B_c >= Lambda_nn / 2``.
* The damper path, the force loop itself: ``F_c x'_c = f~`` integrates the
  force error, so on a wall of stiffness k_e (``dF/dx``) with one step of
  delay the loop gain ``g = k_e T / F_c`` must stay below 1.

The scenarios' design (`scenario.admittance_parameters`): B_c = Lambda_nn of
the controller's model at the start pose, which cancels the inertia path on
the normal axis (the measured force then reaches the torques only through
x_c), and F_c = max(|f_r|, 1 N) / v with v = 0.03 m/s, the free-space
approach speed, the same for every force. For the sphere on the wall
(f ~ d^2 at depth d) that gives g = 2 v T / d, and the force loop's roots
are those of ``B_c s^2 + F_c s + k_e``. Over 2-50 N and 0.1x-30x the
nominal modulus, g stays below 0.3 at T = 2 ms. The cost in force bandwidth:
on arm6 at 10 N on the nominal wall the loop is 14.7 s^2 + 333 s + 8456
(3.8 Hz, damping ratio 0.47) where the old 2 s^2 + 300 s + 8456 had an
overdamped dominant pole at 31 rad/s (4.9 Hz); the free-space admittance
pole F_c / B_c drops from 150 to 23 1/s (the approach no longer rides on
the admittance: below).

The start and the first contact: the scenarios used to begin with the full
force error in free space, so the admittance started at x''_c = f_r / B_c
(5 m/s^2), and it reached the wall at the approach speed with the virtual
mass B_c, overshooting a light touch on a hard wall ninefold. Now
`drake_control.controllers.approach.ContactApproach` moves the reference to
the surface and brakes it on contact while the admittance rests, then
hands the force reference over (a minimum-jerk rise from the force at
contact to f_r); the sensor starts from the reading of the tool at rest.

"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, Demultiplexer, LinearSystem, Multiplexer

from drake_control._systems import as_gain, check_positive, weak_callback
from drake_control.errors import InputError
from drake_control.references.trajectories import ReferenceOutputs

__all__ = ["ForceAdmittance", "ForceDeadband", "ParallelComposition"]


class ForceAdmittance(ReferenceOutputs, Diagram):
    """The force error drives a virtual mass-damper, eqs. 7.47-7.49.

    ``f~ = f_r - f`` and ``B_c x''_c + F_c x'_c = f~``: the outputs are the
    virtual object's pose x_c, velocity x'_c and acceleration x''_c, the
    references of the task controller (eq. 7.51) or their force part (7.50).
    Only the axes in `selection` are force-controlled; the others keep
    x_c at its initial value.

    The state [x_c; x'_c] lives in the Context, in a Drake ``LinearSystem``
    (C++). With `period` > 0 it is discrete, advanced every period by the
    exact solution of the mass-damper for a force error held over the period
    (one evaluation of the force path per step); with `period` = 0 it is
    continuous and integrated by the simulator, whose error control then
    evaluates the whole force path several times per plant step (measured in
    benchmarks/: the discrete form is the default for that reason).

    .. pydrake_system::

        name: ForceAdmittance
        input_ports:
        - desired_force
        - measured_force
        output_ports:
        - pose
        - velocity
        - acceleration

    Args:
        num_axes: m, the size of the task vectors.
        mass: B_c [kg, kg m^2] per axis, > 0 (scalar or m numbers).
        damping: F_c [N s/m, N m s/rad] per axis, >= 0.
        selection: m booleans, True where force is controlled (default: all).
        initial_pose: x_c at t = 0 (default: zeros, for 7.50).
        period: update period [s] of the discrete state, or 0 for continuous.
    """

    def __init__(
        self,
        num_axes: int,
        mass,
        damping,
        *,
        selection: Sequence[bool] | None = None,
        initial_pose=None,
        period: float = 1e-3,
    ):
        super().__init__()
        m = _check_num_axes(num_axes)
        self.num_axes = m
        self.mass = check_positive("mass", mass, m)
        self.damping = as_gain("damping", damping, m)
        selection = (
            np.ones(m, bool) if selection is None else np.asarray(selection, bool).reshape(-1)
        )
        if selection.shape != (m,):
            raise InputError(f"selection must have {m} booleans, got {selection.size}")
        self.selection = selection
        initial_pose = np.zeros(m) if initial_pose is None else np.asarray(initial_pose, float)
        if initial_pose.shape != (m,) or not np.all(np.isfinite(initial_pose)):
            raise InputError(f"initial_pose must be {m} finite numbers, got {initial_pose}")
        self.period = float(as_gain("period", period, 1)[0])

        # State s = [x_c; v_c], input w = [f_r; f], output [x_c; v_c; a_c].
        rate = self.damping / self.mass  # F_c / B_c
        force_gain = np.diag(np.where(selection, 1.0 / self.mass, 0.0))  # f~ -> x''_c
        eye, zero = np.eye(m), np.zeros((m, m))
        to_error = np.hstack([eye, -eye])  # f~ = f_r - f
        if self.period > 0:
            g1, g2 = _mass_damper_step_gains(rate, self.period)
            A = np.block(
                [[eye, np.diag(self.period - g2 * rate)], [zero, np.diag(1.0 - g1 * rate)]]
            )
            B = np.vstack([np.diag(g2) @ force_gain, np.diag(g1) @ force_gain]) @ to_error
        else:
            A = np.block([[zero, eye], [zero, -np.diag(rate)]])
            B = np.vstack([zero, force_gain]) @ to_error
        C = np.vstack(
            [np.hstack([eye, zero]), np.hstack([zero, eye]), np.hstack([zero, -np.diag(rate)])]
        )
        D = np.vstack([zero, zero, force_gain]) @ to_error

        builder = DiagramBuilder()
        dynamics = builder.AddNamedSystem(
            "mass_damper", LinearSystem(A, B, C, D, time_period=self.period)
        )
        dynamics.configure_default_state(np.concatenate([initial_pose, np.zeros(m)]))
        forces = builder.AddNamedSystem("forces", Multiplexer([m, m]))
        builder.Connect(forces.get_output_port(), dynamics.get_input_port())
        builder.ExportInput(forces.get_input_port(0), "desired_force")
        builder.ExportInput(forces.get_input_port(1), "measured_force")
        outputs = builder.AddNamedSystem("outputs", Demultiplexer([m, m, m]))
        builder.Connect(dynamics.get_output_port(), outputs.get_input_port())
        for i, name in enumerate(("pose", "velocity", "acceleration")):
            builder.ExportOutput(outputs.get_output_port(i), name)
        builder.BuildInto(self)

    def get_input_port_desired_force(self):
        return self.GetInputPort("desired_force")

    def get_input_port_measured_force(self):
        return self.GetInputPort("measured_force")


class ForceDeadband(LeafSystem):
    """A deadband with hysteresis on the admittance's force error (ours, beyond the chapter).

    The error that reaches the admittance, e' (per selected axis), moves only
    once the measured error e = f_r - f has moved `width` away from it:
    e'_k = clip(e'_(k-1), e_k - width, e_k + width), a play (backlash) of
    half-width `width`, which starts at 0. At rest a sensor offset under the
    width moves nothing; beyond it e' follows e less the width, continuously
    (no bump at the band's edge); in contact the force may rest up to
    `width` off its reference. Placed between the measured force and the
    admittance: its output is f' = f_r - e', the force the admittance sees.

    .. pydrake_system::

        name: ForceDeadband
        input_ports:
        - desired_force
        - measured_force
        output_ports:
        - measured_force

    Args:
        num_axes: m, the size of the task vectors.
        width: [N] the band's half-width, > 0.
        selection: m booleans, the axes it acts on (default: all).
        period: [s] of the update (the plant's step).
    """

    def __init__(self, num_axes: int, width: float, *, selection=None, period: float = 1e-3):
        super().__init__()
        m = _check_num_axes(num_axes)
        self.width = float(check_positive("width", width, 1)[0])
        self.period = float(check_positive("period", period, 1)[0])
        self.selection = (
            np.ones(m, bool) if selection is None else np.asarray(selection, bool).reshape(-1)
        )
        if self.selection.shape != (m,):
            raise InputError(f"selection must have {m} booleans, got {self.selection.size}")
        self._desired = self.DeclareVectorInputPort("desired_force", m)
        self._measured = self.DeclareVectorInputPort("measured_force", m)
        self._state = self.DeclareDiscreteState(m)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, weak_callback(self._Update))
        self._output = self.DeclareVectorOutputPort(
            "measured_force",
            m,
            weak_callback(self._CalcMeasured),
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket()},
        )

    def get_input_port_desired_force(self):
        return self._desired

    def get_input_port_measured_force(self):
        return self._measured

    def get_output_port(self):
        return self._output

    def _played(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(f_r, e') at `context`: the played error of the selected axes."""
        desired = self._desired.Eval(context)
        error = desired - self._measured.Eval(context)
        held = context.get_discrete_state(self._state).get_value()
        played = np.clip(held, error - self.width, error + self.width)
        return desired, np.where(self.selection, played, error)

    def _Update(self, context, state):
        state.set_value(self._state, self._played(context)[1])

    def _CalcMeasured(self, context, output):
        desired, played = self._played(context)
        output.SetFromVector(desired - played)


def _check_num_axes(num_axes) -> int:
    m = int(num_axes)
    if m < 1 or m != num_axes:
        raise InputError(f"num_axes must be a whole number >= 1, got {num_axes}")
    return m


def _mass_damper_step_gains(rate: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns g1 = (1 - e^(-r h)) / r and g2 = (h - g1) / r per axis (r = F_c / B_c).

    Over one period with the force error held, the mass-damper moves from
    (x, v) to (x + h v + g2 a0, v + g1 a0), a0 its acceleration at the start.
    The limits h and h^2 / 2 are used where r h is tiny (F_c = 0 included).
    """
    rh = rate * h
    small = rh < 1e-6
    safe = np.where(small, 1.0, rate)
    g1 = np.where(small, h * (1.0 - rh / 2.0), -np.expm1(-rh) / safe)
    g2 = np.where(small, h * h * (0.5 - rh / 6.0), (h - g1) / safe)
    return g1, g2


class ParallelComposition(ReferenceOutputs, Diagram):
    """Sums the pose references and the force-control references, eq. 7.50.

    ``x_r = x_d + x_c``, ``x'_r = x'_d + x'_c``, ``x''_r = x''_d + x''_c``
    (three Drake ``Adder`` systems).

    .. pydrake_system::

        name: ParallelComposition
        input_ports:
        - desired_pose
        - desired_velocity
        - desired_acceleration
        - force_pose
        - force_velocity
        - force_acceleration
        output_ports:
        - pose
        - velocity
        - acceleration

    Args:
        num_axes: m, the size of every vector.
    """

    _QUANTITIES = ("pose", "velocity", "acceleration")

    def __init__(self, num_axes: int):
        super().__init__()
        m = _check_num_axes(num_axes)
        self.num_axes = m
        builder = DiagramBuilder()
        adders = [builder.AddNamedSystem(f"{q}_sum", Adder(2, m)) for q in self._QUANTITIES]
        for source, index in (("desired", 0), ("force", 1)):
            for quantity, adder in zip(self._QUANTITIES, adders, strict=True):
                builder.ExportInput(adder.get_input_port(index), f"{source}_{quantity}")
        for quantity, adder in zip(self._QUANTITIES, adders, strict=True):
            builder.ExportOutput(adder.get_output_port(), quantity)
        builder.BuildInto(self)

    def get_input_port_desired_pose(self):
        return self.GetInputPort("desired_pose")

    def get_input_port_desired_velocity(self):
        return self.GetInputPort("desired_velocity")

    def get_input_port_desired_acceleration(self):
        return self.GetInputPort("desired_acceleration")

    def get_input_port_force_pose(self):
        return self.GetInputPort("force_pose")

    def get_input_port_force_velocity(self):
        return self.GetInputPort("force_velocity")

    def get_input_port_force_acceleration(self):
        return self.GetInputPort("force_acceleration")
