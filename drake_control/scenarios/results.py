"""What a run leaves: the logged signals as arrays, and metrics computed from them."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Context

from drake_control.kinematics.task_space import ANGLE_AXES, wrap_angle
from drake_control.scenarios.config import control_period
from drake_control.scenarios.registry import SCENARIOS

FORCE_TOLERANCE = 0.05
"""Relative band around the force reference that counts as reached."""
STEADY_WINDOW = 0.5
"""Length [s] of the end window over which steady values are averaged."""
CHATTER_TOLERANCE = 0.01
"""[N m] An actuation alternation (period-2 amplitude) above this is chatter."""


METRICS: dict[str, str] = {
    "unreachable_reference_samples": "reference poses with no IK solution (q_desired NaN there)",
    "rms_joint_error_rad": "rms over the run of the norm of q_desired - q [rad]",
    "max_joint_error_rad": "largest norm of q_desired - q [rad]",
    "rms_position_error_mm": "rms of the norm of the tool tip's position error p_desired - p [mm]",
    "max_position_error_mm": "largest position error [mm]",
    "rms_orientation_error_deg": "rms of the angle error of phi, theta, psi [deg]",
    "max_orientation_error_deg": "largest angle error [deg]",
    "max_abs_actuation": "largest joint torque the plant applied [N m]",
    "saturation_fraction": "fraction of samples with a torque at its effort limit",
    "actuation_step_rms_Nm": "largest rms step-to-step change of a torque, last 0.5 s [N m]",
    "actuation_chatter_Nm": "largest period-2 alternation of a torque, last 0.5 s [N m]",
    "chatter_joint": "the joint (numbered from 1, as everywhere) of that alternation",
    "chatter_frequency_Hz": "where that joint's step-to-step power lies [Hz]",
    "steady_contact_force_N": "mean contact force on the wall along its normal, last 0.5 s [N]",
    "max_contact_force_N": "largest contact force magnitude on the wall [N]",
    "contact_fraction": "fraction of samples with the tool on the wall",
    "force_reference_N": "the commanded force along the wall's normal [N]",
    "force_ripple_std_N": "std of the contact force along the normal, last 0.5 s [N]",
    "force_ripple_p2p_N": "peak-to-peak of the contact force along the normal, last 0.5 s [N]",
    "force_chatter_N": "period-2 alternation of the contact force, last 0.5 s [N]",
    "steady_measured_force_N": "mean wrist-sensor force along the normal, last 0.5 s [N]",
    "steady_force_error_N": "steady contact force minus the reference [N]",
    "force_reached": "1 if the steady contact force is within 5 % of the reference",
    "rms_tangential_error_mm": "rms of the norm of x_d - x along the wall's face (y_S, z_S) [mm]",
    "max_tangential_error_mm": "largest tangential error [mm]",
    "time_to_contact_s": "time of the first contact with the wall [s] (inf: none)",
    "impact_peak_force_N": "largest normal contact force of the first contact's transient [N]",
    "force_settling_time_s": "from first contact until the normal force stays within 2 % of "
    "the reference for 0.2 s [s] (inf: it does not)",
    "wall_time_s": "wall-clock time of the simulation [s]",
    "real_time_factor": "simulated seconds per wall-clock second",
}
"""Every metric a Result can carry, with its meaning and unit (the CLI's help
and the README list these)."""


@dataclasses.dataclass
class Result:
    """The signals of one run, one row per logged sample, and its metrics.

    ``x`` and ``x_desired`` use the scenario's task axes (also in joint
    scenarios, where x_desired = k(q_desired)). In task and force scenarios
    ``q_desired`` is the inverse kinematics of ``x_desired`` (the chapter's
    Fig. 7.1), NaN where that pose has no solution (counted in
    ``metrics["unreachable_reference_samples"]``). Forces are zero where a
    scenario has no force loop. ``actuation`` is what the plant applied,
    after its effort limits, over the step that ended at ``t`` (the plant's
    sampled output: zeros in row 0, before the first step); likewise the
    wrist sensor's reading is one step old.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_desired: np.ndarray
    x: np.ndarray
    x_desired: np.ndarray
    force_measured: np.ndarray
    force_desired: np.ndarray
    force_contact: np.ndarray
    actuation: np.ndarray
    metrics: dict[str, float]
    axes: tuple[str, ...] = ()
    x_trajectory: np.ndarray | None = None
    """In force scenarios, the pose trajectory x_d (before 7.50's x_c is added)."""
    family: str = ""
    """"joint", "task" or "force": the section of the chapter the law belongs to."""
    effort_limits: np.ndarray | None = None
    """The plant's effort limit of each actuator [N m] (n,), for the saturation metric."""
    control_period: float = 0.0
    """The controller's sampling period [s] (the plant's step when it runs every step)."""
    force_reference: float = 0.0
    """The commanded contact force [N] along the wall's normal, in force scenarios."""
    surface: np.ndarray | None = None
    """R_WS (3 x 3), the surface frame: its x is the wall's normal n, its y
    and z lie along the face (`drake_control.robots.wall.surface_frame`)."""
    ramp_time: float = 0.0
    """[s] of the force reference's rise after contact (the first contact's transient)."""
    live: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    """The live inputs as applied, one column (T,) each, by CSV name
    ``live_<key> [unit]`` (`drake_control.scenarios.live`); empty without."""

    @property
    def normal(self) -> np.ndarray:
        """n (3,), the wall's unit normal (+x where no surface frame is known)."""
        return np.array([1.0, 0.0, 0.0]) if self.surface is None else self.surface[:, 0]

    @property
    def force_normal(self) -> np.ndarray:
        """The contact force on the wall along its normal n (T,) [N]."""
        return self.force_contact @ self.normal

    def along_normal(self, task_vectors: np.ndarray) -> np.ndarray:
        """The component along n of task-space vectors (T, m) (a task force, a
        pose difference): their position rows' world components dotted with n."""
        rows = [i for i, a in enumerate(self.axes) if a in ("x", "y", "z")]
        n = self.normal[["xyz".index(self.axes[i]) for i in rows]]
        return np.asarray(task_vectors)[:, rows] @ n

    def tangential(self, task_vectors: np.ndarray) -> np.ndarray:
        """The part along the face (surface frame y, z) of task-space position
        vectors (T, m), in world coordinates (T, 3)."""
        rows = [i for i, a in enumerate(self.axes) if a in ("x", "y", "z")]
        world = np.zeros((len(task_vectors), 3))
        world[:, ["xyz".index(self.axes[i]) for i in rows]] = np.asarray(task_vectors)[:, rows]
        return world - np.outer(world @ self.normal, self.normal)

    def surface_signals(self) -> dict[str, np.ndarray]:
        """The force scenarios' signals in the surface frame S (x_S = n): the
        contact, measured and desired forces along n (T, 1) and, where a pose
        trajectory x_d is logged, x_d - x along the face, on its `face_axes`
        (y_S, z_S where the task spans them) [m]."""
        out = {
            "force_contact_normal": self.force_normal[:, None],
            "force_measured_normal": self.along_normal(self.force_measured)[:, None],
            "force_desired_normal": self.along_normal(self.force_desired)[:, None],
        }
        if self.x_trajectory is not None:
            R_WS = np.eye(3) if self.surface is None else self.surface
            error = self.tangential(self.x_trajectory - self.x) @ R_WS
            out["tangential_error"] = error[:, ["xyz".index(a) for a in self.face_axes]]
        return out

    @property
    def face_axes(self) -> list[str]:
        """The surface frame's axes along the face ("y", "z": y_S, z_S) that the
        task's position axes span (a planar task spans one)."""
        R_WS = np.eye(3) if self.surface is None else self.surface
        world = ["xyz".index(a) for a in self.axes if a in ("x", "y", "z")]
        outside = [k for k in range(3) if k not in world]
        return [a for k, a in ((1, "y"), (2, "z")) if np.allclose(R_WS[outside, k], 0.0)]

    def signals(self) -> dict[str, np.ndarray]:
        """Returns every (T, k) signal by name, time first, for CSV and plots."""
        out = {"t": self.t}
        names = {
            "q": self.q,
            "v": self.v,
            "q_desired": self.q_desired,
            "x": self.x,
            "x_desired": self.x_desired,
            "force_measured": self.force_measured,
            "force_desired": self.force_desired,
            "force_contact": self.force_contact,
            "actuation": self.actuation,
        }
        out.update(names)
        if self.family == "force":
            out.update(self.surface_signals())
        out.update({column: values[:, None] for column, values in self.live.items()})
        return out


