"""Live inputs: values a person changes while the loop runs (ours, beyond the chapter).

A live input replaces the value of one config key while the simulation
runs: the force reference, the gains, the admittance, the wall, the slide's
speed, and a tare. `live_keys` says which a scenario has, with their units
and ranges. `LiveInputs` reads them every `live.poll_period` from a source
(MeshCat's sliders and buttons, `drake_control.live`; or an `InputSchedule`,
a scripted session or the log of a live one) and holds them in its discrete
state: they reach the diagram through its output ports, never by changing
a system behind the Simulator's back. The same values at the same poll give
the same run, bit for bit: a live session replays from its log.

Between the poll and the loop a change is made bumpless: the gains, the
wall and the slide's speed pass a critically damped second-order filter
that settles over `live.ramp_time` (`smoothing_filter`); the force reference
rises as at contact, minimum jerk over `force.ramp_time`
(`drake_control.controllers.approach`); a tare's zero passes the same
filter as the gains.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from pydrake.symbolic import Variable, cos, sin
from pydrake.symbolic import max as symbolic_max
from pydrake.symbolic import min as symbolic_min
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import (
    AffineSystem,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    SymbolicVectorSystem,
)

from drake_control._systems import weak_callback
from drake_control.errors import InputError
from drake_control.references.trajectories import ReferenceOutputs
from drake_control.robots.wall import RIGID_MOUNT
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.registry import scenario_spec


@dataclasses.dataclass(frozen=True)
class LiveKey:
    """One live input: the config key it overrides, its unit and range."""

    key: str
    unit: str
    low: float
    high: float
    step: float
    default: float
    """The scenario's own value: where the slider starts."""
    label: str = ""
    """Its slider's short name (the key's where empty)."""

    def check(self, value: float, origin: str = "") -> float:
        """`value` as a float; InputError naming the key and its range if outside it."""
        where = f"{origin}: " if origin else ""
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
            raise InputError(f"{where}live input {self.key} must be a number, got {value!r}")
        value = float(value)
        if not (math.isfinite(value) and self.low <= value <= self.high):
            raise InputError(
                f"{where}live input {self.key} = {value:g} {self.unit} is outside its range "
                f"{self.low:g} to {self.high:g} {self.unit}"
            )
        return value

    @property
    def column(self) -> str:
        """Its CSV column: ``live_<key> [unit]``."""
        return f"live_{self.key} [{self.unit}]"


TARE = "tare"
"""The live input that zeroes the wrist sensor: the count of tares asked for."""

_MAX_TARES = 1e6


