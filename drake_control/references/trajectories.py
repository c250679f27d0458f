"""Reference trajectories: joint waypoints, task-space paths as Drake trajectories, one source.

A task path gives the reference pose x_r(t) with its exact first and second
derivatives (the inputs x_r, x'_r, x''_r of eqs. 7.38-7.40). Paths compose:
`Sequence` plays segments one after another and holds the last pose. Every
path is also a Drake ``PiecewisePolynomial`` (`TaskPath.trajectory`: the
circle as quintic pieces exact at 5 ms knots; a Python ``Trajectory``
subclass does not survive pydrake 1.51's Clone), which one C++
``TrajectorySource`` plays (`TaskTrajectorySource`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence as SequenceOf

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_control.errors import InputError

KNOT_SPACING = 0.005
"""[s] Longest piece of a non-polynomial path played as quintic pieces."""


def _vector(name: str, value, size: int | None = None) -> np.ndarray:
    array = np.array(value, dtype=float).reshape(-1)
    if size is not None and array.shape != (size,):
        raise InputError(f"{name} must have {size} entries, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} must be finite, got {array.tolist()}")
    return array


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be > 0, got {value}")
    return value


def joint_trajectory(waypoints, segment_duration: float, hold: float = 0.0) -> PiecewisePolynomial:
    """Returns minimum-jerk (quintic) segments through joint `waypoints`.

    Each segment starts and ends at rest (zero velocity and acceleration), so
    the trajectory is twice continuously differentiable, and after its end
    the reference acceleration is exactly zero (a TrajectorySource holds the
    end values).

    Args:
        waypoints: k configurations (k x n); one configuration gives a constant.
        segment_duration: time between waypoints [s].
        hold: time at rest on the first waypoint before the motion starts [s].
    """
    points = np.atleast_2d(np.array(waypoints, dtype=float))
    if not np.all(np.isfinite(points)):
        raise InputError("joint waypoints must be finite")
    if points.shape[0] == 1:
        return PiecewisePolynomial(points.T)
    T = _positive("segment_duration", segment_duration)
    hold = float(hold)
    if hold < 0:
        raise InputError(f"hold must be >= 0 s, got {hold}")
    pieces = [
        (T, _minimum_jerk_coefficients(a, b - a, T))
        for a, b in zip(points[:-1], points[1:], strict=True)
    ]
    if hold > 0:
        pieces.insert(0, (hold, points[0][:, None]))
    return _piecewise_polynomial(pieces)


def force_ramp(force, ramp_time: float) -> PiecewisePolynomial:
    """Returns a force reference that rises from zero to `force` (m) at rest
    to rest over `ramp_time` [s] (minimum jerk), then holds it; a step at
    t = 0 if `ramp_time` is 0."""
    force = np.asarray(force, dtype=float)
    if ramp_time == 0:
        return joint_trajectory([force], 1.0)
    return joint_trajectory([np.zeros_like(force), force], ramp_time)


def _quintic_coefficients(x0, v0, a0, x1, v1, a1, T: float) -> np.ndarray:
    """Returns the (m, 6) coefficients in t of the quintic with position, velocity
    and acceleration (x0, v0, a0) at t = 0 and (x1, v1, a1) at t = T."""
    x0, v0, a0, x1, v1, a1 = (np.asarray(a, dtype=float) for a in (x0, v0, a0, x1, v1, a1))
    d0 = x1 - (x0 + v0 * T + a0 * T**2 / 2)
    d1 = v1 - (v0 + a0 * T)
    d2 = a1 - a0
    c3 = (10 * d0 - 4 * d1 * T + d2 * T**2 / 2) / T**3
    c4 = (-15 * d0 + 7 * d1 * T - d2 * T**2) / T**4
    c5 = (6 * d0 - 3 * d1 * T + d2 * T**2 / 2) / T**5
    return np.stack([x0, v0, a0 / 2, c3, c4, c5], axis=1)


def _minimum_jerk_coefficients(x0: np.ndarray, delta: np.ndarray, T: float) -> np.ndarray:
    """Returns the (m, 6) coefficients in t of x0 + delta (10 tau^3 - 15 tau^4 + 6 tau^5),
    tau = t / T: at rest (zero velocity and acceleration) at t = 0 and t = T."""
    zero = np.zeros_like(x0)
    return _quintic_coefficients(x0, zero, zero, x0 + delta, zero, zero, T)


def _piecewise_polynomial(pieces) -> PiecewisePolynomial:
    """Returns the PiecewisePolynomial of consecutive (duration, (m, k) coefficients) pieces."""
    pieces = [(duration, c) for duration, c in pieces if duration > 0]
    breaks = np.concatenate([[0.0], np.cumsum([duration for duration, _ in pieces])])
    return PiecewisePolynomial(
        [np.array([[Polynomial(row)] for row in c]) for _, c in pieces], list(breaks)
    )


def rest_to_rest(breaks, values) -> PiecewisePolynomial:
    """Returns the scalar trajectory through `values` at `breaks`: a minimum-jerk
    move from rest to rest between two different successive values, a hold
    between equal ones (twice continuously differentiable)."""
    breaks, values = _vector("breaks", breaks), _vector("values", values)
    if breaks.size != values.size or breaks.size < 2 or np.any(np.diff(breaks) <= 0):
        raise InputError("rest_to_rest needs as many values as increasing breaks (2 or more)")
    pieces = [
        (t1 - t0, _minimum_jerk_coefficients(np.array([x0]), np.array([x1 - x0]), t1 - t0))
        for t0, t1, x0, x1 in zip(breaks[:-1], breaks[1:], values[:-1], values[1:], strict=True)
    ]
    trajectory = _piecewise_polynomial(pieces)
    trajectory.shiftRight(breaks[0])
    return trajectory


def minimum_jerk(tau: float) -> tuple[float, float, float]:
    """Returns s, ds/dtau, d2s/dtau2 of 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1]."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