def _log(scenario, name: str, context: Context) -> np.ndarray | None:
    logger = scenario.loggers.get(name)
    if logger is None:
        return None
    return logger.FindLog(context).data().T


def _live_columns(scenario, context: Context) -> dict[str, np.ndarray]:
    """The logged live inputs by CSV column name (empty without live inputs)."""
    values = _log(scenario, "live", context)
    if values is None:
        return {}
    specs = scenario.live.keys.values()
    return {spec.column: values[:, i].copy() for i, spec in enumerate(specs)}


def make_result(scenario, context: Context, wall_time: float) -> Result:
    """Collects the loggers of `scenario` at the end of a run into a Result."""
    task, plant, config = scenario.task, scenario.plant, scenario.config
    n = scenario.q0.size
    m = task.num_axes
    state_log = scenario.loggers["state"].FindLog(context)
    t = state_log.sample_times()
    state = state_log.data().T
    q, v = state[:, :n], state[:, n:]
    T = t.size
    x = task.poses(q)

    desired_state = _log(scenario, "desired_state", context)
    if desired_state is not None:
        q_desired = desired_state[:, :n]
        x_desired = task.poses(q_desired)
    else:
        x_desired = _log(scenario, "desired_pose", context)
        q_desired = task.track_ik(x_desired, scenario.q0)

    zeros = np.zeros((T, m))
    force_measured = _log(scenario, "force_measured", context)
    force_desired = _log(scenario, "force_desired", context)
    result = Result(
        t=t,
        q=q,
        v=v,
        q_desired=q_desired,
        x=x,
        x_desired=x_desired,
        force_measured=zeros.copy() if force_measured is None else force_measured,
        force_desired=zeros.copy() if force_desired is None else force_desired,
        force_contact=_log(scenario, "force_contact", context),
        actuation=_log(scenario, "actuation", context),
        metrics={},
        axes=task.axes,
        x_trajectory=_log(scenario, "trajectory_pose", context),
        family=SCENARIOS[config.controller].family,
        effort_limits=plant.GetEffortUpperLimits()[
            [
                int(plant.get_joint_actuator(a).input_start())
                for a in plant.GetJointActuatorIndices(scenario.robot_instance)
            ]
        ],
        control_period=control_period(config),
        force_reference=config.force_reference,
        surface=scenario.surface,
        ramp_time=config.force.ramp_time,
        live=_live_columns(scenario, context),
    )
    result.metrics = compute_metrics(result)
    result.metrics["wall_time_s"] = wall_time
    result.metrics["real_time_factor"] = t[-1] / wall_time if wall_time > 0 else float("inf")
    return result