def live_keys(config: ScenarioConfig, slide_speed: float | None = None) -> dict[str, LiveKey]:
    """The live inputs of the resolved `config`'s scenario, by key, with their
    defaults (the config's values; the slide's `slide_speed` [m/s], the
    robot's own where None) and ranges.

    Every scenario has the gains (`gains.natural_frequency` where they are
    derived; `kp`, `kd` where the config gives them as numbers) and the
    wall's `wall.offset` and `wall.mount_stiffness`; the force scenarios add
    the force reference, the admittance damping, the approach speed and the
    tare; force-parallel's slide adds its speed.
    """
    spec = scenario_spec(config.controller)
    family = spec.family
    keys: list[LiveKey] = []
    if config.kp is None:
        omega = float(config.gains.natural_frequency)
        keys.append(
            LiveKey(
                "gains.natural_frequency", "rad/s", 0.2 * omega, 3.0 * omega, 0.5, omega, "ω gains"
            )
        )
    for name in ("kp", "kd"):
        value = getattr(config, name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            keys.append(
                LiveKey(name, "gain", 0.1 * value, 4.0 * value, 0.01 * value, float(value), name)
            )
    wall = config.wall
    offset = wall.offset
    keys.append(
        LiveKey("wall.offset", "m", offset - 0.02, offset + 0.03, 5e-4, offset, "wall offset")
    )
    stiffness = RIGID_MOUNT if wall.mount_stiffness is None else float(wall.mount_stiffness)
    highest = max(stiffness, RIGID_MOUNT)
    keys.append(LiveKey("wall.mount_stiffness", "N/m", 1e3, highest, 1e3, stiffness, "wall k"))
    if family == "force":
        force = config.force
        keys.append(
            LiveKey("force_reference", "N", 0.0, 60.0, 0.5, float(config.force_reference), "force")
        )
        damping = admittance_damping(config)
        keys.append(
            LiveKey(
                "force.admittance_damping",
                "N s/m",
                0.1 * damping,
                5.0 * damping,
                1.0,
                damping,
                "damping",
            )
        )
        keys.append(
            LiveKey(
                "force.approach_speed", "m/s", 0.005, 0.1, 0.001, force.approach_speed, "approach"
            )
        )
        if config.reference == "slide" and spec.force_loop == "parallel":
            speed = _slide_speed(config) if slide_speed is None else float(slide_speed)
            keys.append(LiveKey(SLIDE, "m/s", 0.0, max(0.1, speed), 0.001, speed, "slide"))
        if config.sensor.tare_time is None:  # a timed tare zeroes it otherwise
            keys.append(LiveKey(TARE, "count", 0.0, _MAX_TARES, 1.0, 0.0))
    return {key.key: key for key in keys}


def admittance_damping(config: ScenarioConfig) -> float:
    """F_c [N s/m] of the config (derived where None: max(|f_r|, 1 N) / v_a)."""
    force = config.force
    if force.admittance_damping is not None:
        return float(force.admittance_damping)
    return max(abs(config.force_reference), 1.0) / force.approach_speed


SLIDE = "motion.slide_speed"
"""The live input of force-parallel's slide: its peak speed along the face."""


def _slide_speed(config: ScenarioConfig) -> float:
    """The slide's speed [m/s]: `motion.slide_speed`, or the scenarios' default."""
    from drake_control.robots.setups import SLIDE_SPEED

    speed = config.motion.slide_speed
    return SLIDE_SPEED if speed is None else float(speed)


class InputSchedule:
    """Live inputs given ahead: from `time` on, `key` takes `value`.

    Built from (time [s], key, value) changes (`from_changes`), or from the
    ``live_<key> [unit]`` columns of a run's CSV (`from_csv`, the log of a
    live session, which replays it). A source of `LiveInputs`: `read` gives
    the values at a poll.
    """

    def __init__(self, changes: list[tuple[float, str, float]], origin: str = "the schedule"):
        self.origin = origin
        self.changes = sorted((float(t), str(k), v) for t, k, v in changes)
        for t, _key, _ in self.changes:
            if not (math.isfinite(t) and t >= 0):
                raise InputError(f"{origin}: a change at t = {t} s; times are >= 0 s")

    @classmethod
    def from_changes(cls, changes) -> InputSchedule:
        """From (time, key, value) triples or mappings with those names."""
        rows = []
        for change in changes:
            if isinstance(change, Mapping):
                rows.append((change["time"], change["key"], change["value"]))
            else:
                time, key, value = change
                rows.append((time, key, value))
        return cls(rows)

    @classmethod
    def from_csv(cls, filename: str | Path) -> InputSchedule:
        """From the ``t [s]`` and ``live_<key> [unit]`` columns of a run's CSV:
        each value where it changes (and at the start)."""
        path = Path(filename)
        try:
            with path.open(newline="") as file:
                reader = csv.reader(file)
                header = next(reader)
                rows = [row for row in reader if row]
        except (OSError, StopIteration) as error:
            raise InputError(f"cannot read the inputs file {path}: {error}") from None
        live = [(i, name) for i, name in enumerate(header) if name.startswith("live_")]
        if not header or header[0] != "t [s]" or not live:
            raise InputError(
                f"the inputs file {path} has no 't [s]' and 'live_<key> [unit]' columns: "
                f"give the CSV of a live run (drake-control live --csv FILE)"
            )
        # Row k is logged at the end of step k: it shows what the poll at the
        # step's start applied, one step earlier than its time.
        times = [float(row[0]) for row in rows]
        step = times[1] - times[0] if len(times) > 1 else 0.0
        changes, previous = [], {}
        for t, row in zip(times, rows, strict=True):
            for i, name in live:
                key = name.removeprefix("live_").rsplit(" [", 1)[0]
                value = float(row[i])
                if previous.get(key) != value:
                    changes.append((max(t - step, 0.0), key, value))
                    previous[key] = value
        return cls(changes, origin=str(path))

    def check(self, keys: Mapping[str, LiveKey]):
        """InputError unless every key is one of `keys` and every value in range."""
        for _, key, value in self.changes:
            if key not in keys:
                raise InputError(
                    f"{self.origin}: unknown live input {key!r} for this scenario; valid "
                    f"inputs: {', '.join(keys)}"
                )
            keys[key].check(value, self.origin)

    def start(self, keys: Mapping[str, LiveKey]):
        """Called once the scenario's live inputs are known: checks them (`check`)."""
        self.check(keys)

    def read(self, index: int, time: float, values: dict[str, float]) -> dict[str, float]:
        """The values at the poll at `time`: the last change at or before it."""
        out = dict(values)
        for t, key, value in self.changes:
            if t > time + 1e-9:
                break
            out[key] = float(value)
        return out


class LiveInputs(LeafSystem):
    """The live inputs, read from a source every poll period and held.

    .. pydrake_system::

        name: LiveInputs
        input_ports:
        - tip_wrench (with a tare)
        output_ports:
        - values
        - channels
        - zero (with a tare)

    ``values`` are the inputs as read, in the order of `keys` (what is
    logged); ``channels`` what the loop takes of them, `channels(values)`
    (gain scales, offsets); ``zero`` the wrist sensor's zero, the tip's
    wrench at the last tare (6).

    Args:
        keys: the live inputs (`live_keys`).
        source: an object with ``start(keys)`` (called here) and
            ``read(index, time, values) -> values`` (an `InputSchedule`,
            MeshCat's controls: `drake_control.live`).
        period: [s] between polls.
        channels: values (a dict) -> the channel vector.
    """

    def __init__(
        self,
        keys: Mapping[str, LiveKey],
        source,
        period: float,
        channels: Callable[[dict[str, float]], np.ndarray],
    ):
        super().__init__()
        self.keys, self.source, self.period = dict(keys), source, float(period)
        source.start(self.keys)
        self._names = list(self.keys)
        self._channels = channels
        defaults = {key: spec.default for key, spec in self.keys.items()}
        self._values = self.DeclareDiscreteState([defaults[k] for k in self._names])
        self._channel_state = self.DeclareDiscreteState(np.asarray(channels(defaults), float))
        self.DeclareStateOutputPort("values", self._values)
        self.DeclareStateOutputPort("channels", self._channel_state)
        self._tip_wrench = None
        if TARE in self.keys:
            self._tip_wrench = self.DeclareVectorInputPort("tip_wrench", 6)
            self._zero = self.DeclareDiscreteState(6)
            self.DeclareStateOutputPort("zero", self._zero)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, weak_callback(self._Poll))

    @property
    def names(self) -> list[str]:
        """The keys, in the order of ``values``."""
        return list(self._names)

    def _Poll(self, context: Context, state):
        held = context.get_discrete_state(self._values).get_value()
        current = dict(zip(self._names, held.tolist(), strict=True))
        index = round(context.get_time() / self.period)
        read = self.source.read(index, context.get_time(), current)
        values = [self.keys[k].check(read[k]) for k in self._names]
        new = dict(zip(self._names, values, strict=True))
        state.get_mutable_vector(self._values).SetFromVector(values)
        state.get_mutable_vector(self._channel_state).SetFromVector(self._channels(new))
        if self._tip_wrench is not None and new[TARE] > current[TARE]:
            state.get_mutable_vector(self._zero).SetFromVector(self._tip_wrench.Eval(context))


