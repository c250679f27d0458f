"""The closed loop of a scenario, linearized around an operating point.

A scenario's diagram is a discrete system: every state (the plant's [q; v],
the wrist sensor's held reading, the admittance, a sample-and-hold) advances
once per control period. `linearize` takes the state the simulation reaches
at a time T and computes the Jacobian A of the one-period step map
z(T + P) = Phi(z(T)) over the full numeric state z, by central differences,
each column advanced by the Simulator itself. ``Linearize`` does not apply
directly: the laws are Python systems without AutoDiff.

The eigenvalues of A tell the loop's fate near T: the spectral radius (the
largest |z|) below 1 means the perturbations decay, at or above 1 they
grow; a real eigenvalue near -1 is period-2 chatter (an oscillation at the
Nyquist frequency 1 / (2 P)). Beside them stand the chapter's predictions:
inverse dynamics makes every axis follow e'' + Kd e' + Kp e = 0
(7.19, 7.40), sampled as z = exp(s P); the admittance (7.48) has the pole
-F_c / B_c, and pressed on a wall of stiffness k_e, B_c s^2 + F_c s + k_e.
Each mode names the states it lives in, in words (`Linearization.state_labels`:
"joint 2 speed", "admittance offset along n"); each prediction stands beside
the computed eigenvalues assigned to it one to one (`assign_nearest`), a
repeated root once with its multiplicity.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import Context, Diagram

from drake_control.analysis.predictions import (
    Prediction,
    contact_stiffness,
    force_bandwidth,
    predictions,
    surface_following,
)
from drake_control.errors import InputError
from drake_control.scenarios.builder import Scenario, build_scenario
from drake_control.scenarios.config import ScenarioConfig, control_period

EPSILON = 1e-5
"""Relative perturbation of each state for the central differences: large
enough that SAP's convergence tolerance does not show in the differences (at
1e-8 it does, in contact: the means of clusters of near-repeated eigenvalues
move by 1.3e-4), small enough for the linear regime (against 1e-6 on arm6 in
contact, a lone eigenvalue and a cluster's mean agree to 3.3e-5, a member
of such an ill-conditioned cluster to 2.2e-4)."""


@dataclasses.dataclass(frozen=True)
class Mode:
    """One eigenvalue of the step map and what it means."""

    eigenvalue: complex
    magnitude: float
    frequency_hz: float
    """Oscillation frequency of the equivalent continuous mode [Hz] (the
    Nyquist frequency for a negative real eigenvalue)."""
    damping_ratio: float
    """-Re(s) / |s| of s = log(z) / P; negative for a growing mode."""
    states: tuple[str, ...]
    """The states that dominate the mode (by participation), largest first,
    in words (`Linearization.state_labels`)."""
    null_space: bool = False
    """Whether it is a self-motion of a redundant arm: the joints carry it,
    and their motion lies in the null space of the task Jacobian J."""


@dataclasses.dataclass
class Linearization:
    """The step map's Jacobian at one operating point and its eigenvalues."""

    time: float
    """The operating point: the state the simulation reaches at this time [s]."""
    period: float
    """The step map's period P [s]: the control period."""
    A: np.ndarray
    state_names: list[str]
    """Each state's place in the diagram: "plant elbow_joint_q", "admittance/mass_damper[3]"."""
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    predictions: list[Prediction]
    participation: np.ndarray
    """|v_i w_i| of each state i in each mode (right and left eigenvectors): a
    mode's share in each state, whatever the states' units."""
    contact_stiffness: float | None = None
    """k_e, the contact's elastic stiffness along the wall's normal [N/m]."""
    held_states: list[str] = dataclasses.field(default_factory=list)
    """States the loop does not drive: held constants, references (left out
    of the eigenvalues; `_moving_states`)."""
    chatter_amplitude: np.ndarray | None = None
    """Where the simulation at `time` alternates every period (a period-2
    orbit), half the difference of its two states; the linearization is
    then made at the orbit's centre, the loop's (unstable) fixed point."""
    null_space: np.ndarray | None = None
    """Per eigenvalue, whether its mode is a self-motion (`Mode.null_space`);
    None where the arm is not redundant."""
    admittance: tuple[float, float] | None = None
    """(B_c, F_c) of the admittance's normal axis, in force scenarios."""
    state_labels: list[str] = dataclasses.field(default_factory=list)
    """Each state in words: "joint 2 angle", "sensor force x (1 step back)",
    "admittance offset along n", "held torque joint 3" (empty: the names)."""

    def label(self, state: int) -> str:
        """The state's label, or its name where there is none."""
        return self.state_labels[state] if self.state_labels else self.state_names[state]

    @property
    def force_bandwidth_hz(self) -> float | None:
        """[Hz] The force loop's bandwidth on the surface (7.48 with k_e:
        `drake_control.analysis.predictions.force_bandwidth`), in force scenarios."""
        if self.admittance is None or not self.contact_stiffness:
            return None
        return force_bandwidth(*self.admittance, self.contact_stiffness)

    def surface_following(self, frequency: float) -> complex | None:
        """[N/m] The force error per displacement of a face moving at
        `frequency` [Hz] (`drake_control.analysis.predictions.surface_following`)."""
        if self.admittance is None or not self.contact_stiffness:
            return None
        return surface_following(*self.admittance, self.contact_stiffness, frequency)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    def modes(self, count: int | None = None, states_per_mode: int = 2) -> list[Mode]:
        """Returns the modes, largest |z| first (one per conjugate pair)."""
        order = np.argsort(-np.abs(self.eigenvalues), kind="stable")
        modes = []
        for i in order:
            z = self.eigenvalues[i]
            if z.imag < -1e-12:
                continue  # its conjugate stands for the pair
            dominant = np.argsort(-self.participation[:, i], kind="stable")[:states_per_mode]
            frequency, damping = continuous_mode(z, self.period)
            modes.append(
                Mode(
                    eigenvalue=complex(z),
                    magnitude=float(abs(z)),
                    frequency_hz=frequency,
                    damping_ratio=damping,
                    states=tuple(self.label(j) for j in dominant),
                    null_space=bool(self.null_space is not None and self.null_space[i]),
                )
            )
        return modes if count is None else modes[:count]

    def nearest(self, z: complex) -> complex:
        """Returns the computed eigenvalue nearest to `z`."""
        return complex(self.eigenvalues[np.argmin(np.abs(self.eigenvalues - z))])