class TaskPath:
    """A reference pose x_r(t) (m,) with its exact derivatives over [0, duration]."""

    duration: float = 0.0

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (x_r, x'_r, x''_r) at time `t` from the path's start."""
        raise NotImplementedError

    def polynomial_pieces(self) -> list:
        """Returns [(duration, (m, k) coefficients in local time)] of the path.

        A path that is not polynomial is cut into pieces of at most
        `KNOT_SPACING`, each the quintic that matches x_r, x'_r and x''_r
        exactly at both of its ends (twice continuously differentiable;
        within about 1e-9 m of the circle of the scenarios).
        """
        count = max(1, math.ceil(self.duration / KNOT_SPACING - 1e-9))
        h = self.duration / count
        pieces, start = [], self.evaluate(0.0)
        for k in range(1, count + 1):
            end = self.evaluate(k * h)
            pieces.append((h, _quintic_coefficients(*start, *end, h)))
            start = end
        return pieces

    def trajectory(self) -> PiecewisePolynomial:
        """Returns the path as a Drake trajectory of its `polynomial_pieces` (m x 1
        values over [0, duration]; a constant if the path has no duration)."""
        pieces = self.polynomial_pieces()
        if any(duration > 0 for duration, _ in pieces):
            return _piecewise_polynomial(pieces)
        return PiecewisePolynomial(self.start[:, None])

    @property
    def start(self) -> np.ndarray:
        return self.evaluate(0.0)[0]

    @property
    def end(self) -> np.ndarray:
        return self.evaluate(self.duration)[0]


class Hold(TaskPath):
    """Holds pose `x` for `duration` seconds."""

    def __init__(self, x, duration: float = 0.0):
        self._x = _vector("x", x)
        self.duration = max(float(duration), 0.0)

    def evaluate(self, t):
        zero = np.zeros_like(self._x)
        return self._x.copy(), zero, zero.copy()

    def polynomial_pieces(self):
        return [(self.duration, self._x[:, None])]


class PointToPoint(TaskPath):
    """A straight line from `x0` to `x1` with a minimum-jerk time profile.

    Every component (position and angles alike) moves along the line, at rest
    at both ends; components equal in `x0` and `x1` are held.
    """

    def __init__(self, x0, x1, duration: float):
        self._x0 = _vector("x0", x0)
        self._delta = _vector("x1", x1, self._x0.size) - self._x0
        self.duration = _positive("duration", duration)

    def evaluate(self, t):
        s, ds, dds = minimum_jerk(t / self.duration)
        T = self.duration
        return self._x0 + s * self._delta, ds / T * self._delta, dds / T**2 * self._delta

    def polynomial_pieces(self):
        return [(self.duration, _minimum_jerk_coefficients(self._x0, self._delta, self.duration))]


class Circle(TaskPath):
    """`turns` turns of a circle through `x0`, at rest at start and end.

    The circle lies in the plane spanned by the unit directions `u` and `v`
    (vectors of the task axes, orthogonal), with centre ``x0 - radius u``;
    other components are held at their values in `x0`. The phase follows a
    minimum-jerk profile, so the speed peaks mid-way. It plays as quintic
    pieces (`TaskPath.polynomial_pieces`).
    """

    def __init__(self, x0, radius: float, u, v, duration: float, turns: float = 1.0):
        self._x0 = _vector("x0", x0)
        self._u = _vector("u", u, self._x0.size)
        self._v = _vector("v", v, self._x0.size)
        if not (np.isclose(self._u @ self._u, 1) and np.isclose(self._v @ self._v, 1)):
            raise InputError("circle directions u and v must be unit vectors")
        if not np.isclose(self._u @ self._v, 0):
            raise InputError("circle directions u and v must be orthogonal")
        self._radius = _positive("radius", radius)
        self.duration = _positive("duration", duration)
        self._angle = 2.0 * np.pi * float(turns)

    def evaluate(self, t):
        s, ds, dds = minimum_jerk(t / self.duration)
        T, r, u, v = self.duration, self._radius, self._u, self._v
        a, da, dda = self._angle * s, self._angle * ds / T, self._angle * dds / T**2
        c, sn = np.cos(a), np.sin(a)
        x = self._x0 - r * u + r * (c * u + sn * v)
        xd = r * da * (-sn * u + c * v)
        xdd = r * dda * (-sn * u + c * v) - r * da**2 * (c * u + sn * v)
        return x, xd, xdd


class Sequence(TaskPath):
    """Plays `segments` one after another; before 0 and after the end it holds."""

    def __init__(self, segments: SequenceOf[TaskPath]):
        if not segments:
            raise InputError("a Sequence needs at least one segment")
        self._segments = list(segments)
        self._starts = np.cumsum([0.0] + [s.duration for s in self._segments])
        self.duration = float(self._starts[-1])

    def evaluate(self, t):
        index = int(np.searchsorted(self._starts, t, side="right")) - 1
        index = min(max(index, 0), len(self._segments) - 1)
        segment = self._segments[index]
        local = min(max(t - self._starts[index], 0.0), segment.duration)
        return segment.evaluate(local)

    def polynomial_pieces(self):
        return [piece for segment in self._segments for piece in segment.polynomial_pieces()]


class ReferenceOutputs:
    """Accessors of a task reference's outputs ``pose``, ``velocity``, ``acceleration``
    (x_r, x'_r, x''_r), shared by every system that produces one."""

    def get_output_port_pose(self):
        return self.GetOutputPort("pose")

    def get_output_port_velocity(self):
        return self.GetOutputPort("velocity")

    def get_output_port_acceleration(self):
        return self.GetOutputPort("acceleration")


class TaskTrajectorySource(ReferenceOutputs, Diagram):
    """Outputs a task path's reference pose, velocity and acceleration at time t.

    The path's polynomial pieces play in Drake's C++ ``TrajectorySource``
    (no Python in the loop); before 0 and after its duration the path's ends
    are held.

    .. pydrake_system::

        name: TaskTrajectorySource
        output_ports:
        - pose
        - velocity
        - acceleration

    Args:
        path: the TaskPath.
    """

    def __init__(self, path: TaskPath):
        super().__init__()
        self.path = path
        m = path.start.size
        builder = DiagramBuilder()
        source = builder.AddNamedSystem(
            "trajectory", TrajectorySource(path.trajectory(), output_derivative_order=2)
        )
        split = builder.AddNamedSystem("split", Demultiplexer([m, m, m]))
        builder.Connect(source.get_output_port(), split.get_input_port())
        for i, name in enumerate(("pose", "velocity", "acceleration")):
            builder.ExportOutput(split.get_output_port(i), name)
        builder.BuildInto(self)


def task_reference_source(path: TaskPath) -> TaskTrajectorySource:
    """Returns the system that outputs `path` (a `TaskTrajectorySource`)."""
    return TaskTrajectorySource(path)