def _rms(values: np.ndarray, axis=None):
    if not values.size:
        return 0.0
    return np.sqrt(np.mean(values**2, axis=axis))


def alternation(signal: np.ndarray) -> np.ndarray:
    """Returns, per column of the (T, k) `signal`, rms(second difference) / 4.

    For a period-2 alternation a (-1)^k that is a; an oscillation at
    frequency f counts with the weight sin^2(pi f h), and a smooth signal
    gives about h^2 |s''| (h the sample period): a measure of the power
    near the Nyquist frequency, blind to slow motion.
    """
    if signal.shape[0] < 3:
        return np.zeros(signal.shape[1])
    return _rms(np.diff(signal, n=2, axis=0), axis=0) / 4.0


def dominant_frequency(signal: np.ndarray, period: float) -> float:
    """Returns the frequency [Hz] of the largest spectral peak of the second
    difference of the 1-D `signal` sampled every `period` (the chatter's)."""
    if signal.size < 4:
        return 0.0
    change = np.diff(signal, n=2)
    change = change[change.size % 2 :]  # an even count: the Nyquist frequency is a bin
    spectrum = np.abs(np.fft.rfft(change))
    return float(np.fft.rfftfreq(change.size, period)[np.argmax(spectrum)])


def actuation_metrics(actuation: np.ndarray, period: float) -> dict[str, float]:
    """Returns the step-to-step behaviour of the (T, n) `actuation`, sampled every
    control `period`: the largest rms step-to-step change of a torque, its
    largest period-2 alternation (`alternation`) and, for that joint, the
    frequency where that power lies."""
    step = np.diff(actuation, axis=0)
    chatter = alternation(actuation)
    worst = int(np.argmax(chatter)) if chatter.size else 0
    return {
        "actuation_step_rms_Nm": float(np.max(_rms(step, axis=0))) if step.size else 0.0,
        "actuation_chatter_Nm": float(chatter[worst]) if chatter.size else 0.0,
        "chatter_joint": float(worst + 1),
        "chatter_frequency_Hz": dominant_frequency(actuation[:, worst], period),
    }