SETTLING = 5.84
"""w T_s of a critically damped second-order rise within 2 % at T_s:
1 - (1 + w T_s) e^(-w T_s) = 0.98 at w T_s = 5.834."""


def smoothing_filter(initial: np.ndarray, settling_time: float, step: float) -> LinearSystem:
    """A critically damped second-order low-pass per channel, discrete at
    `step` (the exact step for an input held over it): y'' + 2 w y' + w^2 y =
    w^2 u with w = SETTLING / `settling_time` (within 2 % after it), starting at
    rest on `initial`. Outputs [y; y'] (a change of u moves y with no step,
    y' with no step either)."""
    initial = np.asarray(initial, float)
    k = initial.size
    w = SETTLING / settling_time
    # x = [y; y'] (k channels each), and the exact step of x' = A x + B u for
    # u held over a step (Drake's zero-order-hold discretization).
    zero, eye = np.zeros((k, k)), np.eye(k)
    A = np.block([[zero, eye], [-(w**2) * eye, -2.0 * w * eye]])
    B = np.vstack([zero, w**2 * eye])
    continuous = LinearSystem(A, B, np.eye(2 * k), np.zeros((2 * k, k)))
    system = DiscreteTimeApproximation(continuous, step)
    system.configure_default_state(np.concatenate([initial, np.zeros(k)]))
    return system


