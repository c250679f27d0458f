"""The wall in front of the robot: its configuration and its model in a plant.

A compliant hydroelastic box (models/wall.sdf) whose face the tool presses;
the controllers believe the face is at `WallConfig.distance`, and
`WallConfig.offset` is what they do not know.
"""

import dataclasses
import math
import numbers
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex, PrismaticJoint
from pydrake.symbolic import Variable, sqrt
from pydrake.symbolic import max as symbolic_max
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, SymbolicVectorSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_control.errors import InputError
from drake_control.references.trajectories import rest_to_rest
from drake_control.robots.models import DRAKE_NAMESPACE, make_parser, models_dir

DEFAULT_WALL_DISTANCE = 0.6
"""[m] The wall's nominal face where `WallConfig.distance` is None."""

DEFAULT_NORMAL = (1.0, 0.0, 0.0)
"""The direction in which the tool presses the default face: into the wall in front, +x."""

WALL_SIZE = 1.2
"""[m] The wall's face is WALL_SIZE x WALL_SIZE (models/wall.sdf), 0.1 m thick."""

MOTION_KINDS = ("", "retreat", "sinusoid")
"""`WallMotion.kind`: none, a retreat and return, a sinusoid along the normal."""


@dataclasses.dataclass
class WallMotion:
    """How the face moves along its normal (the controllers do not know it).

    ``retreat``: at `start` the face moves `distance` away from the tool (a
    minimum-jerk move of `transition`: sudden, the contact is lost), stays
    away for `hold`, and returns over `return_time` (pushing the tool back:
    the admittance yields at the face's speed v under a force error of about
    F_c v).
    ``sinusoid``: from `start`, `amplitude` sin(2 pi `frequency` (t - start)),
    its amplitude rising over the first period (minimum jerk).
    """

    kind: str = ""
    """"" (a still face), "retreat" or "sinusoid"."""

    start: float = 1.5
    """[s] When the motion starts."""

    distance: float = 0.01
    """[m] How far a retreat moves the face away from the tool."""

    hold: float = 1.5
    """[s] How long a retreated face stays away."""

    transition: float = 0.05
    """[s] The duration of a retreat's move away."""

    return_time: float = 1.0
    """[s] The duration of a retreat's move back (its peak speed 1.875
    distance / return_time: 1.9 cm/s by default, below the approach speed)."""

    amplitude: float = 0.002
    """[m] The sinusoid's amplitude along the normal."""

    frequency: float = 1.0
    """[Hz] The sinusoid's frequency."""


@dataclasses.dataclass
class WallConfig:
    """The surface the tool presses: a compliant hydroelastic box.

    Its contact face is the plane n . p = `distance` + `offset` in world, n
    the unit `normal` (the direction in which the tool presses the face; +x
    by default, the wall in front of the robot). The controllers believe the
    face is at `distance`; `offset` is the error of that belief (true minus
    nominal) [m]; `motion` moves the face along n.
    """

    distance: float | None = None
    """Nominal distance of the contact face from world's origin along the
    normal [m]; None: 0.6 m (`DEFAULT_WALL_DISTANCE`) for the default
    normal, or where the robot's derived home faces it (a robot from a
    file, a small arm, another normal: `drake_control.robots.derive`)."""

    offset: float = 0.0
    """True minus nominal position of the face along the normal [m], unknown to controllers."""

    hydroelastic_modulus: float = 3.0e6
    """Hydroelastic modulus of the wall [Pa] (a sponge ~1e5, glass ~1e8)."""

    dissipation: float = 5.0
    """Hunt-Crossley dissipation [s/m]."""

    friction: float = 0.2
    """Coulomb friction coefficient of the wall's surface (static = dynamic)."""

    normal: list[float] = dataclasses.field(default_factory=lambda: list(DEFAULT_NORMAL))
    """The direction in which the tool presses the face (three numbers, made
    unit): [1, 0, 0] a wall in front, [0, 0, -1] a table, between them an
    inclined face."""

    motion: WallMotion = dataclasses.field(default_factory=WallMotion)
    """How the face moves along its normal."""

    mount_stiffness: float | None = None
    """[N/m] The spring that holds the face along its normal; None: rigid
    (welded, or a moving face's stiff track, `RIGID_MOUNT`). A softer mount
    gives under the force: the surface is then the contact's stiffness and
    this spring in series."""

    def __post_init__(self):
        for name in ("distance", "offset", "hydroelastic_modulus", "dissipation", "friction"):
            value = getattr(self, name)
            if name == "distance" and value is None:
                continue
            _real(f"wall.{name}", value)
        if self.hydroelastic_modulus <= 0:
            raise InputError(
                f"wall.hydroelastic_modulus must be > 0 Pa, got {self.hydroelastic_modulus}"
            )
        for name in ("dissipation", "friction"):
            if getattr(self, name) < 0:
                raise InputError(f"wall.{name} must be >= 0, got {getattr(self, name)}")
        unit_normal(self.normal)
        _check_motion(self)
        if (
            self.mount_stiffness is not None
            and _real("wall.mount_stiffness", self.mount_stiffness) <= 0
        ):
            raise InputError(f"wall.mount_stiffness must be > 0 N/m, got {self.mount_stiffness}")

    @property
    def on_track(self) -> bool:
        """Whether the face rides on a track (it moves, or its mount gives)."""
        return bool(self.motion.kind) or self.mount_stiffness is not None

    @property
    def unit_normal(self) -> np.ndarray:
        """n, the unit normal (3,)."""
        return unit_normal(self.normal)

    @property
    def is_default_normal(self) -> bool:
        return bool(np.allclose(self.unit_normal, DEFAULT_NORMAL, rtol=0.0, atol=1e-12))

    @property
    def nominal_x(self) -> float:
        """The face's distance along the normal that the controllers believe in
        [m]: `distance`, or DEFAULT_WALL_DISTANCE where it is None."""
        return DEFAULT_WALL_DISTANCE if self.distance is None else self.distance

    @property
    def surface_x(self) -> float:
        """True distance of the contact face along the normal [m] (at rest)."""
        return self.nominal_x + self.offset