def assign_nearest(targets, candidates) -> np.ndarray:
    """Pairs each of `targets` with a distinct one of `candidates` (complex
    numbers: predicted and computed eigenvalues, or two runs' eigenvalues).

    Globally greedy: the closest pair of all first, both then out, then the
    closest of what is left, and so on. Pairing the targets in their order,
    each with the nearest candidate still free, gives an early target the
    candidate that a later one sits on (of two near-equal eigenvalues); each
    with its nearest, free or not, gives a repeated root one eigenvalue twice.

    Returns:
        Per target, the index of its candidate; -1 where none is left (more
        targets than candidates).
    """
    targets = np.asarray(targets, complex).reshape(-1)
    candidates = np.asarray(candidates, complex).reshape(-1)
    out = np.full(targets.size, -1)
    taken = np.zeros(candidates.size, bool)
    left = min(targets.size, candidates.size)
    distance = np.abs(targets[:, None] - candidates[None, :])
    for flat in np.argsort(distance, axis=None, kind="stable"):
        t, c = divmod(int(flat), candidates.size)
        if out[t] < 0 and not taken[c]:
            out[t], taken[c] = c, True
            left -= 1
            if not left:
                break
    return out


def continuous_mode(z: complex, period: float) -> tuple[float, float]:
    """Returns (frequency [Hz], damping ratio) of s = log(z) / P; z = 0 is
    an infinitely fast decay (0 Hz, damping 1)."""
    if z == 0:
        return 0.0, 1.0
    s = np.log(complex(z)) / period
    frequency = abs(s.imag) / (2 * math.pi)
    magnitude = abs(s)
    return frequency, (-s.real / magnitude if magnitude > 0 else 1.0)