def compute_metrics(result: Result) -> dict[str, float]:
    """Returns the metrics of `result` (from the Result alone): errors, torques,
    saturation, step-to-step behaviour, forces."""
    metrics: dict[str, float] = {}
    valid = np.all(np.isfinite(result.q_desired), axis=1)
    metrics["unreachable_reference_samples"] = float(np.count_nonzero(~valid))
    joint_error = np.linalg.norm(result.q_desired[valid] - result.q[valid], axis=1)
    metrics["rms_joint_error_rad"] = float(_rms(joint_error))
    metrics["max_joint_error_rad"] = float(joint_error.max()) if joint_error.size else 0.0

    is_angle = np.array([a in ANGLE_AXES for a in result.axes], bool)
    pose_error = np.subtract(result.x_desired, result.x)
    pose_error[:, is_angle] = wrap_angle(pose_error[:, is_angle])
    position_error = np.linalg.norm(pose_error[:, ~is_angle], axis=1) * 1e3
    metrics["rms_position_error_mm"] = float(_rms(position_error))
    metrics["max_position_error_mm"] = float(position_error.max())
    if is_angle.any():
        angle_error = np.degrees(np.linalg.norm(pose_error[:, is_angle], axis=1))
        metrics["rms_orientation_error_deg"] = float(_rms(angle_error))
        metrics["max_orientation_error_deg"] = float(angle_error.max())

    metrics["max_abs_actuation"] = float(np.abs(result.actuation).max())
    limits = np.inf if result.effort_limits is None else result.effort_limits
    saturated = np.any(np.abs(result.actuation) >= limits * (1 - 1e-9), axis=1)
    metrics["saturation_fraction"] = float(np.mean(saturated))
    # Step-to-step behaviour over the steady window, one sample per control period.
    sample = result.t[1] - result.t[0] if result.t.size > 1 else result.control_period
    stride = max(1, round(result.control_period / sample)) if result.control_period else 1
    steady = result.t >= result.t[-1] - STEADY_WINDOW
    metrics.update(actuation_metrics(result.actuation[steady][::stride], stride * sample))

    if result.family == "force":
        metrics.update(_force_metrics(result, stride))
    elif np.any(result.force_contact):
        metrics.update(_contact_metrics(result))  # a motion law that touched the wall
    return metrics


def _contact_metrics(result: Result) -> dict[str, float]:
    """The contact force on the wall: its steady mean along the normal, its
    largest magnitude, the fraction of samples in contact."""
    steady = result.t >= result.t[-1] - STEADY_WINDOW
    magnitude = np.linalg.norm(result.force_contact, axis=1)
    return {
        "steady_contact_force_N": float(np.mean(result.force_normal[steady])),
        "max_contact_force_N": float(magnitude.max()),
        "contact_fraction": float(np.mean(magnitude > CONTACT_FORCE)),
    }


CONTACT_FORCE = 1e-6
"""[N] A contact force above this is contact."""
IMPACT_WINDOW = 1.0
"""[s] The first contact's transient: from the contact to the end of the
force reference's rise plus this."""
SETTLING_BAND = 0.02
"""The normal force has settled once it stays within this share of the reference ..."""
SETTLING_HOLD = 0.2
"""[s] ... for this long (or to the end of the run): a later disturbance, a
moving face, is not the first contact's."""


def _first_contact_metrics(result: Result) -> dict[str, float]:
    """When the tool first touches the wall, the peak of that transient, and
    how long the force takes to settle within 2 % of the reference."""
    force, t = result.force_normal, result.t
    touching = np.flatnonzero(np.linalg.norm(result.force_contact, axis=1) > CONTACT_FORCE)
    if not touching.size:
        return {
            "time_to_contact_s": np.inf,
            "impact_peak_force_N": 0.0,
            "force_settling_time_s": np.inf,
        }
    first = touching[0]
    transient = (t >= t[first]) & (t <= t[first] + result.ramp_time + IMPACT_WINDOW)
    outside = np.abs(force - result.force_reference) > SETTLING_BAND * abs(result.force_reference)
    # Samples outside the band before each sample, and the end of its hold window.
    before = np.concatenate([[0], np.cumsum(outside)])
    ends = np.searchsorted(t, t + SETTLING_HOLD, side="right")
    stays = (before[ends] - before[:-1] == 0) & (np.arange(t.size) >= first)
    settled = np.flatnonzero(stays)
    return {
        "time_to_contact_s": float(t[first]),
        "impact_peak_force_N": float(force[transient].max()),
        "force_settling_time_s": float(t[settled[0]] - t[first]) if settled.size else np.inf,
    }


def _force_metrics(result: Result, stride: int) -> dict[str, float]:
    steady = result.t >= result.t[-1] - STEADY_WINDOW
    reference = result.force_reference
    contact = result.force_normal
    metrics = _contact_metrics(result)
    mean_contact = metrics["steady_contact_force_N"]
    metrics |= {
        "force_reference_N": reference,
        "force_ripple_std_N": float(np.std(contact[steady])),
        "force_ripple_p2p_N": float(np.ptp(contact[steady])),
        "force_chatter_N": float(alternation(contact[steady][::stride, None])[0]),
        "steady_measured_force_N": float(
            np.mean(result.along_normal(result.force_measured)[steady])
        ),
        "steady_force_error_N": mean_contact - reference,
    }
    reached = abs(mean_contact - reference) <= FORCE_TOLERANCE * max(abs(reference), 1e-9)
    metrics["force_reached"] = float(reached)
    if result.x_trajectory is not None:
        error = np.linalg.norm(result.tangential(result.x_trajectory - result.x), axis=1)
        metrics["rms_tangential_error_mm"] = float(_rms(error)) * 1e3
        metrics["max_tangential_error_mm"] = float(error.max()) * 1e3
    metrics |= _first_contact_metrics(result)
    return metrics