def _real(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{key} must be a number, got {value!r}")
    if not np.isfinite(value):
        raise InputError(f"{key} must be finite, got {value}")
    return float(value)


def unit_normal(normal) -> np.ndarray:
    """`normal` (three numbers) made unit; InputError for a zero or non-finite one."""
    try:
        vector = np.array(normal, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"wall.normal must be three numbers, got {normal!r}") from None
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise InputError(f"wall.normal must be three finite numbers, got {normal!r}")
    length = float(np.linalg.norm(vector))
    if length < 1e-9:
        raise InputError(f"wall.normal must not be zero, got {normal!r}")
    return vector / length


def _check_motion(wall: WallConfig):
    motion = wall.motion
    if not isinstance(motion, WallMotion):
        raise InputError(f"wall.motion must be a WallMotion, got {motion!r}")
    if motion.kind not in MOTION_KINDS:
        raise InputError(
            f"unknown wall.motion.kind {motion.kind!r}; valid kinds: "
            f"{', '.join(repr(k) for k in MOTION_KINDS)}"
        )
    numbers = ("start", "distance", "hold", "transition", "return_time", "amplitude", "frequency")
    for name in numbers:
        if _real(f"wall.motion.{name}", getattr(motion, name)) < 0:
            raise InputError(f"wall.motion.{name} must be >= 0, got {getattr(motion, name)}")
    if motion.kind == "retreat" and motion.distance >= WALL_SIZE:
        raise InputError(
            f"wall.motion.distance ({motion.distance:g} m) must be smaller than the wall's size "
            f"({WALL_SIZE:g} m)"
        )
    for name in ("transition", "return_time"):
        if motion.kind == "retreat" and not getattr(motion, name) > 0:
            raise InputError(f"wall.motion.{name} must be > 0 s for a retreat")
    if motion.kind == "sinusoid" and not motion.frequency > 0:
        raise InputError("wall.motion.frequency must be > 0 Hz for a sinusoid")
    # The base (world's origin) before the face (n . 0 < distance): a face
    # that comes nearer by more than the distance passes through it. (A face
    # with the base behind its plane, a table above it, clears the base
    # sideways: `face_center`.)
    toward = motion.amplitude if motion.kind == "sinusoid" else 0.0
    if wall.distance is not None and 0 < wall.surface_x <= toward:
        raise InputError(
            f"wall.motion drives the face through the robot's base: the face at "
            f"{wall.surface_x:g} m comes {toward:g} m nearer; keep the amplitude below the "
            f"distance"
        )


def surface_frame(normal) -> np.ndarray:
    """R_WS (3 x 3): the surface frame S, x_S = n (the pressing direction) and
    y_S, z_S along the face: z_S as near world's up (+z) as the face allows
    (world's +x for a horizontal face), y_S = z_S x x_S. The default wall
    (n = +x) has S = world."""
    n = unit_normal(normal)
    up = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    z = up - (up @ n) * n
    z /= np.linalg.norm(z)
    if np.allclose(n, DEFAULT_NORMAL, rtol=0.0, atol=1e-12):
        return np.eye(3)
    return np.column_stack([n, np.cross(z, n), z])


def motion_trajectory(wall: WallConfig, duration: float) -> PiecewisePolynomial:
    """The face's displacement s(t) along its normal over [0, `duration`] [m]
    (twice continuously differentiable; zero for a still face)."""
    motion = wall.motion
    if motion.kind == "retreat":
        t0, move, hold = motion.start, motion.transition, motion.hold
        breaks = [0.0, t0, t0 + move, t0 + move + hold, t0 + move + hold + motion.return_time]
        if t0 == 0:
            breaks, values = breaks[1:], [0.0, motion.distance, motion.distance, 0.0]
        else:
            values = [0.0, 0.0, motion.distance, motion.distance, 0.0]
        return rest_to_rest(breaks, values)
    if motion.kind == "sinusoid":
        return _sinusoid(motion, duration)
    return PiecewisePolynomial(np.zeros((1, 1)))


def _sinusoid(motion: WallMotion, duration: float) -> PiecewisePolynomial:
    """A sin(2 pi f (t - t0)) times a minimum-jerk rise over the first period,
    from t0, as cubic pieces of 2 ms that match its value and slope."""
    t0, omega, period = motion.start, 2 * np.pi * motion.frequency, 1.0 / motion.frequency
    times = np.arange(t0, max(duration, t0) + 0.0041, 0.002)

    def value_and_rate(t):
        tau = np.clip((t - t0) / period, 0.0, 1.0)
        rise = tau**3 * (10 - 15 * tau + 6 * tau**2)
        rate = 30 * tau**2 * (1 - tau) ** 2 / period
        wave, wave_rate = np.sin(omega * (t - t0)), omega * np.cos(omega * (t - t0))
        return motion.amplitude * rise * wave, motion.amplitude * (rate * wave + rise * wave_rate)

    samples = [value_and_rate(t) for t in times]
    position = np.array([[s for s, _ in samples]])
    rate = np.array([[r for _, r in samples]])
    if t0 > 0:
        times = np.concatenate([[0.0], times])
        position, rate = np.hstack([[[0.0]], position]), np.hstack([[[0.0]], rate])
    return PiecewisePolynomial.CubicHermite(times, position, rate)


def _wall_sdf(wall: WallConfig) -> str:
    """Returns models/wall.sdf with its contact values replaced by `wall`'s."""
    ET.register_namespace("drake", DRAKE_NAMESPACE)
    tree = ET.parse(models_dir() / "wall.sdf")
    values = {
        "hydroelastic_modulus": wall.hydroelastic_modulus,
        "hunt_crossley_dissipation": wall.dissipation,
        "mu_dynamic": wall.friction,
        "mu_static": wall.friction,
    }
    for tag, value in values.items():
        for element in tree.iter(f"{{{DRAKE_NAMESPACE}}}{tag}"):
            element.text = repr(float(value))
    return ET.tostring(tree.getroot(), encoding="unicode")


def wall_pose(wall: WallConfig, face_center: np.ndarray | None = None) -> RigidTransform:
    """X_W,wall: the wall's frame (its x along n, its y and z the surface frame's)
    on the face at distance + offset along n. The face (WALL_SIZE square, its
    frame's origin at the middle of its lower edge) is centred on
    `face_center`'s projection onto it; by default the frame's origin is the
    point of the face nearest world's origin (the default wall: in front,
    its lower edge on the floor)."""
    n, R_WS = wall.unit_normal, surface_frame(wall.normal)
    origin = wall.surface_x * n
    if face_center is not None:
        tangential = face_center - (face_center @ n) * n
        origin = origin + tangential - 0.5 * WALL_SIZE * R_WS[:, 2]
    return RigidTransform(RotationMatrix(R_WS), origin)


FACE_CLEARANCE = 0.1
"""[m] between the robot's base and the edge of a face that `face_center` places."""


def face_center(home: np.ndarray, base: np.ndarray, normal) -> np.ndarray:
    """Where a face of `normal` is centred for a tool at `home` (its tip, world
    [m]; or N x 3 of them): on the home, or beyond it along the face's axis
    (y_S or z_S) on which the home lies farther from the robot's `base`, far
    enough that the face clears the base by FACE_CLEARANCE (a table whose
    slab would cut the arm's column). The default wall instead stands on the
    floor in front (`wall_pose` with no centre)."""
    R_WS = surface_frame(normal)
    home = np.asarray(home, float)
    along = (home - np.asarray(base, float)) @ R_WS[:, 1:]
    axis = np.argmax(np.abs(along), axis=-1)
    farther = np.take_along_axis(along, np.expand_dims(axis, -1), -1)[..., 0]
    shift = np.maximum(0.0, 0.5 * WALL_SIZE + FACE_CLEARANCE - np.abs(farther))
    return home + (np.where(farther < 0, -1.0, 1.0) * shift)[..., None] * R_WS[:, 1 + axis].T


def on_face(point: np.ndarray, center: np.ndarray, normal, margin: float) -> np.ndarray:
    """Whether `point` (world [m], or N x 3) projects onto the face centred on
    `center` (the same shape) at least `margin` [m] inside its edges."""
    R_WS = surface_frame(normal)
    along = (np.asarray(point, float) - np.asarray(center, float)) @ R_WS[:, 1:]
    return np.all(np.abs(along) <= 0.5 * WALL_SIZE - margin, axis=-1)


RIGID_MOUNT = 1e6
"""[N/m] A rigid mount's spring (a moving face's track): on the wall's 50 kg,
critically damped, 22 Hz; 10 um under 10 N, a 1 Hz motion followed within
0.2 % (stiffer, its explicit step nears its limit at 1 kHz)."""


def add_wall(
    plant: MultibodyPlant, wall: WallConfig, face_center: np.ndarray | None = None, *, track=None
) -> ModelInstanceIndex:
    """Adds the wall of `wall` to `plant` at `wall_pose`: welded to world, or on
    a track along n, the prismatic joint "wall_motion" with an actuator,
    where the face moves or its mount gives (`WallConfig.on_track`) or
    `track` asks for it (a face a user moves live); `WallMount` drives it.

    Returns:
        The model instance, named "wall".
    """
    (instance,) = make_parser(plant).AddModelsFromString(_wall_sdf(wall), "sdf")
    frame = plant.GetFrameByName("wall", instance)
    X_WF = wall_pose(wall, face_center)
    if not (wall.on_track if track is None else track):
        plant.WeldFrames(plant.world_frame(), frame, X_WF)
        return instance
    rail = plant.AddFrame(FixedOffsetFrame("wall_track", plant.world_frame(), X_WF, instance))
    joint = plant.AddJoint(PrismaticJoint("wall_motion", rail, frame, [1.0, 0.0, 0.0]))
    plant.AddJointActuator("wall_motion", joint)
    return instance


def mount_gains(stiffness: float, mass: float) -> np.ndarray:
    """[k, 2 sqrt(k m)]: a mount of stiffness k, critically damped on the mass m."""
    k = max(float(stiffness), 0.0)
    return np.array([k, 2.0 * math.sqrt(k * mass)])


class WallMount(Diagram):
    """The spring and damper that hold a face on its track, along its normal.

    ``u = k (s_d - s) + 2 sqrt(k m) (s'_d - s')`` (`mount_gains`): the face
    (mass m) follows its target s_d (the motion plus the offset) through a
    critically damped mount of stiffness k, a constant (one MatrixGain) or,
    where `stiffness` is None, the input ``stiffness`` (a live value).
    Explicit, one step late: stable while sqrt(k / m) T stays well under 2
    (at 1e6 N/m and 1 kHz, 0.14).

    .. pydrake_system::

        name: WallMount
        input_ports:
        - wall_state
        - target
        - stiffness (where it is live)
        output_ports:
        - actuation

    Args:
        mass: m [kg], the face's body.
        stiffness: k [N/m], or None for the input.
    """

    def __init__(self, mass: float, stiffness: float | None = None):
        super().__init__()
        self.mass = float(mass)
        builder = DiagramBuilder()
        live = stiffness is None
        if live:
            mount = builder.AddNamedSystem("mount", _live_mount(self.mass))
        else:
            k, d = mount_gains(stiffness, self.mass)
            mount = builder.AddNamedSystem("mount", MatrixGain(np.array([[-k, -d, k, d]])))
        inputs = builder.AddNamedSystem("inputs", Multiplexer([2, 2, 1] if live else [2, 2]))
        builder.ExportInput(inputs.get_input_port(0), "wall_state")
        builder.ExportInput(inputs.get_input_port(1), "target")
        if live:
            builder.ExportInput(inputs.get_input_port(2), "stiffness")
        builder.Connect(inputs.get_output_port(), mount.get_input_port(0))
        builder.ExportOutput(mount.get_output_port(), "actuation")
        builder.BuildInto(self)

    def get_input_port_wall_state(self):
        return self.GetInputPort("wall_state")

    def get_input_port_target(self):
        return self.GetInputPort("target")

    def get_input_port_stiffness(self):
        return self.GetInputPort("stiffness")

    def get_output_port(self):
        return self.GetOutputPort("actuation")


def _live_mount(mass: float) -> SymbolicVectorSystem:
    """`WallMount`'s law with k from its second input, evaluated in C++ (a
    Python system a step would cost more than the law): input [s, s', s_d,
    s'_d, k], output u."""
    s, v, s_d, v_d, k = (Variable(name) for name in ("s", "v", "s_d", "v_d", "k"))
    spring = symbolic_max(k, 0.0)
    u = spring * (s_d - s) + 2.0 * sqrt(spring * mass) * (v_d - v)
    return SymbolicVectorSystem(input=[s, v, s_d, v_d, k], output=[u])