class _NumericState:
    """Reads and writes the full numeric state of a diagram's context, with
    names (`names`: where each state is) and labels (`labels`: what it is)."""

    def __init__(self, scenario: Scenario, context: Context):
        diagram = scenario.diagram
        self._groups = context.num_discrete_state_groups()
        self._continuous = context.num_continuous_states()
        if context.num_abstract_states() and not _only_loggers_are_abstract(scenario, context):
            raise InputError(
                "the closed loop has abstract state beyond the loggers' logs; it cannot "
                "be linearized over numeric state alone"
            )
        discrete, continuous, labels, continuous_labels = [], [], [], []
        words = _StateWords(scenario)
        for path, system in _leaf_systems(diagram):
            sub = system.GetMyContextFromRoot(context)
            if system is scenario.plant:
                plant_names = scenario.plant.GetStateNames(add_model_instance_prefix=False)
                discrete += [f"plant {name}" for name in plant_names]
                labels += words.plant()
                continue
            groups = sub.num_discrete_state_groups()
            for g in range(groups):
                label = path if groups == 1 else f"{path}[{g}]"
                size = sub.get_discrete_state(g).size()
                discrete += [f"{label}[{i}]" for i in range(size)]
                labels += [words.of(path, i, size) or f"{label}[{i}]" for i in range(size)]
            count = sub.num_continuous_states()
            continuous += [f"{path} xc[{i}]" for i in range(count)]
            continuous_labels += [
                words.of(path, i, count) or f"{path} xc[{i}]" for i in range(count)
            ]
        names = discrete + continuous
        self.names = names
        self.labels = labels + continuous_labels
        if len(names) != self.get(context).size:
            raise AssertionError("state names do not match the state's size")

    def get(self, context: Context) -> np.ndarray:
        parts = [context.get_discrete_state(g).CopyToVector() for g in range(self._groups)]
        if self._continuous:
            parts.append(context.get_continuous_state_vector().CopyToVector())
        return np.concatenate(parts) if parts else np.zeros(0)

    def set(self, context: Context, z: np.ndarray):
        start = 0
        for g in range(self._groups):
            group = context.get_mutable_discrete_state(g)
            group.SetFromVector(z[start : start + group.size()])
            start += group.size()
        if self._continuous:
            context.SetContinuousState(z[start:])


_SENSOR_CHANNELS = ("torque x", "torque y", "torque z", "force x", "force y", "force z")
"""The wrist sensor's reading: [torque; force] in its frame."""
_APPROACH_KINDS = ("offset", "speed", "acceleration", "force reference")
"""The approach's state: four task vectors (`drake_control.controllers.approach`) ..."""
_APPROACH_MODE = ("in contact", "ramp start time", "ramp start force", "release time")
"""... then its mode, these first."""


class _StateWords:
    """The states in a user's terms: "joint 2 speed", "sensor force x (1 step
    back)", "admittance offset along n" (`Linearization.state_labels`); None
    for a state it does not know (which keeps its name)."""

    def __init__(self, scenario: Scenario):
        self._scenario = scenario
        task = scenario.task
        surface = scenario.surface
        default = surface is None or np.allclose(surface, np.eye(3))
        first = next((i for i, a in enumerate(task.axes) if a in ("x", "y", "z")), None)
        self._axes = [
            "along n" if i == first else (a if default or a not in "xyz" else f"{a}_S")
            for i, a in enumerate(task.axes)
        ]

    def plant(self) -> list[str]:
        """The plant's states: the robot's joints (numbered from 1), the wall."""
        plant, robot = self._scenario.plant, self._scenario.robot_instance
        names = plant.GetStateNames(add_model_instance_prefix=False)
        q_robot = plant.GetPositionNames(robot, add_model_instance_prefix=False)
        v_robot = plant.GetVelocityNames(robot, add_model_instance_prefix=False)
        out = []
        for name in names:
            if name in q_robot:
                out.append(f"joint {q_robot.index(name) + 1} angle")
            elif name in v_robot:
                out.append(f"joint {v_robot.index(name) + 1} speed")
            elif name.startswith("wall_motion"):
                out.append("wall position" if name.endswith("_x") else "wall speed")
            else:
                out.append(f"plant {name}")
        return out

    def of(self, path: str, index: int, size: int) -> str | None:
        """A state of the leaf system at `path`, of `size` states."""
        m = len(self._axes)
        if path.endswith("wrist_sensor/hold"):
            lag = index // 6
            back = f" ({lag} step{'s' if lag > 1 else ''} back)" if lag else ""
            return f"sensor {_SENSOR_CHANNELS[index % 6]}{back}"
        if path.endswith("wrist_sensor/tare") and size == 6:
            return f"sensor tare {_SENSOR_CHANNELS[index]}"
        if path.endswith("admittance/mass_damper") and size == 2 * m:
            kind = "offset" if index < m else "speed"
            return f"admittance {kind} {self._axes[index % m]}"
        if path.endswith("approach/approach") and size > 4 * m:
            if index < 4 * m:
                return f"approach {_APPROACH_KINDS[index // m]} {self._axes[index % m]}"
            k = index - 4 * m
            return f"approach {_APPROACH_MODE[k] if k < len(_APPROACH_MODE) else f'mode {k}'}"
        if path.endswith("force_deadband") and size == m:
            return f"deadband {self._axes[index]}"
        if path.rsplit("/", 1)[-1] == "dac":
            return f"held torque joint {index + 1}"
        return None