@dataclasses.dataclass
class LivePorts:
    """The live inputs as the loop takes them, smoothed where a step would
    bump (`add_live_inputs`); None where the scenario lacks the input."""

    inputs: LiveInputs
    values: OutputPort
    """The inputs as read (what is logged), in the order of ``inputs.names``."""
    gain_scale: OutputPort | None
    """[s_p, s_d]: the factors on Kp and Kd."""
    wall_target: OutputPort
    """[ds, ds']: the face's offset from its start, and its rate."""
    wall_stiffness: OutputPort
    """[k] [N/m]: the face's mount."""
    approach: OutputPort | None
    """[f_r, v_a, dF_c]: `ContactApproach`'s ``live`` input."""
    zero: OutputPort | None
    """The wrist sensor's zero (6), from the tares."""
    slide_speed: OutputPort | None
    """[v, v'] of the slide's peak speed."""


def add_live_inputs(
    builder: DiagramBuilder, config: ScenarioConfig, keys: Mapping[str, LiveKey], source
) -> LivePorts:
    """Adds `LiveInputs` over `source` and what smooths its values for the
    loop: one `smoothing_filter` over the gains' scales, the wall, the
    approach speed, the admittance damping and the slide's speed (the force
    reference ramps in the approach), one over the sensor's zero."""
    defaults = {key: spec.default for key, spec in keys.items()}
    smooth = _smooth_channels(config, keys)
    names = list(smooth)

    def channels(values: dict[str, float]) -> np.ndarray:
        return np.array([smooth[name](values) for name in names])

    period, step = config.live.poll_period, config.time_step
    live = builder.AddNamedSystem("live_inputs", LiveInputs(keys, source, period, channels))
    ramp = builder.AddNamedSystem(
        "live_smoothing", smoothing_filter(channels(defaults), config.live.ramp_time, step)
    )
    builder.Connect(live.GetOutputPort("channels"), ramp.get_input_port())
    values = live.GetOutputPort("values")
    every = builder.AddNamedSystem(
        "live_all", Multiplexer([values.size(), ramp.get_output_port().size()])
    )
    builder.Connect(values, every.get_input_port(0))
    builder.Connect(ramp.get_output_port(), every.get_input_port(1))
    k = len(names)
    rows = {key: i for i, key in enumerate(live.names)}
    rows.update({name: len(rows) + i for i, name in enumerate(names)})
    rows.update({f"{name}'": len(live.names) + k + i for i, name in enumerate(names)})

    def pick(label: str, *entries: str) -> OutputPort | None:
        if not all(entry in rows for entry in entries):
            return None
        select = np.zeros((len(entries), every.get_output_port().size()))
        for i, entry in enumerate(entries):
            select[i, rows[entry]] = 1.0
        gain = builder.AddNamedSystem(f"live_{label}", MatrixGain(select))
        builder.Connect(every.get_output_port(), gain.get_input_port())
        return gain.get_output_port()

    zero = None
    if TARE in keys:
        zero_ramp = builder.AddNamedSystem(
            "live_zero_smoothing", smoothing_filter(np.zeros(6), config.live.ramp_time, step)
        )
        builder.Connect(live.GetOutputPort("zero"), zero_ramp.get_input_port())
        held = builder.AddNamedSystem("live_zero", MatrixGain(np.eye(6, 12)))
        builder.Connect(zero_ramp.get_output_port(), held.get_input_port())
        zero = held.get_output_port()
    return LivePorts(
        inputs=live,
        values=values,
        gain_scale=pick("gain_scale", "gain_p", "gain_d"),
        wall_target=pick("wall_target", "wall_offset", "wall_offset'"),
        wall_stiffness=pick("wall_stiffness", "wall_stiffness"),
        approach=pick("approach", "force_reference", "approach_speed", "extra_damping"),
        zero=zero,
        slide_speed=pick("slide_speed", "slide_speed", "slide_speed'"),
    )