def _leaf_systems(diagram, prefix: str = ""):
    """Yields (path, system) of every leaf system of `diagram`, depth first: the
    order of a Diagram's state vectors."""
    for system in diagram.GetSystems():
        path = f"{prefix}{system.get_name()}"
        if isinstance(system, Diagram):
            yield from _leaf_systems(system, f"{path}/")
        else:
            yield path, system


def _only_loggers_are_abstract(scenario: Scenario, context: Context) -> bool:
    loggers = {id(logger) for logger in scenario.loggers.values()}
    for system in scenario.diagram.GetSystems():
        if system.GetMyContextFromRoot(context).num_abstract_states() and id(system) not in loggers:
            return False
    return True


def operating_point(scenario: Scenario, at: float) -> Simulator:
    """Returns a Simulator of `scenario` advanced from its start to time `at`."""
    simulator = Simulator(scenario.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(at)
    return simulator


def linearize(
    config_or_scenario: ScenarioConfig | Scenario,
    at: float | None = None,
    *,
    epsilon: float = EPSILON,
) -> Linearization:
    """Linearizes the closed loop of a scenario at the state it reaches at `at`.

    Args:
        config_or_scenario: a ScenarioConfig or a built Scenario.
        at: the operating point [s] (default: the scenario's duration, a
            settled time for the shipped scenarios), rounded to a whole
            number of control periods.
        epsilon: relative perturbation of each state (central differences).

    Returns:
        The Linearization: the one-period Jacobian, its eigenvalues and
        modes, the chapter's predicted eigenvalues.
    """
    scenario = (
        config_or_scenario
        if isinstance(config_or_scenario, Scenario)
        else build_scenario(config_or_scenario)
    )
    config = scenario.config
    period = control_period(config)
    at = config.duration if at is None else at
    if not (math.isfinite(at) and at >= 0):
        raise InputError(f"the operating time must be a time >= 0 s, got {at}")
    at = round(at / period) * period

    step, jacobian, state, base = _step_map(scenario, at, period, epsilon)
    z = state.get(base)
    A = jacobian(z)
    orbit = _period_two_amplitude(z, step)
    if orbit is not None:
        z, A = _fixed_point(z, step(z), step, jacobian, A, state.names)
    moving = _moving_states(A, state.names)
    eigenvalues, vectors = np.linalg.eig(A[np.ix_(moving, moving)])
    eigenvectors = np.zeros((z.size, eigenvalues.size), complex)
    eigenvectors[moving] = vectors
    participation = np.zeros(eigenvectors.shape)
    participation[moving] = _participation(A[np.ix_(moving, moving)], eigenvalues, vectors)
    state.set(base, z)
    stiffness = contact_stiffness(scenario, base) if scenario.sensor is not None else None
    null_space = _null_space_modes(scenario, state.labels, z, eigenvectors, participation)
    return Linearization(
        time=at,
        period=period,
        A=A,
        state_names=state.names,
        eigenvalues=eigenvalues,
        eigenvectors=eigenvectors,
        participation=participation,
        predictions=predictions(scenario, period, stiffness),
        contact_stiffness=stiffness,
        held_states=[state.names[i] for i in range(z.size) if i not in set(moving)],
        chatter_amplitude=orbit,
        null_space=null_space,
        admittance=_admittance(scenario),
        state_labels=state.labels,
    )


def _admittance(scenario: Scenario) -> tuple[float, float] | None:
    """(B_c, F_c) of the admittance's normal axis, or None without one."""
    admittance = scenario.admittance
    if admittance is None:
        return None
    normal = int(np.flatnonzero(admittance.selection)[0])
    return float(admittance.mass[normal]), float(admittance.damping[normal])


NULL_SPACE_TOLERANCE = 0.05
"""A mode is a self-motion where |J dq| <= this share of |J|_2 |dq| for its
joint displacement dq (and likewise its joint velocity)."""


def _null_space_modes(
    scenario: Scenario, labels: list[str], z: np.ndarray, vectors: np.ndarray, participation
) -> np.ndarray | None:
    """Per eigenvalue, whether the mode lives in the arm's joints (half its
    participation or more) and moves them in the null space of the task
    Jacobian at the operating point; None for an arm with n = m."""
    task = scenario.task
    n = task.model.num_positions()
    if n <= task.num_axes:
        return None
    q_rows = [labels.index(f"joint {k} angle") for k in range(1, n + 1)]
    v_rows = [labels.index(f"joint {k} speed") for k in range(1, n + 1)]
    J = task.pose_and_jacobian(z[q_rows])[1]
    scale = np.linalg.norm(J, 2)
    out = np.zeros(vectors.shape[1], bool)
    for k in range(vectors.shape[1]):
        if participation[q_rows + v_rows, k].sum() < 0.5:
            continue
        out[k] = all(
            np.linalg.norm(J @ part) <= NULL_SPACE_TOLERANCE * scale * np.linalg.norm(part)
            for part in (vectors[q_rows, k], vectors[v_rows, k])
            if np.linalg.norm(part) > 0
        )
    return out


def _step_map(scenario: Scenario, at: float, period: float, epsilon: float):
    """The one-period step map z(at + P) = step(z(at)) over the numeric state,
    advanced by the Simulator from the state the run reaches at `at`; its
    central-difference Jacobian; the state's reader and the base context."""
    simulator = operating_point(scenario, at)
    base = simulator.get_context().Clone()
    for logger in scenario.loggers.values():
        logger.FindMutableLog(base).Clear()
    state = _NumericState(scenario, base)
    context = simulator.get_mutable_context()
    no_initialization = InitializeParams(suppress_initialization_events=True)

    def step(z: np.ndarray) -> np.ndarray:
        context.SetTimeStateAndParametersFrom(base)
        state.set(context, z)
        simulator.Initialize(no_initialization)
        simulator.AdvanceTo(at + period)
        return state.get(context)

    def jacobian(z: np.ndarray) -> np.ndarray:
        A = np.empty((z.size, z.size))
        for i in range(z.size):
            delta = epsilon * max(1.0, abs(z[i]))
            plus, minus = z.copy(), z.copy()
            plus[i] += delta
            minus[i] -= delta
            A[:, i] = (step(plus) - step(minus)) / (2 * delta)
        return A

    return step, jacobian, state, base


def _period_two_amplitude(z0: np.ndarray, step) -> np.ndarray | None:
    """Returns the half-difference of the two states of a period-2 orbit through
    `z0`, or None if the state does not alternate (a state that returns after
    two periods much closer than it moves in one)."""
    z1 = step(z0)
    z2 = step(z1)
    moved = np.abs(z1 - z0)
    if moved.max() < 1e-6 or np.abs(z2 - z0).max() > 0.1 * moved.max():
        return None
    return (z1 - z0) / 2


def _fixed_point(z0, z1, step, jacobian, A, names, iterations: int = 4):
    """Returns the fixed point z = step(z) at the centre of the period-2 orbit
    through z0 and z1 (Newton's method from its midpoint, over the moving
    states), and the Jacobian there. The one-period Jacobian at a point of
    the orbit says nothing of the fixed point's stability; at the centre it
    does."""
    z = (z0 + z1) / 2
    for _ in range(iterations):
        A = jacobian(z)
        moving = _moving_states(A, names)
        residual = step(z) - z
        M = A[np.ix_(moving, moving)] - np.eye(len(moving))
        z[moving] -= np.linalg.lstsq(M, residual[moving], rcond=None)[0]
    return z, jacobian(z)


def _participation(A: np.ndarray, eigenvalues: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Returns |v_i w_i| / |w . v| per state i and mode: the share of each mode in
    each state, from its right (v) and left (w) eigenvectors, whatever the
    states' units. Left eigenvectors come from A^T, paired by eigenvalue
    (`assign_nearest`; a
    delay line's defective eigenvalue 0 has no basis of right eigenvectors,
    so inverting them would not do)."""
    left_values, left = np.linalg.eig(A.T)
    out = np.zeros(right.shape)
    for k, j in enumerate(assign_nearest(eigenvalues, left_values)):
        w, v = left[:, j], right[:, k]
        scale = abs(w @ v)
        out[:, k] = np.abs(w * v) / scale if scale > 1e-12 else np.abs(v) / np.abs(v).sum()
    return out


def _moving_states(A: np.ndarray, names: list[str], tolerance: float = 1e-12) -> list[int]:
    """Returns the loop's states: the plant's, and every state that depends
    on them through A (directly or through others).

    The rest the loop does not drive: a tare, an axis the admittance does
    not control, the approach's reference at rest in contact. A is block
    triangular in that split (no loop state enters their rows), so their
    eigenvalues (1 for a held value) say nothing of the loop; the loop's
    eigenvalues are those of A over its own states.
    """
    loop = {i for i, name in enumerate(names) if name.startswith("plant ")}
    depends = np.abs(A) > tolerance
    grown = True
    while grown:
        driven = set(np.flatnonzero(depends[:, sorted(loop)].any(axis=1)).tolist()) - loop
        loop |= driven
        grown = bool(driven)
    return sorted(loop)


def format_report(linearization: Linearization, modes: int = 8) -> str:
    """Returns the analysis as text: the operating point, the spectral
    radius, the dominant modes (their frequency, damping ratio and states in
    words) and the chapter's predictions, each beside the computed
    eigenvalues assigned to it one to one (a repeated root once, "x2")."""
    lin = linearization
    lines = [
        f"operating point: t = {lin.time:.4g} s, step map period {1e3 * lin.period:g} ms, "
        f"{lin.A.shape[0]} states ({len(lin.held_states)} that the loop does not drive, left out)",
        f"spectral radius: {lin.spectral_radius:.6f}",
    ]
    if lin.chatter_amplitude is not None:
        worst = int(np.argmax(np.abs(lin.chatter_amplitude)))
        lines.append(
            f"the simulation alternates every period there ({lin.label(worst)} by "
            f"+-{abs(lin.chatter_amplitude[worst]):.3g}): linearized at the orbit's centre"
        )
    if lin.contact_stiffness is not None:
        lines.append(f"contact stiffness: {lin.contact_stiffness:.4g} N/m")
    if lin.force_bandwidth_hz is not None:
        error = abs(lin.surface_following(1.0)) * 1e-3
        lines.append(
            f"force loop on the surface (7.48 with k_e): bandwidth {lin.force_bandwidth_hz:.3g} Hz;"
            f" a face moving +-1 mm along its normal at 1 Hz leaves a force error of "
            f"+-{error:.3g} N"
        )
    lines.append(f"dominant modes (of {len(lin.modes())}):")
    lines.append("      |z|   eigenvalue               f [Hz]   damping  states")
    for mode in lin.modes(modes):
        z = mode.eigenvalue
        kind = "null space (self-motion): " if mode.null_space else ""
        lines.append(
            f"  {mode.magnitude:8.6f}   {z.real:+.6f}{z.imag:+.6f}j   {mode.frequency_hz:7.2f}"
            f"   {mode.damping_ratio:+7.3f}  {kind}{', '.join(mode.states)}"
        )
    if lin.null_space is not None:
        count = len([mode for mode in lin.modes() if mode.null_space])
        lines.append(f"null-space (self-motion) modes: {count} of {len(lin.modes())}")
    if lin.predictions:
        lines += _prediction_lines(lin)
    return "\n".join(lines)


def _prediction_lines(lin: Linearization) -> list[str]:
    """The chapter's predictions, a repeated root once ("x2"), each beside
    the computed eigenvalues assigned to it one to one (`assign_nearest`;
    axes of one equation share theirs in no particular order)."""
    pair = assign_nearest([p.eigenvalue for p in lin.predictions], lin.eigenvalues)
    lines = [
        "the chapter's predictions (z = exp(s P)) and the computed eigenvalues assigned one to one:"
    ]
    runs = itertools.groupby(enumerate(lin.predictions), lambda item: item[1])
    for prediction, run in runs:
        computed = [lin.eigenvalues[pair[k]] for k, _ in run if pair[k] >= 0]
        z, count = prediction.eigenvalue, prediction.multiplicity
        times = f"x{count}" if count > 1 else ""
        found = ", ".join(f"{c.real:+.6f}{c.imag:+.6f}j" for c in computed) or "none left"
        lines.append(
            f"  {z.real:+.6f}{z.imag:+.6f}j {times:>3}  computed {found}  ({prediction.source})"
        )
    return lines