def _smooth_channels(
    config: ScenarioConfig, keys: Mapping[str, LiveKey]
) -> dict[str, Callable[[dict[str, float]], float]]:
    """The smoothed channels of `keys`, by name, each a function of the values."""
    out: dict[str, Callable[[dict[str, float]], float]] = {}
    if "gains.natural_frequency" in keys:
        omega = keys["gains.natural_frequency"].default
        # Kp ~ w^2 and Kd ~ w (at the same damping ratio).
        out["gain_p"] = lambda v: (v["gains.natural_frequency"] / omega) ** 2
        out["gain_d"] = lambda v: v["gains.natural_frequency"] / omega
    elif "kp" in keys or "kd" in keys:
        out["gain_p"] = _ratio(keys, "kp")
        out["gain_d"] = _ratio(keys, "kd")
    offset = keys["wall.offset"].default
    out["wall_offset"] = lambda v: v["wall.offset"] - offset
    out["wall_stiffness"] = lambda v: v["wall.mount_stiffness"]
    if "force.approach_speed" in keys:
        damping = keys["force.admittance_damping"].default
        out["approach_speed"] = lambda v: v["force.approach_speed"]
        out["extra_damping"] = lambda v: v["force.admittance_damping"] - damping
    if SLIDE in keys:
        out["slide_speed"] = lambda v: v[SLIDE]
    return out


def _ratio(keys: Mapping[str, LiveKey], key: str) -> Callable[[dict[str, float]], float]:
    """value / default of `key`, or 1 where `keys` lacks it."""
    if key not in keys:
        return lambda v: 1.0
    default = keys[key].default
    return lambda v: v[key] / default


class LiveSlide(ReferenceOutputs, Diagram):
    """Force-parallel's slide at a live speed: the pose x_d = x_0 + d L sin(phi)
    back and forth along the face (direction d, half-stroke L) with phi' =
    v / L, v the peak speed (input ``speed`` [v, v'], smoothed), rising in
    by minimum jerk over `rise` from `start` [s] (ours: a live session has no
    end to slide toward). The phase and the offset along d with its two
    rates are one symbolic system, C++ affine maps turn them into the task
    vectors (no Python in the loop).

    .. pydrake_system::

        name: LiveSlide
        input_ports:
        - speed
        output_ports:
        - pose
        - velocity
        - acceleration
    """

    def __init__(
        self, home, direction, stroke: float, start: float, period: float, rise: float = 0.5
    ):
        super().__init__()
        home, direction = np.asarray(home, float), np.asarray(direction, float)
        builder = DiagramBuilder()
        phase = builder.AddNamedSystem("phase", _slide_phase(stroke, start, period, rise))
        builder.ExportInput(phase.get_input_port(), "speed")
        for order, name in enumerate(("pose", "velocity", "acceleration")):
            pick = np.zeros((home.size, 3))
            pick[:, order] = direction
            offset = home if order == 0 else np.zeros(home.size)
            empty = (np.zeros((0, 0)), np.zeros((0, 3)), [], np.zeros((home.size, 0)))
            along = builder.AddNamedSystem(name, AffineSystem(*empty, pick, offset))
            builder.Connect(phase.get_output_port(), along.get_input_port())
            builder.ExportOutput(along.get_output_port(), name)
        builder.BuildInto(self)


def _slide_phase(stroke: float, start: float, period: float, rise: float):
    """`LiveSlide`'s phase phi (discrete, advanced a step by phi' T) and its
    output [s, s', s''] (s = L sin(phi) along d) from the input [v, v'],
    evaluated in C++: phi' = v r / L, phi'' = (v' r + v r') / L with r the
    minimum-jerk rise 10 tau^3 - 15 tau^4 + 6 tau^5, tau = (t - start) /
    rise clamped to [0, 1]."""
    t, phi, v, dv = (Variable(name) for name in ("t", "phi", "v", "dv"))
    tau = symbolic_min(symbolic_max((t - start) / rise, 0.0), 1.0)
    r = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    r_rate = 30.0 * tau**2 * (1.0 - tau) ** 2 / rise
    rate, rate2 = v * r / stroke, (dv * r + v * r_rate) / stroke
    along = [
        stroke * sin(phi),
        stroke * cos(phi) * rate,
        stroke * (cos(phi) * rate2 - sin(phi) * rate * rate),
    ]
    return SymbolicVectorSystem(
        time=t,
        state=[phi],
        input=[v, dv],
        dynamics=[phi + period * rate],
        output=along,
        time_period=period,
    )
